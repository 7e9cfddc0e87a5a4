"""From what the robot saw to its subgoals (stages/stage3/subgoals.py), on tutor
demonstrations turned into per-frame features by hand (the camera's part is
tests/test_stage3.py): the states of a motionese demonstration, the random subgoal of an
unpaused one, the Fig. 20 detector, and every bad demonstration."""

import numpy as np
import pytest

from devjax.perception.features import N_FEATURES, POSITION, SIZE, VISIBILITY
from devjax.stages.stage3 import DemoStyle, Watched, demonstrate, filled_positions, segment
from devjax.stages.stage3.subgoals import reliable_frames

DT = 0.1  # a 10 Hz camera
START, GOAL = np.array([0.0, -0.08, 0.025]), np.array([0.0, 0.08, 0.025])
OTHER = np.array([0.0, 0.0, 0.02])
MOTIONESE = DemoStyle("rectangle", duration=7.0, height=0.08, pauses=2, tremor=0.002)
NAIVE = DemoStyle("arc", duration=4.0, height=0.02, tremor=0.002)


def seen(paths, rng, noise=0.002):
    """(T, K, 43) features of objects at ``paths`` (K of (T, 3)): visible, 5 cm boxes, the
    centre jittered by ``noise``."""
    t = len(paths[0])
    f = np.zeros((t, len(paths), N_FEATURES), np.float32)
    f[:, :, VISIBILITY] = 1.0
    f[:, :, SIZE] = 0.05
    for k, p in enumerate(paths):
        f[:, k, POSITION] = p + rng.normal(0, noise, p.shape)
    return f


def watched(style, seed=0, other=True):
    rng = np.random.default_rng(seed)
    demo = demonstrate(style, START, GOAL, DT, rng)
    paths = [demo.positions] + ([np.tile(OTHER, (len(demo.positions), 1))] if other else [])
    return Watched(seen(paths, rng), DT, 0), demo


@pytest.mark.parametrize("seed", range(3))
def test_motionese_gives_start_two_pauses_and_the_goal(seed):
    w, demo = watched(MOTIONESE, seed)
    seg = segment(w, rng=np.random.default_rng(0))
    assert seg.kinds == ("start", "pause", "pause", "goal")
    assert seg.movers == (0,)
    pos = seg.states[:, 0, POSITION]
    np.testing.assert_allclose(pos[0], START, atol=0.005)
    np.testing.assert_allclose(pos[1], START + [0, 0, 0.08], atol=0.01)  # lifted
    np.testing.assert_allclose(pos[2], GOAL + [0, 0, 0.08], atol=0.01)  # over the goal
    np.testing.assert_allclose(pos[3], GOAL, atol=0.005)
    for state in seg.states:  # the other object stays where it is in every state
        np.testing.assert_allclose(state[1, POSITION], OTHER, atol=0.003)


def test_no_pause_gives_one_random_subgoal_on_the_path():
    w, demo = watched(NAIVE)
    a = segment(w, rng=np.random.default_rng(7))
    b = segment(w, rng=np.random.default_rng(7))
    assert a.kinds == ("start", "random", "goal")
    np.testing.assert_array_equal(a.states, b.states)  # the same draw for the same seed
    lo, hi = demo.motion
    frame = a.frames[1, 0]
    assert lo - DT <= frame * DT <= hi + 1.0  # a frame of the motion (or its smoothed end)
    draws = {segment(w, rng=np.random.default_rng(s)).frames[1, 0] for s in range(8)}
    assert len(draws) > 1


def test_the_fig20_detector_finds_a_minimum_in_each_pause():
    w, demo = watched(MOTIONESE)
    seg = segment(w, detector="minima")
    inner = [k for k in seg.kinds if k == "pause"]
    assert len(inner) >= 2
    for a, b in demo.pauses:
        assert any(a - 0.5 <= p.start * DT <= b + 0.5 for p in seg.pauses)


