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
    dataset.save(out / "explore", arrays, meta)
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
    figures.object_trajectories(arrays, out / "fig7.png")
    ch = result["primitive_channel"]
    figures.hand_trajectories(
        arrays,
        np.asarray(result["rows"][ch]),
        np.asarray(result["labels"][ch]),
        result["primitives"],
        out / "fig8.png",
    )
    summary = {
        "channels": result["channels"],
        "n_primitives": len(result["primitives"]),
        "primitive_names": [p["name"] for p in result["primitives"]],
        "exploration": result["exploration"],
        "backend": meta["backend"],
    }
    _write_json(out / "summary.json", summary)
    return summary


STAGES: dict[int, tuple[str, Callable]] = {1: ("stage1", stage1)}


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
