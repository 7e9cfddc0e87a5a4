"""Stage II in a run directory: what it writes, and its section of report.md.

stage2/affordance.npz, effect.npz   the executions
stage2/curves.json                  the learning curves (Figs. 11, 12; ``in_hand``: the
                                    in-hand effect predictors', stage2.in_hand_effect own)
stage2/models.npz, models.json      the predictors (``load_predictors``)
stage2/study.json                   the Fig. 13 study
stage2/objects.json, executed.json  per object; the executed primitives
stage2/ml_comparison.json           jitted kernels against scikit-learn (``ml.compare``)
stage2/explore.json                 the rounds of active exploration (``stage2.explore``)
stage2/fig11-13.png
stage2/summary.json                 ``Stage2Summary``: a function of config and seed
stage2/timings.json                 the wall time of each part (s)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from devjax.run import figures
from devjax.run.rundir import RunDir, read_json, write_json
from devjax.run.stage1 import NAME as STAGE1
from devjax.run.stage1 import fmt_param
from devjax.stages.config import RunConfig
from devjax.stages.predictors import save_predictors
from devjax.stages.stage2 import Stage2Summary, run_stage2

NAME = "stage2"
REPORT_OBJECTS = 40  # rows of the report's per-object table (objects.json has them all)


def execute(cfg: RunConfig, run: RunDir, out: Path, log, progress: bool) -> Stage2Summary:
    """Run Stage II on the run's Stage I primitives and write its artifacts into ``out``."""
    if not run.is_complete(STAGE1):
        raise ValueError(
            f"stage 2 needs stage 1's primitives in {run.path}; run stages 1 and 2 together "
            "(--stages 1,2) or stage 1 first"
        )
    primitives = read_json(run.stage_dir(STAGE1) / "primitives.json")
    res = run_stage2(cfg, primitives, log, progress)
    for name, arrays in res.data.items():
        np.savez_compressed(out / f"{name}.npz", **arrays)
    curves = {"affordance": res.affordance_curves, "effect": res.effect_curves,
              "in_hand": res.in_hand_curves}  # fmt: skip
    write_json(out / "curves.json", curves)
    save_predictors(out, res.predictors)
    write_json(out / "study.json", res.study)
    write_json(out / "objects.json", res.objects)
    write_json(out / "executed.json", [
        {k: p[k] for k in ("name", "stage1_name", "size", "params")} for p in res.executed
    ])  # fmt: skip
    if res.comparison is not None:
        write_json(out / "ml_comparison.json", res.comparison)
    if res.explore_history:
        write_json(out / "explore.json", res.explore_history)
    figures.learning_curves(res.affordance_curves, out / "fig11.png", "accuracy (%)",
                            "Affordance detection on unseen objects", percent=True)  # fmt: skip
    held = {f"{b} (in the hand)": c for b, c in res.in_hand_curves.items()}
    figures.learning_curves({**res.effect_curves, **held}, out / "fig12.png", "error (cm)",
                            "Effect prediction error on unseen objects", percent=False)  # fmt: skip
    if res.study:
        figures.effect_study(res.study, out / "fig13.png")
    write_json(out / "timings.json", res.seconds)
    write_json(out / "summary.json", res.summary.to_json())
    return res.summary


def load_summary(d: Path) -> Stage2Summary:
    """The summary of a complete Stage II folder."""
    return Stage2Summary.from_json(read_json(d / "summary.json"))


def _timings(d: Path) -> dict[str, float]:
    """The wall time of each part (a folder written before timings.json had its own file
    keeps them in summary.json)."""
    if (d / "timings.json").exists():
        return read_json(d / "timings.json")
    return read_json(d / "summary.json").get("seconds", {})


def _pct(v) -> str:
    return "-" if v is None else f"{100 * v:.0f} %"


def _explored(d: Path, names) -> list[str]:
    """A line on Stage II.b's active exploration (``stage2.explore: active``), where it ran."""
    if not (d / "explore.json").exists():
        return []
    rounds = read_json(d / "explore.json")
    per = rounds[-1]["per_primitive"]
    return [
        f"The random-end executions were chosen actively, in {len(rounds)} rounds "
        f"(stage2/explore.json; docs/active-exploration.md): "
        f"{', '.join(f'{n} {k}' for n, k in zip(names, per, strict=True))} of "
        f"{rounds[-1]['executions']}.",
        "",
    ]


