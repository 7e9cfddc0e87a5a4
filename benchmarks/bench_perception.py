"""Perception speed: range frames per second (worlds x frames) at full resolution (with the
43-D features) and at the visibility resolution (visibility only), and what perception
would add to a swipe.

  python benchmarks/bench_perception.py [--batch 64] [--swipes 64] [--backend cpu|mjx]
      [--observe-batch B]

Scene: the 5 cm box in plain view, the hand beside it. B worlds are rendered at once
(``jax.vmap`` over worlds, and inside each frame over pixels); compile reported on its own,
then one timed call ending in ``block_until_ready``. A swipe needs 2 full frames (before
and after) and 200 visibility frames (one per control step); that cost is set against the
physics of the same number of swipes on the chosen engine, timed in the same run; then
the real perception pass (perception/observe.py) runs over those swipes' rollouts and is timed the
same way, which is the measured figure (the frame rates are its parts).
Writes benchmarks/results/bench_perception-*.json (and regenerates RESULTS.md's summary).
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

import _results
from devjax.engine import Swipes, make_engine
from devjax.perception import (
    CameraConfig,
    Frame,
    Observer,
    PerceptionConfig,
    RangeCamera,
    image_features,
    visibility,
)
from devjax.world import WorldConfig, build_model, get_object, sample_stage1


def frames(m, d, batch: int, rng) -> Frame:
    """(B,) frames of the box at random places in the placement area."""
    oq, mq = m.joint("object").qposadr[0], m.joint("mount_x").qposadr[0]
    xpos, xmat = [], []
    for _ in range(batch):
        xy = rng.uniform([-0.1, -0.05], [0.1, 0.05])
        d.qpos[:] = m.qpos0
        d.qpos[oq : oq + 2] = xy
        d.qpos[mq : mq + 3] = (xy[0] - 0.1, xy[1] - 0.1, 0.1)
        mujoco.mj_forward(m, d)
        xpos.append(d.geom_xpos.copy())
        xmat.append(d.geom_xmat.reshape(-1, 3, 3).copy())
    return Frame(jnp.asarray(np.array(xpos)), jnp.asarray(np.array(xmat)))


def timed(fn, *args) -> tuple[float, float]:
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    wall = time.perf_counter() - t0
    return wall, first - wall


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=64, help="worlds rendered at once")
    p.add_argument("--swipes", type=int, default=64, help="swipes for the physics peer")
    p.add_argument("--backend", choices=["cpu", "mjx"], default="cpu")
    p.add_argument("--observe-batch", type=int, default=None, help="worlds per observe call")
    p.add_argument("--no-write", action="store_true")
    args = p.parse_args()
    world, cam_cfg, pc = WorldConfig(), CameraConfig(), PerceptionConfig()
    box = get_object("box5")
    m = build_model(world, box)
    mx = mjx.put_model(m, impl="jax")
    cam = RangeCamera(cam_cfg, world, m)
    camp = jnp.asarray(cam.origin)
    full_dirs = jnp.asarray(cam.directions())
    s = cam_cfg.visibility_stride
    low_dirs = jnp.asarray(cam.directions(s))
    batch = frames(m, mujoco.MjData(m), args.batch, np.random.default_rng(0))

    @jax.jit
    def full(fr):
        def one(f):
            depth, _ = cam.render(mx, f)
            return image_features(depth, full_dirs, camp, pc, world)[0]

        return jax.vmap(one)(fr)

    @jax.jit
    def low(fr):
        def one(f):
            depth, _ = cam.render(mx, f, stride=s)
            return visibility(depth, low_dirs, camp, pc, world)

        return jax.vmap(one)(fr)

    full_s, full_c = timed(full, batch)
    low_s, low_c = timed(low, batch)
    fps_full, fps_low = args.batch / full_s, args.batch / low_s
    per_swipe = 2 / fps_full + 200 / fps_low  # s of perception per swipe

    n = args.swipes
    params, placement = sample_stage1(jax.random.key(0), n)
    origin = np.c_[placement, np.full(n, box.half_height)]
    engine = make_engine(args.backend, world, [box], batch=n)
    swipes = Swipes(np.zeros(n, int), params, origin)
    engine.run(swipes)  # compile and warm up
    t0 = time.perf_counter()
    batch_run = engine.run(swipes)
    physics = (time.perf_counter() - t0) / n
    engine.close()
    # The real pass over those swipes (perception/observe.py), as exploration runs it.
    observer = Observer(world, [box], cam_cfg, pc, batch=args.observe_batch)
    t0 = time.perf_counter()
    observer.observe(batch_run, jax.random.key(0))
    observe_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    seen = observer.observe(batch_run, jax.random.key(0))
    observe = (time.perf_counter() - t0) / n
    device = jax.devices()[0].device_kind
    h, w = low_dirs.shape[:2]
    res = {
        "device": device,
        "batch": args.batch,
        "full_resolution": [cam_cfg.width, cam_cfg.height],
        "visibility_resolution": [w, h],
        "frames_per_s_full_with_features": fps_full,
        "frames_per_s_visibility": fps_low,
        "compile_s_full": full_c,
        "compile_s_visibility": low_c,
        "perception_s_per_swipe": per_swipe,
        "physics_s_per_swipe": physics,
        "physics_backend": engine.name,
        "added_fraction": per_swipe / physics,
        "swipes": n,
        "observe_batch": observer.batch,
        "observe_s_per_swipe": observe,
        "observe_compile_s": observe_first - observe * n,
        "observe_added_fraction": observe / physics,
        "visible_fraction": float(seen.visible.mean()),
    }
    print(
        f"full {cam_cfg.width}x{cam_cfg.height}: {fps_full:8.1f} frames/s  visibility {w}x{h}: "
        f"{fps_low:8.1f} frames/s  perception {1e3 * per_swipe:.1f} ms/swipe against "
        f"{engine.name} physics {1e3 * physics:.1f} ms/swipe (+{100 * res['added_fraction']:.0f} %)"
    )
    print(
        f"observe pass on {n} swipes: {1e3 * observe:.1f} ms/swipe "
        f"(+{100 * res['observe_added_fraction']:.0f} % over the physics), "
        f"compile {res['observe_compile_s']:.1f} s"
    )
    rows = [
        (f"range frames/s with features, {cam_cfg.width}x{cam_cfg.height}, JAX on {device}",
         f"{fps_full:.1f}", str(args.batch)),
        (f"range frames/s, visibility only, {w}x{h}, JAX on {device}", f"{fps_low:.1f}",
         str(args.batch)),
        (f"perception time added to a swipe (2 full + 200 visibility frames) over the "
         f"{engine.name} engine's physics", f"+{100 * res['added_fraction']:.0f} %", str(n)),
        (f"observe pass added to a swipe over the {engine.name} engine's physics, "
         f"measured", f"+{100 * res['observe_added_fraction']:.0f} %", str(n)),
        ("observe pass compile s", f"{res['observe_compile_s']:.1f}", str(observer.batch)),
    ]  # fmt: skip
    if not args.no_write:
        path = _results.write("bench_perception", res, rows)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
