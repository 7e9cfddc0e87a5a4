"""Tutors who learn to teach (stages/stage3/tutors.py, teaching.py, run/teaching.py): each
rule's response to what a tutor sees, the curvature of known paths, and the teaching stage
of the tiny run: artifacts, a killed population resuming to the same result, the stage's
own identity, its errors."""

import dataclasses
import json
import shutil

import numpy as np
import pytest

from canonical import tiny_stage3 as tiny
from devjax.run import config, pipeline, sweep, sweep_point
from devjax.run.check import check
from devjax.stages.stage3 import tasks as stage3_tasks
from devjax.stages.stage3 import teaching, tutors
from devjax.stages.stage3.tutor import DemoStyle
from devjax.stages.stage3.tutors import Outcome, TutorRule

SHOVED = Outcome(False, 10.0, 5.0, 0.0, 1.0, False, 1)
SKIPPED = Outcome(False, 8.0, 0.0, 3.0, 0.0, False, 2)
MISSED = Outcome(False, 6.0, 0.0, 6.0, 1.0, False, 2)
WON = Outcome(True, 1.0, 0.0, 6.0, 1.0, False, 3)


def test_the_naive_prior_is_a_short_fast_arc_without_pauses():
    for i in range(20):
        s = tutors.naive_style(np.random.default_rng(i))
        assert s.path == "arc" and s.pauses == 0 and 3.5 <= s.duration <= 4.5
        assert s.height <= (0.05 if s.plane == "vertical" else 0.10)


def test_the_heuristic_goes_over_a_shoved_object_pauses_when_skipped_and_slows_down():
    rule = TutorRule("h")
    arc = DemoStyle("arc", duration=4.0, height=0.03, plane="horizontal")
    over = tutors.heuristic_next(rule, arc, SHOVED)
    assert over.plane == "vertical" and over.path == "triangle" and over.height > 0.03
    rect = tutors.heuristic_next(rule, over, SHOVED)
    assert rect.path == "rectangle" and rect.height > over.height and rect.pauses == 0
    # Over it already, and still shoved: the robot did not follow the path: pauses.
    paused = tutors.heuristic_next(rule, rect, SHOVED)
    assert paused.pauses == 1 and paused.height == rect.height
    more = tutors.heuristic_next(rule, paused, SKIPPED)
    assert more.pauses == 2 and more.pause_s > paused.pause_s
    slower = tutors.heuristic_next(rule, more, MISSED)
    assert slower.duration > more.duration and slower.pauses == 2
    assert tutors.heuristic_next(rule, slower, WON) == slower


def test_cem_moves_towards_its_elite_and_repeats_a_success():
    rule = TutorRule("c", "cem")
    state = tutors.first(rule, np.random.default_rng(0))
    good = np.array([8.0, 0.09, 2.5, 2.5, 1.5, 1.0])
    bad = np.array([3.0, 0.02, 0.5, 0.5, 0.5, 0.0])
    cem = tutors.cem_update(rule, state["cem"], bad, SHOVED)
    cem = tutors.cem_update(rule, cem, good, MISSED)
    cem = tutors.cem_update(rule, cem, bad, SHOVED)
    assert np.linalg.norm(np.asarray(cem["mean"]) - good) < np.linalg.norm(
        np.asarray(state["cem"]["mean"]) - good
    )
    x = tutors.cem_sample(cem, np.random.default_rng(1))
    assert (x >= tutors.CEM_LOW).all() and (x <= tutors.CEM_HIGH).all()
    cem = tutors.cem_update(rule, cem, good, WON)
    assert np.allclose(tutors.cem_sample(cem, np.random.default_rng(2)), good)
    style = tutors.cem_style(good, 0.002)
    assert style.path == "rectangle" and style.pauses == 2 and style.plane == "vertical"


def test_infer_brackets_the_robots_pause_threshold():
    rule = TutorRule("i", "infer")
    state = tutors.infer_init()
    arc = DemoStyle("arc", duration=4.0, height=0.03)
    nxt, state = tutors.infer_next(rule, state, arc, SHOVED)  # no stop yet: it learns none
    assert nxt.pauses >= 1 and nxt.plane == "vertical" and state["long_enough"] is None
    short = dataclasses.replace(nxt, pause_s=0.5)
    nxt, state = tutors.infer_next(rule, state, short, SKIPPED)
    assert state["too_short"] == 0.5 and nxt.pause_s > 0.5
    long = dataclasses.replace(nxt, pause_s=1.6)
    nxt, state = tutors.infer_next(rule, state, long, MISSED)  # its stops were imitated
    assert state["long_enough"] == 1.6 and nxt.pause_s == pytest.approx(1.6)


