"""Perception speed: range frames per second at full resolution (depth and the 43-D
features) and at the visibility resolution, on both executions of the camera, and the
perception pass of a swipe against the swipe's physics, side by side.

  devjax bench perception [--batch 16] [--worlds 16] [--backend auto|cpu|mjx]
      [--threads N] [--observe-batch B] [--jax-pass]

Scene: the 5 cm box at random places in the placement area, the hand beside it.

- JAX (camera.py, features.py; the MJX engine's): B frames rendered at once (``jax.vmap``
  over frames, and inside each over pixels); compile on its own, then one timed call ending
  in ``block_until_ready``.
- MuJoCo C and the host (camera_mujoco.py, features_host.py; the CPU engine's, with
  ``--backend cpu``): its frame rates are those of the real pass (observe_cpu.py, on
  ``--threads`` worker processes) over the swipes below, with and without the visibility
  frames; its parts on one thread over the B frames: the ray cast, beside the OpenGL
  renderer's depth and segmentation buffers for the same camera where a headless context
  can be made (EGL); the host features, beside the JAX features jitted over a batch of the
  same depth images.

A swipe needs 2 full frames (before and after) and 200 visibility frames (one per control
step). The swipes' physics runs on the chosen engine, timed in the same run (after a warm-up
call); then the real perception pass over those rollouts (observe.py, and observe_cpu.py on
the CPU engine), timed the same way: that pass against the physics is the figure.
Writes benchmarks/results/bench_perception-*.json (and regenerates RESULTS.md's summary).
"""

from __future__ import annotations

import math
import os
import time

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from devjax._mjx import mjx
from devjax.bench.results import Figure, Report
from devjax.engine import Swipes, make_engine
from devjax.perception import (
    CameraConfig,
    CpuObserver,
    Frame,
    MujocoRangeCamera,
    Observer,
    PerceptionConfig,
    RangeCamera,
    image_features,
    visibility,
)
from devjax.perception import features_host as host
from devjax.world import WorldConfig, build_model, get_object, sample_stage1


def poses(m, batch: int, rng) -> np.ndarray:
    """(B, nq) the box at random places in the placement area, the hand beside it."""
    oq, mq = m.joint("object").qposadr[0], m.joint("mount_x").qposadr[0]
    out = np.repeat(m.qpos0[None], batch, axis=0)
    xy = rng.uniform([-0.1, -0.05], [0.1, 0.05], (batch, 2))
    out[:, oq : oq + 2] = xy
    out[:, mq : mq + 3] = np.c_[xy[:, 0] - 0.1, xy[:, 1] - 0.1, np.full(batch, 0.1)]
    return out


def frames_of(m, qs) -> Frame:
    d = mujoco.MjData(m)
    xpos, xmat = [], []
    for q in qs:
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        xpos.append(d.geom_xpos.copy())
        xmat.append(d.geom_xmat.reshape(-1, 3, 3).copy())
    return Frame(jnp.asarray(np.array(xpos), jnp.float32), jnp.asarray(np.array(xmat), jnp.float32))


def timed(fn, *args) -> tuple[float, float]:
    """(seconds of a warm call, seconds the first call took beyond it: compile)."""
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    wall = time.perf_counter() - t0
    return wall, first - wall


def gl_peer(m, cam_cfg: CameraConfig, qs) -> dict:
    """The OpenGL renderer's depth and segmentation buffers of the same camera (a pinhole of
    the same pitch; timing only), frames/s on one thread, or why it cannot run here."""
    try:
        r = mujoco.Renderer(m, cam_cfg.height, cam_cfg.width)
    except Exception as e:  # no GL context here: say so in the JSON
        return {"available": False, "why": f"{type(e).__name__}: {e}"}
    try:
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        axis = np.subtract(cam_cfg.look_at, cam_cfg.position)
        cam.lookat[:] = cam_cfg.look_at
        cam.distance = float(np.linalg.norm(axis))
        cam.azimuth = math.degrees(math.atan2(axis[1], axis[0]))
        cam.elevation = math.degrees(math.atan2(axis[2], np.linalg.norm(axis[:2])))
        pitch = math.tan(math.radians(cam_cfg.resolution_deg))
        m.vis.global_.fovy = 2 * math.degrees(math.atan(0.5 * cam_cfg.height * pitch))
        d = mujoco.MjData(m)

        def frame(q):
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            r.update_scene(d, camera=cam)
            r.enable_depth_rendering()
            depth = r.render()
            r.disable_depth_rendering()
            r.enable_segmentation_rendering()
            seg = r.render()
            r.disable_segmentation_rendering()
            return depth, seg

        frame(qs[0])
        t0 = time.perf_counter()
        for q in qs:
            frame(q)
        wall = time.perf_counter() - t0
        return {"available": True, "frames_per_s": len(qs) / wall, "gl": os.environ["MUJOCO_GL"]}
    finally:
        r.close()


