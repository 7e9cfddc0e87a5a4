"""The random object set: reproducible, spanning the library's families, every object a valid
world that MJX can run, and few compiled structures for many objects."""

import mujoco
import numpy as np
import pytest

from devjax.stages import Stage2Config
from devjax.world import build_model
from devjax.world.objects import CYLINDER_MESHES, LIBRARY, random_objects


def test_random_objects_are_reproducible_and_seeded():
    a, b = random_objects(30, seed=3), random_objects(30, seed=3)
    assert a == b
    assert random_objects(30, seed=4) != a
    # a longer draw begins with the shorter one: growing a set keeps its first objects
    assert random_objects(40, seed=3)[:30] == a
    assert random_objects(0) == ()


def test_random_objects_span_the_documented_families_and_ranges():
    objs = random_objects(300, seed=0)
    names = [o.name for o in objs]
    assert len(set(names)) == len(names) and not set(names) & set(LIBRARY)
    kinds = {(o.shape, o.pose) for o in objs}
    assert kinds == {("box", "upright"), ("sphere", "upright"), ("cylinder", "upright"),
                     ("cylinder", "lying")}  # fmt: skip
    shares = np.mean([o.shape == "box" for o in objs])
    assert 0.3 < shares < 0.5  # boxes are 40 % of the draw
    for o in objs:
        assert 0.03 <= o.mass <= 0.6 and 0.7 <= o.friction <= 1.3
        if o.shape == "box":
            assert all(0.025 <= s <= 0.16 for s in o.size) and -90 <= o.yaw < 90
        elif o.shape == "sphere":
            assert 0.035 <= o.size[0] <= 0.14 and o.yaw == 0
        else:
            assert o.size in CYLINDER_MESHES
            assert o.yaw == 0 or o.pose == "lying"
    yaws = [o.yaw for o in objs if o.shape == "box"]
    assert np.std(yaws) > 30  # turned all ways, not a handful of angles


@pytest.mark.parametrize("bad", [-1, 1.5, True, "3"])
def test_random_objects_reject_a_bad_count(bad):
    with pytest.raises(ValueError, match="random objects"):
        random_objects(bad)


def test_every_random_object_rests_on_the_table(world_cfg):
    for spec in random_objects(24, seed=1):
        model = build_model(world_cfg, spec)
        d = mujoco.MjData(model)
        mujoco.mj_forward(model, d)
        assert d.body("object").xpos[2] == pytest.approx(spec.half_height, abs=1e-9), spec.name


def test_many_random_objects_need_few_compiled_structures(world_cfg):
    from devjax.world import ModelTable

    objs = random_objects(16, seed=2)
    table = ModelTable([build_model(world_cfg, o) for o in objs])

    # Boxes of any size share a structure, and spheres; a cylinder mesh has its own. An
    # object turned in its body (yaw, or a lying cylinder) has its inertia off the body axes,
    # which changes the sparsity of MuJoCo's mass matrix: one more structure each.
    def structure(o):
        if o.shape == "cylinder":
            return ("cylinder", o.size, o.pose)
        return (o.shape, o.yaw != 0)

    assert len(table) == len({structure(o) for o in objs}) < len(objs) // 2


def test_stage2_object_set_mixes_library_and_random_objects():
    s2 = Stage2Config(objects=("box5", "sphere6"), random_objects=8, object_seed=5,
                      test_objects=2)  # fmt: skip
    specs = s2.object_specs()
    assert s2.n_objects == len(specs) == 10
    assert [o.name for o in specs[:2]] == ["box5", "sphere6"]
    assert specs[2:] == random_objects(8, seed=5)
    # the curves' default sizes go on past 20 training objects in a 1-2-5 series
    assert Stage2Config(random_objects=200).sizes == (2, 5, 10, 15, 20, 50, 100, 200, 220)
    assert Stage2Config().sizes == (2, 5, 10, 15, 20)
    assert Stage2Config(objects=(), random_objects=9, test_objects=3).n_objects == 9


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"random_objects": -2}, "random_objects"),
        ({"objects": ("box5",), "random_objects": 2, "test_objects": 2}, "test_objects \\+ 2"),
        ({"objects": (), "random_objects": 10, "train_sizes": (9,), "test_objects": 2},
         "train_sizes"),
    ],
)  # fmt: skip
def test_stage2_object_set_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Stage2Config(**kwargs)
