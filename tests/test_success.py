"""A task's outcome (stages/stage3/success.py): each condition on hand-made final scenes, the
precise view, the Wilson interval, and the config's errors."""

import numpy as np
import pytest
import yaml

from devjax.run.config import ConfigError, from_dict, read_yaml
from devjax.stages.config import PAPER_TASKS, RunConfig
from devjax.stages.stage3.success import TaskSuccess, judge, tolerance_curve, wilson
from devjax.world.objects import get_object

BOX5, BOX4, BOX8 = (get_object(n) for n in ("box5", "box4", "box8"))
KEEP = 0.02


def scene(*xy):
    return np.array([[x, y, 0.025] for x, y in xy])


def test_task1_moved_left_far_enough_and_near_the_goal():
    rule = TaskSuccess(min_progress=0.5)
    start, goal = scene((0, -0.05)), np.array([0.0, 0.05, 0.025])
    assert all(judge(rule, (BOX5,), start, goal, scene((0.01, 0.02)), KEEP).values())
    # within one width (5 cm) of the goal but short of half the way (5 cm of 10)
    short = judge(rule, (BOX5,), start, goal, scene((0.0, -0.005)), KEEP)
    assert short == {"goal": False, "progress": False, "kept": True}
    # far enough, but 6 cm beside the goal
    assert not judge(rule, (BOX5,), start, goal, scene((0.06, 0.05)), KEEP)["goal"]


def test_task2_next_to_the_big_object_which_stays():
    rule = TaskSuccess(next_to=1)
    start, goal = scene((0, -0.06), (0, 0.15)), np.array([0.0, 0.045, 0.025])
    ok = judge(rule, (BOX5, BOX8), start, goal, scene((0, 0.06), (0, 0.15)), KEEP)
    assert ok == {"goal": True, "next_to": True, "kept": True}
    # 4.5 cm from the goal, but 5.5 cm short of box8's face (gap > next_gap)
    far = judge(rule, (BOX5, BOX8), start, goal, scene((0.0, 0.0), (0, 0.15)), KEEP)
    assert far["goal"] and not far["next_to"]
    pushed = judge(rule, (BOX5, BOX8), start, goal, scene((0, 0.06), (0, 0.18)), KEEP)
    assert not pushed["kept"]


def test_task3_past_the_small_object_which_stays():
    rule = TaskSuccess(far_side_of=1)
    start, goal = scene((0, -0.07), (0, 0.0)), np.array([0.0, 0.07, 0.025])
    assert all(judge(rule, (BOX5, BOX4), start, goal, scene((0, 0.06), (0, 0.01)), KEEP).values())
    # set down short of it: near enough the goal in x-y? no, and not past it
    short = judge(rule, (BOX5, BOX4), start, goal, scene((0.03, -0.005), (0, 0.0)), KEEP)
    assert not short["far_side"]
    shoved = judge(rule, (BOX5, BOX4), start, goal, scene((0, 0.07), (0, 0.05)), KEEP)
    assert shoved["far_side"] and not shoved["kept"]


def test_keep_names_the_objects_that_must_stay():
    start, goal = scene((0, -0.07), (0, 0.0)), np.array([0.0, 0.07, 0.025])
    final = scene((0, 0.07), (0, 0.05))
    assert not judge(TaskSuccess(), (BOX5, BOX4), start, goal, final, KEEP)["kept"]
    assert judge(TaskSuccess(keep=()), (BOX5, BOX4), start, goal, final, KEEP)["kept"]


def test_tolerance_curve_counts_within_each_tolerance_and_kept():
    err = np.array([0.005, 0.025, 0.045, 0.2])
    kept = np.array([True, True, False, True])
    curve = tolerance_curve(err, kept)
    assert len(curve) == 10
    assert curve[0] == 0.25 and curve[2] == 0.5 and curve[4] == 0.5 and curve[9] == 0.5
    assert tolerance_curve(np.zeros(0), np.zeros(0, bool)) == [0.0] * 10


def test_wilson_interval():
    lo, hi = wilson(90, 100)
    assert lo == pytest.approx(0.826, abs=1e-3) and hi == pytest.approx(0.945, abs=1e-3)
    assert wilson(0, 0) == (0.0, 1.0)
    assert wilson(0, 10)[0] == 0.0


def test_paper_tasks_state_their_outcomes():
    rules = {t.name: t.success for t in PAPER_TASKS}
    assert rules["task1"].min_progress == 0.5
    assert rules["task2"].next_to == 1
    assert rules["task3"].far_side_of == 1


def test_stage3_tasks_yaml_states_the_same_outcomes():
    cfg = from_dict(RunConfig, read_yaml("configs/stage3-tasks.yaml"))
    got = {t.name: t.success for t in cfg.stage3.tasks}
    assert got == {t.name: t.success for t in PAPER_TASKS}


@pytest.mark.parametrize(
    ("override", "needle"),
    [
        ("success={far_side_of: 2}", "far_side_of"),
        ("success={next_to: 0}", "next_to"),
        ("success={min_progress: 1.5}", "min_progress"),
        ("success={goal_within: -0.01}", "goal_within"),
    ],
)
def test_bad_success_rules_name_the_field(override, needle):
    data = read_yaml("configs/stage3-tasks.yaml")
    key, value = override.split("=", 1)
    task = dict(data["stage3"]["tasks"][2])
    task[key] = yaml.safe_load(value)
    data["stage3"]["tasks"] = [task]
    with pytest.raises((ConfigError, ValueError), match=needle):
        from_dict(RunConfig, data)
