"""The CPU engine reproduces the paper's four tactile patterns, deterministically, and flags
diverged worlds without stopping the batch."""

import dataclasses

import numpy as np
import pytest

from canonical import (
    BOX_HALF,
    CANONICAL,
    INIT,
    ORIGIN,
    canonical_params,
    grasp_params,
    poison_object_z,
)
from devjax.engine import Batch, Swipes, start_poses
from devjax.perception import Pattern, contact_pattern
from devjax.world import as_swipe_params


@pytest.fixture(scope="module")
def canonical(box_engine):
    pats, params = canonical_params()
    n = len(pats)
    out = box_engine.run(Swipes(np.zeros(n, int), params, np.tile(ORIGIN, (n, 1)))).rollouts
    return {p: i for i, p in enumerate(pats)}, out


def test_four_patterns(canonical):
    rows, out = canonical
    got = contact_pattern(out.tactile)
    assert {p: Pattern(got[i]) for p, i in rows.items()} == {p: p for p in rows}
    assert not out.diverged.any()


def test_no_touch(canonical):
    rows, out = canonical
    i = rows[Pattern.NO_TOUCH]
    assert not out.tactile[i].any()
    np.testing.assert_allclose(out.obj_final[i, :3], ORIGIN, atol=1e-3)


def test_push_moves_the_object_without_carrying_it(canonical):
    rows, out = canonical
    i = rows[Pattern.PUSH]
    assert out.tactile[i, :, 1].any() and not out.tactile[i, :, 0].any()
    assert out.close[i] == -1.0  # no palm contact, no reflex
    moved = np.linalg.norm(out.obj_final[i, :2] - ORIGIN[:2])
    assert moved >= 0.01
    assert np.linalg.norm(out.obj_final[i, :3] - out.hand_traj[i, -1]) > 0.05  # left behind
    assert out.obj_final[i, 2] == pytest.approx(BOX_HALF, abs=2e-3)  # still on the table


def test_grasp_holds_and_carries_the_object(canonical):
    rows, out = canonical
    i = rows[Pattern.GRASP]
    t = out.tactile[i]
    k = int(round(out.close[i] * 200))  # the reflex: first palm contact closes the hand
    assert out.close[i] > 0 and t[k - 1, 0] and not t[: k - 1, 0].any()
    assert (t[k:, 0] & t[k:, 1]).mean() > 0.9  # palm and fingers from the reflex to the end
    assert t[-5:].all()
    hand_end = out.hand_traj[i, -1]
    assert np.linalg.norm(out.obj_final[i, :3] - hand_end) < 0.03
    assert np.linalg.norm(out.obj_final[i, :2] - ORIGIN[:2]) > 0.10  # carried back to init
    assert out.obj_final[i, 2] - BOX_HALF > 0.01  # off the table: the end is above it


def test_release_lets_go_and_the_object_comes_to_rest(canonical):
    rows, out = canonical
    i, g = rows[Pattern.RELEASE], rows[Pattern.GRASP]
    t = out.tactile[i]
    assert out.close[i] == out.close[g]  # same grasp up to the opening
    opened = int(0.75 * 200)
    assert t[:opened, 0].any() and not t[opened + 10 :].any()  # contact ends after opening
    assert np.linalg.norm(out.obj_final[i, :3] - out.hand_traj[i, -1]) > 0.05
    assert out.obj_final[i, 2] == pytest.approx(BOX_HALF, abs=3e-3)  # back on the table
    assert np.abs(out.obj_traj[i, -1, :3] - out.obj_final[i, :3]).max() < 5e-3  # at rest


def test_same_inputs_same_outputs(box_engine, canonical):
    rows, out = canonical
    pats, params = canonical_params()  # built afresh: same values, new arrays
    n = len(pats)
    again = box_engine.run(Swipes(np.zeros(n, int), params, np.tile(ORIGIN, (n, 1)))).rollouts
    for a, b in zip(again.__dict__.values(), out.__dict__.values(), strict=True):
        np.testing.assert_array_equal(a, b)


def test_diverged_world_is_flagged_and_the_batch_goes_on(box_engine, canonical):
    rows, out = canonical
    n = 3
    poison = poison_object_z(box_engine.index.object_qpos, world=1)
    swipes = Swipes(np.zeros(n, int), grasp_params(n), np.tile(ORIGIN, (n, 1)))
    got = box_engine.run(swipes, initial_qpos_hook=poison).rollouts
    assert got.diverged.tolist() == [False, True, False]
    assert np.isnan(got.obj_final[1]).all()
    g = rows[Pattern.GRASP]
    for i in (0, 2):
        np.testing.assert_array_equal(got.tactile[i], out.tactile[g])


