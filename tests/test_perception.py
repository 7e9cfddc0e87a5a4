"""The range camera and the 43-D features: ray-cast depth against MuJoCo C's mj_ray, size and
centre of known boxes (with and without noise), shapes told apart, visibility, labelling
against scipy, bad input."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
import scipy.ndimage

from devjax._mjx import mjx
from devjax.perception import CameraConfig, Frame, RangeCamera
from devjax.perception.features import (
    PerceptionConfig,
    image_features,
    label_components,
    median_filter,
    window_median,
)
from devjax.world import ObjectSpec, WorldConfig, build_model

WORLD = WorldConfig()
PERCEPTION = PerceptionConfig()
SIZE_TOL = 0.01  # m, the bound on size and x-y centre without noise
NOISY_TOL = 0.02  # m, with 1 cm depth noise


class Scene:
    """One object's world, a camera, and one jitted image -> features function."""

    def __init__(self, spec: ObjectSpec, camera: CameraConfig | None = None):
        camera = camera or CameraConfig()
        self.m = build_model(WORLD, spec)
        self.d = mujoco.MjData(self.m)
        self.mx = mjx.put_model(self.m, impl="jax")
        self.cam = RangeCamera(camera, WORLD, self.m)
        dirs, camp = jnp.asarray(self.cam.directions()), jnp.asarray(self.cam.origin)

        def features(frame, key):
            depth, geom = self.cam.render(self.mx, frame, key=key)
            return image_features(depth, dirs, camp, PERCEPTION, WORLD)[0], depth, geom

        self.features = jax.jit(features)

    def place(self, xyz, yaw=0.0, hand=(-0.3, -0.2, 0.2), quat=None):
        oq = self.m.joint("object").qposadr[0]
        mq = self.m.joint("mount_x").qposadr[0]
        self.d.qpos[oq : oq + 3] = xyz
        self.d.qpos[oq + 3 : oq + 7] = (
            quat if quat is not None else [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
        )
        self.d.qpos[mq : mq + 3] = hand
        mujoco.mj_forward(self.m, self.d)
        return Frame(jnp.asarray(self.d.geom_xpos), jnp.asarray(self.d.geom_xmat.reshape(-1, 3, 3)))

    def see(self, frame, seed=0):
        f, depth, geom = self.features(frame, jax.random.key(seed))
        return np.asarray(f), np.asarray(depth), np.asarray(geom)


@pytest.fixture(scope="module")
def box_scene():
    return Scene(ObjectSpec("b", "box", (0.06, 0.05, 0.04)))


def test_depth_matches_mj_ray(box_scene):
    s = box_scene
    frame = s.place((0.02, 0.01, 0.02), yaw=0.3, hand=(-0.08, -0.1, 0.12))
    _, depth, _ = s.see(frame)
    dirs = s.cam.directions().reshape(-1, 3).astype(np.float64)
    ref = np.empty(len(dirs))
    gid = np.zeros(1, np.int32)
    for k, v in enumerate(dirs):
        ref[k] = mujoco.mj_ray(s.m, s.d, s.cam.origin.astype(np.float64), v, None, 1, -1, gid)
    both = (depth.reshape(-1) > 0) & (ref > 0)
    assert both.sum() > 0.7 * len(dirs)
    assert np.abs(depth.reshape(-1)[both] - ref[both]).max() < 1e-3


# The noisy case is 15 s more of compiles (CI's 20 min): slow; the noise's effect on the
# features stays in CI through test_perception_cpu's wider Gaussian.
@pytest.mark.parametrize(
    "noise,tol", [(0.0, SIZE_TOL), pytest.param(0.01, NOISY_TOL, marks=pytest.mark.slow)]
)
def test_box_size_and_centre(noise, tol):
    rng = np.random.default_rng(1)
    for size in [(0.05, 0.05, 0.05), (0.08, 0.04, 0.06)]:
        s = Scene(ObjectSpec("b", "box", size), CameraConfig(depth_noise=noise))
        for trial in range(3):
            xy = rng.uniform([-0.1, -0.05], [0.1, 0.05])
            yaw = rng.uniform(-0.5, 0.5)
            f, _, _ = s.see(s.place((xy[0], xy[1], size[2] / 2), yaw=yaw), seed=trial)
            rot = s.d.xmat[s.m.body("object").id].reshape(3, 3)
            extents = np.abs(rot) @ np.asarray(size)
            assert f[0, 0] == 1.0
            np.testing.assert_allclose(f[0, 1:3], xy, atol=tol)
            np.testing.assert_allclose(f[0, 4:7], extents, atol=tol)
            assert (f[1:, 0] == 0).all()  # one object, one component


def test_visibility_cases(box_scene):
    s = box_scene
    f, _, _ = s.see(s.place((0.0, 0.0, 0.02)))
    assert f[0, 0] == 1.0 and np.isfinite(f).all()
    fallen, _, _ = s.see(s.place((0.0, 0.6, -0.73)))  # on the floor, off the table
    assert fallen[0, 0] == 0.0 and np.isfinite(fallen).all()


def test_empty_table_gives_visibility_zero_and_finite_features(box_scene):
    s = box_scene
    f, _, _ = s.see(s.place((2.0, 2.0, -0.73)))  # the object is far off the table
    assert (f[:, 0] == 0).all() and np.isfinite(f).all()


def test_a_camera_that_sees_no_table_is_an_error():
    m = build_model(WORLD, ObjectSpec("b", "box", (0.05, 0.05, 0.05)))
    with pytest.raises(ValueError, match="sees no part of the table"):
        RangeCamera(CameraConfig(position=(-0.5, 0, 0.5), look_at=(-1.0, 0.0, 1.0)), WORLD, m)
    with pytest.raises(ValueError, match="resolution_deg"):
        CameraConfig(resolution_deg=2.0)


def test_labelling_matches_scipy():
    rng = np.random.default_rng(3)
    mask = scipy.ndimage.binary_opening(rng.random((40, 50)) > 0.45)
    ones_r, ones_d = np.ones((40, 49), bool), np.ones((39, 50), bool)
    ours = np.asarray(label_components(jnp.asarray(mask), jnp.asarray(ones_r), jnp.asarray(ones_d)))
    ref, n = scipy.ndimage.label(mask)
    assert len(np.unique(ours[mask])) == n
    # The same partition: every scipy component is exactly one of ours.
    for c in range(1, n + 1):
        assert len(np.unique(ours[ref == c])) == 1
    assert (ours[~mask] == -1).all()


# 29 s, its own model's render compile (CI's 20 min): slow. Two-object worlds' perception
# stays in CI (test_scenes, test_stage3).
@pytest.mark.slow
def test_two_separated_objects_give_two_components():
    from devjax.world import world_xml

    xml = world_xml(WORLD, ObjectSpec("b", "box", (0.05, 0.05, 0.05)))
    second = (
        '<body name="other" pos="0.05 0.12 0.03"><geom type="box" size="0.02 0.03 0.03" '
        'rgba="0.2 0.6 0.2 1"/></body></worldbody>'
    )
    m = mujoco.MjModel.from_xml_string(xml.replace("</worldbody>", second))
    d = mujoco.MjData(m)
    d.qpos[m.joint("mount_x").qposadr[0] :][:3] = (-0.3, -0.2, 0.2)
    mujoco.mj_forward(m, d)
    cam = RangeCamera(CameraConfig(), WORLD, m)
    depth, _ = cam.render(mjx.put_model(m, impl="jax"), Frame(jnp.asarray(d.geom_xpos),
                          jnp.asarray(d.geom_xmat.reshape(-1, 3, 3))))  # fmt: skip
    f, _ = image_features(depth, jnp.asarray(cam.directions()), jnp.asarray(cam.origin),
                          PERCEPTION, WORLD)  # fmt: skip
    f = np.asarray(f)
    assert f[:, 0].sum() == 2
    centres = sorted(f[f[:, 0] > 0, 1:3].tolist(), key=lambda c: c[1])
    np.testing.assert_allclose(centres[0], (0.0, 0.0), atol=SIZE_TOL)
    np.testing.assert_allclose(centres[1], (0.05, 0.12), atol=SIZE_TOL)


def test_tracking_keeps_slots_through_reordering_and_occlusion():
    from devjax.perception import order_by_position, remember, track

    def feats(*centres):
        f = np.zeros((4, 43), np.float32)
        for i, c in enumerate(centres):
            if c is not None:
                f[i, 0], f[i, 1:4] = 1.0, c
        return jnp.asarray(f)

    a, b = (0.0, -0.1, 0.02), (0.05, 0.1, 0.02)
    first = order_by_position(feats(b, a))  # sizes put b first; slots go by y: a, b
    np.testing.assert_allclose(np.asarray(first[:2, 1:4]), [a, b])
    moved_b = (0.07, 0.09, 0.02)
    t1 = track(feats(moved_b, a), first)  # reordered by size in this frame
    np.testing.assert_allclose(np.asarray(t1[:2, 1:4]), [a, moved_b])
    memory = remember(t1, first)
    t2 = track(feats(moved_b), memory)  # a is hidden
    assert float(t2[0, 0]) == 0.0 and float(t2[1, 0]) == 1.0
    memory = remember(t2, memory)
    t3 = track(feats(moved_b, (0.01, -0.1, 0.02), (0.0, 0.2, 0.02)), memory)  # a back, c new
    np.testing.assert_allclose(np.asarray(t3[:3, 1:3]), [(0.01, -0.1), (0.07, 0.09), (0.0, 0.2)])


def _shape_samples(kind, rng, n_sizes, n_poses, camera_fn):
    """Shape features (n_sizes * n_poses, 36) of one kind at random sizes (>= 4 cm), places
    in the placement area and yaws within +-0.5 rad."""
    out = []
    for _ in range(n_sizes):
        if kind == "box":
            spec = ObjectSpec("o", "box", tuple(rng.uniform(0.04, 0.09, 3)))
        elif kind == "sphere":
            spec = ObjectSpec("o", "sphere", (rng.uniform(0.04, 0.09),))
        elif kind == "upright":
            spec = ObjectSpec("o", "cylinder", tuple(rng.uniform([0.04, 0.04], [0.08, 0.10])))
        else:
            spec = ObjectSpec(
                "o", "cylinder", tuple(rng.uniform([0.04, 0.05], [0.08, 0.10])), pose="lying"
            )
        m = build_model(WORLD, spec)
        d = mujoco.MjData(m)
        mx = mjx.put_model(m, impl="jax")
        oq, mq = m.joint("object").qposadr[0], m.joint("mount_x").qposadr[0]
        for _ in range(n_poses):
            xy = rng.uniform([-0.1, -0.05], [0.1, 0.05])
            yaw = rng.uniform(-0.5, 0.5)
            d.qpos[:] = m.qpos0
            d.qpos[oq : oq + 3] = (xy[0], xy[1], spec.half_height)
            q = np.zeros(4)
            mujoco.mju_mulQuat(q, np.array([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]),
                               m.qpos0[oq + 3 : oq + 7].copy())  # fmt: skip
            d.qpos[oq + 3 : oq + 7] = q
            d.qpos[mq : mq + 3] = (-0.3, -0.2, 0.2)
            mujoco.mj_forward(m, d)
            frame = Frame(jnp.asarray(d.geom_xpos), jnp.asarray(d.geom_xmat.reshape(-1, 3, 3)))
            out.append(np.asarray(camera_fn(mx, frame)))
    return np.array(out)


@pytest.mark.slow
def test_shape_features_tell_four_shapes_apart():
    """Nearest centroid (Hellinger distance: Euclidean on the square roots of the
    histograms) on the 36 shape values; train and test on different random sizes, yaw
    within +-0.5 rad. Measured 98 % on 6 sizes x 5 poses per shape (this seed: 2 upright
    cylinders taken for boxes); 85 % with longitude from -x instead of the object's own
    direction."""
    m = build_model(WORLD, ObjectSpec("b", "box", (0.05, 0.05, 0.05)))
    cam = RangeCamera(CameraConfig(), WORLD, m)
    dirs, camp = jnp.asarray(cam.directions()), jnp.asarray(cam.origin)

    @jax.jit
    def shape(mx, frame):
        depth, _ = cam.render(mx, frame)
        return image_features(depth, dirs, camp, PERCEPTION, WORLD)[0][0, 7:]

    rng = np.random.default_rng(0)
    kinds = ("box", "sphere", "upright", "lying")
    train = [np.sqrt(_shape_samples(k, rng, 6, 5, shape)) for k in kinds]
    test = [np.sqrt(_shape_samples(k, rng, 6, 5, shape)) for k in kinds]
    centroids = np.stack([t.mean(0) for t in train])
    right = sum(
        (np.argmin(((t[:, None] - centroids[None]) ** 2).sum(-1), 1) == k).sum()
        for k, t in enumerate(test)
    )
    assert right / sum(len(t) for t in test) >= 0.90


def test_distance_to_robot_shapes():
    from devjax.perception.camera import distance_to_geoms

    G = mujoco.mjtGeom
    types = np.array([G.mjGEOM_BOX, G.mjGEOM_CAPSULE, G.mjGEOM_SPHERE])
    sizes = jnp.array([[1.0, 2.0, 3.0], [0.5, 1.0, 0.0], [1.0, 0.0, 0.0]])
    pos = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 0.0]])
    frame = Frame(jnp.asarray(pos), jnp.asarray(np.tile(np.eye(3), (3, 1, 1))))

    def one(g, p):
        return float(distance_to_geoms(jnp.array([p]), frame, np.array([g]), types[[g]],
                                       sizes[np.array([g])])[0])  # fmt: skip

    assert one(0, (2.0, 0.0, 0.0)) == pytest.approx(1.0)  # outside a box face
    assert one(0, (0.0, 0.0, 0.0)) == pytest.approx(-1.0)  # inside: to the nearest face
    assert one(0, (2.0, 3.0, 0.0)) == pytest.approx(np.sqrt(2.0))  # off an edge
    assert one(1, (10.0, 0.0, 3.0)) == pytest.approx(1.5)  # beyond the capsule's end
    assert one(1, (11.0, 0.0, 0.5)) == pytest.approx(0.5)  # beside its segment
    assert one(2, (3.0, 10.0, 0.0)) == pytest.approx(2.0)  # a sphere
    both = distance_to_geoms(jnp.array([[2.0, 0.0, 0.0]]), frame, np.arange(3), types, sizes)
    assert float(both[0]) == pytest.approx(1.0)  # the nearest of several


def test_median_filter_matches_numpy_and_keeps_no_data():
    """The rank-counting median equals NumPy's median on windows with ties and no-data, and
    the filter leaves no-data pixels no-data (scipy's median_filter has no no-data rule, so
    the reference is NumPy on the same windows)."""
    rng = np.random.default_rng(4)
    win = np.round(rng.random((30, 25)), 1).astype(np.float32)  # many ties
    win[rng.random(win.shape) < 0.3] = np.inf
    np.testing.assert_array_equal(np.asarray(window_median(jnp.asarray(win))),
                                  np.median(win, axis=-1))  # fmt: skip
    depth = rng.uniform(0.5, 1.5, (12, 14)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.2] = -1.0
    out = np.asarray(median_filter(jnp.asarray(depth), 3))
    pad = np.pad(np.where(depth > 0, depth, np.inf), 1, constant_values=np.inf)
    ref = np.median(np.stack([pad[i : i + 12, j : j + 14] for i in range(3) for j in range(3)],
                             -1), -1)  # fmt: skip
    ref = np.where((depth > 0) & np.isfinite(ref), ref, -1.0)
    np.testing.assert_allclose(out, ref)
