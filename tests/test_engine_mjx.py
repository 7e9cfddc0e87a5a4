"""The MJX engine agrees with the CPU engine on the four canonical swipes, compiles once per
chunk shape, quarantines diverged worlds, and batches objects of one structure together.

MJX on CPU is slow (about 500 world-steps/s on 2 cores at the default contact budget), so
these tests share one engine per horizon and run at most 8 worlds per call. The four-device
split and the exploration's layout on MJX compile programs of their own and are marked
slow (CI's 20-minute budget, issue 50): ``-m slow`` runs them."""

import numpy as np
import pytest

from canonical import INIT, ORIGIN, canonical_params, grasp_params, poison_object_z
from devjax.engine import Swipes
from devjax.perception import Pattern, contact_pattern
from devjax.world import as_swipe_params

BATCH = 8
FLEX_TOL = 0.05  # rad: finger joints of the two engines, over most of a calm swipe
FLEX_PEAK_TOL = 0.15  # rad: at any one control step, up to a shift of FLEX_SHIFT steps
FLEX_SHIFT = 10  # control steps (0.2 s): how far apart one finger's slip may come
# MJX on one device against the same worlds split over four (another compiled program).
SHARDED_HAND_TOL = 5e-3  # m: the mount, driven by the controller, nudged by contacts
SHARDED_OBJECT_TOL = 0.01  # m: an object untouched or held (the two engines' bound here)
SHARDED_TOUCH_BITS = 0.005  # share of the (worlds, steps, sensors) touch bits that differ


@pytest.fixture(scope="module")
def mjx_engine(world_cfg):
    from devjax.engine import MjxEngine
    from devjax.world import get_object

    return MjxEngine(world_cfg, [get_object("box5")], batch=BATCH)


def _canonical_swipes() -> Swipes:
    pats, params = canonical_params()
    n = len(pats)
    return Swipes(np.zeros(n, int), params, np.tile(ORIGIN, (n, 1)))


@pytest.fixture(scope="module")
def canonical_both(mjx_engine, box_engine):
    pats, _ = canonical_params()
    swipes = _canonical_swipes()
    mjx = mjx_engine.run(swipes).rollouts
    cpu = box_engine.run(swipes).rollouts
    return {p: i for i, p in enumerate(pats)}, mjx, cpu


def test_four_canonical_patterns_match_the_cpu_engine(canonical_both):
    rows, mjx, cpu = canonical_both
    got = contact_pattern(mjx.tactile)
    assert {p: Pattern(got[i]) for p, i in rows.items()} == {p: p for p in rows}
    np.testing.assert_array_equal(got, contact_pattern(cpu.tactile))
    np.testing.assert_array_equal(mjx.close, cpu.close)  # the reflex fires at the same step
    assert not mjx.diverged.any()


@pytest.mark.slow  # another compiled program (four devices): 2-4 min on 2 cores
def test_four_devices_keep_every_contact_pattern(canonical_both, world_cfg):
    """The worlds split over four devices (2 a device, the chunk of 8 the one-device engine
    runs whole): the same contact patterns, the same reflex, and the same motion up to the
    float rounding of another compiled program (docs/scale.md), which contact can amplify."""
    from devjax.engine import MjxEngine
    from devjax.world import get_object

    rows, one, _ = canonical_both
    engine = MjxEngine(world_cfg, [get_object("box5")], batch=2, devices=4)
    assert (engine.devices, engine.batch) == (4, 8)
    four = engine.run(_canonical_swipes()).rollouts
    np.testing.assert_array_equal(contact_pattern(four.tactile), contact_pattern(one.tactile))
    # A touch bit may flip where a contact begins or ends within rounding of the threshold.
    assert (four.tactile != one.tactile).mean() <= SHARDED_TOUCH_BITS
    for field in ("close", "touching", "diverged", "hand_closed"):
        np.testing.assert_array_equal(getattr(four, field), getattr(one, field), field)
    np.testing.assert_allclose(four.hand_traj, one.hand_traj, atol=SHARDED_HAND_TOL)
    for p in (Pattern.NO_TOUCH, Pattern.GRASP):  # not chaotic (as against the CPU engine)
        i = rows[p]
        np.testing.assert_allclose(four.obj_traj[i, :, :3], one.obj_traj[i, :, :3],
                                   atol=SHARDED_OBJECT_TOL)  # fmt: skip


