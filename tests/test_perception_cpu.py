"""The CPU execution of perception against the JAX one: MuJoCo C depth images against the
JAX ray cast, and the host (NumPy/SciPy) features and visibility against features.py's, on
every library object; the culled visibility frames against full ones; bad input."""

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from devjax._mjx import mjx
from devjax.perception import CameraConfig, Frame, PerceptionConfig, RangeCamera
from devjax.perception import features_host as host
from devjax.perception.camera_mujoco import MujocoRangeCamera
from devjax.perception.features import SHAPE, image_features, visibility
from devjax.perception.observe_cpu import CpuObserver, geoms_in_reach, stop_workers
from devjax.world import WorldConfig, build_model
from devjax.world.objects import LIBRARY

WORLD = WorldConfig()
PERCEPTION = PerceptionConfig()
CAMERA = CameraConfig()
POSES = 2  # per library object: the hand out of the way, then near the object
# m: float32 (JAX) against float64 (MuJoCo C) ray intersection, loosest near a large
# sphere's silhouette, where a grazing ray's depth is the square root of a small difference
# (the test prints the largest difference).
DEPTH_TOL = 2e-4
EDGE_SHARE = 0.002  # at most this share of a frame's pixels differ in hit/no-hit (edges)
POINT_TOL = 1e-4  # m: centre and size, the two feature executions on the same image
# Shape: an upward normal (latitude 90 degrees) and a box's side faces (longitude +-90) lie on
# bin edges (20-degree bins centred on multiples of 20), so which bin each such pixel falls in
# is float rounding, which differs between the two executions: weight moves between the two
# bins beside the edge. Bounded per bin, and by the earth mover's distance between the
# histograms (in bins: weight moved times how far), which a move to a farther bin would break.
SHAPE_TOL = 0.05  # per bin (each histogram sums to 1)
SHAPE_EMD_TOL = 0.05  # bins
NOISE = 0.01  # m: the SR-4000's depth noise, for the noisy half of the feature frames


def _random_pose(m, rng, near: bool) -> np.ndarray:
    """A pose of the world: the object somewhere in the placement area at a random yaw, the
    hand beside it (``near``: often in front of it, as the camera sees it during a swipe;
    else out of its way), a random curl of the fingers."""
    q = m.qpos0.copy()
    oq, mq = m.joint("object").qposadr[0], m.joint("mount_x").qposadr[0]
    xy = rng.uniform([-0.1, -0.05], [0.1, 0.05])
    q[oq : oq + 2] = xy
    yaw = rng.uniform(-np.pi, np.pi)
    turn = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
    base = q[oq + 3 : oq + 7].copy()  # the object's own resting orientation
    res = np.empty(4)
    mujoco.mju_mulQuat(res, turn, base)
    q[oq + 3 : oq + 7] = res
    if near:
        q[mq : mq + 3] = (xy[0] + rng.uniform(-0.15, 0.02), xy[1] + rng.uniform(-0.12, 0.12),
                          rng.uniform(0.04, 0.15))  # fmt: skip
    else:
        q[mq : mq + 3] = (xy[0] - 0.1, xy[1] + rng.choice([-0.25, 0.25]), 0.15)
    for j in range(m.njnt):
        if m.joint(j).name.startswith(("finger", "thumb")):
            lo, hi = m.jnt_range[j]
            q[m.jnt_qposadr[j]] = rng.uniform(lo, hi)
    return q


@pytest.fixture(scope="module")
def library_frames():
    """For POSES random poses of every library object: the JAX and the MuJoCo C depth image
    (full and visibility resolution) and geom ids."""
    rng = np.random.default_rng(0)
    out = []
    render = jax.jit(lambda mx, fr, cam: cam.render(mx, fr), static_argnums=2)
    render_low = jax.jit(lambda mx, fr, cam: cam.render(mx, fr, stride=CAMERA.visibility_stride),
                         static_argnums=2)  # fmt: skip
    for spec in LIBRARY.values():
        m = build_model(WORLD, spec)
        d = mujoco.MjData(m)
        mx = mjx.put_model(m, impl="jax")
        cam = RangeCamera(CAMERA, WORLD, m)
        cpu = MujocoRangeCamera(cam, m)
        qs = np.stack([_random_pose(m, rng, near=k > 0) for k in range(POSES)])
        c_depth, c_geom = cpu.render(m, d, qs)
        c_low, _ = cpu.render(m, d, qs, CAMERA.visibility_stride)
        culled, _ = cpu.render(m, d, qs, CAMERA.visibility_stride,
                               only=geoms_in_reach(m, WORLD, PERCEPTION))  # fmt: skip
        for k, q in enumerate(qs):
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            fr = Frame(jnp.asarray(d.geom_xpos, jnp.float32),
                       jnp.asarray(d.geom_xmat.reshape(-1, 3, 3), jnp.float32))  # fmt: skip
            j_depth, j_geom = (np.asarray(a) for a in render(mx, fr, cam))
            j_low, _ = render_low(mx, fr, cam)
            out.append(dict(name=spec.name, jax=j_depth, jax_geom=j_geom, c=c_depth[k],
                            c_geom=c_geom[k], jax_low=np.asarray(j_low), c_low=c_low[k],
                            culled=culled[k]))  # fmt: skip
    return out