def test_median_curvature_of_known_paths():
    dt = 0.02
    t = np.linspace(0, 1, 400)
    line = np.stack([t * 0.2, 0 * t, 0 * t], axis=1)
    r = 0.05
    circle = np.stack([r * np.cos(np.pi * t), r * np.sin(np.pi * t), 0 * t], axis=1)
    motion = (0.0, (len(t) - 1) * dt)
    assert teaching.median_curvature(line, motion, dt) < 0.5
    assert teaching.median_curvature(circle, motion, dt) == pytest.approx(1 / r, rel=0.1)


def test_what_a_tutor_sees_of_a_record():
    after = [[[0.0, -0.07, 0.10], [0, 0, 0.02]], [[0.0, 0.03, 0.10], [0, 0, 0.02]]]
    record = {"start": [[0.0, -0.07, 0.02], [0.0, 0.0, 0.02]], "success": False,
              "goal_error_cm": 5.0, "keep_error_cm": [3.5], "failure": "goal missed",
              "steps": [{"ran": True, "truth_after": a} for a in after]}  # fmt: skip
    stops = np.array([[0.0, -0.07, 0.10], [0.0, 0.07, 0.10]])
    seen = tutors.outcome_of(record, stops, 3.0)
    assert seen.moves == 2 and seen.lifted_cm == pytest.approx(8.0)
    assert seen.stops_visited == 0.5 and seen.others_cm == 3.5 and not seen.blocked


TEACH = ["teaching.tutors=1", "teaching.budget=2"]


@pytest.fixture(scope="module")
def taught(run_dir, tmp_path_factory):
    src, _ = run_dir
    out = tmp_path_factory.mktemp("taught")
    shutil.copytree(src, out, dirs_exist_ok=True)
    logs = []
    pipeline.run(tiny(*TEACH), out, stages=[1, 2, 4], resume=True, log=logs.append)
    return out, logs


def test_the_teaching_stage_writes_its_study(taught):
    out, logs = taught
    assert any("stage 1: complete, skipped" in line for line in logs)  # its own identity
    assert any("stage 2: complete, skipped" in line for line in logs)
    d = out / "teaching"
    for name in ("attempts.json", "tutors.json", "summary.json", "timings.json",
                 "fig17_20.png", "fig_attempts.png", "done.json"):  # fmt: skip
        assert (d / name).exists(), name
    attempts = json.loads((d / "attempts.json").read_text())
    people = json.loads((d / "tutors.json").read_text())
    assert len(people) == 3
    for tu in people:
        mine = [a for a in attempts if a["tutor"] == tu["tutor"] and
                a["rule"] == ["heuristic", "cem", "infer"][tu["rule"]]]  # fmt: skip
        assert len(mine) == (tu["success_at"] or 2)
    summary = json.loads((d / "summary.json").read_text())
    assert set(summary["rules"]) == {"heuristic", "cem", "infer"}
    assert summary["paper_attempts"] == [14, 20, 18]
    for name, r in summary["rules"].items():
        assert r["tutors"] == 1 and len(r["understood_at"]) <= 1
        assert r["succeeded"] == len(r["attempts_to_success"])
        shown = [a["outcome"]["success"] for a in attempts if a["rule"] == name and
                 a["appropriate"]]  # fmt: skip
        assert (r["appropriate_attempts"], r["appropriate_successes"]) == (len(shown), sum(shown))
        # Each tutor's own row agrees with tutors.json and with the rule's lists.
        (row,) = r["per_tutor"]
        (tu,) = [t for t in people if ["heuristic", "cem", "infer"][t["rule"]] == name]
        assert row["success_at"] == tu["success_at"]
        assert row["censored"] == (tu["success_at"] is None)
        assert row["attempts"] == (tu["success_at"] or 2)
        assert [row["appropriate_from"]] == (r["appropriate_at"] or [None])
    # Every attempt appropriate, one of them a success: the robot imitated 1 of them.
    cfg = tiny(*TEACH)
    made = [{**a, "appropriate": True, "outcome": {**a["outcome"], "success": i == 0}}
            for i, a in enumerate(x for x in attempts if x["rule"] == "heuristic")]  # fmt: skip
    again = teaching.summarize(cfg, {"tutors": people, "attempts": made})["rules"]["heuristic"]
    assert again["appropriate_attempts"] == len(made) and again["appropriate_successes"] == 1
    assert again["appropriate_success"] == pytest.approx(1 / len(made))
    for a in attempts:
        assert a["duration_s"] > 0 and a["curvature"] >= 0 and a["pauses"] >= 0
    assert not (out / ".teaching.rounds.json").exists()
    assert "## Teaching" in (out / "report.md").read_text()
    row = sweep_point.metrics({4: summary})
    assert "teaching.heuristic.succeeded" in row and "teaching.cem.median_attempts" in row
    assert "teaching.infer.median_understood" in row
    assert "teaching.heuristic.appropriate_success" in row
    assert "appropriate attempts imitated" in (out / "report.md").read_text()


