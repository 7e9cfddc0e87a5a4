"""The perception pass over recorded swipes: what the camera sees of the four canonical
swipes (a grasped object is hidden by the closed hand, a pushed one stays in view), an object
fallen off the table, diverged worlds, noise that does not depend on the chunking."""

import dataclasses

import jax
import numpy as np
import pytest

from canonical import BOX_HALF, ORIGIN, canonical_params
from devjax.engine import Batch, Rollouts, Swipes
from devjax.perception import (
    POSITION,
    SIZE,
    VISIBILITY,
    CameraConfig,
    CpuObserver,
    Observer,
    Pattern,
)
from devjax.world import get_object

BATCH = 8  # one compiled pass for every test here
CHUNKING_TOL = 0.01  # features of the same frames, compiled for different batch sizes
POSE_TOL = 0.01  # m: centre and size of the box in plain view (the perception tests' bound)
# The CPU pass against the JAX one: the same frames, ray cast and filtered by two executions
# (tests/test_perception_cpu.py has the per-pixel and per-feature comparison).
CPU_POINT_TOL = 1e-4  # m: centre and size
CPU_SHAPE_TOL = 0.05  # per histogram bin: weight moved across a bin edge by rounding


@pytest.fixture(scope="module")
def canonical(box_engine, world_cfg):
    pats, params = canonical_params()
    n = len(pats)
    origin = np.tile(ORIGIN, (n, 1))
    batch = box_engine.run(Swipes(np.zeros(n, int), params, origin))
    observer = Observer(world_cfg, [get_object("box5")], batch=BATCH)
    seen = observer.observe(batch, jax.random.key(0))
    return {p: i for i, p in enumerate(pats)}, batch, batch.rollouts, seen, observer


def test_box_before_the_swipe_is_where_and_as_large_as_it_is(canonical):
    _, _, _, seen, _ = canonical
    f = seen.feat_before
    assert (f[:, VISIBILITY] == 1).all()
    np.testing.assert_allclose(f[:, POSITION][:, :2], np.tile(ORIGIN[:2], (4, 1)), atol=POSE_TOL)
    np.testing.assert_allclose(f[:, SIZE], 2 * BOX_HALF, atol=POSE_TOL)


def test_no_touch_and_push_keep_the_object_in_view(canonical):
    row, _, rolls, seen, _ = canonical
    assert seen.visible[row[Pattern.NO_TOUCH]].all()
    push = row[Pattern.PUSH]
    assert seen.visible[push, -20:].all()
    assert seen.feat_after[push, VISIBILITY] == 1
    # the features follow the object to where the push left it
    np.testing.assert_allclose(
        seen.feat_after[push, POSITION][:2], rolls.obj_final[push, :2], atol=POSE_TOL
    )


def test_closed_hand_hides_the_grasped_object(canonical):
    row, _, rolls, seen, _ = canonical
    g = row[Pattern.GRASP]
    palm = rolls.tactile[g, :, 0]
    held = np.arange(len(palm)) >= np.flatnonzero(palm)[0] + 10  # once the grasp has closed
    assert palm[held].all()
    assert not seen.visible[g, held].any()
    assert seen.feat_after[g, VISIBILITY] == 0
    assert np.isfinite(seen.feat_after[g]).all()


def test_released_object_is_seen_again(canonical):
    row, _, rolls, seen, _ = canonical
    r = row[Pattern.RELEASE]
    assert not seen.visible[r, 100:120].all()  # hidden while held
    assert seen.visible[r, -10:].all()  # seen again once the hand has let go
    np.testing.assert_allclose(
        seen.feat_after[r, POSITION][:2], rolls.obj_final[r, :2], atol=POSE_TOL
    )


def test_object_fallen_off_the_table_is_not_visible(canonical, world_cfg):
    _, batch, rolls, _, observer = canonical
    fallen = rolls.obj_traj.copy()
    fallen[:, 100:, :3] = (world_cfg.table_half[0] + 0.1, 0.0, BOX_HALF)  # on the floor
    qpos_final = rolls.qpos_final.copy()
    obj = observer.index.object_qpos
    qpos_final[:, obj : obj + 3] = fallen[:, -1, :3]
    moved = dataclasses.replace(rolls, obj_traj=fallen, qpos_final=qpos_final)
    seen = observer.observe(dataclasses.replace(batch, rollouts=moved), jax.random.key(0))
    assert not seen.visible[:, 100:].any()
    assert (seen.feat_after[:, VISIBILITY] == 0).all()
    assert (seen.feat_before[:, VISIBILITY] == 1).all()