def _edges(geom: np.ndarray) -> np.ndarray:
    """(H, W) bool pixels with a 4-neighbour that sees another geom (or nothing)."""
    p = np.pad(geom, 1, mode="edge")
    c = p[1:-1, 1:-1]
    return (c != p[:-2, 1:-1]) | (c != p[2:, 1:-1]) | (c != p[1:-1, :-2]) | (c != p[1:-1, 2:])


def test_depth_images_match_the_jax_ray_cast_on_every_library_object(library_frames):
    differ_total, worst = 0, 0.0
    for f in library_frames:
        hit_j, hit_c = f["jax"] > 0, f["c"] > 0
        both = hit_j & hit_c
        assert both.mean() > 0.5, f["name"]
        np.testing.assert_allclose(f["c"][both], f["jax"][both], atol=DEPTH_TOL, err_msg=f["name"])
        np.testing.assert_array_equal(f["c_geom"][both], f["jax_geom"][both], err_msg=f["name"])
        differ = hit_j != hit_c
        # Every pixel whose hit differs is at a silhouette edge (of an object or the robot's
        # padded body) in both images, and there are few.
        assert (_edges(f["c_geom"]) | _edges(f["jax_geom"]))[differ].all(), f["name"]
        assert differ.mean() <= EDGE_SHARE, (f["name"], int(differ.sum()))
        differ_total += int(differ.sum())
        worst = max(worst, float(np.abs(f["c"][both] - f["jax"][both]).max()))
    print(
        f"hit/no-hit differs at {differ_total} of {len(library_frames) * hit_j.size} pixels; "
        f"depth differs by at most {worst:.2e} m where both hit"
    )


def test_every_library_object_is_in_view_in_some_frame(library_frames):
    """The test above would prove little if the objects were hidden: each is seen."""
    seen = {}
    for f in library_frames:
        feats = host.image_features(
            f["c"],
            RangeCamera(CAMERA, WORLD, _any_model()).directions(),
            np.asarray(CAMERA.position, np.float32),
            PERCEPTION,
            WORLD,
        )
        seen[f["name"]] = seen.get(f["name"], False) or feats[0, 0] == 1
    assert all(seen.values()), [k for k, v in seen.items() if not v]


def _any_model():
    return build_model(WORLD, LIBRARY["box5"])


def test_host_features_match_jax_features_on_every_library_object(library_frames):
    cam = RangeCamera(CAMERA, WORLD, _any_model())
    dirs, eye = cam.directions(), np.asarray(cam.origin, np.float32)
    rng = np.random.default_rng(1)
    depth = np.stack([f["c"] for f in library_frames])
    noisy = depth + np.where(depth > 0, NOISE * rng.standard_normal(depth.shape), 0.0)
    depth = np.concatenate([depth, noisy.astype(np.float32)])
    jax_f = jax.jit(jax.vmap(lambda dd: image_features(dd, jnp.asarray(dirs), jnp.asarray(eye),
                                                       PERCEPTION, WORLD)[0]))  # fmt: skip
    ref = np.asarray(jax_f(jnp.asarray(depth)))
    got = np.stack([host.image_features(dd, dirs, eye, PERCEPTION, WORLD) for dd in depth])
    assert (ref[:, 0, 0] == 1).mean() > 0.6  # most frames see their object
    np.testing.assert_array_equal(got[..., 0], ref[..., 0])
    np.testing.assert_allclose(got[..., 1:7], ref[..., 1:7], atol=POINT_TOL)
    np.testing.assert_allclose(got[..., SHAPE], ref[..., SHAPE], atol=SHAPE_TOL)
    worst = 0.0
    for half in (slice(7, 25), slice(25, 43)):  # latitude, longitude
        moved = np.abs(np.cumsum(got[..., half] - ref[..., half], axis=-1)).sum(-1)
        assert moved.max() <= SHAPE_EMD_TOL, moved.max()
        worst = max(worst, float(moved.max()))
    edges = np.abs(got[..., SHAPE] - ref[..., SHAPE]) > 1e-3
    print(
        f"shape bins differing by > 0.001: {edges.sum()} of {edges.size}, at feature indices "
        f"{sorted(set((np.nonzero(edges)[-1] + 7).tolist()))}; earth mover's distance at most "
        f"{worst:.4f} bins; centre and size at most "
        f"{np.abs(got[..., 1:7] - ref[..., 1:7]).max():.2e} m"
    )


