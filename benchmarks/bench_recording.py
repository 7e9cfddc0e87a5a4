"""The cost of a run's rerun recording: each stage's recording time, beside the stage's own
wall time, and its size.

  python benchmarks/bench_recording.py --run RUN_DIR [--repeats 2] [key=value ...]

RUN_DIR: a complete run (every stage; the paper configuration is `devjax run --out
RUN_DIR`). Its stage folders are copied to a scratch directory, so RUN_DIR is left as it
is, and recorded there with the run's config and ``record.enabled=true`` (further
``record.*`` overrides apply), ``--repeats`` times; the best time is kept. A stage's own
time is its done.json's. Recording runs after the stages from their artifacts, so with it
off the stages' times are unchanged by construction (tests/test_recording.py checks that
nothing of rerun is even imported then).
Writes benchmarks/results/bench_recording-*.json (and regenerates RESULTS.md's summary).
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import _results
from devjax.run import config
from devjax.run.recording import FILE, FOLDER, PARTS
from devjax.run.recording import record as record_run
from devjax.run.rundir import RunDir, read_json
from devjax.stages.config import RunConfig


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, required=True, help="a complete run directory")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("overrides", nargs="*", help="record.* overrides")
    args = ap.parse_args()
    cfg = config.load(RunConfig, args.run / "config.yaml", ["record.enabled=true",
                                                             *args.overrides])  # fmt: skip
    missing = [n for n in PARTS if not (args.run / n / "done.json").exists()]
    if missing:
        raise SystemExit(f"{args.run} is not a complete run: {', '.join(missing)} missing")
    best: dict | None = None
    for _ in range(args.repeats):
        with tempfile.TemporaryDirectory() as scratch:
            d = Path(scratch) / args.run.name
            d.mkdir()
            for n in PARTS:
                shutil.copytree(args.run / n, d / n)
            shutil.copy(args.run / "config.yaml", d / "config.yaml")
            rd = RunDir(d, config.to_dict(cfg))
            t0 = time.perf_counter()
            info = record_run(cfg, rd, log=lambda s: None)
            info["total_s"] = time.perf_counter() - t0
            if best is None or info["total_s"] < best["total_s"]:
                best = info
    stages = {}
    rows = []
    for n in PARTS:
        own = read_json(args.run / n / "done.json")["seconds"]
        s = best["stages"][n]
        stages[n] = {"seconds": s["seconds"], "stage_seconds": own, "bytes": s["bytes"],
                     "counts": s["counts"], "share": s["seconds"] / own}  # fmt: skip
        rows.append((f"recording {n}", f"{s['seconds']:.1f} s (+{100 * s['seconds'] / own:.2f} %"
                     f" of the stage's {own:.0f} s), {s['bytes'] / 1e6:.1f} MB", ""))  # fmt: skip
        print(rows[-1][0], rows[-1][1])
    total_own = sum(v["stage_seconds"] for v in stages.values())
    print(f"all: {best['total_s']:.1f} s with the merge ({best['merge_s']:.1f} s), "
          f"{best['bytes'] / 1e6:.1f} MB; the stages took {total_own:.0f} s")  # fmt: skip
    payload = {
        "run": str(args.run),
        "config_seed": cfg.seed,
        "settings": {k: v for k, v in config.to_dict(cfg)["record"].items() if k != "enabled"},
        "stages": stages,
        "merge_s": best["merge_s"],
        "total_s": best["total_s"],
        "stages_s": total_own,
        "bytes": best["bytes"],
        "file": FILE,
        "folder": FOLDER,
        "repeats": args.repeats,
        "stage_times_note": "the run's own done.json times, measured when it ran",
    }
    path = _results.write("bench_recording", payload, rows)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
