"""Stage III end to end on the CPU engine: demonstrations seen through the range camera
(the perceived path, the pauses, a tutor's path through an object), and a tiny run of the
orchestrator (stages 1-3): artifacts, summary, the same plans for the same seed, resume
across the stage boundary, and a stage that cannot run."""

import json
import shutil

import jax
import numpy as np
import pytest

from canonical import tiny_stage3 as tiny
from devjax.perception import CameraConfig
from devjax.perception.features import POSITION, VISIBILITY
from devjax.run import config, figures, pipeline
from devjax.stages import SceneRunner, load_predictors
from devjax.stages.stage3 import DemoStyle, boundary_f1, demonstrate, segment, watch
from devjax.stages.stage3.budget import STEP_TYPES
from devjax.stages.stage3.stage import run_stage3
from devjax.world import get_object

DT = 0.1
SCENE = (get_object("box5"), get_object("box4"))
CENTRES = np.array([[0.0, -0.08, np.nan], [0.0, 0.0, np.nan]])


@pytest.fixture(scope="module")
def runner(world_cfg):
    camera = CameraConfig(depth_noise=0.01, self_padding=0.005)
    with SceneRunner(world_cfg, [SCENE], camera, backend="cpu", nthread=2,
                     key=jax.random.PRNGKey(3)) as r:  # fmt: skip
        yield r


def demo(world_cfg, style, seed=0):
    top = world_cfg.table_top
    start, goal = np.array([0.0, -0.08, top + 0.025]), np.array([0.0, 0.08, top + 0.025])
    return demonstrate(style, start, goal, DT, np.random.default_rng(seed))


def test_the_camera_sees_the_demonstrated_path_and_its_pauses(runner, world_cfg):
    """A motionese rectangle over box4 through the camera with the SR-4000's 1 cm depth
    noise: the perceived centre follows the tutor's within 2 cm (median under 1 cm), box4
    stays put, and the pauses are found (boundary F1 1.0)."""
    style = DemoStyle("rectangle", duration=5.0, height=0.08, pauses=2, tremor=0.002,
                      return_s=1.0)  # fmt: skip
    d = demo(world_cfg, style)
    centres = CENTRES.copy()
    centres[0] = d.positions[0]
    (w,) = watch(runner, [0], centres[None], [0], [d])
    f = w.features
    assert f.shape == (len(d.positions), 2, 43) and (f[:, :, VISIBILITY] > 0).all()
    err = np.linalg.norm(f[:, 0, POSITION] - d.positions, axis=1)
    assert np.median(err) < 0.01 and err.max() < 0.02
    assert np.ptp(f[:, 1, POSITION][:, :2], axis=0).max() < 0.01
    seg = segment(w)
    assert seg.kinds == ("start", "pause", "pause", "goal")
    assert boundary_f1(seg.pauses, d.pauses, DT) == 1.0


def test_a_path_through_an_object_cannot_be_demonstrated(runner, world_cfg):
    d = demo(world_cfg, DemoStyle("straight", duration=2.0, display_s=0.5, return_s=0.5))
    centres = CENTRES.copy()
    centres[0] = d.positions[0]
    with pytest.raises(ValueError, match="overlap"):
        watch(runner, [0], centres[None], [0], [d])
    with pytest.raises(ValueError, match="one row per demonstration"):
        watch(runner, [0, 0], centres[None], [0], [d])
    bad = d._replace(positions=np.where(np.arange(len(d.positions))[:, None] == 3, np.nan,
                                        d.positions))  # fmt: skip
    with pytest.raises(ValueError, match="not finite"):
        watch(runner, [0], centres[None], [0], [bad])
    with pytest.raises(ValueError, match="T >= 2"):
        watch(runner, [0], centres[None], [0], [d._replace(positions=d.positions[:1])])


def _read(d, name):
    return json.loads((d / "stage3" / name).read_text())


