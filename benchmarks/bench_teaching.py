"""Teaching rounds per second: a population's attempts demonstrated, watched and imitated
together (``teaching.teach``), against the same attempts imitated one at a time.

  python benchmarks/bench_teaching.py --run RUN_DIR [--tutors 4] [--rounds 2]
      [--peer-max M] [--backend auto|cpu|mjx] [key=value ...]

RUN_DIR: a run with Stage II complete (its predictors and config; the paper
configuration's by default in the docs). ``--tutors`` of each of the three rules, so a
round is up to 3 x tutors attempts. The first round (compilation and the engine's start
included) is reported on its own; then ``--rounds`` timed rounds. The peer: the last
round's attempts again (the first ``--peer-max`` of them, all by default), one
``imitate_all`` call each, in the same process (warm), against that round's time.
Writes benchmarks/results/bench_teaching-*.json (and regenerates RESULTS.md's summary).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import _results
from devjax.run import config
from devjax.run.rundir import read_json
from devjax.stages.config import RunConfig
from devjax.stages.predictors import load_predictors
from devjax.stages.stage3 import stage as stage3
from devjax.stages.stage3 import tasks as stage3_tasks
from devjax.stages.stage3 import teaching


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, required=True)
    ap.add_argument("--tutors", type=int, default=4)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument(
        "--peer-max",
        type=int,
        default=None,
        help="imitate at most this many of the last round's attempts one at a "
        "time (a large round on a card would take longer than the rest)",
    )
    ap.add_argument("--backend", default=None)
    ap.add_argument("overrides", nargs="*")
    args = ap.parse_args()
    over = [f"teaching.tutors={args.tutors}", f"teaching.budget={args.rounds + 1}",
            *([f"backend={args.backend}"] if args.backend else []), *args.overrides]  # fmt: skip
    cfg = config.load(RunConfig, args.run / "config.yaml", over)
    d2 = args.run / "stage2"
    executed = read_json(d2 / "executed.json")
    _, names, kinds, planner, swipes = stage3.robot_of(cfg, executed, load_predictors(d2))
    marks, sizes, states = [time.perf_counter()], [], []

    def tick(state: dict) -> None:
        marks.append(time.perf_counter())
        sizes.append(sum(1 for a in state["attempts"] if a["attempt"] == state["round"]))
        states.append(state)

    state, seconds = teaching.teach(cfg, planner, names, kinds, swipes, print, None, tick)
    rounds = [marks[i + 1] - marks[i] for i in range(len(marks) - 1)]
    first_s, timed = rounds[0], rounds[1:]
    attempts = sum(sizes[1:])
    # The peer: the last round's attempts again, one at a time (warm now). Rounds differ (a
    # path through the other object is not simulated, and the first rounds have many),
    # so the same attempts, from the round where the tutors are furthest along.
    robot = teaching.robot_config(cfg)
    t = [x.name for x in robot.stage3.tasks].index(cfg.teaching.task)
    last = len(states) - 1
    peer_attempts = teaching.round_attempts(robot, states[last - 1], last)[: args.peer_max]
    key = teaching.round_key(cfg, last)
    t0 = time.perf_counter()
    for a in peer_attempts:
        stage3_tasks.imitate_all(robot, t, planner, names, kinds, swipes, [a], key)
    one_s = time.perf_counter() - t0
    batched = attempts / sum(timed) if timed else None
    sequential = len(peer_attempts) / one_s
    payload = {
        "peer_round": last + 1,
        "peer_round_s": rounds[last],
        "peer_round_attempts": sizes[last],
        "peer_round_attempts_per_s": sizes[last] / rounds[last],
        "run": str(args.run),
        "backend": cfg.backend,
        "tutors_per_rule": args.tutors,
        "rules": [r.name for r in cfg.teaching.rules],
        "first_round_s": first_s,
        "first_round_attempts": sizes[0],
        "round_s": timed,
        "round_attempts": sizes[1:],
        "rounds_per_s": len(timed) / sum(timed) if timed else None,
        "attempts_per_s": batched,
        "sequential_attempts": len(peer_attempts),
        "sequential_s": one_s,
        "sequential_attempts_per_s": sequential,
        "parts_s": seconds,
    }
    rows = [("teaching rounds/s", f"{payload['rounds_per_s']:.4f}", f"{sizes[1:]} attempts"),
            ("attempts/s, the last round together", f"{sizes[last] / rounds[last]:.3f}", ""),
            ("attempts/s, the timed rounds together", f"{batched:.3f}", ""),
            ("attempts/s, one at a time", f"{sequential:.3f}", "")]  # fmt: skip
    for r in rows:
        print(*r)
    print(f"wrote {_results.write(f'bench_teaching-{cfg.backend}', payload, rows)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
