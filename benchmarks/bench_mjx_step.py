"""What one MJX physics step costs under each physics setting: the cone, the contact
budget, solver iterations.

  python benchmarks/bench_mjx_step.py [--batch 8] [--variant "label:key=val,key=val" ...]
      [--phases]

One ``jax.vmap(mjx.step)`` over ``batch`` copies of the swipe world with the palm pressed on
the 5 cm box (6 contacts in MuJoCo C, every candidate evaluated in MJX), each world's palm
moved by up to 1 cm so that their contacts differ, jitted; compile time on its own, then
the mean of 20 steps after a warm-up step. Reports the candidate contacts and constraint
rows MJX allocates per world, and its solver iterations (in the last step, the most any
world took).
``--phases`` also times the step's parts on their own, each jitted and vmapped the same way
on the stepped state: ``fwd_position`` (kinematics, collision, constraint rows),
``collision`` alone, and the constraint ``solve``; what is left of the step (velocities,
actuation, smooth dynamics, sensors, integration) is the difference.
Writes benchmarks/results/bench_mjx_step-*.json (and regenerates RESULTS.md's summary).
"""

from __future__ import annotations

import argparse
import time
from functools import partial

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

import _results
from devjax._mjx import mjx
from devjax.bench.rollout import parse_settings
from devjax.world import WorldConfig, build_model, get_object

JITTER = 0.01  # m, per world, on the mount's x, y and z

DEFAULT_VARIANTS = [
    "elliptic:cone=elliptic,max_contact_points=None",
    "pyramidal:max_contact_points=None",
    "pyramidal cap32:max_contact_points=32",
    "pyramidal cap16:max_contact_points=16",
    "elliptic cap16:cone=elliptic,max_contact_points=16",
]


def pressed_state(model: mujoco.MjModel) -> mujoco.MjData:
    """The palm resting on the box's top corner region (several contacts)."""
    d = mujoco.MjData(model)
    d.qpos[:3] = (0.0, 0.0, 0.02)
    mujoco.mj_forward(model, d)
    return d


def _timed(fn, args: tuple, steps: int) -> float:
    """Milliseconds per call of jit(fn) on args, after compiling and one warm-up call."""
    compiled = jax.jit(fn).lower(*args).compile()
    jax.block_until_ready(compiled(*args))
    t0 = time.perf_counter()
    for _ in range(steps):
        out = compiled(*args)
    jax.block_until_ready(out)
    return 1e3 * (time.perf_counter() - t0) / steps


def _phase_times(mx, state, steps: int) -> dict[str, float]:
    """ms per batched call of the step's parts (see the module docstring)."""
    batched = partial(jax.vmap, in_axes=(None, 0))
    return {
        "fwd_position": _timed(batched(mjx.fwd_position), (mx, state), steps),
        "collision": _timed(batched(mjx.collision), (mx, state), steps),
        "solve": _timed(batched(mjx.solve), (mx, state), steps),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=8)
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--variant", action="append", default=[])
    p.add_argument("--phases", action="store_true", help="also time the step's parts")
    p.add_argument("--no-write", action="store_true")
    args = p.parse_args()
    out, rows = [], []
    for v in args.variant or DEFAULT_VARIANTS:
        label, _, spec = v.partition(":")
        over = parse_settings([s for s in spec.split(",") if s])
        m = build_model(WorldConfig(**over), get_object("box5"))
        d = pressed_state(m)
        mx = mjx.put_model(m, impl="jax")
        dx = mjx.put_data(m, d, impl="jax")
        batch = jax.tree_util.tree_map(
            lambda x: jnp.broadcast_to(x, (args.batch, *x.shape)) if hasattr(x, "shape") else x,
            dx,
        )
        # Each world's palm moved up to JITTER from the pressed pose, so the worlds' contacts
        # differ as in a real batch (the solver runs until its slowest world is done).
        jitter = np.random.default_rng(0).uniform(-JITTER, JITTER, (args.batch, 3))
        batch = batch.replace(qpos=batch.qpos.at[:, :3].add(jnp.asarray(jitter, batch.qpos.dtype)))
        step = jax.jit(jax.vmap(mjx.step, in_axes=(None, 0)))
        t0 = time.perf_counter()
        step_c = step.lower(mx, batch).compile()
        compile_s = time.perf_counter() - t0
        state = jax.block_until_ready(step_c(mx, batch))
        t0 = time.perf_counter()
        for _ in range(args.steps):
            state = step_c(mx, state)
        jax.block_until_ready(state)
        per_step = (time.perf_counter() - t0) / args.steps
        phases = _phase_times(mx, state, args.steps) if args.phases else {}
        res = {
            "label": label,
            "settings": over,
            "batch": args.batch,
            "candidate_contacts": int(batch._impl.contact.dist.shape[-1]),
            "constraint_rows": int(state._impl.efc_J.shape[-2]),
            "solver_iterations": int(state._impl.solver_niter.max()),
            "ms_per_batched_step": 1e3 * per_step,
            "world_steps_per_s": args.batch / per_step,
            "compile_s": compile_s,
            **({"phase_ms": phases} if phases else {}),
        }
        out.append(res)
        print(
            f"{label:18s} {res['candidate_contacts']:3d} contacts {res['constraint_rows']:4d} rows "
            f"{res['ms_per_batched_step']:8.2f} ms/step  {res['world_steps_per_s']:9.0f} "
            f"world-steps/s  {res['solver_iterations']:2d} solver its  compile {compile_s:5.1f} s"
            + "".join(f"  {k} {v:.2f} ms" for k, v in phases.items()),
            flush=True,
        )
        rows.append(
            (
                f"MJX world-steps/s, one step, palm on box ({label}: "
                f"{res['candidate_contacts']} contacts)",
                f"{res['world_steps_per_s']:.0f}",
                str(args.batch),
            )
        )
    if not args.no_write:
        device = jax.devices()[0].device_kind
        path = _results.write("bench_mjx_step", {"device": device, "variants": out}, rows)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
