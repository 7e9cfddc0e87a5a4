"""MJX against the CPU engine on swipe sequences in scenes of two objects: contact-pattern
agreement step by step, and sequence steps per second on each.

  python benchmarks/bench_sequences.py [--n 256] [--threads K] [--backends cpu mjx]

Every sequence is a world of two objects (SCENES: the acted-on object and a second one 11-16
cm away in a random direction, both at random on the table) and runs PLANS[i % 2]: a grasp
that lifts (Table I's grasp target, 6-10 cm up), a carry to a random point 5-12 cm away, a
put-down (lowered onto the table as perceived, opened, held still); or a push of the first
object towards the second, then a push of the second. Offsets are measured from each
engine's own perception of the scene (stages/sequences.py), so the engines run the same
commands on the same scenes and are compared per step by their contact patterns (pushing
is chaotic: positions are not compared). After the first step the two engines' worlds
differ (a push that went a little further), so later steps compare executions from
different states; ``same start`` also runs each step's swipes of the first engine, from its
start poses, on the second engine: the engines' parity on multi-object steps (held objects
included) without the history. Writes benchmarks/results/*.json.
"""

from __future__ import annotations

import argparse
import os
import time

import jax
import numpy as np

import _results  # benchmarks/ is on sys.path when a script in it runs
from devjax.engine import make_engine
from devjax.perception import contact_pattern
from devjax.perception.camera import CameraConfig
from devjax.stages.sequences import SceneRunner
from devjax.world import WorldConfig, as_swipe_params, get_object

SCENES = (("box5", "box8"), ("box6", "box4"), ("cyl5_up", "box6"), ("sphere5", "box8"))
INIT = (-0.10, -0.10, 0.05)
GRASP_TARGET = (0.024, 0.066, -0.032)
PUSH_TARGET = (0.0, -0.02, 0.0)


