"""Worlds of several objects and swipe sequences in them (world/scene.py, world/placement.py,
stages/sequences.py): objects collide with each other, a step starts where the last one
ended, an object in the hand stays there, a batch of sequences equals its sequences run
one by one, and bad input fails clearly.

The MJX engine's versions of the physics tests are marked slow (MJX on JAX's CPU compiles
each scene structure for about a minute); run them with ``-m slow``.
"""

import numpy as np
import pytest

from devjax.engine import CpuEngine, Swipes
from devjax.perception.camera import CameraConfig
from devjax.perception.features import POSITION
from devjax.stages.sequences import SceneRunner
from devjax.world import LIBRARY, WorldIndex, as_swipe_params, build_model, get_object
from devjax.world.placement import check_overlaps, scene_qpos
from devjax.world.scene import world_xml

# A push along +y (the hand's fingers meet the object's right side and sweep it left)
# of box6 at the origin into box4 9 cm to its left.
PUSH = dict(init=(0.0, -0.10, 0.02), target=(0.0, -0.02, 0.02), end=(0.0, 0.08, 0.02))
# A grasp (Table I's grasp target, closing a quarter of the way in), lifting 9 cm.
GRASP_TARGET = (0.024, 0.066, -0.032)
INIT = (-0.10, -0.10, 0.05)
# An object carried in the hand moves with it: its displacement over a carry matches the
# commanded hand displacement within this much (m, horizontal); and it is put down there.
CARRY_TOL = 0.02


def _pair_world(engine, a, b, ya=0.0, yb=0.09):
    """Start poses of box6 at (0, ya) and box4 at (0, yb), the hand at the push's init."""
    idx = engine.index
    centres = np.array([[[0.0, ya, np.nan], [0.0, yb, np.nan]]])
    hand = np.array([[0.0, ya, a.half_height]]) + PUSH["init"]
    return scene_qpos(engine.cfg, engine.models[0].qpos0, idx, (a, b), centres, hand)


def _push_into_second(engine):
    a, b = get_object("box6"), get_object("box4")
    q = _pair_world(engine, a, b)
    idx = engine.index
    origin = q[:, idx.objects_qpos[0] : idx.objects_qpos[0] + 3]
    p = as_swipe_params([PUSH["init"]], [PUSH["target"]], [PUSH["end"]], [-1], [-1])
    out = engine.run(Swipes(np.zeros(1, int), p, origin, start=q))
    r = out.rollouts
    xy = idx.objects_qpos[:, None] + np.arange(2)  # (K, 2) each object's x, y in qpos
    return out, r.qpos_final[0, xy] - q[0, xy]


@pytest.fixture(scope="module")
def pair_engine(world_cfg):
    with CpuEngine(world_cfg, [(get_object("box6"), get_object("box4"))], nthread=2) as e:
        yield e


def test_one_object_world_is_the_same_model(world_cfg):
    obj = get_object("box5")
    assert world_xml(world_cfg, obj) == world_xml(world_cfg, (obj,))


def test_scene_model_has_every_object_colliding(world_cfg):
    scene = (get_object("box6"), get_object("sphere5"), get_object("cyl5_up"))
    m = build_model(world_cfg, scene)
    idx = WorldIndex.of(m, world_cfg)
    assert idx.n_objects == 3 and idx.zone_pos_sensors.shape == (3, 1 + len(idx.flex_qpos))
    geoms = list(idx.object_geoms)
    for i in geoms:
        for j in geoms + [m.geom("table").id, m.geom("forearm").id, m.geom("palm").id]:
            if i != j:
                assert (m.geom_contype[i] & m.geom_conaffinity[j]) or (
                    m.geom_contype[j] & m.geom_conaffinity[i]
                ), (m.geom(i).name, m.geom(j).name)


def test_push_drives_one_object_into_a_second(pair_engine):
    out, (moved_a, moved_b) = _push_into_second(pair_engine)
    assert not out.rollouts.diverged.any()
    assert moved_a[1] > 0.03  # the pushed box went left
    assert moved_b[1] > 0.02  # and shoved the second one left too
    assert out.rollouts.tactile[0, :, 1].any()  # the fingers felt it