def cpu_parts(m, world, cam, pc, qs) -> dict:
    """One thread's parts of the CPU execution on the frames ``qs`` (B, nq): the MuJoCo C
    ray cast (camera_mujoco.py), the host features (features_host.py) and, on the same depth
    images, the JAX features jitted over the batch (the alternative for the CPU)."""
    cpu = MujocoRangeCamera(cam, m)
    dirs, eye = cam.directions(), np.asarray(cam.origin, np.float32)
    data = mujoco.MjData(m)
    cpu.render(m, data, qs[:1])  # the static image, once
    t0 = time.perf_counter()
    depths, _ = cpu.render(m, data, qs)
    cast_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    for d in depths:
        host.image_features(d, dirs, eye, pc, world)
    host_features_s = time.perf_counter() - t0
    jax_features = jax.jit(
        jax.vmap(lambda dd: image_features(dd, jnp.asarray(dirs), jnp.asarray(eye), pc, world)[0])
    )
    jax_features_s, jax_features_c = timed(jax_features, jnp.asarray(depths))
    n = len(qs)
    return {
        "ray_cast_frames_per_s_one_thread": n / cast_s,
        "host_features_ms_per_frame_one_thread": 1e3 * host_features_s / n,
        "jax_features_ms_per_frame_batched": 1e3 * jax_features_s / n,
        "jax_features_compile_s": jax_features_c,
        "renderer": gl_peer(m, cam.cfg, qs),
    }