def test_diverged_world_is_not_seen_and_has_nan_features(canonical):
    _, batch, rolls, seen, observer = canonical
    bad = dataclasses.replace(rolls, diverged=np.array([False, True, False, False])).quarantine()
    got = observer.observe(dataclasses.replace(batch, rollouts=bad), jax.random.key(0))
    assert not got.visible[1].any() and np.isnan(got.feat_before[1]).all()
    np.testing.assert_array_equal(got.visible[[0, 2, 3]], seen.visible[[0, 2, 3]])


@pytest.fixture(scope="module")
def short(canonical):
    """The canonical batch's first three control steps: enough here, and they keep the
    extra compiles small."""
    _, batch, rolls, _, _ = canonical
    steps3 = Rollouts(*(x[:, :3] if x.ndim == 3 else x for x in dataclasses.astuple(rolls)))
    return dataclasses.replace(batch, rollouts=steps3)


# 35 s, three observers' compiles: slow for CI's 20 min. The per-world noise keys stay in
# CI through test_perception_cpu and test_active.
@pytest.mark.slow
def test_noisy_observation_is_the_same_whatever_the_chunking(short, world_cfg):
    noisy, obj = CameraConfig(depth_noise=0.01), [get_object("box5")]
    whole, pairs = (
        Observer(world_cfg, obj, noisy, batch=4),
        Observer(world_cfg, obj, noisy, batch=2),
    )
    a = whole.observe(short, jax.random.key(3))
    b = pairs.observe(short, jax.random.key(3))
    # The same noise; only float rounding differs between the two compiled batch sizes (a
    # normal near a bin edge may move a histogram by one pixel's weight).
    np.testing.assert_array_equal(a.visible, b.visible)
    np.testing.assert_allclose(a.feat_before, b.feat_before, atol=CHUNKING_TOL)
    np.testing.assert_allclose(a.feat_after, b.feat_after, atol=CHUNKING_TOL)
    c = whole.observe(short, jax.random.key(4))
    assert not np.array_equal(a.feat_before, c.feat_before)  # the noise follows the key
    # The CPU pass draws the same noise for the same frames.
    _same_observation(
        CpuObserver(world_cfg, obj, noisy, workers=1).observe(short, jax.random.key(3)), a
    )


@pytest.mark.slow  # another compiled program (four devices): 25-50 s on 2 cores
def test_four_devices_see_what_one_does(short, world_cfg):
    """The worlds' frames split over four devices (one world a device): the same noise
    (each world's key is its row's), and the same features up to the rounding of another
    compiled program, as between two chunkings."""
    noisy, obj = CameraConfig(depth_noise=0.01), [get_object("box5")]
    one = Observer(world_cfg, obj, noisy, batch=4).observe(short, jax.random.key(3))
    split = Observer(world_cfg, obj, noisy, batch=1, devices=4)
    assert split.batch == 4 and split.mesh.size == 4
    four = split.observe(short, jax.random.key(3))
    np.testing.assert_array_equal(four.visible, one.visible)
    np.testing.assert_allclose(four.feat_before, one.feat_before, atol=CHUNKING_TOL)
    np.testing.assert_allclose(four.feat_after, one.feat_after, atol=CHUNKING_TOL)


def _same_observation(got, ref):
    np.testing.assert_array_equal(got.visible, ref.visible)
    for g, r in ((got.feat_before, ref.feat_before), (got.feat_after, ref.feat_after)):
        np.testing.assert_array_equal(g[:, VISIBILITY], r[:, VISIBILITY])
        np.testing.assert_allclose(g[:, 1:7], r[:, 1:7], atol=CPU_POINT_TOL)
        np.testing.assert_allclose(g[:, 7:], r[:, 7:], atol=CPU_SHAPE_TOL)


def test_the_cpu_pass_sees_what_the_jax_pass_sees(canonical, world_cfg):
    _, batch, _, seen, _ = canonical
    got = CpuObserver(world_cfg, [get_object("box5")], workers=1).observe(batch, jax.random.key(0))
    _same_observation(got, seen)


def test_mismatched_rollouts_are_an_error(canonical):
    _, batch, rolls, _, observer = canonical
    with pytest.raises(ValueError, match="4 swipes holds 4 start poses and 2 rollouts"):
        Batch(batch.swipes, batch.qpos_start, rolls.take(slice(0, 2)))
    elsewhere = dataclasses.replace(batch.swipes, object_index=np.ones(4, int))
    with pytest.raises(ValueError, match="object_index out of range"):
        observer.observe(dataclasses.replace(batch, swipes=elsewhere), jax.random.key(0))