def test_touch_senses_every_object(world_cfg, pair_engine):
    """A push on the second object alone (box4, 30 cm from box6): the hand feels it."""
    a, b = get_object("box6"), get_object("box4")
    idx = pair_engine.index
    q = _pair_world(pair_engine, a, b, ya=-0.2, yb=0.1)
    # Sweep the fingers through box4 (object 1) from its right, far from box6.
    origin = q[:, idx.objects_qpos[1] : idx.objects_qpos[1] + 3]
    q[:, idx.mount_qpos] = origin + PUSH["init"]
    p = as_swipe_params([PUSH["init"]], [PUSH["target"]], [PUSH["end"]], [-1], [-1])
    r = pair_engine.run(Swipes(np.zeros(1, int), p, origin, actor=np.ones(1, int), start=q))
    assert r.rollouts.tactile[0].any(axis=0).all()  # palm and fingers
    # obj_traj follows the acted-on object (1), which moved; object 0 did not.
    assert r.rollouts.obj_traj[0, -1, 1] - origin[0, 1] > 0.03
    q0 = idx.objects_qpos[0]
    np.testing.assert_allclose(r.rollouts.qpos_final[0, q0 : q0 + 3], q[0, q0 : q0 + 3], atol=2e-3)


def test_bad_scenes_fail_clearly(world_cfg, pair_engine):
    a, b = get_object("box6"), get_object("box4")
    with pytest.raises(ValueError, match="1 to 4 objects"):
        build_model(world_cfg, (a,) * 5)
    with pytest.raises(ValueError, match="same number of objects"):
        CpuEngine(world_cfg, [a, (a, b)])
    q = _pair_world(pair_engine, a, b, yb=0.03)  # 6 cm box and 4 cm box 3 cm apart: overlap
    with pytest.raises(ValueError, match="object and object1 overlap by 20.0 mm"):
        check_overlaps(pair_engine.models[0], pair_engine.index, q)
    p = as_swipe_params([INIT], [INIT], [INIT], [-1], [-1])
    ok = _pair_world(pair_engine, a, b)
    with pytest.raises(ValueError, match=r"actor\[0\] = 2 is out of range: the world holds 2"):
        pair_engine.run(
            Swipes(np.zeros(1, int), p, np.zeros((1, 3)), actor=np.array([2]), start=ok)
        )
    with pytest.raises(ValueError, match="starts from given poses"):
        pair_engine.run(Swipes(np.zeros(1, int), p, np.zeros((1, 3))))
    with pytest.raises(ValueError, match="start poses have 3 values"):
        pair_engine.run(Swipes(np.zeros(1, int), p, np.zeros((1, 3)), start=np.zeros((1, 3))))


# ---- sequences -----------------------------------------------------------------------------

GRASPABLE = [n for n, o in LIBRARY.items() if min(o.extents) <= 0.06 + 1e-9]
CAMERA = CameraConfig(self_padding=0.002)  # Stage II's: a held object stays in view


def _params(n, target, end, close, open_):
    b = np.broadcast_to
    return as_swipe_params(b(INIT, (n, 3)), b(target, (n, 3)), b(end, (n, 3)), [close] * n,
                           [open_] * n)  # fmt: skip


def _carry_sequence(world_cfg, names, backend):
    """Grasp and lift, carry, put down, in one batch: each named object beside box8 (the
    second object). Returns the world index and the steps' (state before, params, result,
    state after)."""
    scenes = [(get_object(n), get_object("box8")) for n in names]
    s = len(scenes)
    with SceneRunner(world_cfg, scenes, CAMERA, backend=backend, nthread=2) as run:
        state = run.reset(
            np.arange(s), np.array([[[0.0, -0.05, np.nan], [-0.12, 0.2, np.nan]]] * s)
        )
        lift = _params(s, GRASP_TARGET, np.add(GRASP_TARGET, (0, 0, 0.09)), 0.28, -1)
        carry = _params(s, (0.0, 0.0, 0.0), (0.08, 0.05, 0.03), -1, -1)  # kept off the table
        steps = []
        for kind, p in (("grasp", lift), ("grasp", carry), ("release", None)):
            if p is None:  # lower the object to the table as perceived, then open
                f = state.remembered()[:, 0]
                down = np.c_[np.zeros((s, 2)), -(f[:, 3] - 0.5 * f[:, 6]) + 0.005]
                # From the hand (in_hand_offsets: hand): straight down to ``down``, opened
                # there (a release opening midway, Stage I's 0.75, drops it from half way).
                p = _params(s, (0.0, 0.0, 0.0), down, -1, 0.95)
            new, res = run.step(state, np.zeros(s, int), [kind] * s, p)
            steps.append((state, p, res, new))
            state = new
        return run.index, steps