def test_host_features_follow_a_wider_gaussian(library_frames):
    """The host crops and pads each component by the config's reach, not a fixed one."""
    import dataclasses as dc

    wide = dc.replace(PERCEPTION, gaussian=7, gaussian_sigma=2.0)
    cam = RangeCamera(CAMERA, WORLD, _any_model())
    dirs, eye = cam.directions(), np.asarray(cam.origin, np.float32)
    depth = library_frames[0]["c"]
    ref = np.asarray(image_features(jnp.asarray(depth), jnp.asarray(dirs), jnp.asarray(eye),
                                    wide, WORLD)[0])  # fmt: skip
    got = host.image_features(depth, dirs, eye, wide, WORLD)
    assert ref[0, 0] == 1
    np.testing.assert_allclose(got[:, :7], ref[:, :7], atol=POINT_TOL)
    np.testing.assert_allclose(got[:, SHAPE], ref[:, SHAPE], atol=SHAPE_TOL)


def test_host_visibility_matches_jax_and_culled_frames_match_full_ones(library_frames):
    cam = RangeCamera(CAMERA, WORLD, _any_model())
    dirs = cam.directions(CAMERA.visibility_stride)
    eye = np.asarray(cam.origin, np.float32)
    low = np.stack([f["c_low"] for f in library_frames])
    jax_v = jax.jit(jax.vmap(lambda dd: visibility(dd, jnp.asarray(dirs), jnp.asarray(eye),
                                                   PERCEPTION, WORLD)))  # fmt: skip
    ref = np.asarray(jax_v(jnp.asarray(low)))
    assert 0 < ref.sum() < len(ref) or ref.all()
    np.testing.assert_array_equal(host.visibility(low, dirs, eye, PERCEPTION, WORLD), ref)
    # JAX's own low-resolution images give the same visibility as MuJoCo C's.
    jl = np.stack([f["jax_low"] for f in library_frames])
    np.testing.assert_array_equal(host.visibility(jl, dirs, eye, PERCEPTION, WORLD), ref)
    # Culling casts fewer rays and changes no ROI pixel, so no visibility.
    culled = np.stack([f["culled"] for f in library_frames])
    assert (culled > 0).sum() < 0.5 * (low > 0).sum()
    np.testing.assert_array_equal(host.visibility(culled, dirs, eye, PERCEPTION, WORLD), ref)
    roi = host.region_of_interest(host.points_of(low, dirs, eye), low > 0, PERCEPTION, WORLD)
    np.testing.assert_array_equal(culled[roi], low[roi])


def test_host_labelling_cuts_depth_jumps_and_keeps_frames_apart():
    rng = np.random.default_rng(2)
    roi = rng.random((3, 20, 30)) > 0.3
    points = np.zeros((3, 20, 30, 3), np.float32)
    points[..., 2] = np.where(np.arange(30) < 15, 0.0, 0.5)  # a jump between columns 14, 15
    labels = host.label_components(points, roi, depth_jump=0.02)
    assert (labels[~roi] == 0).all()
    left, right = labels[..., :15], labels[..., 15:]
    assert not np.intersect1d(left[left > 0], right[right > 0]).size  # the jump cuts
    per_frame = [set(np.unique(labels[k][labels[k] > 0])) for k in range(3)]
    assert not (per_frame[0] & per_frame[1]) and not (per_frame[1] & per_frame[2])
    # Without the jump, the same partition as scipy's 4-connected labelling per frame.
    import scipy.ndimage

    flat = host.label_components(np.zeros_like(points), roi, depth_jump=0.02)
    for k in range(3):
        ref, n = scipy.ndimage.label(roi[k])
        assert len(np.unique(flat[k][roi[k]])) == n
        for c in range(1, n + 1):
            assert len(np.unique(flat[k][ref == c])) == 1


