"""The world compiles for every object, suits MJX's JAX implementation, is shaped as specified."""

import mujoco
import numpy as np
import pytest

from devjax._mjx import mjx
from devjax.world import (
    LIBRARY,
    HandConfig,
    ObjectSpec,
    WorldConfig,
    WorldIndex,
    build_model,
    get_object,
)


@pytest.mark.parametrize("name", sorted(LIBRARY))
def test_every_object_builds_and_puts_on_mjx(world_cfg, name):
    model = build_model(world_cfg, LIBRARY[name])
    # put_model raises NotImplementedError for any geom pair MJX's JAX implementation
    # cannot collide, and for unsupported sensors or options.
    mjx.put_model(model, impl="jax")
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    # the object rests on the table top at its half height
    assert d.body("object").xpos[2] == pytest.approx(LIBRARY[name].half_height, abs=1e-9)


def test_hand_structure(world_cfg):
    model = build_model(world_cfg, get_object("box5"))
    names = [model.body(i).name for i in range(model.nbody)]
    fingers = [n for n in names if n.startswith("finger") and n.endswith("_1")]
    assert len(fingers) == 4 and "thumb_1" in names
    for f in [n[:-2] for n in fingers] + ["thumb"]:
        assert sum(n.startswith(f + "_") for n in names) >= 2  # at least two phalanges
    assert model.geom("forearm").contype and model.body("palm").id == model.geom("forearm").bodyid
    idx = WorldIndex.of(model, world_cfg)
    assert len(idx.flex_ctrl) == 14 and len(idx.mount_ctrl) == 3
    assert model.body_gravcomp[model.geom("palm").bodyid] == 1.0


def _pairs(model):
    """Geom pairs that can collide under contype/conaffinity (excluding same-body pairs)."""
    out = set()
    for a in range(model.ngeom):
        for b in range(a + 1, model.ngeom):
            if model.geom_bodyid[a] == model.geom_bodyid[b]:
                continue
            ok = (model.geom_contype[a] & model.geom_conaffinity[b]) or (
                model.geom_contype[b] & model.geom_conaffinity[a]
            )
            if ok:
                out.add((model.geom(a).name, model.geom(b).name))
    return out


def test_collision_filtering():
    cfg = WorldConfig()
    pairs = _pairs(build_model(cfg, get_object("box5")))
    hand = (
        {"palm", "forearm"}
        | {f"finger{i}_{j}" for i in range(4) for j in (1, 2, 3)}
        | {"thumb_1", "thumb_2"}
    )
    assert not any(a in hand and b in hand for a, b in pairs), "the hand must not touch itself"
    assert ("table", "object") in pairs and ("floor", "object") in pairs
    assert ("forearm", "object") in pairs or ("object", "forearm") in pairs
    assert any("table" in p and "finger0_3" in p for p in pairs)
    off = _pairs(build_model(WorldConfig(hand_table_contact=False), get_object("box5")))
    assert not any("table" in p and "palm" in p for p in off)


def test_tilt_sets_palm_normal():
    for tilt in (0.0, 30.0, 60.0):
        cfg = WorldConfig(hand=HandConfig(tilt_deg=tilt))
        model = build_model(cfg, get_object("box5"))
        d = mujoco.MjData(model)
        mujoco.mj_forward(model, d)
        normal = d.body("palm").xmat.reshape(3, 3)[:, 2]
        t = np.radians(tilt)
        np.testing.assert_allclose(normal, [0, np.cos(t), -np.sin(t)], atol=1e-9)
        np.testing.assert_allclose(d.body("palm").xmat.reshape(3, 3)[:, 0], [1, 0, 0], atol=1e-9)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(name="x", shape="cone", size=(0.1,)), "shape must be one of"),
        (dict(name="x", shape="box", size=(0.1, 0.1)), "takes 3 size values"),
        (dict(name="x", shape="sphere", size=(float("nan"),)), "finite and > 0"),
        (dict(name="x", shape="sphere", size=(0.05,), pose="lying"), "only cylinders"),
        (dict(name="x", shape="box", size=(0.1, 0.1, 0.1), mass=0.0), "mass must be > 0"),
    ],
)
def test_bad_object_specs(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ObjectSpec(**kwargs)


def test_unknown_object_names_the_library():
    with pytest.raises(ValueError, match="unknown object 'teapot'.*box5"):
        get_object("teapot")


def test_bad_world_configs():
    with pytest.raises(ValueError, match="control_dt"):
        WorldConfig(timestep=0.003)
    with pytest.raises(ValueError, match="tilt_deg"):
        HandConfig(tilt_deg=120.0)


def test_yaw_turns_the_object_in_its_resting_pose(world_cfg):
    box = get_object("box5_yaw45")
    assert box.extents[0] == pytest.approx(0.05 * 2**0.5) and box.extents[2] == 0.05
    for name, axis in (("cyl5_lying", [0, 1, 0]), ("cyl5_lying_yaw90", [1, 0, 0])):
        model = build_model(world_cfg, get_object(name))
        d = mujoco.MjData(model)
        mujoco.mj_forward(model, d)
        along = d.geom("object").xmat.reshape(3, 3)[:, 2]  # the prism's axis
        np.testing.assert_allclose(np.abs(along), axis, atol=1e-9)
        assert d.geom("object").xpos[2] == pytest.approx(get_object(name).half_height)
    with pytest.raises(ValueError, match="yaw"):
        ObjectSpec("bad", "box", (0.05, 0.05, 0.05), yaw=400.0)