@pytest.fixture(scope="module")
def carried(world_cfg):
    """Every graspable library object on the CPU engine (``_carry_sequence``)."""
    return _carry_sequence(world_cfg, GRASPABLE, "cpu")


def _hand_put(index, before, p, res):
    """(S, 3) where the commanded hand point puts the object: its offset from the hand at
    the step's start added to the commanded point (origin + end: the origin is the hand's,
    and the release opens near the end)."""
    q0 = index.objects_qpos[0]
    offset = before.qpos[:, q0 : q0 + 3] - before.qpos[:, index.mount_qpos]
    return res.origin + p.end + offset


def test_a_grasp_lifts_and_the_object_stays_in_the_hand(carried):
    index, steps = carried
    (_, _, lift, after), (_, _, carry, _), _ = steps
    q0 = index.objects_qpos[0]
    held = lift.held_after == 0
    assert held.mean() > 0.75, dict(zip(GRASPABLE, lift.held_after, strict=True))
    rest = np.array([LIBRARY[n].half_height for n in GRASPABLE])
    lifted = after.qpos[:, q0 + 2] - rest
    # Held (the closed hand touches it) is the robot's belief: a flat box and a lying
    # cylinder, pinned but not lifted, are dragged and lost in the carry.
    off = lifted[held] > 0.02  # off the table
    assert off.mean() > 0.8, dict(zip(GRASPABLE, lifted.round(3), strict=True))
    # A held object starts the carry in the closed hand, from where the hand is.
    np.testing.assert_array_equal(carry.batch.swipes.hand_closed, held[carry.ran])
    assert (carry.held_before == lift.held_after).all()


def test_carry_and_put_down_go_where_the_commanded_ends_put_them(carried):
    index, steps = carried
    q0 = index.objects_qpos[0]
    (_, _, lift, _), (before, p, carry, after), (b2, p2, down, end) = steps
    held = (lift.held_after == 0) & (carry.held_after == 0)
    names = np.array(GRASPABLE)[held]

    def error(state, put):  # (S,) horizontal distance of object 0 from where it was put
        return np.linalg.norm(state.qpos[:, q0 : q0 + 2] - put[:, :2], axis=1)

    err = error(after, _hand_put(index, before, p, carry))
    report = {str(n): round(100 * e, 2) for n, e in zip(names, err[held], strict=True)}
    print("carry error (cm):", report)
    # docs/sequences.md: a sphere rolls in the hand, and is lost or carried 2.5 cm off.
    assert (err[held] < CARRY_TOL).mean() >= 0.9 and err[held].max() < 1.5 * CARRY_TOL, report
    err = error(end, _hand_put(index, b2, p2, down))
    report = {str(n): round(100 * e, 2) for n, e in zip(names, err[held], strict=True)}
    print("put-down error (cm):", report)
    # docs/sequences.md: a misperceived held object is pressed into the table and springs
    # away when the fingers open (box5: 10 cm).
    assert np.median(err[held]) < CARRY_TOL, report
    assert (down.held_after == -1).all()  # let go
    rest = np.array([LIBRARY[n].half_height for n in names])
    assert (np.abs(end.qpos[held, q0 + 2] - rest) < 0.02).mean() > 0.7  # on the table


def test_a_held_objects_step_is_measured_from_the_hand(carried):
    """in_hand_offsets "hand" (the default): a held object's step starts and turns at the
    hand (init = target = 0) and its origin is the hand's reference point, not the held
    object's perceived centre (sequences.py)."""
    index, steps = carried
    before, _, carry, _ = steps[1]
    held = carry.held_before[carry.ran] == 0
    assert held.any()
    ran = np.flatnonzero(carry.ran)[held]
    executed = carry.batch.swipes.params
    np.testing.assert_array_equal(executed.init[held], 0.0)
    np.testing.assert_array_equal(executed.target[held], 0.0)
    hand = before.qpos[ran][:, index.mount_qpos]
    np.testing.assert_allclose(carry.origin[ran], hand, atol=1e-6)


