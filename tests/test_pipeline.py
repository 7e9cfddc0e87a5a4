"""The orchestrator on a tiny Stage I (8 swipes of 1 s on the CPU engine): the run
directory's artifacts, the same result for the same config, resume after a kill, the
errors of a directory that cannot be used, the command line."""

import json

import pytest

from devjax import config, figures, pipeline
from devjax.cli import main
from devjax.run_config import RunConfig
from devjax.rundir import RunDirError

TINY = [
    "backend=cpu",
    "world.duration=1.0",
    "stage1.n=8",
    "stage1.kmax=4",
    "stage1.dtw_kmax=3",
]


def tiny(*more):
    return config.load(RunConfig, None, [*TINY, *more])


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    logs = []
    pipeline.run(tiny(), out, stages=[1], log=logs.append)
    return out, logs


def _read(d, name):
    return json.loads((d / "stage1" / name).read_text())


def test_run_directory_holds_every_artifact(first_run):
    out, logs = first_run
    artifacts = ["primitives.json", "table1.json", "channels.json", "summary.json"]
    artifacts += ["clusters.npz", "fig7.png", "fig8.png", "done.json", "explore/explore.npz"]
    for name in artifacts:
        assert (out / "stage1" / name).exists(), name
    assert config.from_dict(RunConfig, config.read_yaml(out / "config.yaml")) == tiny()
    prims = _read(out, "primitives.json")
    assert (
        prims
        and sum(p["size"] for p in prims) == _read(out, "summary.json")["exploration"]["executions"]
    )
    for p in prims:
        assert set(p) >= {"name", "size", "signature", "params"}
        assert set(p["params"]) == {"target", "end", "open", "close"}
        assert len(p["signature"]) == 50 and len(p["signature"][0]) == 2
    channels = _read(out, "channels.json")
    assert set(channels) >= {"visibility", "position", "raw", "compact", "dtw"}
    report = (out / "report.md").read_text()
    assert "| compact |" in report and "stage1/fig8.png" in report
    assert any("stage 1: done" in line for line in logs)


def test_same_config_same_primitives(first_run, tmp_path):
    out, _ = first_run
    pipeline.run(tiny(), tmp_path, stages=[1], log=lambda s: None)
    for name in ("primitives.json", "channels.json", "table1.json"):
        assert _read(tmp_path, name) == _read(out, name), name


def test_killed_stage_resumes_to_the_same_result(first_run, tmp_path, monkeypatch):
    out, _ = first_run

    def killed(*args, **kwargs):
        raise KeyboardInterrupt("killed while drawing the last figure")

    with monkeypatch.context() as m:
        m.setattr(figures, "hand_trajectories", killed)
        with pytest.raises(KeyboardInterrupt):
            pipeline.run(tiny(), tmp_path, stages=[1], log=lambda s: None)
    assert not (tmp_path / "stage1").exists()  # nothing half-written in place
    assert list(tmp_path.glob(".stage1.partial-*"))
    logs = []
    pipeline.run(tiny(), tmp_path, stages=[1], resume=True, log=logs.append)
    assert not list(tmp_path.glob(".stage1.partial-*"))
    for name in ("primitives.json", "channels.json"):
        assert _read(tmp_path, name) == _read(out, name), name
    logs.clear()
    pipeline.run(tiny(), tmp_path, stages=[1, 2], resume=True, log=logs.append)
    assert "stage 1: complete, skipped (--resume)" in logs
    assert "stage 2: not built yet, skipped" in logs


def test_directory_of_another_config_needs_force(first_run):
    out, _ = first_run
    other = tiny("seed=5")
    with pytest.raises(RunDirError, match="holds the run of another config"):
        pipeline.run(other, out, stages=[], log=lambda s: None)
    assert (out / "stage1").exists()


def test_force_replaces_another_config(tmp_path):
    pipeline.run(tiny(), tmp_path, stages=[], log=lambda s: None)
    (tmp_path / "stage1").mkdir()
    pipeline.run(tiny("seed=9"), tmp_path, stages=[], force=True, log=lambda s: None)
    assert not (tmp_path / "stage1").exists()
    assert config.read_yaml(tmp_path / "config.yaml")["seed"] == 9


def test_unwritable_directory_is_an_error(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    with pytest.raises(RunDirError, match="not writable"):
        pipeline.run(tiny(), blocker / "run", stages=[1], log=lambda s: None)
    with pytest.raises(ValueError, match="stages are 1, 2 and 3"):
        pipeline.run(tiny(), tmp_path, stages=[4], log=lambda s: None)


def test_cli_run(first_run, tmp_path, capsys):
    out, _ = first_run
    assert main(["run", "--out", str(tmp_path), "--stages", "1", "--quiet", *TINY]) == 0
    assert _read(tmp_path, "primitives.json") == _read(out, "primitives.json")
    assert "report:" in capsys.readouterr().out
    assert main(["run", "--out", str(tmp_path / "x"), "stage1.n=oops"]) == 2
    assert "stage1.n: expected an integer" in capsys.readouterr().err
    assert main(["run", "--out", str(tmp_path / "x"), "--stages", "one"]) == 2
    assert "--stages must be like 1,2,3" in capsys.readouterr().err
