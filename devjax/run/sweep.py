"""``devjax sweep``: one run per point of a grid (or list) of config overrides, one CSV of
their summary metrics.

A sweep file (YAML):

  base: paper.yaml            # the run config the points start from (relative to this file;
                              # optional: the built-in defaults)
  set: [backend=cpu]          # overrides every point gets (optional)
  grid:                       # the Cartesian product of these values ...
    seed: [0, 1, 2]
    stage1.zones: [separate, merged]
  points:                     # ... or an explicit list of override mappings
    - {world.duration: 1.0}

Each point runs in ``OUT/<index>_<key>=<value>...`` (resumable as any run), and
``OUT/summary.csv`` gets one row per point: its overrides, then the metrics of its stages
(``sweep_point.metrics``). Every point's config is checked before the first one runs.
"""

from __future__ import annotations

import csv
import itertools
import re
from collections.abc import Callable
from pathlib import Path

from devjax.run import config, executors
from devjax.run.config import ConfigError
from devjax.run.executors import EXECUTORS
from devjax.run.sweep_point import Point, new_invocation, text_of
from devjax.stages.config import CHANNELS, RunConfig


def points(spec: dict, where: str = "sweep") -> list[dict[str, object]]:
    """The override mappings of a sweep spec (``grid`` product or ``points`` list)."""
    unknown = set(spec) - {"base", "set", "grid", "points"}
    if unknown:
        raise ConfigError(
            f"{where}: unknown key {sorted(unknown)[0]} (allowed: base, grid, points, set)"
        )
    if ("grid" in spec) == ("points" in spec):
        raise ConfigError(f"{where}: give exactly one of grid or points")
    if "grid" in spec:
        grid = spec["grid"]
        if not isinstance(grid, dict) or not grid:
            raise ConfigError(f"{where}.grid: expected a mapping of key -> list of values")
        for k, v in grid.items():
            if not isinstance(v, list) or not v:
                raise ConfigError(f"{where}.grid.{k}: expected a non-empty list of values")
        keys = list(grid)
        return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*grid.values())]
    pts = spec["points"]
    if not isinstance(pts, list) or not pts or not all(isinstance(p, dict) for p in pts):
        raise ConfigError(f"{where}.points: expected a non-empty list of override mappings")
    return [dict(p) for p in pts]


def point_name(index: int, point: dict) -> str:
    label = ",".join(f"{k}={text_of(v)}" for k, v in point.items())
    return f"{index:03d}_" + re.sub(r"[^A-Za-z0-9._=,-]", "_", label)[:120]


def sweep(
    spec_path: str | Path,
    out: str | Path,
    *,
    stages: tuple[int, ...] = (1, 2, 3),
    resume: bool = False,
    force: bool = False,
    extra: tuple[str, ...] = (),
    log: Callable[[str], None] = print,
    progress: bool = True,
    reuse: str | Path | None = None,
    executor: str = "local",
    address: str | None = None,
    workers: int | None = None,
) -> Path:
    """Run every point of the sweep in ``spec_path``; returns the CSV's path.

    ``reuse``: a run directory whose complete stages are copied into a point's directory
    where that point would compute the same stage (the stage's config digest matches):
    a sweep over the teaching study's keys, say, runs stages 1 and 2 once. With it, every
    point resumes.

    ``executor``: ``local`` (this process, in order) or ``ray`` (a Ray task a point, on a
    local instance of ``workers`` CPUs or the cluster at ``address``: executors.py). The
    CSV is the same whichever runs the points."""
    if executor not in EXECUTORS:
        raise ConfigError(f"executor must be one of {list(EXECUTORS)}, got {executor!r}")
    if executor == "local" and (address is not None or workers is not None):
        raise ConfigError("--address and --workers are for --executor ray")
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    if executor == "ray":
        executors.import_ray()
    spec_path = Path(spec_path)
    spec = config.read_yaml(spec_path)
    pts = points(spec, str(spec_path))
    base = spec.get("base")
    base_data = config.read_yaml(spec_path.parent / base) if base else {}
    common = spec.get("set", [])
    if not isinstance(common, list) or not all(isinstance(s, str) for s in common):
        raise ConfigError(f"{spec_path}.set: expected a list of key.path=value strings")
    cfgs = []
    for p in pts:
        over = [*common, *extra, *(f"{k}={text_of(v)}" for k, v in p.items())]
        cfgs.append(config.from_dict(RunConfig, config.apply_overrides(base_data, over)))
    out = Path(out).resolve()
    invocation = new_invocation()
    work = [
        Point(i, point_name(i, p), dict(p), config.to_dict(cfg),
                        str(out / point_name(i, p)), tuple(stages), resume, force,
                        None if reuse is None else str(Path(reuse).resolve()), invocation)
        for i, (p, cfg) in enumerate(zip(pts, cfgs, strict=True))
    ]  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    if executor == "ray":
        rows = executors.run_ray(work, log, progress, address=address, workers=workers)
    else:
        rows = executors.run_local(work, log, progress)
    fields = list(dict.fromkeys(k for r in rows for k in r))
    csv_path = out / "summary.csv"
    with open(csv_path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    (out / "report.md").write_text(report(spec_path, rows, list(pts[0])))
    return csv_path


def report(spec_path: Path, rows: list[dict], keys: list[str]) -> str:
    """report.md of a sweep: per point, its overrides, the primitives' kinds and the
    clusters and ARI of each Stage I channel."""
    cols = [*keys, "stage1.n_primitives", "stage1.kinds"]
    chans = CHANNELS
    head = cols + [f"{c} k / ARI" for c in chans]
    lines = [f"# devjax sweep: {spec_path.name}", "", f"{len(rows)} runs; CSV: summary.csv.", ""]
    lines += ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for r in rows:
        cells = [str(r.get(c, "")) for c in cols]
        cells += [
            f"{r.get(f'stage1.{c}.clusters', '')} / {r.get(f'stage1.{c}.ari', '')}" for c in chans
        ]
        lines.append("| " + " | ".join(cells) + " |")
    if rows and "stage1.paper_kinds" in rows[0]:
        hits = sum(bool(r["stage1.paper_kinds"]) for r in rows)
        lines += ["", f"Primitives of exactly the paper's four kinds: {hits} of {len(rows)} runs."]
    return "\n".join(lines) + "\n"