def test_stage3_artifacts_summary_and_report(run_dir):
    out, logs = run_dir
    assert any("stage 1: complete, skipped" in line for line in logs)
    assert any("stage 2: complete, skipped" in line for line in logs)
    for name in ("imitations.json", "examples.json", "emulation.json", "sweep.json",
                 "summary.json", "timings.json", "fig14.png", "fig15.png", "fig16.png",
                 "fig_sweep.png", "done.json"):  # fmt: skip
        assert (out / "stage3" / name).exists(), name
    summary = _read(out, "summary.json")
    cell = summary["tasks"]["task3"]
    assert set(cell) == {"naive", "motionese"}
    for kind in cell.values():
        assert kind["n"] == 1 and 0.0 <= kind["success_rate"] <= 1.0
        assert 0.0 <= kind["f1"] <= 1.0
    records = _read(out, "imitations.json")
    assert len(records) == 2
    motionese = next(r for r in records if r["kind"] == "motionese")
    assert motionese["subgoals"] == ["start", "pause", "pause", "goal"]
    for r in records:
        assert r["success"] == (r["failure"] == "")
        for st in r["steps"]:
            assert set(st) >= {"primitive", "object", "end", "predicted_error", "ran",
                               "seen_before", "seen_after", "truth_before"}  # fmt: skip
    assert set(summary["budget"]) == {"all", "task3"}
    assert set(summary["budget"]["all"]) <= set(STEP_TYPES)
    steps = sum(st["ran"] for r in records for st in r["steps"])
    assert sum(b["n"] for b in summary["budget"]["all"].values()) == steps
    emu = _read(out, "emulation.json")
    assert len(emu) == 1 and set(emu[0]) >= {"grid", "refined", "exhaustive"}
    assert emu[0]["exhaustive"]["executed_cm"] >= 0
    report = (out / "report.md").read_text()
    assert "## Stage III" in report and "stage3/fig16.png" in report


def test_the_oracle_imitates_the_same_demonstrations(run_dir):
    """stage3.oracle_seeds=1: each kind's first demonstration imitated again, every step
    the grid's truly best (oracle.py): each step taken lowers the true error by at least
    min_gain, and its record is scored as the robot's are."""
    out, _ = run_dir
    summary = _read(out, "summary.json")
    assert set(summary["oracle"]["task3"]) == {"naive", "motionese"}
    best = _read(out, "oracle.json")
    robot = {r["kind"]: r for r in _read(out, "imitations.json")}
    assert sorted(r["kind"] for r in best) == ["motionese", "naive"]
    for r in best:
        assert r["start"] == robot[r["kind"]]["start"] and r["goal"] == robot[r["kind"]]["goal"]
        assert r["subgoals"] == robot[r["kind"]]["subgoals"]
        assert r["success"] == (r["failure"] == "")
        for st in r["steps"]:
            assert st["error_after"] < st["error_before"] - tiny().stage3.min_gain + 1e-9
        if r["steps"]:
            final = np.array(r["final"])
            np.testing.assert_allclose(final, r["steps"][-1]["truth_after"], atol=1e-3)
    assert "The oracle" in (out / "report.md").read_text()


def test_same_seed_same_plans(run_dir):
    out, _ = run_dir
    cfg = tiny()
    executed = json.loads((out / "stage2" / "executed.json").read_text())
    res = run_stage3(cfg, executed, load_predictors(out), log=lambda s: None)
    assert json.loads(json.dumps(res.records)) == _read(out, "imitations.json")
    assert res.summary.to_json() == _read(out, "summary.json")


def test_a_stage3_killed_mid_way_resumes_to_the_same_result(run_dir, stage2_dir, tmp_path,
                                                           monkeypatch):  # fmt: skip
    out, _ = run_dir
    shutil.copytree(stage2_dir, tmp_path, dirs_exist_ok=True)

    def killed(*args, **kwargs):
        raise KeyboardInterrupt("killed while drawing the imitation figure")

    with monkeypatch.context() as m:
        m.setattr(figures, "imitation_steps", killed)
        with pytest.raises(KeyboardInterrupt):
            pipeline.run(tiny(), tmp_path, stages=[1, 2, 3], resume=True, log=lambda s: None)
    assert not (tmp_path / "stage3").exists() and (tmp_path / "stage2").exists()
    pipeline.run(tiny(), tmp_path, stages=[1, 2, 3], resume=True, log=lambda s: None)
    for name in ("imitations.json", "summary.json", "emulation.json"):
        assert _read(tmp_path, name) == _read(out, name), name


def test_stage3_needs_stage2(tmp_path):
    with pytest.raises(ValueError, match="stage 3 needs stage 2"):
        pipeline.run(tiny(), tmp_path, stages=[3], log=lambda s: None)


def test_bad_stage3_configs_name_the_key():
    with pytest.raises(config.ConfigError, match="stage3"):
        tiny("stage3.detector=fancy")
    with pytest.raises(config.ConfigError, match="stage3"):
        tiny("stage3.tasks=[{name: t, objects: [nosuchbox], centres: [[0, 0]], goal: [0, 0],"
             " demos: [{name: a}]}]")  # fmt: skip