def test_a_bad_in_hand_rule_is_refused(world_cfg):
    with pytest.raises(ValueError, match="in_hand_offsets"):
        SceneRunner(world_cfg, [(get_object("box5"),)], in_hand_offsets="palm")
    with pytest.raises(ValueError, match="held_position"):
        SceneRunner(world_cfg, [(get_object("box5"),)], held_position="guess")


@pytest.mark.parametrize("rule", ["hand", "camera"])
def test_a_held_object_out_of_view_is_where_the_hand_took_it(world_cfg, rule):
    """The default camera's self-filter hides a held box5: after a carry it is out of view,
    and the robot remembers it moved by the hand's displacement (held_position hand, the
    truth within 1 cm), or where it last saw it (camera)."""
    ends = np.array([[0.0, 0.12, 0.0], [0.1, 0.2, 0.1], [-0.15, 0.1, 0.2]])
    s = len(ends)
    with SceneRunner(world_cfg, [(get_object("box5"),)], CameraConfig(), backend="cpu",
                     nthread=2, held_position=rule) as run:  # fmt: skip
        start = run.reset(np.zeros(s, int), np.array([[[0.0, -0.05, np.nan]]] * s))
        lift = _params(s, GRASP_TARGET, np.add(GRASP_TARGET, (0, 0, 0.09)), 0.28, -1)
        up, _ = run.step(start, np.zeros(s, int), ["grasp"] * s, lift)
        carry = _params(s, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), -1, -1)._replace(
            end=ends.astype(np.float32)
        )
        over, _ = run.step(up, np.zeros(s, int), ["grasp"] * s, carry)
        q0, mount = run.index.objects_qpos[0], run.index.mount_qpos
    assert (up.held == 0).all() and (over.held == 0).all()
    assert (over.perceived()[:, 0, 0] == 0).all()  # out of view
    remembered = over.remembered()[:, 0, POSITION] - up.remembered()[:, 0, POSITION]
    hand = over.qpos[:, mount] - up.qpos[:, mount]
    truth = over.qpos[:, q0 : q0 + 3] - up.qpos[:, q0 : q0 + 3]
    if rule == "hand":
        np.testing.assert_allclose(remembered, hand, atol=1e-5)
        np.testing.assert_allclose(remembered, truth, atol=0.01)
    else:
        np.testing.assert_array_equal(remembered, 0.0)


# The paper run's release primitive (Table I's init, target, close, open): a reach that
# closes at 0.32 of its path and opens at 0.75.
RELEASE = dict(init=(-0.10, -0.10, 0.05), target=(0.012, 0.040, -0.019), close=0.324, open=0.75)


@pytest.mark.parametrize("withdraw", [False, True])
def test_the_robot_looks_with_its_empty_hand_out_of_the_way(world_cfg, withdraw):
    """Releases that push box5 left and end above it, as Task 1's naive imitations plan
    them: left where the step ended, the hand hides box5 from Stage III's camera (no
    depth noise); withdrawn (``withdraw_hand``), the hand waits at ``hand_away`` and the
    camera sees box5 within 1 cm of where it truly came to rest."""
    ends = np.array([[-0.083, 0.124, 0.12], [-0.097, 0.098, 0.104]], np.float32)
    s = len(ends)
    cam = CameraConfig(self_padding=0.005, depth_noise=0.0)
    b = np.broadcast_to
    with SceneRunner(world_cfg, [(get_object("box5"),)], cam, backend="cpu", nthread=2,
                     withdraw_hand=withdraw) as run:  # fmt: skip
        start = run.reset(np.zeros(s, int), np.array([[[0.0, -0.05, np.nan]]] * s))
        p = as_swipe_params(b(RELEASE["init"], (s, 3)), b(RELEASE["target"], (s, 3)), ends,
                            [RELEASE["close"]] * s, [RELEASE["open"]] * s)  # fmt: skip
        after, _ = run.step(start, np.zeros(s, int), ["release"] * s, p)
        q0, mount, away = run.index.objects_qpos[0], run.index.mount_qpos, run.hand_away
    truth = after.qpos[:, q0 : q0 + 3]
    assert (after.held == -1).all()
    assert (np.linalg.norm(truth[:, :2] - (0.0, -0.05), axis=1) > 0.05).all()  # pushed
    seen = after.perceived()[:, 0]
    if withdraw:
        np.testing.assert_allclose(after.qpos[:, mount], np.tile(away, (s, 1)))
        assert (seen[:, 0] > 0).all()
        assert (np.linalg.norm(seen[:, POSITION][:, :2] - truth[:, :2], axis=1) < 0.01).all()
    else:
        assert (seen[:, 0] == 0).all()  # hidden by the hand
        assert (np.linalg.norm(after.qpos[:, mount] - away, axis=1) > 0.3).all()