def layout(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 2, 3) centres: the first object in the placement area, the second 11-16 cm away
    in a random direction (NaN z: on the table)."""
    first = np.c_[rng.uniform(-0.08, 0.08, n), rng.uniform(-0.08, 0.02, n)]
    ang = rng.uniform(0, 2 * np.pi, n)
    dist = rng.uniform(0.11, 0.16, n)  # apart: box8 and box6 overlap at 9.9 cm corner to corner
    second = first + np.c_[dist * np.cos(ang), dist * np.sin(ang)]
    second[:, 1] = np.clip(second[:, 1], -0.22, 0.22)
    z = np.full((n, 1), np.nan)
    return np.stack([np.c_[first, z], np.c_[second, z]], axis=1)


def plan_step(j: int, state, rng: np.random.Generator):
    """(actor (n,), kinds (n,), params) of step j of every sequence (PLANS, by row parity)."""
    n = len(state.scene_index)
    carry = np.arange(n) % 2 == 0
    tgt = np.zeros((n, 3), np.float32)
    end = np.zeros((n, 3), np.float32)
    actor = np.zeros(n, np.int64)
    kinds = np.where(carry, "grasp", "push").astype("<U8")
    close = np.where(carry, 0.28, -1.0)
    open_ = np.full(n, -1.0)
    seen = state.remembered()  # (n, 2, 43) the engine's own view
    if j == 0:
        lift = rng.uniform(0.06, 0.10, n)
        tgt[carry] = GRASP_TARGET
        end[carry] = np.c_[
            np.tile(GRASP_TARGET[:2], (carry.sum(), 1)), GRASP_TARGET[2] + lift[carry]
        ]
        toward = seen[:, 1, 1:3] - seen[:, 0, 1:3]
        toward /= np.maximum(np.linalg.norm(toward, axis=1, keepdims=True), 1e-6)
        tgt[~carry] = PUSH_TARGET
        end[~carry] = np.c_[0.08 * toward[~carry], np.zeros((~carry).sum())]
    elif j == 1:
        ang, reach = rng.uniform(0, 2 * np.pi, n), rng.uniform(0.05, 0.12, n)
        end[carry] = np.c_[reach * np.cos(ang), reach * np.sin(ang), np.zeros(n)][carry]
        actor[~carry] = 1
        tgt[~carry] = PUSH_TARGET
        end[~carry] = (0.0, 0.08, 0.0)
    else:
        down = -(seen[:, 0, 3] - 0.5 * seen[:, 0, 6]) + 0.005
        tgt[:, 2] = end[:, 2] = down
        kinds[:] = "release"
        open_[:] = 0.5
        close[:] = -1.0
        actor[:] = 0
    params = as_swipe_params(np.tile(INIT, (n, 1)), tgt, end, close, open_)
    return actor, kinds, params


def run_backend(backend: str, n: int, threads: int, seed: int) -> dict:
    cfg = WorldConfig()
    scenes = [tuple(get_object(o) for o in s) for s in SCENES]
    rng = np.random.default_rng(seed)
    scene_index = np.arange(n) % len(scenes)
    centres = layout(rng, n)
    steps = []
    t0 = time.perf_counter()
    with SceneRunner(cfg, scenes, CameraConfig(self_padding=0.002), backend=backend,
                     nthread=threads, key=jax.random.key(seed)) as run:  # fmt: skip
        state = run.reset(scene_index, centres, require_seen=False)
        plan_rng = np.random.default_rng(seed + 1)
        for j in range(3):
            actor, kinds, params = plan_step(j, state, plan_rng)
            t1 = time.perf_counter()
            state, res = run.step(state, actor, kinds, params)
            pat = np.full(n, -1)
            if res.batch is not None:
                pat[res.ran] = contact_pattern(res.batch.rollouts.tactile)
            seconds = time.perf_counter() - t1
            steps.append({"pattern": pat, "ran": res.ran, "diverged": res.diverged,
                          "held_after": res.held_after, "seconds": seconds,
                          "batch": res.batch})  # fmt: skip
    return {"steps": steps, "seconds": time.perf_counter() - t0}


def same_start(steps: list[dict], backend: str, threads: int) -> dict:
    """Each step's swipes of the reference run (its start poses, actors, hand states) run
    again on ``backend``: contact-pattern agreement per step and over all."""
    cfg = WorldConfig()
    scenes = [tuple(get_object(o) for o in s) for s in SCENES]
    agree, compared = [], []
    with make_engine(backend, cfg, scenes, nthread=threads) as engine:
        for st in steps:
            ref = st["batch"]
            if ref is None:
                agree.append(float("nan"))
                compared.append(0)
                continue
            other = engine.run(ref.swipes).rollouts
            ok = ~ref.rollouts.diverged & ~other.diverged
            same = contact_pattern(ref.rollouts.tactile) == contact_pattern(other.tactile)
            agree.append(float(same[ok].mean()))
            compared.append(int(ok.sum()))
    total = sum(compared)
    overall = sum(a * c for a, c in zip(agree, compared, strict=True) if c) / max(total, 1)
    return {"agreement": overall, "compared": total, "per_step": agree}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=256)
    p.add_argument("--threads", type=int, default=os.cpu_count())
    p.add_argument("--backends", nargs=2, default=["cpu", "mjx"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-write", action="store_true")
    args = p.parse_args()
    out = {b: run_backend(b, args.n, args.threads, args.seed) for b in args.backends}
    a, b = args.backends
    per_step, rows = [], []
    for j in range(3):
        sa, sb = out[a]["steps"][j], out[b]["steps"][j]
        ok = sa["ran"] & sb["ran"] & ~sa["diverged"] & ~sb["diverged"]
        agree = float((sa["pattern"][ok] == sb["pattern"][ok]).mean()) if ok.any() else None
        held = float((sa["held_after"][ok] == sb["held_after"][ok]).mean()) if ok.any() else None
        secs = {f"{k}_seconds": out[k]["steps"][j]["seconds"] for k in args.backends}
        per_step.append({"step": j, "compared": int(ok.sum()), "agreement": agree,
                         "held_agreement": held, **secs})  # fmt: skip
        print(f"step {j}: {ok.sum()} compared, pattern agreement {agree:.1%}, "
              f"object in the hand agrees {held:.1%}, "
              + ", ".join(f"{k} {out[k]['steps'][j]['seconds']:.1f} s" for k in args.backends),
              flush=True)  # fmt: skip
    total = sum(s["compared"] for s in per_step)
    overall = sum(s["agreement"] * s["compared"] for s in per_step if s["compared"]) / max(total, 1)
    print(f"overall pattern agreement {overall:.1%} over {total} steps")
    same = same_start(out[a]["steps"], b, args.threads)
    print(f"same start ({b} from {a}'s start poses): pattern agreement "
          f"{same['agreement']:.1%} over {same['compared']} steps, per step "
          f"{[round(x, 3) for x in same['per_step']]}")  # fmt: skip
    rate = {k: 3 * args.n / sum(s["seconds"] for s in out[k]["steps"]) for k in args.backends}
    rows.append((f"{b}-{a} pattern agreement, 2-object sequences", f"{overall:.1%}", str(args.n)))
    rows.append((f"{b}-{a} pattern agreement, 2-object steps from the same start",
                 f"{same['agreement']:.1%}", str(args.n)))  # fmt: skip
    for k in args.backends:
        rows.append((f"{k} sequence steps/s, 2 objects (with perception)", f"{rate[k]:.1f}",
                     str(args.n)))  # fmt: skip
    if not args.no_write:
        path = _results.write(
            "bench_sequences",
            {"device": jax.devices()[0].device_kind, "backends": args.backends, "n": args.n,
             "threads": args.threads, "scenes": SCENES, "per_step": per_step,
             "overall_agreement": overall, "same_start": same, "steps_per_s": rate},
            rows,
        )  # fmt: skip
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
