"""Wall time of ``devjax run`` per stage, from a cold and from a warm compilation cache.

  python benchmarks/bench_pipeline.py [--config configs/paper.yaml] [--stages 1]
      [--set key=value ...] [--sklearn] [--cold-only]

Runs ``devjax run CONFIG`` twice as a fresh process (so that nothing is compiled in
memory), each time into a new run directory: first with an empty JAX compilation cache
(cold), then with the cache the first run filled (warm). Per stage, the seconds the
orchestrator recorded in the stage's ``done.json``; per run, the process's wall time
(interpreter start and imports included). With Stage II, also its parts (executions,
learning curves, final models, the Fig. 13 study, the backend comparison) and, with
``--sklearn``, a third warm run with ``ml.backend=sklearn`` (``ml.compare=false``): Stage
II's learning on the jitted kernels against scikit-learn in the same benchmark.
``--cold-only`` skips the warm run (a large one-off, such as Stage I at N = 1e5 on the GPU).
What Stage I found (executions, primitives, compact k and ARI) is reported beside its time.
Writes benchmarks/results/bench_pipeline-*.json (and regenerates RESULTS.md's summary).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _results
from devjax.stages import Stage1Summary


def one_run(config: str, out: Path, cache: Path, stages: str, sets: list[str]) -> dict:
    env = {**os.environ, "DEVJAX_JAX_CACHE": str(cache), "PYTHONUNBUFFERED": "1"}
    cmd = [sys.executable, "-m", "devjax.cli", "run", config, "--out", str(out), "--stages",
           stages, "--quiet", *sets]  # fmt: skip
    t0 = time.perf_counter()
    # The run's log goes to stderr line by line as it comes, stamped with the seconds since
    # the start: a run stopped by a time limit (the GPU calls') still says how far it got.
    lines = []
    with subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True, bufsize=1) as proc:  # fmt: skip
        for line in proc.stdout:
            lines.append(line)
            print(f"  [{time.perf_counter() - t0:7.1f} s] {line.rstrip()}", file=sys.stderr,
                  flush=True)  # fmt: skip
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"devjax run failed (exit {proc.returncode}):\n{''.join(lines)}")
    per_stage = {}
    for d in sorted(out.glob("stage*")):
        per_stage[d.name] = json.loads((d / "done.json").read_text())["seconds"]
    parts, stage1 = {}, None
    if (out / "stage2" / "timings.json").exists():
        parts = json.loads((out / "stage2" / "timings.json").read_text())
    if (out / "stage1" / "summary.json").exists():  # what the run found, beside its time
        stage1 = json.loads((out / "stage1" / "summary.json").read_text())
    return {"wall_s": wall, "stages_s": per_stage, "stage2_parts_s": parts,
            "stage1_summary": stage1}  # fmt: skip


def _kinds(stage1_summary: dict) -> set[str]:
    """The primitive kinds among a Stage I summary's names (``grasp-2`` is a grasp)."""
    return set(Stage1Summary.from_json(stage1_summary).kinds)


def learning_s(r: dict) -> float:
    """Stage II's learning: the curves and the final models (not executions or study)."""
    p = r["stage2_parts_s"]
    return p.get("curves_s", 0.0) + p.get("models_s", 0.0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", default="configs/paper.yaml")
    p.add_argument("--stages", default="1")
    p.add_argument("--set", action="append", default=[], help="override key=value")
    p.add_argument("--sklearn", action="store_true",
                   help="a third, warm run with ml.backend=sklearn (Stage II)")  # fmt: skip
    p.add_argument("--cold-only", action="store_true",
                   help="the cold run only (a large one-off, e.g. Stage I at N = 1e5)")  # fmt: skip
    p.add_argument("--no-write", action="store_true")
    args = p.parse_args()
    if args.cold_only and args.sklearn:
        p.error("--sklearn needs the warm run: drop --cold-only")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cold = one_run(args.config, tmp / "cold", tmp / "cache", args.stages, args.set)
        warm = None
        if not args.cold_only:
            warm = one_run(args.config, tmp / "warm", tmp / "cache", args.stages, args.set)
        ref = None
        if args.sklearn:
            sets = [*args.set, "ml.backend=sklearn", "ml.compare=false"]
            ref = one_run(args.config, tmp / "sklearn", tmp / "cache", args.stages, sets)
    res = {"config": args.config, "stages": args.stages, "set": args.set, "cold": cold,
           "warm": warm, "sklearn": ref}  # fmt: skip
    runs = [("cold", cold)] + ([("warm", warm)] if warm is not None else [])
    for name, r in runs:
        stages = ", ".join(f"{k} {v:.1f} s" for k, v in r["stages_s"].items())
        print(f"{name} cache: {r['wall_s']:.1f} s wall ({stages})")
    label = args.config + (" " + " ".join(args.set) if args.set else "")
    rows = []
    for name, r in runs:
        rows.append((f"devjax run {label}, {name} compilation cache, wall s", f"{r['wall_s']:.1f}",
                     "-"))  # fmt: skip
        for stage, s in r["stages_s"].items():
            rows.append((f"devjax run {label}, {name} cache, {stage} s", f"{s:.1f}", "-"))
        for part, s in r["stage2_parts_s"].items():
            rows.append((f"devjax run {label}, {name} cache, stage2 {part}", f"{s:.1f}", "-"))
    s1 = cold["stage1_summary"]
    if s1 is not None:
        ex, ch = s1["exploration"], s1["channels"].get("compact")
        found = f"{s1['n_primitives']} primitives of kinds {sorted(_kinds(s1))}" + (
            f", compact k {ch['n_clusters']} ARI {ch['ari']:.3f}" if ch else "")  # fmt: skip
        rows.append((f"devjax run {label}, stage1 executions ({s1['backend']}); {found}",
                     str(ex["executions"]), "-"))  # fmt: skip
    if ref is not None:
        jax_s, sk_s = learning_s(warm), learning_s(ref)
        print(f"stage 2 learning: jax {jax_s:.1f} s, sklearn {sk_s:.1f} s")
        rows.append((f"devjax run {label}, stage2 learning (curves + models), jax, warm s",
                     f"{jax_s:.1f}", "-"))  # fmt: skip
        rows.append((f"devjax run {label}, stage2 learning, sklearn / jax time ratio",
                     f"{sk_s / max(jax_s, 1e-9):.2f}", "-"))  # fmt: skip
        rows.append((f"devjax run {label}, stage2 learning (curves + models), sklearn s",
                     f"{sk_s:.1f}", "-"))  # fmt: skip
        rows.append((f"devjax run {label}, ml.backend=sklearn, stage2 s",
                     f"{ref['stages_s'].get('stage2', 0.0):.1f}", "-"))  # fmt: skip
    if not args.no_write:
        path = _results.write("bench_pipeline", res, rows)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
