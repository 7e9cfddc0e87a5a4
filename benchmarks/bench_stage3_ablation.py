"""Stage III's ablation (issue 49): what each change to the carry buys, on one config.

Each variant is the base config plus its overrides, run through stages 1-3 in its own run
directory (``devjax run``; the variants as parallel processes, each with its share of the
cores). The table it prints and writes (``benchmarks/results/``, as
``bench_stage3_ablation-TAG-DATE-HOST.json``) holds, per variant: Stage II's in-hand
effect errors on unseen objects, and per task and kind of demonstration Stage III's success
rate (the task's outcome, with its 95 % Wilson interval), the precise rate (3 cm), the
median goal error, and the oracle's rate beside it (``stage3.oracle_seeds``).
docs/stage3.md reads it.

    python benchmarks/bench_stage3_ablation.py --out runs/ablation --tag vm --jobs 2 \\
        --set backend=cpu ml.compare=false stage2.splits=10 stage3.emulation_goals=0 \\
        stage3.sweep_demos=0 stage3.oracle_seeds=4

Variants (``--variants`` picks some), each adding one change: ``object-shared``, the rules
before issue 49 (a held object's offsets from its perceived centre, one eff_b for the table
and the hand, a held object out of view remembered where last seen); ``hand-shared``,
offsets from the hand; ``hand-own``, each primitive's own in-hand predictor;
``hand-follow``, that predictor learning the displacement less the end (the held object
follows the hand); ``hand-follow-eye``, a held object out of view moved with the hand
(hand-eye coordination); ``hand-follow-eye-withdraw``, the empty hand out of the camera's
way before the robot looks after a step (every default since then);
``hand-follow-x10``, ten times the in-hand executions.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from _results import write

CAMERA = "stage3.held_position=camera"  # a held object out of view: where last seen
IN_PLACE = "stage3.withdraw_hand=false"  # the robot looks with the hand where the step left it
VARIANTS = {
    "object-shared": [
        "stage2.in_hand_offsets=object",
        "stage2.in_hand_effect=shared",
        CAMERA,
        IN_PLACE,
    ],
    "hand-shared": ["stage2.in_hand_effect=shared", CAMERA, IN_PLACE],
    "hand-own": ["stage2.in_hand_effect=own", CAMERA, IN_PLACE],
    "hand-follow": ["stage2.in_hand_effect=follow", CAMERA, IN_PLACE],
    "hand-follow-eye": ["stage2.in_hand_effect=follow", "stage3.held_position=hand", IN_PLACE],
    "hand-follow-eye-withdraw": [
        "stage2.in_hand_effect=follow",
        "stage3.held_position=hand",
        "stage3.withdraw_hand=true",
    ],
    "hand-follow-x10": ["stage2.in_hand_effect=follow", "stage2.in_hand_trials=40", IN_PLACE],
}


def run_variants(config: str, out: Path, names: list[str], common: list[str], jobs: int):
    """Run each variant (``devjax run``) into ``out/NAME``, ``jobs`` at a time; the wall
    time of each (s)."""
    cores = max(1, (os.cpu_count() or 1) // max(1, min(jobs, len(names))))
    pending, running, seconds = list(names), {}, {}
    while pending or running:
        while pending and len(running) < jobs:
            name = pending.pop(0)
            d = out / name
            d.mkdir(parents=True, exist_ok=True)
            cmd = [sys.executable, "-c", "from devjax.cli import main; main()", "run", config,
                   "--out", str(d), "--resume", *common, *VARIANTS[name]]  # fmt: skip
            env = {**os.environ, "OMP_NUM_THREADS": str(cores)}
            log = open(d / "ablation.log", "w")  # noqa: SIM115 (closed when it ends)
            running[name] = (subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env),
                             log, time.perf_counter())  # fmt: skip
            print(f"started {name}: {' '.join(cmd[3:])}", flush=True)
        time.sleep(2.0)
        for name, (proc, log, t0) in list(running.items()):
            if proc.poll() is not None:
                log.close()
                seconds[name] = time.perf_counter() - t0
                del running[name]
                print(f"{name}: exit {proc.returncode} in {seconds[name]:.0f} s", flush=True)
    return seconds


def collect(out: Path, names: list[str]) -> dict:
    """Per variant: its Stage II in-hand errors and Stage III's summary (``summary.json``)."""
    rows = {}
    for name in names:
        d = out / name
        try:
            s2 = json.loads((d / "stage2" / "summary.json").read_text())
        except FileNotFoundError as e:
            rows[name] = {"error": f"incomplete run: {e.filename}"}
            continue
        # A run without a Stage III summary (stages 1-2 alone, or stopped) has no tasks.
        third = d / "stage3" / "summary.json"
        s3 = json.loads(third.read_text()) if third.exists() else {"tasks": {}}
        tasks = {}
        for task, kinds in s3["tasks"].items():
            oracle = s3.get("oracle", {}).get(task, {})
            tasks[task] = {kind: _cell(r, oracle.get(kind)) for kind, r in kinds.items()}
        rows[name] = {
            "overrides": VARIANTS[name],
            "in_hand_effect_error_cm": s2.get("in_hand_effect_error_cm", {}),
            "effect_error_cm": s2["effect_error_cm"],
            "tasks": tasks,
        }
    return rows


