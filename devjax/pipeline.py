"""The orchestrator: the stages of a run, in order, in one run directory.

Each stage is a function of (config, run directory) that reads the artifacts of earlier
stages from the directory and writes its own into a partial folder, which the run
directory commits atomically (rundir.py). ``resume`` skips stages already complete for
this config. The report collects what every complete stage found.
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from devjax import config as config_mod
from devjax import dataset
from devjax.run_config import RunConfig
from devjax.rundir import RunDir

Log = Callable[[str], None]


def _write_json(path: Path, obj) -> None:
    path.write_text(json.dumps(obj, indent=2) + "\n")


def stage1(cfg: RunConfig, run: RunDir, out: Path, log: Log, progress: bool) -> dict:
    """Stage I into ``out``: explore/ (the dataset), primitives.json, table1.json,
    channels.json, clusters.npz (each channel's rows and labels), fig7.png, fig8.png."""
    from devjax import figures
    from devjax.stages.stage1 import run_stage1

    arrays, meta, result = run_stage1(cfg, log, progress)
    t0 = time.perf_counter()
    dataset.save(out / "explore", arrays, meta)
    log(f"stage 1: dataset written in {time.perf_counter() - t0:.1f} s")
    _write_json(out / "primitives.json", result["primitives"])
    _write_json(out / "table1.json", result["table1"])
    _write_json(
        out / "channels.json",
        {"primitive_channel": result["primitive_channel"], **result["channels"]},
    )
    np.savez_compressed(
        out / "clusters.npz",
        **{f"{k}_rows": np.asarray(v, np.int32) for k, v in result["rows"].items()},
        **{f"{k}_labels": np.asarray(v, np.int32) for k, v in result["labels"].items()},
    )
    t0 = time.perf_counter()
    figures.object_trajectories(arrays, out / "fig7.png")
    ch = result["primitive_channel"]
    figures.hand_trajectories(
        arrays,
        np.asarray(result["rows"][ch]),
        np.asarray(result["labels"][ch]),
        result["primitives"],
        out / "fig8.png",
    )
    log(f"stage 1: figures 7 and 8 drawn in {time.perf_counter() - t0:.1f} s")
    summary = {
        "channels": result["channels"],
        "n_primitives": len(result["primitives"]),
        "primitive_names": [p["name"] for p in result["primitives"]],
        "exploration": result["exploration"],
        "backend": meta["backend"],
    }
    _write_json(out / "summary.json", summary)
    return summary


def stage2(cfg: RunConfig, run: RunDir, out: Path, log: Log, progress: bool) -> dict:
    """Stage II into ``out``: affordance.npz and effect.npz (the executions), curves.json
    (Figs. 11, 12), models.npz + models.json (predictors.load_predictors), study.json
    (Fig. 13), objects.json, ml_comparison.json (when ``ml.compare``), fig11-13.png and
    summary.json (``affordance_accuracy`` and ``effect_error_cm`` per primitive, with all
    training objects)."""
    from devjax import figures
    from devjax.predictors import save_predictors
    from devjax.stages.stage2 import run_stage2

    if not run.is_complete("stage1"):
        raise ValueError(
            f"stage 2 needs stage 1's primitives in {run.path}; run stages 1 and 2 together "
            "(--stages 1,2) or stage 1 first"
        )
    primitives = json.loads((run.stage_dir("stage1") / "primitives.json").read_text())
    res = run_stage2(cfg, primitives, log, progress)
    for name, arrays in res["data"].items():
        np.savez_compressed(out / f"{name}.npz", **arrays)
    curves = {"affordance": res["affordance_curves"], "effect": res["effect_curves"]}
    _write_json(out / "curves.json", curves)
    save_predictors(out, res["predictors"])
    _write_json(out / "study.json", res["study"])
    _write_json(out / "objects.json", res["objects"])
    _write_json(out / "executed.json", [
        {k: p[k] for k in ("name", "stage1_name", "size", "params")} for p in res["executed"]
    ])  # fmt: skip
    if res["comparison"] is not None:
        _write_json(out / "ml_comparison.json", res["comparison"])
    figures.learning_curves(res["affordance_curves"], out / "fig11.png", "accuracy (%)",
                            "Affordance detection on unseen objects", percent=True)  # fmt: skip
    figures.learning_curves(res["effect_curves"], out / "fig12.png", "error (cm)",
                            "Effect prediction error on unseen objects", percent=False)  # fmt: skip
    if res["study"]:
        figures.effect_study(res["study"], out / "fig13.png")
    summary = res["summary"]
    _write_json(out / "summary.json", summary)
    return summary


STAGES: dict[int, tuple[str, Callable]] = {1: ("stage1", stage1), 2: ("stage2", stage2)}


def run(
    cfg: RunConfig,
    out: str | Path,
    *,
    stages: Sequence[int] = (1, 2, 3),
    resume: bool = False,
    force: bool = False,
    log: Log = print,
    progress: bool = False,
) -> dict[int, dict]:
    """Run the chosen stages that exist, in order; returns each stage's summary."""
    bad = [s for s in stages if s not in (1, 2, 3)]
    if bad:
        raise ValueError(f"stages are 1, 2 and 3, got {bad}")
    resolved = config_mod.to_dict(cfg)
    rd = RunDir(out, resolved, force=force)
    summaries = {}
    for s in sorted(set(stages)):
        if s not in STAGES:
            log(f"stage {s}: not built yet, skipped")
            continue
        name, fn = STAGES[s]
        if resume and rd.is_complete(name):
            log(f"stage {s}: complete, skipped (--resume)")
            summaries[s] = json.loads((rd.stage_dir(name) / "summary.json").read_text())
            continue
        t0 = time.perf_counter()
        tmp = rd.begin(name)
        summaries[s] = fn(cfg, rd, tmp, log, progress)
        rd.commit(name, tmp, {"seconds": time.perf_counter() - t0})
        log(f"stage {s}: done in {time.perf_counter() - t0:.1f} s -> {rd.stage_dir(name)}")
    rd.write_report(report(cfg, rd))
    return summaries


def report(cfg: RunConfig, rd: RunDir) -> str:
    """report.md from the complete stages of the run directory."""
    lines = ["# devjax run", "", f"Config: `{rd.path / 'config.yaml'}` (seed {cfg.seed}).", ""]
    if rd.is_complete("stage1"):
        lines += _stage1_report(rd.stage_dir("stage1"))
    else:
        lines += ["Stage I has not run in this directory.", ""]
    if rd.is_complete("stage2"):
        lines += _stage2_report(rd.stage_dir("stage2"))
    return "\n".join(lines) + "\n"


def _fmt(v) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(f"{x:+.2f}" for x in v) + "]"
    return f"{v:+.2f}" if v != -1 else "-1"


def _stage1_report(d: Path) -> list[str]:
    summary = json.loads((d / "summary.json").read_text())
    table = json.loads((d / "table1.json").read_text())
    channels = json.loads((d / "channels.json").read_text())
    prims = json.loads((d / "primitives.json").read_text())
    done = json.loads((d / "done.json").read_text())
    ex = summary["exploration"]
    pats = ", ".join(f"{k} {v}" for k, v in ex["patterns"].items())
    lines = [
        "## Stage I: behaviour primitives",
        "",
        f"{ex['executions']} executions ({ex['diverged']} diverged, left out) on the "
        f"{summary['backend']} engine in {done['seconds']:.1f} s. Contact patterns from the "
        f"physics: {pats}.",
        "",
        "Clusters per channel (X-means, BIC; DTW: k-medoids, k by silhouette) and the "
        "adjusted Rand index and purity (the share of executions in a cluster whose most "
        "common pattern is theirs) against the physics' contact pattern:",
        "",
        "| channel | executions | clusters | ARI | purity |",
        "| --- | --- | --- | --- | --- |",
    ]
    for name in ("visibility", "position", "raw", "compact", "dtw"):
        if name not in channels:
            lines.append(f"| {name} | - | - | - | - |")
            continue
        c = channels[name]
        lines.append(
            f"| {name} | {c['n']} | {c['n_clusters']} | {c['ari']:.3f} | {c['purity']:.3f} |"
        )
    lines += [
        "",
        f"Primitives from the `{channels['primitive_channel']}` clusters (Table I analogue; "
        "offsets in m from the object centre, close/open as trajectory fractions, -1 never; "
        "names read from each signature; the physics' patterns of the members beside them):",
        "",
        "| name | size | target | end | open | close | members' patterns |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row, p in zip(table, prims, strict=True):
        mix = ", ".join(f"{k} {v}" for k, v in p["physics_patterns"].items() if v)
        lines.append(
            f"| {row['name']} | {row['size']} | {_fmt(row['target'])} | {_fmt(row['end'])} | "
            f"{_fmt(row['open'])} | {_fmt(row['close'])} | {mix} |"
        )
    distinct = sorted({re.sub(r"-\d+$", "", p["name"]) for p in prims})
    lines += [
        "",
        f"{len(prims)} primitives; the distinct kinds their signatures name: "
        f"{', '.join(distinct)}.",
        "",
        "![Fig. 7 analogue: object paths](stage1/fig7.png)",
        "",
        "![Fig. 8 analogue: hand paths by primitive](stage1/fig8.png)",
        "",
    ]
    return lines


REPORT_OBJECTS = 40  # rows of the report's per-object table (objects.json has them all)


def _pct(v) -> str:
    return "-" if v is None else f"{100 * v:.0f} %"


def _stage2_report(d: Path) -> list[str]:
    summary = json.loads((d / "summary.json").read_text())
    curves = json.loads((d / "curves.json").read_text())
    executed = json.loads((d / "executed.json").read_text())
    objects = json.loads((d / "objects.json").read_text())
    study = json.loads((d / "study.json").read_text())
    done = json.loads((d / "done.json").read_text())
    names = summary["primitives"]
    ex = summary["executions"]
    run_of = ", ".join(f"{p['name']} (from {p['stage1_name']})" for p in executed)
    lines = [
        "## Stage II: affordances and effects",
        "",
        "Executed primitives (the largest Stage I primitive of each kind): "
        f"{run_of}. "
        f"{ex['affordance']} executions for affordances, {ex['effect']} with random ends, "
        f"on {len(objects)} objects; stage time {done['seconds']:.1f} s "
        f"(ML backend {summary['ml_backend']}).",
        "",
        "Where the time went (s): "
        + ", ".join(
            f"{k.removesuffix('_s').replace('_', ' ')} {v:.1f}"
            for k, v in summary["seconds"].items()
        )
        + ".",
        "",
        f"With {summary['train_objects']} training objects, on {summary['test_objects']} "
        f"unseen objects, mean over {summary['splits']} splits:",
        "",
        "| primitive | affordance accuracy | majority-class accuracy | effect error (cm) | "
        "no-motion error (cm) | visibility accuracy |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for b in names:
        a = curves["affordance"].get(b, {}).get("points") or [{}]
        e = curves["effect"].get(b, {}).get("points") or [{}]
        a, e = a[-1], e[-1]
        lines.append(
            f"| {b} | {_pct(a.get('mean'))} | {_pct(a.get('base'))} | "
            f"{e['mean']:.2f} +- {e['std']:.2f} | {e['no_motion_cm']:.2f} | "
            f"{_pct(e['visibility_accuracy'])} |"
            if "mean" in e
            else f"| {b} | {_pct(a.get('mean'))} | {_pct(a.get('base'))} | - | - | - |"
        )
    lines += ["", "Learning curves (mean over the splits; training objects in brackets):", ""]
    for kind, unit in (("affordance", "%"), ("effect", "cm")):
        for b, c in curves[kind].items():
            pts = ", ".join(
                f"[{p['train_objects']}] {100 * p['mean'] if unit == '%' else p['mean']:.1f}"
                for p in c["points"]
            )
            if not c["points"] and "objects" in c:
                pts = (
                    f"none: {c['n']} successful executions on {c['objects']} objects, fewer "
                    f"than the {summary['test_objects'] + 1} objects a split needs"
                )
            lines.append(f"- {kind} {b} ({unit}): {pts}")
    lines += ["", "![Fig. 11 analogue](stage2/fig11.png)", "",
              "![Fig. 12 analogue](stage2/fig12.png)", ""]  # fmt: skip
    if study:
        lines += ["Fig. 13 study: the predicted (and the simulated) displacement for ends all "
                  "around; about its mean over the ends, the cosine of each displacement with "
                  "its end offset (1: carried along the end) and the gain (displacement over "
                  "offset; 0: the same whatever the end):", "",
                  "| primitive | predicted cos | predicted gain | simulated cos | simulated gain "
                  "| mean predicted displacement (m) |",
                  "| --- | --- | --- | --- | --- | --- |"]  # fmt: skip
        for b, s in study.items():
            p, m = s["predicted_follow"], s["measured_follow"] or {}
            lines.append(
                f"| {b} | {p['cos']:.2f} | {p['gain']:.2f} | {m.get('cos', float('nan')):.2f} "
                f"| {m.get('gain', float('nan')):.2f} | {_fmt(p['mean'])} |"
            )
        lines += ["", "![Fig. 13 analogue](stage2/fig13.png)", ""]
    if (d / "ml_comparison.json").exists():
        cmp_ = json.loads((d / "ml_comparison.json").read_text())
        lines += [
            f"Jitted kernels against scikit-learn, {cmp_['train_objects']} training objects, "
            f"{cmp_['splits']} splits, the same folds and grid:",
            "",
            "| backend | "
            + " | ".join(f"{b} accuracy" for b in names)
            + " | "
            + " | ".join(f"{b} error (cm)" for b in names)
            + " | fit time (s) |",
            "| --- " * (2 * len(names) + 2) + "|",
        ]
        for be in ("jax", "sklearn"):
            r = cmp_[be]
            acc = " | ".join(_pct(r["affordance_accuracy"].get(b)) for b in names)
            err = " | ".join(
                f"{r['effect_error_cm'][b]:.2f}" if b in r["effect_error_cm"] else "-"
                for b in names
            )
            lines.append(f"| {be} | {acc} | {err} | {r['seconds']:.1f} |")
        lines.append("")
    head = "| object | " + " | ".join(f"{b} success | {b} moved (cm)" for b in names)
    lines += ["Per object (Stage II.a success; mean horizontal displacement over all "
              "executions; fell off the table):", "",
              head + " | fell off |", "| --- " * (2 * len(names) + 2) + "|"]  # fmt: skip
    shown = objects[:REPORT_OBJECTS]
    for row in shown:
        cells = " | ".join(
            f"{_pct(row[f'{b}_success'])} | "
            + ("-" if row[f"{b}_moved_cm"] is None else f"{row[f'{b}_moved_cm']:.1f}")
            for b in names
        )
        lines.append(f"| {row['object']} | {cells} | {_pct(row['fell_off'])} |")
    if len(objects) > len(shown):
        lines += ["", f"(the first {len(shown)} of {len(objects)} objects; all of them, with "
                  "their specs, in stage2/objects.json)"]  # fmt: skip
    lines.append("")
    return lines