def test_host_median_matches_the_jax_median():
    from devjax.perception.features import median_filter

    rng = np.random.default_rng(5)
    depth = np.round(rng.uniform(0.5, 0.9, (30, 40)), 2).astype(np.float32)  # ties
    depth[rng.random(depth.shape) < 0.3] = -1.0
    np.testing.assert_array_equal(host.median_filter(depth, 5),
                                  np.asarray(median_filter(jnp.asarray(depth), 5)))  # fmt: skip


@pytest.mark.parametrize("stride", [1, 4])
def test_sphere_pixel_boxes_hold_every_ray_that_meets_the_sphere(stride):
    m = _any_model()
    cpu = MujocoRangeCamera(RangeCamera(CAMERA, WORLD, m), m)
    rng = np.random.default_rng(6)
    h, w = cpu.shape(stride)
    dirs = cpu.directions(stride).reshape(h, w, 3)
    centres = rng.uniform([-0.3, -0.3, -0.05], [0.3, 0.3, 0.3], (40, 3))
    radii = rng.uniform(0.005, 0.15, 40)
    boxes = cpu.sphere_pixel_boxes(centres, radii, stride)
    assert (boxes[:, 1] > boxes[:, 0]).any()
    for c, r, (r0, r1, c0, c1) in zip(centres, radii, boxes, strict=True):
        rel = c - cpu.origin
        along = dirs @ rel
        meets = (along > 0) & ((rel @ rel) - along**2 <= r * r)
        inside = np.zeros((h, w), bool)
        inside[r0:r1, c0:c1] = True
        assert not (meets & ~inside).any()
        depth = (
            rel
            @ np.subtract(CAMERA.look_at, CAMERA.position)
            / np.linalg.norm(np.subtract(CAMERA.look_at, CAMERA.position))
        )
        if meets.any() and r < 0.25 * depth:  # not much larger than the sphere's image (the
            # corner bound loosens as a sphere nears the camera)
            rows, cols = np.nonzero(meets)
            tight = (np.ptp(rows) + 7) * (np.ptp(cols) + 7)
            assert inside.sum() <= 3 * tight


def test_static_geoms_below_the_roi_are_out_of_reach():
    m = _any_model()
    reach = geoms_in_reach(m, WORLD, PERCEPTION)
    names = {m.geom(g).name for g in np.flatnonzero(reach)}
    assert names == {"object"}  # not the table, the floor or the robot


def test_bad_input_is_a_clear_error(box_engine):
    from devjax.world import get_object

    with pytest.raises(ValueError, match="at least one object"):
        CpuObserver(WORLD, [])
    with pytest.raises(ValueError, match="workers"):
        CpuObserver(WORLD, [get_object("box5")], workers=-1)
    m = _any_model()
    noisy = MujocoRangeCamera(RangeCamera(CameraConfig(depth_noise=0.01), WORLD, m), m)
    with pytest.raises(ValueError, match="noise draws"):
        noisy.render(m, mujoco.MjData(m), m.qpos0[None])


def test_one_process_and_two_give_the_same_observation(box_engine):
    from canonical import ORIGIN, canonical_params
    from devjax.engine import Swipes
    from devjax.world import get_object

    _, params = canonical_params()
    batch = box_engine.run(Swipes(np.zeros(4, int), params, np.tile(ORIGIN, (4, 1))))
    obj = [get_object("box5")]
    a = CpuObserver(WORLD, obj, workers=1, chunk=3).observe(batch, jax.random.key(0))
    b = CpuObserver(WORLD, obj, workers=2, chunk=1).observe(batch, jax.random.key(0))
    stop_workers()
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    short = dataclasses.replace(batch.swipes, object_index=np.ones(4, int))
    with pytest.raises(ValueError, match="object_index out of range"):
        CpuObserver(WORLD, obj, workers=1).observe(
            dataclasses.replace(batch, swipes=short), jax.random.key(0)
        )