def test_bad_engine_inputs(box_engine):
    params = as_swipe_params([INIT], [(0, 0, 0)], [INIT], [-1], [-1])
    with pytest.raises(ValueError, match="object_index out of range"):
        box_engine.run(Swipes(np.array([3]), params, np.array([ORIGIN])))
    with pytest.raises(ValueError, match="disagree on N"):
        Swipes(np.array([0, 0]), params, np.array([ORIGIN]))
    with pytest.raises(ValueError, match="settle_steps must be >= 0"):
        box_engine.run(Swipes(np.array([0]), params, np.array([ORIGIN])), settle_steps=-1)


def test_table_is_finite_objects_off_it_fall_to_the_floor(box_engine, world_cfg):
    # the box starts just past the table's +x edge: nothing holds it up
    edge = world_cfg.table_half[0]
    origin = np.array([[edge + 0.03, 0.0, BOX_HALF]])
    params = as_swipe_params([INIT], [CANONICAL[Pattern.NO_TOUCH][0]], [INIT], [-1], [-1])
    out = box_engine.run(Swipes(np.zeros(1, int), params, origin)).rollouts
    floor = world_cfg.table_top - world_cfg.floor_depth
    assert out.obj_final[0, 2] == pytest.approx(floor + BOX_HALF, abs=0.02)


def test_mixed_objects_in_one_batch_match_single_object_batches(world_cfg):
    """Worlds of different shapes (box, mesh prism, sphere) run in one batch exactly as alone."""
    from devjax.engine import CpuEngine
    from devjax.world import get_object

    # box5_yaw45 shares box5's model signature but not its MjData (engine/cpu.py).
    objs = [get_object(n) for n in ("box5", "cyl5_up", "sphere5", "box5_yaw45")]
    target = CANONICAL[Pattern.GRASP][0]
    origin = np.array([[0.0, 0.0, o.half_height] for o in objs])
    n = len(objs)
    params = as_swipe_params(
        np.tile(INIT, (n, 1)),
        np.tile(target, (n, 1)),
        np.tile(INIT, (n, 1)),
        -np.ones(n),
        -np.ones(n),
    )
    with CpuEngine(world_cfg, objs, nthread=2) as engine:
        mixed = engine.run(Swipes(np.arange(n), params, origin), settle_steps=0).rollouts
        assert not mixed.diverged.any()
        for i in range(n):
            one = Swipes(
                np.array([i]), as_swipe_params(INIT, target, INIT, -1, -1), origin[i : i + 1]
            )
            alone = engine.run(one, settle_steps=0).rollouts
            np.testing.assert_array_equal(mixed.tactile[i], alone.tactile[0])
            np.testing.assert_array_equal(mixed.obj_traj[i], alone.obj_traj[0])


def test_the_batch_carries_its_swipes_and_start_poses(box_engine):
    """The one object every later layer reads: the swipes as run, the start poses the engine
    built (the object at rest at its origin, the hand at origin + init) and the rollouts,
    taken apart and put back together row for row."""
    pats, params = canonical_params()
    n = len(pats)
    swipes = Swipes(np.zeros(n, np.int32), params, np.tile(ORIGIN, (n, 1)))
    batch = box_engine.run(swipes, settle_steps=0)
    idx = box_engine.index
    np.testing.assert_array_equal(
        batch.qpos_start, start_poses(box_engine.models[0].qpos0, idx, swipes)
    )
    np.testing.assert_allclose(
        batch.qpos_start[:, idx.object_qpos : idx.object_qpos + 3], swipes.origin
    )
    np.testing.assert_allclose(batch.qpos_start[:, idx.mount_qpos], swipes.origin + params.init)
    assert batch.swipes.object_index.dtype == np.int64 and batch.swipes.origin.dtype == np.float64
    np.testing.assert_array_equal(batch.executed_params.close, batch.rollouts.close)
    np.testing.assert_array_equal(batch.executed_params.target, params.target)
    again = Batch.concatenate([batch.take(slice(0, 1)), batch.take(np.arange(1, n))])
    for a, b in zip(
        dataclasses.astuple(again.rollouts), dataclasses.astuple(batch.rollouts), strict=True
    ):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(again.qpos_start, batch.qpos_start)
    np.testing.assert_array_equal(again.swipes.params.end, batch.swipes.params.end)
