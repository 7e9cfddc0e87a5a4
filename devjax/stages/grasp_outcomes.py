"""What became of every grasp: a per-execution diagnosis from the recorded trajectories.

The touch bits say what the hand felt; this says what the object did, from its motion
relative to the hand (``obj_traj`` against ``hand_traj``: the hand does not turn, so the
object's offset from the hand's reference point in world axes is its offset in the hand
frame). At a control step the object is *in the hand* when its centre is within
``HOLD_RADIUS`` of the hand's reference point (where a held object sits: the palm's
centre plus 3 cm along its normal). It is *enclosed* when it comes into the hand after
the reflex closed it and before any commanded opening (a grasped object may take a
while to settle into the fingers), and it is *held* from then on for as long as it stays
in the hand without a break. Outcomes:

- ``NO_CLOSURE``: the hand never closed;
- ``NEVER_ENCLOSED``: it closed, but the object was not in it once the fingers had closed
  (pushed away, or slipped out while closing);
- ``DROPPED``: in the hand after closing, out of it before the end, with no opening
  commanded before it left (a drop in transport);
- ``HELD_AWAY_FROM_PALM``: in the hand to the end, the palm's touch bit off over the last
  ``TAIL`` steps (a pinch of fingers and thumb that the palm does not feel);
- ``HELD_AGAINST_PALM``: in the hand to the end, the palm's bit on in the last steps;
- ``RELEASED_ON_COMMAND``: in the hand until the commanded opening, out of it at the end;
- ``KEPT_AFTER_OPENING``: the opening was commanded, the object still in the hand at the
  end.

All from the Stage I dataset's arrays (stages/dataset.py); diverged executions are
``DIVERGED``. This is a diagnosis of the physics, for the reports and the tests: Stage I's
clustering never sees it.
"""

from __future__ import annotations

import enum

import numpy as np

from devjax.perception.tactile import Pattern

HOLD_RADIUS = 0.05  # m from the reference point: a held 4-6 cm object's centre is within it
TAIL = 5  # control steps at the end that say whether the palm still feels the object


class Outcome(enum.IntEnum):
    NO_CLOSURE = 0
    NEVER_ENCLOSED = 1
    DROPPED = 2
    HELD_AWAY_FROM_PALM = 3
    HELD_AGAINST_PALM = 4
    RELEASED_ON_COMMAND = 5
    KEPT_AFTER_OPENING = 6
    DIVERGED = 7


HELD = (Outcome.HELD_AWAY_FROM_PALM, Outcome.HELD_AGAINST_PALM)


def grasp_outcomes(arrays: dict[str, np.ndarray]) -> np.ndarray:
    """(N,) int32 ``Outcome`` of every execution of an exploration dataset.

    Reads ``obj_traj`` (N, T, 7), ``hand_traj`` (N, T, 3), ``tactile`` (N, T, 2), ``close``
    and ``open`` (N,) (trajectory fractions, -1 never) and ``diverged`` (N,)."""
    obj = np.asarray(arrays["obj_traj"], np.float64)[..., :3]
    hand = np.asarray(arrays["hand_traj"], np.float64)
    n, T = hand.shape[:2]
    close, opening = np.asarray(arrays["close"]), np.asarray(arrays["open"])
    offset = obj - hand  # (N, T, 3)
    t_close = np.where(close >= 0, np.round(close * T).astype(int), T)
    t_open = np.where(opening >= 0, np.round(opening * T).astype(int), T)
    in_hand = np.linalg.norm(offset, axis=-1) < HOLD_RADIUS  # (N, T)
    steps = np.arange(T)[None, :]
    # The first step after the closure with the object in the hand, and the first after
    # that without it (T: never).
    t_in = np.where((steps >= t_close[:, None]) & in_hand, steps, T).min(axis=1)
    out = np.where((steps >= t_in[:, None]) & ~in_hand, steps, T).min(axis=1)
    held_to_end = out >= T
    palm_at_end = np.asarray(arrays["tactile"], bool)[:, -TAIL:, 0].any(axis=1)

    result = np.full(n, Outcome.NEVER_ENCLOSED, np.int32)
    closed = close >= 0
    enclosed = closed & (t_in < np.minimum(t_open, T))
    held = enclosed & held_to_end
    commanded = opening >= 0
    result[held & palm_at_end] = Outcome.HELD_AGAINST_PALM
    result[held & ~palm_at_end] = Outcome.HELD_AWAY_FROM_PALM
    result[held & commanded] = Outcome.KEPT_AFTER_OPENING
    lost = enclosed & ~held_to_end
    result[lost & (out < t_open)] = Outcome.DROPPED
    result[lost & (out >= t_open)] = Outcome.RELEASED_ON_COMMAND
    result[~closed] = Outcome.NO_CLOSURE
    result[np.asarray(arrays["diverged"], bool)] = Outcome.DIVERGED
    return result