def test_the_second_object_stays_put(carried):
    index, steps = carried
    q1 = index.objects_qpos[1]
    first, last = steps[0][0].qpos, steps[-1][3].qpos
    moved = np.linalg.norm(last[:, q1 : q1 + 2] - first[:, q1 : q1 + 2], axis=1)
    assert (moved < 0.01).mean() > 0.8, moved


def test_features_before_and_after_every_step_follow_identity(carried):
    _, steps = carried
    for before, _, res, after in steps:
        np.testing.assert_array_equal(res.feat_before, before.perceived())
        np.testing.assert_array_equal(res.feat_after, after.perceived())
    # box8 (object 1) never moves: its slot's perceived centre stays within a centimetre.
    first = steps[0][2].feat_before[:, 1, POSITION]
    for _, _, res, _ in steps:
        assert (np.linalg.norm(res.feat_after[:, 1, POSITION] - first, axis=1) < 0.01).all()


def test_a_batch_of_sequences_equals_its_sequences_one_by_one(world_cfg):
    scenes = [(get_object("box5"), get_object("box8")), (get_object("box6"), get_object("box8"))]
    centres = np.array(
        [[[0.0, -0.05, np.nan], [0.0, 0.15, np.nan]], [[0.02, 0.0, np.nan], [-0.05, 0.17, np.nan]]]
    )
    plan = [("grasp", (GRASP_TARGET, np.add(GRASP_TARGET, (0, 0, 0.06)), 0.28, -1), [0, 0]),
            ("push", ((0.0, -0.02, 0.0), (0.0, 0.06, 0.0), -1, -1), [0, 1])]  # fmt: skip

    def run_rows(rows):
        with SceneRunner(world_cfg, scenes, CAMERA, backend="cpu", nthread=1) as run:
            state = run.reset(np.asarray(rows), centres[rows])
            out = []
            for kind, args, actor in plan:
                state, res = run.step(state, np.asarray(actor)[rows], [kind] * len(rows),
                                      _params(len(rows), *args))  # fmt: skip
                out.append((state.qpos, res.feat_after, res.held_after))
            return out

    together = run_rows([0, 1])
    alone = [run_rows([0]), run_rows([1])]
    for j in range(len(plan)):
        for i in range(2):
            np.testing.assert_array_equal(together[j][0][i], alone[i][j][0][0])
            np.testing.assert_array_equal(together[j][1][i], alone[i][j][1][0])
            assert together[j][2][i] == alone[i][j][2][0]


def test_a_step_on_an_object_off_the_table_is_skipped(world_cfg):
    """Push box4 off the table's left edge, then try to grasp it: the step is skipped, the
    world left as it was; and a step on an object the scene does not hold is an error."""
    scenes = [(get_object("box4"), get_object("box8"))]
    y_edge = world_cfg.table_half[1] - 0.04
    with SceneRunner(world_cfg, scenes, CAMERA, backend="cpu", nthread=1) as run:
        state = run.reset(
            np.zeros(1, int), np.array([[[0.0, y_edge, np.nan], [0.0, -0.1, np.nan]]])
        )
        # The palm leads a push to the left; opening at 0 keeps the reflex from grasping.
        shove = _params(1, (0.0, -0.02, 0.0), (0.0, 0.15, 0.0), -1, 0)
        state, res = run.step(state, np.zeros(1, int), ["push"], shove)
        q0 = run.index.objects_qpos[0]
        assert state.qpos[0, q0 + 2] < world_cfg.table_top - 0.1  # on the floor
        before = state.qpos.copy()
        grasp = _params(1, GRASP_TARGET, GRASP_TARGET, 0.28, -1)
        state, res = run.step(state, np.zeros(1, int), ["grasp"], grasp)
        assert not res.ran[0] and "not in view" in res.skipped[0]
        np.testing.assert_array_equal(state.qpos, before)
        with pytest.raises(ValueError, match=r"actor\[0\] = 2 is out of range"):
            run.step(state, np.array([2]), ["grasp"], grasp)
        with pytest.raises(ValueError, match="kind must be"):
            run.step(state, np.zeros(1, int), ["lift"], grasp)
        with pytest.raises(ValueError, match="overlap"):
            run.reset(np.zeros(1, int), np.array([[[0.0, 0.0, np.nan], [0.0, 0.02, np.nan]]]))


