"""kernels/distance.py against MuJoCo C's mj_geomDistance, and the proximity touch of the
engines (devjax/engine/touch.py) against the same reference on the real hand and objects."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from devjax.engine.touch import object_shapes, zone_distances, zone_shapes
from devjax.world import get_object
from devjax.world.scene import WorldConfig, WorldIndex, build_model
from kernels.distance import make_shape, quat_to_mat, shape_distance, shape_samples

# The sampled distance never undershoots the true one (float32 round-off aside), and its
# excess stays below this within 2 cm of contact (the module docstring's bound for 3 mm
# edge samples is 0.4 mm at 3 mm; the 1 cm rims of a cylinder add up to 0.5 mm).
UNDERSHOOT = 2e-6  # m
EXCESS = 6e-4  # m

_PAIR = """<mujoco><worldbody>
<body mocap="true"><geom type="{ta}" size="{sa}"/></body>
<body mocap="true"><geom type="{tb}" size="{sb}"/></body>
</worldbody></mujoco>"""


def _random_quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


@pytest.mark.parametrize(
    "ta, sa, tb, sb, b_edges",
    [
        ("box", (0.045, 0.04, 0.012), "box", (0.025, 0.025, 0.025), False),
        ("box", (0.045, 0.04, 0.012), "box", (0.07, 0.03, 0.015), False),
        ("capsule", (0.009, 0.02), "box", (0.025, 0.025, 0.025), False),
        ("box", (0.045, 0.04, 0.012), "sphere", (0.025,), False),
        ("capsule", (0.009, 0.015), "cylinder", (0.025, 0.05), False),
        ("box", (0.045, 0.04, 0.012), "cylinder", (0.04, 0.07), False),
        ("sphere", (0.02,), "box", (0.03, 0.02, 0.01), True),
    ],
)
def test_shape_distance_matches_mujoco(ta, sa, tb, sb, b_edges):
    """Random poses of a zone-like shape A (edges every 3 mm) near an object-like shape B
    (vertices, rims every 1 cm): the sampled distance against mj_geomDistance."""
    fmt = " ".join
    m = mujoco.MjModel.from_xml_string(
        _PAIR.format(ta=ta, sa=fmt(map(str, sa)), tb=tb, sb=fmt(map(str, sb)))
    )
    d = mujoco.MjData(m)
    a = make_shape(ta, sa, 0.003)
    b = make_shape(tb, sb, 0.01, edges=b_edges)
    dist = jax.jit(jax.vmap(lambda p, q: shape_distance(a, p, quat_to_mat(q), b)))
    rng = np.random.default_rng(7)
    pos, quat, ref = [], [], []
    fromto = np.zeros(6)
    while (np.array(ref) > 0).sum() < 150:
        d.mocap_pos[0] = rng.normal(size=3) * 0.06
        d.mocap_quat[0], d.mocap_quat[1] = _random_quat(rng), _random_quat(rng)
        mujoco.mj_kinematics(m, d)
        r = mujoco.mj_geomDistance(m, d, 0, 1, 0.05, fromto)
        if r > 0.02 or (r <= 0 and len(ref) >= 300):
            continue
        rb = d.geom_xmat[1].reshape(3, 3)
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, (rb.T @ d.geom_xmat[0].reshape(3, 3)).reshape(-1))
        pos.append(rb.T @ (d.geom_xpos[0] - d.geom_xpos[1]))
        quat.append(q)
        ref.append(r)
    got = np.asarray(dist(jnp.asarray(np.array(pos), jnp.float32), jnp.asarray(np.array(quat))))
    ref = np.array(ref)
    outside = ref > 0  # inside, both are penetration estimates of different kinds
    err = got[outside] - ref[outside]
    assert err.min() > -UNDERSHOOT, f"undershoots by {-err.min():.2e} m"
    assert err.max() < EXCESS, f"exceeds by {err.max():.2e} m"
    # A shallow penetration by an edge whose ends lie outside may read as a fraction of a
    # millimetre apart (the crossing falls between edge samples): still well within any
    # touch distance.
    assert (got[~outside] < EXCESS).all()


def test_shape_samples_reject_bad_input():
    with pytest.raises(ValueError, match="spacing"):
        shape_samples("box", (0.01, 0.01, 0.01), 0.0)
    with pytest.raises(ValueError, match="unknown shape kind"):
        shape_samples("cone", (0.01,), 0.01)
    with pytest.raises(ValueError, match="more than"):
        make_shape("box", (0.05, 0.05, 0.05), 0.003, n_points=4)


@pytest.mark.parametrize("name", ["box5", "box5_yaw45", "sphere5", "cyl5_lying_yaw90"])
def test_zone_distances_match_mujoco_on_the_hand(name):
    """The engines' proximity: every zone of the real hand (palm, 14 phalanges) against a
    library object at random poses near the palm, from the model's own frame sensors,
    against mj_geomDistance between the same geoms (a cylinder's prism mesh: its flats lie
    within 1 % of the radius, so the tolerance adds that). The palm's zone is its whole
    inner face here (palm_pad 1, 1), compared where MuJoCo's nearest point of the palm box
    lies on that face."""
    cfg = WorldConfig()
    obj = get_object(name)
    m = build_model(cfg, obj)
    idx = WorldIndex.of(m, cfg)
    d = mujoco.MjData(m)
    zones = zone_shapes(m, idx, (1.0, 1.0))
    palm = int(idx.zone_geoms[0])
    face_z = m.geom_size[palm][2]
    shapes = object_shapes([obj])
    shape = jax.tree.map(lambda a: a[0], shapes.shape)
    f = jax.jit(lambda p, q: zone_distances(zones, shape, shapes.rot[0], p, q))
    rng = np.random.default_rng(3)
    obj_geom = m.geom("object").id
    tol = EXCESS + (0.01 * 0.5 * obj.size[0] if obj.shape == "cylinder" else 0.0)
    fromto = np.zeros(6)
    checked = 0
    for _ in range(80):
        d.qpos[:] = m.qpos0
        d.qpos[idx.mount_qpos] = (0.0, -0.06, 0.06) + rng.normal(size=3) * 0.01
        d.qpos[idx.flex_qpos] = idx.flex_open + rng.uniform(0, 1) * (
            idx.flex_closed - idx.flex_open
        )
        d.qpos[idx.object_qpos : idx.object_qpos + 3] = (0.0, 0.0, 0.03)
        d.qpos[idx.object_qpos + 3 : idx.object_qpos + 7] = _random_quat(rng)
        mujoco.mj_forward(m, d)
        sd = d.sensordata
        pos = np.stack([sd[a : a + 3] for a in idx.zone_pos_sensors[0]])
        quat = np.stack([sd[a : a + 4] for a in idx.zone_quat_sensors[0]])
        got = np.asarray(f(jnp.asarray(pos, jnp.float32), jnp.asarray(quat, jnp.float32)))
        ref, on_face = [], []
        for g in idx.zone_geoms:
            ref.append(mujoco.mj_geomDistance(m, d, int(g), obj_geom, 0.05, fromto))
            local = d.geom_xmat[palm].reshape(3, 3).T @ (fromto[:3] - d.geom_xpos[palm])
            on_face.append(g != palm or abs(local[2] - face_z) < 1e-6)
        ref = np.array(ref)
        near = (ref > 0) & (ref < 0.02) & np.array(on_face)
        checked += near.sum()
        assert (np.abs(got[near] - ref[near]) < tol).all(), (got[near] - ref[near]).max()
        assert (got[(ref < 0) & np.array(on_face)] < tol).all()
    assert checked > 40


def test_the_palm_zone_is_its_central_pad():
    """A sphere 3 mm off the palm's inner face reads near over the pad (the central half of
    the face by default) and not over the rim; with the whole face as the pad, both."""
    cfg = WorldConfig()
    obj = get_object("sphere5")
    m = build_model(cfg, obj)
    idx = WorldIndex.of(m, cfg)
    d = mujoco.MjData(m)
    shapes = object_shapes([obj])
    shape = jax.tree.map(lambda a: a[0], shapes.shape)
    palm = int(idx.zone_geoms[0])
    half = m.geom_size[palm]
    r = 0.5 * obj.size[0]
    got = {}
    for pad in (cfg.hand.palm_pad, (1.0, 1.0)):
        zones = zone_shapes(m, idx, pad)
        near = jax.jit(lambda p, q, z=zones: zone_distances(z, shape, shapes.rot[0], p, q))
        for where, x in (("centre", 0.0), ("rim", 0.9 * half[0])):
            mujoco.mj_resetData(m, d)
            mujoco.mj_kinematics(m, d)
            rot = d.geom_xmat[palm].reshape(3, 3)
            centre = d.geom_xpos[palm] + rot @ (x, 0.0, half[2] + r + 0.003)
            d.qpos[idx.object_qpos : idx.object_qpos + 3] = centre
            mujoco.mj_forward(m, d)
            sd = d.sensordata
            pos = np.stack([sd[a : a + 3] for a in idx.zone_pos_sensors[0]])
            quat = np.stack([sd[a : a + 4] for a in idx.zone_quat_sensors[0]])
            dist = near(jnp.asarray(pos, jnp.float32), jnp.asarray(quat, jnp.float32))
            got[pad, where] = float(dist[0])
    default = cfg.hand.palm_pad
    assert got[default, "centre"] == pytest.approx(0.003, abs=1e-4)
    assert got[default, "rim"] > cfg.touch_distance
    assert got[(1.0, 1.0), "rim"] == pytest.approx(0.003, abs=1e-4)