def outcome_counts(outcomes: np.ndarray) -> dict[str, int]:
    """The number of executions of each outcome, by name (lower case)."""
    return {o.name.lower(): int((outcomes == o).sum()) for o in Outcome}


def held_rate(arrays: dict[str, np.ndarray], outcomes: np.ndarray | None = None) -> float | None:
    """Of the closures with no commanded opening (the grasp reflex's own grasps), the share
    whose object stays in the hand to the end; None when there is none."""
    outcomes = grasp_outcomes(arrays) if outcomes is None else outcomes
    reflex = (np.asarray(arrays["close"]) >= 0) & (np.asarray(arrays["open"]) < 0)
    reflex &= outcomes != Outcome.DIVERGED
    if not reflex.any():
        return None
    return float(np.isin(outcomes[reflex], HELD).mean())


# An object whose centre moved less than this (m) over a swipe without closure was not
# pushed: the touch-free reading of "no touch". The table's contact settles a resting
# object by well under a millimetre.
MOVED = 0.005


def motion_pattern(arrays: dict[str, np.ndarray], outcomes: np.ndarray | None = None) -> np.ndarray:
    """(N,) int32 ``Pattern`` of every execution by the object's motion, not by the touch
    bits: the ground truth of the touch patterns (perception/tactile.contact_pattern),
    computed the other way so that the two can be compared.

    GRASP: in the hand to the end (held, or kept after a commanded opening); RELEASE: the
    hand closed (its palm sensed the object) and the object is not in it at the end;
    PUSH: no closure, and the object's centre moved ``MOVED`` or more from where it stood;
    NO_TOUCH: no closure and no such motion. Diverged executions come out NO_TOUCH (leave
    them out, as the summaries do)."""
    outcomes = grasp_outcomes(arrays) if outcomes is None else outcomes
    obj = np.asarray(arrays["obj_traj"], np.float64)[..., :3]
    start = (
        np.asarray(arrays["origin"], np.float64)[:, None, :] if "origin" in arrays else obj[:, :1]
    )
    moved = np.nan_to_num(np.linalg.norm(obj - start, axis=-1), nan=0.0).max(axis=1) >= MOVED
    out = np.where(moved, Pattern.PUSH, Pattern.NO_TOUCH)
    out = np.where(outcomes != Outcome.NO_CLOSURE, Pattern.RELEASE, out)
    out = np.where(np.isin(outcomes, (*HELD, Outcome.KEPT_AFTER_OPENING)), Pattern.GRASP, out)
    out = np.where(outcomes == Outcome.DIVERGED, Pattern.NO_TOUCH, out)
    return out.astype(np.int32)


def pattern_agreement(touch: np.ndarray, motion: np.ndarray) -> dict:
    """How the touch patterns and the motion patterns (both (N,) ``Pattern``) agree: the
    share of executions where they are equal, and the count of every (touch, motion)
    pair that occurs, keyed ``"touch->motion"``."""
    touch, motion = np.asarray(touch), np.asarray(motion)
    pairs = {}
    for t in Pattern:
        for m in Pattern:
            c = int(((touch == t) & (motion == m)).sum())
            if c:
                pairs[f"{t.name.lower()}->{m.name.lower()}"] = c
    share = float((touch == motion).mean()) if len(touch) else None
    return {"share": share, "pairs": pairs}