def test_hidden_frames_are_filled_between_the_frames_that_saw_the_object():
    w, demo = watched(MOTIONESE)
    f = w.features.copy()
    f[40:60, 1] = 0.0  # the other object hidden for 2 s: it stays where it was
    pos = filled_positions(f)
    np.testing.assert_allclose(pos[40:60, 1], np.tile(OTHER, (20, 1)), atol=0.006)
    seg = segment(Watched(f, DT, 0))
    assert seg.kinds == ("start", "pause", "pause", "goal")
    # The moved object hidden for 1.2 s mid-motion: no pause where it was not seen.
    a, b = demo.pauses[0]
    g = w.features.copy()
    hide = slice(int(b / DT) + 5, int(b / DT) + 17)
    g[hide, 0] = 0.0
    seg = segment(Watched(g, DT, 0))
    assert seg.kinds == ("start", "pause", "pause", "goal")


def test_a_half_hidden_frame_is_not_a_motion():
    """The visible part of an object behind the tutor's shrinks and its centre shifts: such
    frames are left out, so the static object does not 'move' with the tutor's."""
    w, _ = watched(MOTIONESE)
    f = w.features.copy()
    f[40:50, 1, SIZE] = (0.05, 0.02, 0.05)  # a sliver left in view
    f[40:50, 1, 2] += 0.04  # its centre 4 cm off
    assert not reliable_frames(f)[40:50, 1].any()
    assert segment(Watched(f, DT, 0)).movers == (0,)


def test_an_object_that_leaves_the_view_for_good():
    """The tutor takes the object away (out of the camera's view) and brings it back: its
    state while out of view is where it was last seen, visibility 0 (a documented outcome:
    the robot plans on what it saw)."""
    w, _ = watched(MOTIONESE)
    f = w.features.copy()
    f[45:75, 0] = 0.0  # gone from view during the second stretch and the pause after it
    seg = segment(Watched(f, DT, 0))
    assert seg.kinds[0] == "start" and seg.kinds[-1] == "goal"
    assert seg.states[-1, 0, VISIBILITY] > 0


def test_objects_moved_one_after_the_other_are_one_demonstration():
    rng = np.random.default_rng(0)
    d0 = demonstrate(NAIVE, START, GOAL, DT, rng)
    d1 = demonstrate(NAIVE, OTHER, OTHER + [0.1, 0, 0], DT, rng)
    t0, t1 = len(d0.positions), len(d1.positions)
    # object 0's whole demonstration, then object 1's
    p0 = np.r_[d0.positions, np.tile(d0.positions[-1], (t1, 1))]
    p1 = np.r_[np.tile(OTHER, (t0, 1)), d1.positions]
    seg = segment(Watched(seen([p0, p1], rng), DT, 0))
    assert seg.movers == (0, 1)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda f: f[:1], "at least two frames"),
        (lambda f: np.where(np.arange(len(f))[:, None, None] == 5, np.nan, f), "not finite"),
        (lambda f: np.where(np.arange(f.shape[1])[None, :, None] == 1, 0.0, f), "never seen"),
        (lambda f: f[:, :, :10], r"\(T, K, 43\)"),
        (lambda f: np.repeat(f[:1], len(f), 0), "no object moves"),
    ],
)
def test_bad_demonstrations_are_clear_errors(edit, match):
    w, _ = watched(MOTIONESE)
    with pytest.raises(ValueError, match=match):
        segment(Watched(edit(w.features), DT, 0))


def test_two_objects_moving_at_once_is_an_error():
    rng = np.random.default_rng(0)
    d0 = demonstrate(NAIVE, START, GOAL, DT, rng)
    d1 = demonstrate(NAIVE, OTHER, OTHER + [0.1, 0, 0], DT, rng)
    n = min(len(d0.positions), len(d1.positions))
    with pytest.raises(ValueError, match="move at once"):
        segment(Watched(seen([d0.positions[:n], d1.positions[:n]], rng), DT, 0))


def test_a_demonstration_that_never_rests_at_a_goal():
    rng = np.random.default_rng(0)
    demo = demonstrate(NAIVE, START, GOAL, DT, rng)
    # The motion alone, there and back: no display before or after, no rest between.
    moving = demo.positions[int(demo.motion[0] / DT) + 5 : int(demo.motion[1] / DT) - 3]
    f = seen([np.r_[moving, moving[::-1]]], rng)
    with pytest.raises(ValueError, match="no goal"):
        segment(Watched(f, DT, 0))