# ---- the MJX engine (slow on JAX's CPU: one compile per scene structure) --------------------


@pytest.mark.slow
def test_mjx_push_drives_one_object_into_a_second(world_cfg):
    from devjax.engine import MjxEngine

    engine = MjxEngine(world_cfg, [(get_object("box6"), get_object("box4"))])
    out, (moved_a, moved_b) = _push_into_second(engine)
    assert not out.rollouts.diverged.any()
    assert moved_a[1] > 0.03 and moved_b[1] > 0.02
    assert out.rollouts.tactile[0, :, 1].any()


@pytest.mark.slow
def test_mjx_carries_like_the_cpu_engine(world_cfg):
    """The carry on the boxes (one MJX structure) on MJX: held, carried within the bound."""
    names = ["box4", "box5", "box6", "heavybox6", "tallbox", "longbox"]
    index, steps = _carry_sequence(world_cfg, names, "mjx")
    q0 = index.objects_qpos[0]
    (_, _, lift, _), (before, p, carry, after), _ = steps
    held = (lift.held_after == 0) & (carry.held_after == 0)
    assert held.mean() > 0.8, dict(zip(names, carry.held_after, strict=True))
    put = _hand_put(index, before, p, carry)
    err = np.linalg.norm(after.qpos[:, q0 : q0 + 2] - put[:, :2], axis=1)
    print("mjx carry error (cm):", dict(zip(names, (100 * err).round(2), strict=True)))
    assert (err[held] < CARRY_TOL).mean() >= 0.8


def test_an_object_hidden_by_the_hand_keeps_its_identity(world_cfg):
    """Three images of box4 and box8 through the range camera: the hand away, the hand (and
    forearm) between the camera and box8, the hand away again with box8 moved 2 cm. Tracked,
    box8 keeps its slot: empty while hidden, its own again when it reappears."""
    import jax

    from devjax.perception.observe_cpu import CpuObserver
    from devjax.perception.tracking import track_frames

    scene = (get_object("box4"), get_object("box8"))
    m = build_model(world_cfg, scene)
    idx = WorldIndex.of(m, world_cfg)
    obs = CpuObserver(world_cfg, [scene], CAMERA, workers=1, visibility=False)
    away, hiding = [0.0, -0.45, 0.30], [-0.385, 0.03, 0.356]
    centres = np.array([[[0.0, 0.10, np.nan], [0.0, -0.12, np.nan]]] * 3)
    centres[2, 1, :2] += (0.02, 0.0)
    q = scene_qpos(world_cfg, m.qpos0, idx, scene, centres, np.array([away, hiding, away]))
    images = obs.perceive_poses(np.zeros(3, int), q, jax.random.key(0))
    assert (images[:, :, 0] > 0).sum(1).tolist() == [2, 1, 2]  # box8 hidden in the second
    tracked = np.asarray(track_frames(images))
    # The first image orders by y: box8 (y = -0.12) takes slot 0, box4 slot 1.
    np.testing.assert_allclose(tracked[0, 0, POSITION][:2], (0.0, -0.12), atol=0.01)
    np.testing.assert_allclose(tracked[:, 1, POSITION][:, 1], 0.10, atol=0.01)  # box4 stays
    assert tracked[1, 0, 0] == 0  # box8's slot empty while hidden
    np.testing.assert_allclose(tracked[2, 0, POSITION][:2], (0.02, -0.12), atol=0.01)