def _cell(r: dict, oracle: dict | None) -> dict:
    cell = {
        "success_rate": r["success_rate"],
        "success_ci95": r["success_ci95"],
        "precise_rate": r["precise_rate"],
        "median_goal_error_cm": r["goal_error_cm"]["median"],
        "n": r["n"],
        "failures": r["failures"],
    }
    if oracle:
        cell["oracle_success_rate"] = oracle["success_rate"]
        cell["oracle_median_goal_error_cm"] = oracle["goal_error_cm"]["median"]
        cell["oracle_n"] = oracle["n"]
    return cell


def table(rows: dict) -> str:
    """The ablation as Markdown."""
    lines = ["| variant | in-hand error grasp / release / push (cm) | task | kind | success "
             "(95 % CI) | precise | median goal error | oracle | n |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]  # fmt: skip
    for name, row in rows.items():
        if "error" in row:
            lines.append(f"| {name} | {row['error']} | | | | | | | |")
            continue
        held = " / ".join(f"{row['in_hand_effect_error_cm'][b]:.1f}"
                          if b in row["in_hand_effect_error_cm"] else "-"
                          for b in ("grasp", "release", "push"))  # fmt: skip
        if not row["tasks"]:
            lines.append(f"| {name} | {held} | no Stage III summary | | | | | | |")
        for task, kinds in row["tasks"].items():
            for kind, c in kinds.items():
                lo, hi = c["success_ci95"]
                orc = (f"{100 * c['oracle_success_rate']:.0f} % (n {c['oracle_n']})"
                       if "oracle_success_rate" in c else "-")  # fmt: skip
                rate = f"{100 * c['success_rate']:.0f} % ({100 * lo:.0f}-{100 * hi:.0f})"
                med = f"{c['median_goal_error_cm']:.1f} cm"
                precise = f"{100 * c['precise_rate']:.0f} %"
                cells = (name, held, task, kind, rate, precise, med, orc, str(c["n"]))
                lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default="configs/paper.yaml")
    ap.add_argument("--out", type=Path, default=Path("runs/ablation"))
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--set", nargs="*", default=[], help="overrides common to every variant")
    ap.add_argument("--jobs", type=int, default=1, help="variants run at once")
    ap.add_argument("--tag", default="vm", help="the machine, in the result's name")
    ap.add_argument("--collect-only", action="store_true", help="read finished runs only")
    ap.add_argument("--note", default="", help="how the runs read were made, for the JSON")
    args = ap.parse_args(argv)
    seconds = {} if args.collect_only else run_variants(args.config, args.out, args.variants,
                                                        args.set, args.jobs)  # fmt: skip
    rows = collect(args.out, args.variants)
    print(table(rows))
    figures = [(f"{task} {kind} success, {name}", f"{100 * c['success_rate']:.0f} %",
                f"n {c['n']}")
               for name, row in rows.items() for task, kinds in row.get("tasks", {}).items()
               for kind, c in kinds.items()]  # fmt: skip
    write(f"bench_stage3_ablation-{args.tag}", {
        "config": args.config, "common_overrides": args.set, "variants": rows,
        "seconds": seconds, "jobs": args.jobs, "note": args.note,
    }, figures)  # fmt: skip


if __name__ == "__main__":
    main()
