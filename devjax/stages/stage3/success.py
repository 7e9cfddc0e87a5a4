"""When an imitation has done the task: the task's outcome, as the paper judges it, and the
precise view beside it (issue 49).

The paper calls an imitation successful when the robot brought about what the tutor did:
the object moved left, set down next to the big one, carried over the small one that
stays where it was (Section IV-C, Fig. 14). Its effect predictors were no more precise
than ours (under 5 cm, Fig. 12), so its judgement was of the outcome, not of a tolerance
of a few centimetres. ``TaskSuccess`` writes a task's outcome as conditions on the true
final positions; ``judge`` checks them. ``tolerance_curve`` gives the precise view: the
rate at which the moved object ends within each tolerance of the demonstrated goal, the
other objects kept.

Every position here is the simulation's truth (the robot never reads it); object 0 is the
one the tutor moved.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.stats import binomtest

from devjax.world.objects import ObjectSpec

# The tolerances (m) of the precise view: 1 to 10 cm.
TOLERANCES = tuple(round(0.01 * i, 2) for i in range(1, 11))


@dataclasses.dataclass(frozen=True)
class TaskSuccess:
    """A task's outcome: every condition set here must hold of the final scene.

    Attributes:
      goal_within: object 0 within this (m, horizontal) of the demonstrated goal; None:
        one object width (the larger of its footprint's sides).
      min_progress: object 0 moved along the demonstrated displacement by at least this
        fraction of it (0: no condition).
      next_to: object 0 ends next to this object (its index in the scene): their
        footprints at most ``next_gap`` apart. None: no condition.
      next_gap: see ``next_to`` (m).
      far_side_of: object 0 ends on the far side of this object, along the demonstrated
        displacement (past its centre). None: no condition.
      keep: the objects that must stay within ``stage3.keep_tolerance`` of their starts
        (indices in the scene); None: every object but 0.
    """

    goal_within: float | None = None
    min_progress: float = 0.0
    next_to: int | None = None
    next_gap: float = 0.05
    far_side_of: int | None = None
    keep: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if self.goal_within is not None and not self.goal_within > 0:
            raise ValueError(f"success.goal_within must be null or > 0, got {self.goal_within}")
        if not 0 <= self.min_progress <= 1:
            raise ValueError(f"success.min_progress must be in [0, 1], got {self.min_progress}")
        if not self.next_gap >= 0:
            raise ValueError(f"success.next_gap must be >= 0, got {self.next_gap}")

    def check_scene(self, n_objects: int, task: str) -> None:
        """ValueError if a condition names an object the task's scene does not hold (or
        object 0 itself)."""
        named = [("next_to", self.next_to), ("far_side_of", self.far_side_of)]
        named += [("keep", i) for i in self.keep or ()]
        for field, i in named:
            if i is not None and not 1 <= i < n_objects:
                raise ValueError(
                    f"task {task}: success.{field} = {i} must name another object of the "
                    f"scene, 1 to {n_objects - 1}"
                )


def footprint(spec: ObjectSpec) -> np.ndarray:
    """(2,) half extents (x, y) of an object's footprint, m."""
    return 0.5 * np.asarray(spec.extents[:2])


def judge(
    rule: TaskSuccess, objects: tuple[ObjectSpec, ...], start: np.ndarray, goal: np.ndarray,
    final: np.ndarray, keep_tolerance: float,
) -> dict[str, bool]:  # fmt: skip
    """Each condition of ``rule`` on one imitation: start, final (K, 3) the objects' true
    centres, goal (3,) the demonstrated goal of object 0. Returns condition -> held (only
    the conditions the rule sets, ``goal`` and ``kept`` always); the task succeeded when
    all hold."""
    start, final, goal = (np.asarray(a, np.float64) for a in (start, final, goal))
    width = 2 * footprint(objects[0]).max()
    within = width if rule.goal_within is None else rule.goal_within
    out = {"goal": bool(np.linalg.norm(final[0, :2] - goal[:2]) <= within)}
    shown = goal[:2] - start[0, :2]
    along = shown / max(np.linalg.norm(shown), 1e-9)
    if rule.min_progress > 0:
        moved = float((final[0, :2] - start[0, :2]) @ along)
        out["progress"] = moved >= rule.min_progress * float(np.linalg.norm(shown))
    if rule.next_to is not None:
        j = rule.next_to
        gap = np.abs(final[0, :2] - final[j, :2]) - footprint(objects[0]) - footprint(objects[j])
        out["next_to"] = bool(gap.max() <= rule.next_gap)
    if rule.far_side_of is not None:
        j = rule.far_side_of
        out["far_side"] = bool((final[0, :2] - final[j, :2]) @ along > 0)
    keep = range(1, len(objects)) if rule.keep is None else rule.keep
    drift = np.linalg.norm(final[list(keep)] - start[list(keep)], axis=1)
    out["kept"] = bool((drift <= keep_tolerance).all())
    return out


def tolerance_curve(goal_error: np.ndarray, kept: np.ndarray) -> list[float]:
    """The precise view: per tolerance of ``TOLERANCES``, the fraction of imitations whose
    moved object ended within it of the goal (``goal_error`` (N,) m) with the others kept
    (``kept`` (N,) bool)."""
    goal_error, kept = np.asarray(goal_error, np.float64), np.asarray(kept, bool)
    if not len(goal_error):
        return [0.0] * len(TOLERANCES)
    return [float(np.mean((goal_error <= t) & kept)) for t in TOLERANCES]


def wilson(successes: int, n: int) -> tuple[float, float]:
    """The 95 % Wilson score interval of a rate of ``successes`` in ``n`` (scipy's)."""
    if n == 0:
        return (0.0, 1.0)
    ci = binomtest(int(successes), int(n)).proportion_ci(0.95, method="wilson")
    return (float(ci.low), float(ci.high))