def test_final_positions_match_where_the_swipe_is_not_chaotic(canonical_both):
    rows, mjx, cpu = canonical_both
    for p in (Pattern.NO_TOUCH, Pattern.GRASP):  # untouched, or held in the hand
        i = rows[p]
        assert np.linalg.norm(mjx.obj_final[i, :3] - cpu.obj_final[i, :3]) < 0.01, p
    assert np.abs(mjx.hand_traj - cpu.hand_traj).max() < 0.01  # the mount tracks alike


def test_whole_pose_is_recorded_alike(canonical_both, mjx_engine):
    """flex_traj and qpos_final (what perception renders from) agree between engines for the
    swipes that are not chaotic, and qpos_final holds obj_final."""
    rows, mjx, cpu = canonical_both
    idx = mjx_engine.index
    for r in (mjx, cpu):
        q = r.qpos_final[:, idx.object_qpos : idx.object_qpos + 7]
        np.testing.assert_array_equal(q, r.obj_final)
        assert r.flex_traj.shape == (len(rows), r.tactile.shape[1], len(idx.flex_qpos))
    T = mjx.flex_traj.shape[1]
    near = np.clip(np.arange(T)[:, None] + np.arange(-FLEX_SHIFT, FLEX_SHIFT + 1), 0, T - 1)
    for p in (Pattern.NO_TOUCH, Pattern.GRASP):
        i = rows[p]
        per_step = np.abs(mjx.flex_traj[i] - cpu.flex_traj[i]).max(1)  # (T,) rad
        # Each joint's distance to the other engine's same joint within FLEX_SHIFT steps:
        # a finger that slips past the box's edge does so in both engines, but not at the
        # same step (docs/measured-choices.md, "Engines").
        shifted = np.abs(mjx.flex_traj[i][:, None] - cpu.flex_traj[i][near]).min(1).max(1)
        # The two solvers differ most for a few steps while the fingers squeeze the box, and
        # how much depends on the host CPU; a pose recorded wrongly (a joint out of order,
        # open for closed) is off by far more, and over most of the swipe.
        assert shifted.max() < FLEX_PEAK_TOL and np.median(per_step) < FLEX_TOL, p
        np.testing.assert_allclose(mjx.qpos_final[i, idx.mount_qpos],
                                   cpu.qpos_final[i, idx.mount_qpos], atol=0.01)  # fmt: skip


def test_new_batch_same_shape_no_recompile_and_diverged_world_quarantined(
    mjx_engine, canonical_both
):
    rows, first, _ = canonical_both
    built = mjx_engine.compile_count
    n = 3
    poison = poison_object_z(mjx_engine.index.object_qpos, world=1)
    swipes = Swipes(np.zeros(n, int), grasp_params(n), np.tile(ORIGIN, (n, 1)))
    got = mjx_engine.run(swipes, initial_qpos_hook=poison).rollouts
    assert mjx_engine.compile_count == built  # 3 worlds pad to the same 8 as 4 did
    assert got.diverged.tolist() == [False, True, False]
    assert np.isnan(got.obj_final[1]).all() and np.isnan(got.obj_traj[1]).all()
    g = rows[Pattern.GRASP]
    for i in (0, 2):  # the other worlds ran exactly as before
        np.testing.assert_array_equal(got.tactile[i], first.tactile[g])
        np.testing.assert_array_equal(got.obj_final[i], first.obj_final[g])


@pytest.fixture(scope="module")
def short_world():
    from devjax.world import WorldConfig

    return WorldConfig(duration=0.4)  # 20 control steps: enough to see objects settle


def test_objects_of_one_structure_share_one_group(short_world):
    from devjax.engine import MjxEngine
    from devjax.world import get_object

    objs = [get_object(n) for n in ("box5", "box14", "flatbox")]
    assert MjxEngine(short_world, objs, batch=BATCH).n_groups == 1  # one compiled rollout


