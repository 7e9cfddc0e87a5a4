"""The error budget of Stage III's steps (issue 49): where an imitation's error comes from,
per type of step.

Every executed step of ``imitate`` logs where the robot saw the acted-on object before it,
the effect it predicted, where it saw every object after it, and the simulation's truth
(imitate.py). From those, per step type:

- **perception**: the perceived position of the acted-on object after the step against
  its true one (what the camera costs: a held object is seen a few cm off, docs/stage3.md);
- **prediction**: the predicted outcome (perceived start + predicted effect) against the
  perceived outcome: the effect predictor's error as Stage II measures it;
- **outcome**: the predicted outcome against the true one, split into its **bias** (the
  length of the mean difference: what a constant correction would remove) and its
  **spread** (the root-mean-square distance about that mean: the scatter no predictor of
  these inputs removes). The spread is across the steps of a type, whose commanded ends
  differ, not of one command repeated: in simulation one command from one state gives one
  outcome.

Step types, by the hand before and after (``held_after`` of the step before; -1 at the
start) and the primitive's kind (stage1.kind_of):

- ``lift``: a grasp of an object on the table that holds it after;
- ``grasp on the table``: a grasp of an object on the table that does not hold it;
- ``push`` (``release on the table``): a push (release) of an object on the table;
- ``carry``: a grasp of the object in the hand that still holds it;
- ``put-down``: any step on the object in the hand that leaves it out of the hand.
"""

from __future__ import annotations

import numpy as np

from devjax.stages.stage1 import kind_of

STEP_TYPES = ("lift", "grasp on the table", "push", "release on the table", "carry", "put-down")


def step_type(kind: str, held_before: int, obj: int, held_after: int) -> str:
    """The type of a step of primitive ``kind`` on object ``obj`` (module docstring)."""
    if held_before == obj:
        return "carry" if kind == "grasp" and held_after == obj else "put-down"
    if kind == "grasp":
        return "lift" if held_after == obj else "grasp on the table"
    return "push" if kind == "push" else "release on the table"


def typed_steps(records: list[dict]):
    """Every executed step of ``records`` (imitations.json's) that logged what the budget
    needs, with its type: (type, step) pairs."""
    out = []
    for r in records:
        held = -1
        for st in r["steps"]:
            if st.get("ran") and "seen_after" in st and "predicted_effect" in st:
                t = step_type(kind_of(st["primitive"]), held, st["object"], st["held_after"])
                out.append((t, st))
            held = st["held_after"]
    return out


def error_budget(records: list[dict]) -> dict[str, dict]:
    """Per step type present: ``n`` and the medians (cm) of the perception, prediction and
    outcome errors, the outcome's bias and spread (cm) (module docstring)."""
    by: dict[str, list[dict]] = {}
    for t, st in typed_steps(records):
        by.setdefault(t, []).append(st)
    table = {}
    for t in STEP_TYPES:
        steps = by.get(t)
        if not steps:
            continue
        # The acted-on object's row of each step (the tasks' scenes differ in K).
        seen_after = np.array([st["seen_after"][st["object"]] for st in steps])  # (n, 3)
        truth_after = np.array([st["truth_after"][st["object"]] for st in steps])
        predicted = np.array([st["seen_before"] for st in steps]) + np.array(
            [st["predicted_effect"][1:4] for st in steps]
        )
        miss = truth_after - predicted
        bias = miss.mean(axis=0)
        table[t] = {
            "n": len(steps),
            "perception_cm": _median_cm(seen_after - truth_after),
            "prediction_cm": _median_cm(predicted - seen_after),
            "outcome_cm": _median_cm(miss),
            "bias_cm": float(100 * np.linalg.norm(bias)),
            "spread_cm": float(100 * np.sqrt((np.linalg.norm(miss - bias, axis=1) ** 2).mean())),
        }
    return table


def _median_cm(d: np.ndarray) -> float:
    return float(100 * np.median(np.linalg.norm(d, axis=1)))
