"""Stage III's error budget (stages/stage3/budget.py) on hand-made steps: the step types
by the hand before and after, and each error against its definition."""

import numpy as np
import pytest

from devjax.stages.stage3.budget import error_budget, step_type


def test_step_types_follow_the_hand():
    assert step_type("grasp", -1, 0, 0) == "lift"
    assert step_type("grasp", -1, 0, -1) == "grasp on the table"
    assert step_type("push", -1, 1, -1) == "push"
    assert step_type("release", -1, 0, -1) == "release on the table"
    assert step_type("grasp", 0, 0, 0) == "carry"
    assert step_type("release", 0, 0, -1) == "put-down"
    assert step_type("push", 0, 0, -1) == "put-down"
    assert step_type("grasp", 0, 0, -1) == "put-down"  # a carry that dropped it


def _step(prim, obj, held_after, seen_before, effect, seen_after, truth_after):
    return {"primitive": prim, "object": obj, "held_after": held_after, "ran": True,
            "seen_before": seen_before, "predicted_effect": [0.0, *effect],
            "seen_after": seen_after, "truth_after": truth_after}  # fmt: skip


def test_the_budget_of_known_steps():
    """Two lifts (one in a scene of one object: the tasks' K differ) and a carry of object
    0: the lifts seen 3 cm off and predicted 2 cm off what was seen, their outcomes missed
    by (+-3, +-2, 0) cm (bias 0, spread 3.6 cm); the carry seen 4 cm off, predicted 2 cm
    off, missed by (0, 4, 2) cm (bias 4.5 cm, spread 0)."""
    o = [0.0, 0.0, 0.0]
    lift_a = _step("grasp", 0, 0, o, [0.0, 0.0, 0.1], [[0.0, 0.02, 0.1], o],
                   [[0.03, 0.02, 0.1], o])  # fmt: skip
    lift_b = _step("grasp-2", 0, 0, o, [0.0, 0.0, 0.1], [[0.0, -0.02, 0.1], o],
                   [[-0.03, -0.02, 0.1], o])  # fmt: skip
    carry = _step("grasp", 0, 0, [0.0, 0.0, 0.1], [0.1, 0.0, 0.0],
                  [[0.1, 0.0, 0.12], o], [[0.1, 0.04, 0.12], o])  # fmt: skip
    lift_b["seen_after"] = lift_b["seen_after"][:1]  # a scene of one object: K differs
    lift_b["truth_after"] = lift_b["truth_after"][:1]
    records = [{"steps": [lift_a, carry]}, {"steps": [lift_b]}]
    b = error_budget(records)
    assert set(b) == {"lift", "carry"}
    assert b["lift"]["n"] == 2 and b["carry"]["n"] == 1
    lift = b["lift"]
    assert lift["perception_cm"] == pytest.approx(3.0, abs=1e-6)
    assert lift["prediction_cm"] == pytest.approx(2.0, abs=1e-6)
    assert lift["outcome_cm"] == pytest.approx(np.hypot(3, 2), abs=1e-6)
    assert lift["bias_cm"] == pytest.approx(0.0, abs=1e-6)
    assert lift["spread_cm"] == pytest.approx(np.hypot(3, 2), abs=1e-6)
    c = b["carry"]
    assert c["perception_cm"] == pytest.approx(4.0, abs=1e-6)
    assert c["prediction_cm"] == pytest.approx(2.0, abs=1e-6)
    assert c["bias_cm"] == pytest.approx(np.hypot(4, 2), abs=1e-6)
    assert c["spread_cm"] == pytest.approx(0.0, abs=1e-6)


def test_steps_not_run_or_without_a_prediction_are_left_out():
    o = [0.0, 0.0, 0.0]
    st = _step("push", 0, -1, o, [0.01, 0, 0], [o], [o])
    oracle = {k: v for k, v in st.items() if k != "predicted_effect"}
    assert error_budget([{"steps": [{**st, "ran": False}, oracle]}]) == {}
