"""Pause detection on demonstrations with known pauses (stages/stage3/segmentation.py):
the paper's threshold-and-duration rule, the Fig. 20 local minima, the boundary F1, and
bad input."""

import numpy as np
import pytest

from devjax.stages.stage3 import boundary_f1, detect_pauses, local_minimum_pauses, object_speed

DT = 1 / 20  # a 20 Hz camera
NOISE = 0.002  # m per frame on the perceived centre (a centroid of many noisy pixels)


def demonstration(segments, rng, noise=NOISE):
    """(T, 3) positions and the true pauses (start, end) s: ``segments`` is a list of
    ("move", dx, dy, dz, seconds) (minimum-jerk along a straight line) and ("pause", s);
    a 1 s rest before and after."""
    pos = [np.zeros(3)]
    truth, t = [], 1.0
    frames = [np.zeros((int(round(1.0 / DT)), 3))]
    for seg in segments:
        if seg[0] == "pause":
            n = int(round(seg[1] / DT))
            frames.append(np.repeat(pos[-1][None], n, axis=0))
            truth.append((t, t + seg[1]))
            t += seg[1]
        else:
            *d, secs = seg[1:]
            n = int(round(secs / DT))
            u = np.arange(1, n + 1) / n
            s = 10 * u**3 - 15 * u**4 + 6 * u**5
            frames.append(pos[-1] + s[:, None] * np.asarray(d))
            pos.append(frames[-1][-1])
            t += secs
    frames.append(np.repeat(pos[-1][None], int(round(1.0 / DT)), axis=0))
    p = np.concatenate(frames)
    return p + rng.normal(0, noise, p.shape), truth


MOTIONESE = [("move", 0, 0, 0.10, 1.5), ("pause", 1.2), ("move", 0, 0.15, 0, 2.0),
             ("pause", 1.5), ("move", 0, 0, -0.10, 1.5)]  # fmt: skip
NAIVE = [("move", 0, 0.15, 0.0, 4.0)]


@pytest.mark.parametrize("seed", range(5))
def test_paused_demonstrations_give_their_pauses(seed):
    pos, truth = demonstration(MOTIONESE, np.random.default_rng(seed))
    speed = object_speed(pos, DT)
    pauses = detect_pauses(speed, DT, returns=False)  # these end at rest, no return
    assert len(pauses) == 2
    assert boundary_f1(pauses, truth, DT) == 1.0
    for p, (a, b) in zip(pauses, truth, strict=True):
        assert abs(p.seconds - (b - a)) < 0.5
    minima = local_minimum_pauses(speed, DT)
    for a, b in truth:  # a local minimum inside each pause
        assert any(a <= i * DT < b for i in minima)


def test_a_fast_unpaused_demonstration_has_no_pause():
    pos, truth = demonstration(NAIVE, np.random.default_rng(0))
    assert truth == []
    pauses = detect_pauses(object_speed(pos, DT), DT, returns=False)
    assert pauses == []
    assert boundary_f1(pauses, truth, DT) == 1.0


def test_a_pause_shorter_than_the_threshold_is_not_one():
    short = [("move", 0, 0.1, 0, 1.5), ("pause", 0.6), ("move", 0, 0.1, 0, 1.5)]
    pos, _ = demonstration(short, np.random.default_rng(1))
    speed = object_speed(pos, DT)
    assert detect_pauses(speed, DT, returns=False) == []
    assert len(detect_pauses(speed, DT, min_pause_s=0.4, returns=False)) == 1


def test_boundary_f1_counts_misses_and_extras():
    from devjax.stages.stage3 import Pause

    truth = [(1.0, 2.0), (4.0, 5.0)]
    one = [Pause(20, 40, 1.0)]  # 1.0-2.0 s at 20 Hz
    assert boundary_f1(one, truth, DT) == pytest.approx(2 * 1.0 * 0.5 / 1.5)
    assert boundary_f1([], truth, DT) == 0.0
    assert boundary_f1(one, [], DT) == 0.0


def test_bad_demonstrations_fail_clearly():
    pos, _ = demonstration(MOTIONESE, np.random.default_rng(0))
    pos[30] = np.nan
    with pytest.raises(ValueError, match="not finite at 1 frame"):
        object_speed(pos, DT)
    with pytest.raises(ValueError, match="at least two frames"):
        object_speed(np.zeros((1, 3)), DT)
    with pytest.raises(ValueError, match=r"\(T, 3\)"):
        object_speed(np.zeros(10), DT)
    with pytest.raises(ValueError, match="dt must be"):
        object_speed(np.zeros((5, 3)), 0.0)
    assert detect_pauses(np.zeros(50), DT) == []  # never moves: no pause, no error


# ---- the tutor's demonstrations (stages/stage3/tutor.py) ------------------------------------

START, GOAL = (0.0, 0.10, 0.03), (0.0, -0.05, 0.03)


@pytest.mark.parametrize(
    "style, f1",
    [
        (dict(path="rectangle", duration=6.0, height=0.10, pauses=2), 1.0),
        (dict(path="triangle", duration=5.0, height=0.06, pauses=1), 1.0),
        # On a straight line each piece starts and stops at rest (minimum jerk) and is
        # short: it leaves a pause slowly, and the detected ends are 0.55 s late.
        (dict(path="straight", duration=5.0, pauses=2), 0.75),
        (
            dict(path="rectangle", duration=6.0, height=0.10, pauses=2, rounding=0.1, tremor=0.002),
            1.0,
        ),  # fmt: skip
    ],
)
def test_the_tutors_pauses_and_goal_display_are_found(style, f1):
    from devjax.stages.stage3 import DemoStyle, demonstrate, goal_display

    demo = demonstrate(DemoStyle(**style), START, GOAL, rng=np.random.default_rng(0))
    speed = object_speed(demo.positions, demo.dt)
    pauses = detect_pauses(speed, demo.dt)
    assert len(pauses) == style["pauses"]
    assert boundary_f1(pauses, demo.pauses, demo.dt) >= f1
    shown = goal_display(speed, demo.dt)
    assert abs(shown.start * demo.dt - demo.goal[0]) < 0.5
    np.testing.assert_allclose(demo.positions[0], START, atol=0.01)
    np.testing.assert_allclose(demo.positions[-1], START, atol=0.01)  # moved back
    at_goal = demo.positions[int(np.mean(demo.goal) / demo.dt)]
    np.testing.assert_allclose(at_goal, GOAL, atol=0.01)
    lift = demo.positions[:, 2].max() - START[2]
    assert lift == pytest.approx(style.get("height", 0.0), abs=0.01)


def test_a_naive_demonstration_has_no_pause():
    from devjax.stages.stage3 import DemoStyle, demonstrate

    demo = demonstrate(DemoStyle(), START, GOAL)  # a 4 s low arc, no pause: the paper's first
    assert demo.pauses == []
    assert detect_pauses(object_speed(demo.positions, demo.dt), demo.dt) == []
    assert demo.motion[1] - demo.motion[0] == pytest.approx(4.0, abs=0.1)


@pytest.mark.parametrize(
    "bad, message",
    [
        (dict(path="spiral"), "path must be one of"),
        (dict(path="triangle", pauses=2), "a triangle takes 0 to 1 pauses"),
        (dict(duration=0.0), "duration must be > 0"),
        (dict(tremor=-0.001), "tremor must be >= 0"),
    ],
)
def test_bad_styles_fail_clearly(bad, message):
    from devjax.stages.stage3 import DemoStyle

    with pytest.raises(ValueError, match=message):
        DemoStyle(**bad)
