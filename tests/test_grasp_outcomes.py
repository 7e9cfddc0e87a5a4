"""The grasp diagnosis: what became of each grasp, from the object's motion relative to the
hand, on hand-made trajectories (one per outcome) and on the four canonical swipes."""

import numpy as np
import pytest

from canonical import ORIGIN, canonical_params
from devjax.engine import Swipes
from devjax.perception import Pattern
from devjax.stages.grasp_outcomes import (
    HOLD_RADIUS,
    MOVED,
    Outcome,
    grasp_outcomes,
    held_rate,
    motion_pattern,
    pattern_agreement,
)

T = 40


def _one(close=-1.0, opening=-1.0, near=None, palm_end=False):
    """One execution: the hand at rest at the origin, the object at 1 cm from the reference
    point during the steps in ``near`` (a slice or indices; None: never) and 20 cm away
    otherwise."""
    hand = np.zeros((T, 3))
    obj = np.tile([0.2, 0.0, 0.0], (T, 1))
    if near is not None:
        obj[near] = (0.01, 0.0, 0.0)
    tactile = np.zeros((T, 2), bool)
    tactile[-1, 0] = palm_end
    return {"obj_traj": np.c_[obj, np.ones((T, 1)), np.zeros((T, 3))], "hand_traj": hand,
            "tactile": tactile, "close": close, "open": opening}  # fmt: skip


def _dataset(*executions):
    keys = executions[0]
    out = {k: np.stack([np.asarray(e[k]) for e in executions]) for k in keys}
    out["diverged"] = np.zeros(len(executions), bool)
    return out


def test_every_outcome_from_hand_made_trajectories():
    cases = {
        Outcome.NO_CLOSURE: _one(),
        Outcome.NEVER_ENCLOSED: _one(close=0.25),
        Outcome.DROPPED: _one(close=0.25, near=slice(12, 30)),
        Outcome.HELD_AWAY_FROM_PALM: _one(close=0.25, near=slice(15, T)),
        Outcome.HELD_AGAINST_PALM: _one(close=0.25, near=slice(10, T), palm_end=True),
        Outcome.RELEASED_ON_COMMAND: _one(close=0.25, opening=0.75, near=slice(12, 31)),
        Outcome.KEPT_AFTER_OPENING: _one(close=0.25, opening=0.75, near=slice(12, T)),
    }
    data = _dataset(*cases.values())
    got = grasp_outcomes(data)
    assert [Outcome(g) for g in got] == list(cases)
    # Of the reflex's own closures (no opening): held, held, dropped, never enclosed.
    assert held_rate(data) == pytest.approx(2 / 4)


def test_a_break_in_the_hold_is_a_drop_and_divergence_wins():
    data = _dataset(
        _one(close=0.25, near=np.r_[12:20, 22:T]),  # out for two steps: dropped, caught
        _one(close=0.25, near=slice(12, T)),
    )
    data["diverged"][1] = True
    assert [Outcome(g) for g in grasp_outcomes(data)] == [Outcome.DROPPED, Outcome.DIVERGED]
    assert held_rate(data) == 0.0
    assert held_rate(_dataset(_one())) is None  # no closure: no rate


def test_motion_patterns_from_hand_made_trajectories():
    """Grasp: in the hand to the end (kept after an opening too); release: closed, not in
    it at the end; push: no closure and the object moved; no touch: neither."""
    pushed = _one()
    pushed["obj_traj"][20:, 1] += MOVED + 0.001
    nudged = _one()
    nudged["obj_traj"][20:, 1] += MOVED - 0.001
    cases = [
        (_one(), Pattern.NO_TOUCH),
        (nudged, Pattern.NO_TOUCH),
        (pushed, Pattern.PUSH),
        (_one(close=0.25), Pattern.RELEASE),  # never enclosed
        (_one(close=0.25, near=slice(12, 30)), Pattern.RELEASE),  # dropped
        (_one(close=0.25, opening=0.75, near=slice(12, 31)), Pattern.RELEASE),
        (_one(close=0.25, near=slice(15, T)), Pattern.GRASP),  # held away from the palm
        (_one(close=0.25, near=slice(10, T), palm_end=True), Pattern.GRASP),
        (_one(close=0.25, opening=0.75, near=slice(12, T)), Pattern.GRASP),  # kept
    ]
    data = _dataset(*(c for c, _ in cases))
    assert [Pattern(p) for p in motion_pattern(data)] == [p for _, p in cases]
    agree = pattern_agreement(np.array([0, 1, 2, 3]), np.array([0, 1, 3, 3]))
    pairs = {"no_touch->no_touch": 1, "push->push": 1, "grasp->release": 1, "release->release": 1}
    assert agree == {"share": 0.75, "pairs": pairs}


def test_the_radius_is_from_the_reference_point():
    data = _dataset(_one(close=0.25, near=slice(10, T)))
    data["obj_traj"][0, 10:, 0] = HOLD_RADIUS + 0.001  # just outside
    assert grasp_outcomes(data)[0] == Outcome.NEVER_ENCLOSED


def test_the_canonical_swipes(box_engine):
    pats, params = canonical_params()
    n = len(pats)
    rolls = box_engine.run(Swipes(np.zeros(n, int), params, np.tile(ORIGIN, (n, 1)))).rollouts
    data = {"obj_traj": rolls.obj_traj, "hand_traj": rolls.hand_traj, "tactile": rolls.tactile,
            "close": rolls.close, "open": params.open, "diverged": rolls.diverged}  # fmt: skip
    data["origin"] = np.tile(ORIGIN, (n, 1))
    got = dict(zip(pats, (Outcome(g) for g in grasp_outcomes(data)), strict=True))
    # On the canonical swipes the object's motion gives the touch bits' pattern.
    assert [Pattern(p) for p in motion_pattern(data)] == list(pats)
    assert got == {
        Pattern.NO_TOUCH: Outcome.NO_CLOSURE,
        Pattern.PUSH: Outcome.NO_CLOSURE,
        Pattern.GRASP: Outcome.HELD_AGAINST_PALM,
        Pattern.RELEASE: Outcome.RELEASED_ON_COMMAND,
    }