def test_a_population_killed_mid_way_resumes_to_the_same_result(taught, run_dir, tmp_path,
                                                                monkeypatch):  # fmt: skip
    out, _ = taught
    shutil.copytree(run_dir[0], tmp_path, dirs_exist_ok=True)
    real = stage3_tasks.imitate_all
    calls = []

    def killed(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt("killed in round 2")
        return real(*args, **kwargs)

    monkeypatch.setattr(teaching, "imitate_all", killed)
    with pytest.raises(KeyboardInterrupt):
        pipeline.run(tiny(*TEACH), tmp_path, stages=[4], resume=True, log=lambda s: None)
    saved = json.loads((tmp_path / ".teaching.rounds.json").read_text())
    assert saved["state"]["round"] == 1
    lines, intact = check(tmp_path)  # devjax check says how far the study got
    assert intact and any(line.startswith("teaching: under way, 1 of ") for line in lines), lines
    monkeypatch.setattr(teaching, "imitate_all", real)
    logs = []
    pipeline.run(tiny(*TEACH), tmp_path, stages=[4], resume=True, log=logs.append)
    assert any("resuming after round 1" in line for line in logs)
    for name in ("attempts.json", "tutors.json"):
        assert (tmp_path / "teaching" / name).read_text() == (out / "teaching" / name).read_text()
    lines, intact = check(tmp_path)
    assert intact and "teaching: ok" in " ".join(lines) and "under way" not in " ".join(lines)


def test_teaching_errors_name_what_is_wrong(tmp_path, run_dir):
    with pytest.raises(config.ConfigError, match="teaching.rules"):
        tiny("teaching.rules=[{name: x, rule: magic}]")
    with pytest.raises(config.ConfigError, match="teaching"):
        tiny("teaching.tutors=0")
    shutil.copytree(run_dir[0], tmp_path, dirs_exist_ok=True)
    with pytest.raises(ValueError, match="teaching.task"):
        pipeline.run(tiny("teaching.task=nosuchtask"), tmp_path, stages=[4], resume=True,
                     log=lambda s: None)  # fmt: skip
    with pytest.raises(ValueError, match="stage 2's predictors"):
        pipeline.run(tiny(), tmp_path / "empty", stages=[4], log=lambda s: None)


def test_a_sweep_drives_the_study_reusing_the_runs_earlier_stages(run_dir, tmp_path):
    import yaml

    from canonical import TINY_STAGE3

    spec = tmp_path / "teach.yaml"
    spec.write_text(yaml.safe_dump({
        "set": [*TINY_STAGE3, "teaching.tutors=1", "teaching.budget=1",
                "teaching.rules=[{name: h, rule: heuristic}]"],
        "grid": {"teaching.robot_pause_s": [0.5, 2.0]},
    }))  # fmt: skip
    logs = []
    csv_path = sweep.sweep(spec, tmp_path / "out", stages=(1, 2, 4), log=logs.append,
                           progress=False, reuse=run_dir[0])  # fmt: skip
    assert sum("stage1 reused" in line for line in logs) == 2
    assert sum("stage2 reused" in line for line in logs) == 2
    assert not any("stage 1: done" in line for line in logs)
    text = csv_path.read_text()
    assert "teaching.h.succeeded" in text.splitlines()[0]
    assert len(text.strip().splitlines()) == 3