def run(args) -> Report:
    from devjax.engine import resolve_backend

    backend = resolve_backend(args.backend)[0]
    world, cam_cfg, pc = WorldConfig(), CameraConfig(), PerceptionConfig()
    box = get_object("box5")
    m = build_model(world, box)
    mx = mjx.put_model(m, impl="jax")
    cam = RangeCamera(cam_cfg, world, m)
    camp = jnp.asarray(cam.origin)
    full_dirs = jnp.asarray(cam.directions())
    s = cam_cfg.visibility_stride
    low_dirs = jnp.asarray(cam.directions(s))
    qs = poses(m, args.batch, np.random.default_rng(0))
    batch = frames_of(m, qs)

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
    cpu = cpu_parts(m, world, cam, pc, qs) if backend == "cpu" else None

    n = args.swipes
    params, placement = sample_stage1(jax.random.key(0), n)
    origin = np.c_[placement, np.full(n, box.half_height)]
    engine = make_engine(backend, world, [box], batch=n)
    swipes = Swipes(np.zeros(n, int), params, origin)
    engine.run(swipes)  # compile and warm up
    t0 = time.perf_counter()
    batch_run = engine.run(swipes)
    physics = (time.perf_counter() - t0) / n
    engine.close()

    def pass_s(observer) -> tuple[float, float, float]:
        """(s per swipe warm, compile s, visible share) of a perception pass."""
        t0 = time.perf_counter()
        observer.observe(batch_run, jax.random.key(0))
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        seen = observer.observe(batch_run, jax.random.key(0))
        per = (time.perf_counter() - t0) / n
        return per, first - per * n, float(seen.visible.mean())

    jax_pass = None
    if backend == "mjx" or args.jax_pass:
        jax_observer = Observer(world, [box], cam_cfg, pc, batch=args.observe_batch)
        jax_pass = pass_s(jax_observer)
    cpu_pass = None
    if backend == "cpu":
        # The pass, and the same without its visibility frames: the frame rates of the two.
        cpu_pass = pass_s(CpuObserver(world, [box], cam_cfg, pc, workers=args.threads))
        observer = CpuObserver(world, [box], cam_cfg, pc, workers=args.threads, visibility=False)
        observer.observe(batch_run, jax.random.key(0))  # the workers warm
        t0 = time.perf_counter()
        observer.observe(batch_run, jax.random.key(0))
        full_only = (time.perf_counter() - t0) / n
        cpu.update(workers=args.threads, frames_per_s_full_with_features=2 / full_only,
                   frames_per_s_visibility=200 / max(cpu_pass[0] - full_only, 1e-9))  # fmt: skip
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
        "perception_s_per_swipe": 2 / fps_full + 200 / fps_low,
        "physics_s_per_swipe": physics,
        "physics_backend": engine.name,
        "swipes": n,
        "cpu_execution": cpu,
    }
    if jax_pass is not None:
        res.update(
            observe_batch=jax_observer.batch,
            observe_s_per_swipe=jax_pass[0],
            observe_compile_s=jax_pass[1],
            observe_added_fraction=jax_pass[0] / physics,
            visible_fraction=jax_pass[2],
        )
    if cpu_pass is not None:
        res.update(cpu_observe_s_per_swipe=cpu_pass[0], cpu_observe_first_call_extra_s=cpu_pass[1],
                   cpu_observe_added_fraction=cpu_pass[0] / physics,
                   cpu_visible_fraction=cpu_pass[2])  # fmt: skip
    rows = [
        (f"range frames/s with features, {cam_cfg.width}x{cam_cfg.height}, JAX on {device}",
         f"{fps_full:.1f}", str(args.batch)),
        (f"range frames/s, visibility only, {w}x{h}, JAX on {device}", f"{fps_low:.1f}",
         str(args.batch)),
    ]  # fmt: skip
    if cpu is not None:
        rows += [
            (f"range frames/s with features, MuJoCo C + NumPy, {cpu['workers']} processes",
             f"{cpu['frames_per_s_full_with_features']:.1f}", str(2 * n)),
            (f"range frames/s, visibility only, MuJoCo C + NumPy, {cpu['workers']} processes",
             f"{cpu['frames_per_s_visibility']:.1f}", str(200 * n)),
        ]  # fmt: skip
    if jax_pass is not None:
        rows.append((f"JAX observe pass s per swipe, {engine.name} engine's physics "
                     f"{physics:.4f}", f"{jax_pass[0]:.4f}", str(n)))  # fmt: skip
    if cpu_pass is not None:
        rows.append((f"CPU observe pass s per swipe, cpu engine's physics {physics:.4f}",
                     f"{cpu_pass[0]:.4f}", str(n)))  # fmt: skip
    return Report("bench_perception", res, rows, _figures(res, device, physics, engine.name))


def _figures(res: dict, device: str, physics: float, engine: str) -> list[Figure]:
    """The pass against the swipe's physics (ratio: physics over pass, above 1 when seeing
    costs less than simulating), and the JAX camera's frame rates against MuJoCo C's ray
    cast on one thread (CPU engine only)."""
    out = []
    phys = f"the swipe's {engine} physics {1e3 * physics:.1f}"
    if "cpu_observe_s_per_swipe" in res:
        t = res["cpu_observe_s_per_swipe"]
        out.append(Figure(f"perception: CPU pass (MuJoCo C ray cast + NumPy, "
                          f"{res['cpu_execution']['workers']} processes), ms per swipe",
                          f"{1e3 * t:.1f}", phys, physics / t, "cpu", None))  # fmt: skip
    if "observe_s_per_swipe" in res:
        t = res["observe_s_per_swipe"]
        out.append(Figure(f"perception: JAX pass on {device}, ms per swipe", f"{1e3 * t:.1f}",
                          phys, physics / t, device, res["observe_compile_s"]))  # fmt: skip
    cpu = res.get("cpu_execution")
    one = cpu["ray_cast_frames_per_s_one_thread"] if cpu else None
    w, h = res["full_resolution"]
    for what, key, comp in ((f"{w}x{h} with features", "frames_per_s_full_with_features",
                             "compile_s_full"),
                            ("visibility only", "frames_per_s_visibility",
                             "compile_s_visibility")):  # fmt: skip
        fps = res[key]
        peer = f"MuJoCo C ray cast, one thread {one:.1f}" if one else "none on this engine"
        out.append(Figure(f"perception: JAX range frames/s, {what}, batch {res['batch']}",
                          f"{fps:.1f}", peer, fps / one if one else None, device,
                          res[comp]))  # fmt: skip
    return out