def report(d: Path) -> list[str]:
    """Stage II's section of report.md, from its complete folder ``d``."""
    summary = load_summary(d)
    curves = read_json(d / "curves.json")
    executed = read_json(d / "executed.json")
    objects = read_json(d / "objects.json")
    study = read_json(d / "study.json")
    done = read_json(d / "done.json")
    names = summary.primitives
    ex = summary.executions
    run_of = ", ".join(f"{p['name']} (from {p['stage1_name']})" for p in executed)
    lines = [
        "## Stage II: affordances and effects",
        "",
        "Executed primitives (the largest Stage I primitive of each kind): "
        f"{run_of}. "
        f"{ex['affordance']} executions for affordances, {ex['effect']} with random "
        "three-dimensional ends (some starting with the object in the hand), "
        f"on {len(objects)} objects; stage time {done['seconds']:.1f} s "
        f"(ML backend {summary.ml_backend}).",
        "",
        *_explored(d, names),
        "Where the time went (s): "
        + ", ".join(
            f"{k.removesuffix('_s').replace('_', ' ')} {v:.1f}" for k, v in _timings(d).items()
        )
        + ".",
        "",
        f"With {summary.train_objects} training objects, on {summary.test_objects} "
        f"unseen objects, mean over {summary.splits} splits:",
        "",
        "| primitive | affordance accuracy | majority-class accuracy | effect error (cm) | "
        "error along x, y, z (cm) | object in the hand at the start (cm) | "
        "no-motion error (cm) | visibility accuracy |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for b in names:
        a = curves["affordance"].get(b, {}).get("points") or [{}]
        e = curves["effect"].get(b, {}).get("points") or [{}]
        a, e = a[-1], e[-1]
        axes = ", ".join(f"{v:.2f}" for v in e.get("axis_error_cm", ())) or "-"
        # The in-hand error: of b's own in-hand predictor, else of the shared eff_b.
        own = (curves.get("in_hand", {}).get(b, {}).get("points") or [{}])[-1]
        held = ("-" if "mean" not in own and "in_hand_error_cm" not in e
                else f"{own.get('mean', e.get('in_hand_error_cm')):.2f}")  # fmt: skip
        lines.append(
            f"| {b} | {_pct(a.get('mean'))} | {_pct(a.get('base'))} | "
            f"{e['mean']:.2f} +- {e['std']:.2f} | {axes} | {held} | {e['no_motion_cm']:.2f} | "
            f"{_pct(e['visibility_accuracy'])} |"
            if "mean" in e
            else f"| {b} | {_pct(a.get('mean'))} | {_pct(a.get('base'))} | - | - | - | - | - |"
        )
    lines += ["", "Learning curves (mean over the splits; training objects in brackets):", ""]
    for kind, unit in (("affordance", "%"), ("effect", "cm"), ("in_hand", "cm")):
        for b, c in curves.get(kind, {}).items():
            pts = ", ".join(
                f"[{p['train_objects']}] {100 * p['mean'] if unit == '%' else p['mean']:.1f}"
                for p in c["points"]
            )
            if not c["points"] and "objects" in c:
                pts = (
                    f"none: {c['n']} {'in-hand' if kind == 'in_hand' else 'successful'} "
                    f"executions on {c['objects']} objects, fewer "
                    f"than the {summary.test_objects + 1} objects a split needs"
                )
            what = "effect in the hand" if kind == "in_hand" else kind
            lines.append(f"- {what} {b} ({unit}): {pts}")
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
                f"| {m.get('gain', float('nan')):.2f} | {fmt_param(p['mean'])} |"
            )
        lines += ["", "![Fig. 13 analogue](stage2/fig13.png)", ""]
    if (d / "ml_comparison.json").exists():
        cmp_ = read_json(d / "ml_comparison.json")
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