# The rollout costs 40 s of compiles (CI's 20 min); the grouping itself stays in CI (above).
@pytest.mark.slow
def test_objects_of_one_structure_share_a_rollout_each_with_its_own_size(short_world):
    from devjax.engine import MjxEngine
    from devjax.world import get_object

    objs = [get_object(n) for n in ("box5", "box14", "flatbox")]
    eng = MjxEngine(short_world, objs, batch=BATCH)
    assert eng.n_groups == 1  # every box in one compiled rollout
    n = 3
    origin = np.array([[0.05 * i, 0.02, o.half_height] for i, o in enumerate(objs)])
    params = as_swipe_params(
        np.tile((-0.1, -0.1, 0.12), (n, 1)),
        np.tile((-0.1, -0.1, 0.12), (n, 1)),
        np.tile((-0.1, -0.1, 0.12), (n, 1)),
        -np.ones(n),
        -np.ones(n),
    )  # the hand stays far above
    out = eng.run(Swipes(np.arange(n), params, origin), settle_steps=0).rollouts
    assert eng.compile_count == 1
    # Each box rests where it was put: a box given another's size would sink or drop.
    np.testing.assert_allclose(out.obj_final[:, :3], origin, atol=1e-3)
    assert not out.tactile.any()


def test_other_shapes_get_their_own_group(short_world):
    from devjax.engine import MjxEngine
    from devjax.world import get_object

    eng = MjxEngine(short_world, [get_object(n) for n in ("box5", "sphere5", "sphere8", "box8")])
    assert eng.n_groups == 2


def test_bad_inputs_get_clear_errors(mjx_engine):
    from devjax.engine import MjxEngine

    params = as_swipe_params([INIT], [(0, 0, 0)], [INIT], [-1], [-1])
    with pytest.raises(ValueError, match="object_index out of range"):
        mjx_engine.run(Swipes(np.array([1]), params, np.array([ORIGIN])))
    with pytest.raises(ValueError, match="disagree on N"):
        Swipes(np.array([0, 0]), params, np.array([ORIGIN]))
    with pytest.raises(ValueError, match="settle_steps"):
        mjx_engine.run(Swipes(np.array([0]), params, np.array([ORIGIN])), settle_steps=-1)
    with pytest.raises(ValueError, match="origin must be finite"):
        Swipes(np.array([0]), params, np.array([[np.nan, 0, 0]]))
    with pytest.raises(ValueError, match="1-D integer array"):
        Swipes(np.array([0.0]), params, np.array([ORIGIN]))
    with pytest.raises(ValueError, match="batch must be >= 1"):
        MjxEngine(mjx_engine.cfg, mjx_engine.objects, batch=0)
    with pytest.raises(ValueError, match="at least one object"):
        MjxEngine(mjx_engine.cfg, [])


def test_auto_backend_is_the_cpu_engine_without_an_accelerator():
    from devjax.engine import resolve_backend

    backend, why = resolve_backend("auto")
    assert backend == "cpu" and "no accelerator" in why
    assert resolve_backend("mjx") == ("mjx", "requested")
    with pytest.raises(ValueError, match="backend must be one of"):
        resolve_backend("gpu")


@pytest.mark.slow  # a Stage I exploration on each engine: 1.5-2.5 min on 2 cores
def test_explore_on_mjx_writes_the_same_layout_as_on_cpu(tmp_path):
    import devjax
    from devjax.stages import dataset
    from devjax.stages import exploration as ex

    layouts = {}
    for backend in ("cpu", "mjx"):
        over = ["stage1.n=6", "seed=1", f"backend={backend}", "world.duration=0.4"]
        cfg = devjax.load_config(None, [*over, f"stage1.batch={BATCH}"])
        ex.write(cfg, tmp_path / backend)
        arrays, meta = dataset.load(tmp_path / backend)
        assert meta["backend"] == backend
        layouts[backend] = {k: (v.shape[1:], v.dtype) for k, v in arrays.items()}
    assert layouts["cpu"] == layouts["mjx"]


def test_cpu_backend_caps_the_chunk_size(mjx_engine):
    from devjax.engine import CPU_MAX_BATCH, MjxEngine

    assert MjxEngine(mjx_engine.cfg, mjx_engine.objects, batch=4096).batch == CPU_MAX_BATCH
