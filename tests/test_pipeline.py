"""The orchestrator on a tiny Stage I (8 swipes of 1 s on the CPU engine): the run
directory's artifacts, the same result for the same config, resume after a kill, the
errors of a directory that cannot be used, the command line."""

import json

import pytest

from canonical import TINY_RUN
from devjax.cli import main
from devjax.run import RunDirError, config, figures, pipeline
from devjax.stages import RunConfig

TINY = TINY_RUN


def tiny(*more):
    return config.load(RunConfig, None, [*TINY, *more])


@pytest.fixture(scope="module")
def first_run(tiny_run):
    return tiny_run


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


# 15 s: slow for CI's 20 min. The four-device split stays in CI through test_sharding.py.
@pytest.mark.slow
def test_same_config_same_primitives_on_one_device_or_four(first_run, tmp_path):
    """The same config again, with X-means' points split over four devices this time (the
    CPU engine, which JAX's devices do not concern): the same artifacts; and the devices
    are not the run's identity, so a resume on one device runs nothing again."""
    out, _ = first_run
    pipeline.run(tiny("devices=4"), tmp_path, stages=[1], log=lambda s: None)
    for name in ("primitives.json", "channels.json", "table1.json"):
        assert _read(tmp_path, name) == _read(out, name), name
    logs = []
    pipeline.run(tiny("devices=1"), tmp_path, stages=[1], resume=True, log=logs.append)
    assert "stage 1: complete, skipped (--resume)" in logs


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
    with pytest.raises(ValueError, match="stage 3 needs stage 2"):
        pipeline.run(tiny(), tmp_path, stages=[1, 3], resume=True, log=logs.append)
    assert "stage 1: complete, skipped (--resume)" in logs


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
    with pytest.raises(ValueError, match=r"stages are 1, 2, 3, 4 \(teaching\) and 5"):
        pipeline.run(tiny(), tmp_path, stages=[6], log=lambda s: None)


def test_cli_run(first_run, tmp_path, capsys):
    out, _ = first_run
    assert main(["run", "--out", str(tmp_path), "--stages", "1", "--quiet", *TINY]) == 0
    assert _read(tmp_path, "primitives.json") == _read(out, "primitives.json")
    assert "report:" in capsys.readouterr().out
    assert main(["run", "--out", str(tmp_path / "x"), "stage1.n=oops"]) == 2
    assert "stage1.n: expected an integer" in capsys.readouterr().err
    assert main(["run", "--out", str(tmp_path / "x"), "--stages", "one"]) == 2
    assert "--stages must be like 1,2,3" in capsys.readouterr().err


@pytest.fixture(scope="module")
def zones_sweep(tmp_path_factory):
    """A two-point sweep (zones separate and merged) run by the local executor: (its spec,
    its directory, its summary.csv)."""
    from devjax.run import sweep

    d = tmp_path_factory.mktemp("sweep")
    spec = d / "s.yaml"
    spec.write_text("set: [" + ", ".join(TINY) + "]\ngrid:\n  stage1.zones: [separate, merged]\n")
    path = sweep.sweep(spec, d / "out", stages=(1,), log=lambda s: None, progress=False)
    return spec, d / "out", path


def test_sweep_runs_every_point_and_writes_one_csv(first_run, zones_sweep):
    import csv

    _, out_dir, path = zones_sweep
    rows = list(csv.DictReader(open(path)))
    assert [r["stage1.zones"] for r in rows] == ["separate", "merged"]
    out, _ = first_run
    first = _read(out, "summary.json")
    assert int(rows[0]["stage1.n_primitives"]) == first["n_primitives"]  # the same run
    assert {"stage1.compact.ari", "stage1.dtw.clusters", "stage1.paper_kinds"} <= set(rows[0])
    assert "| merged |" in (out_dir / "report.md").read_text()
    merged = json.loads((out_dir / rows[1]["run"] / "stage1" / "primitives.json").read_text())
    assert {p["name"].split("-")[0] for p in merged} <= {"no", "touch", "hold"}


@pytest.mark.slow  # Ray's start and its workers' imports: a minute of CI (pyproject.toml)
@pytest.mark.filterwarnings("ignore:os.fork:RuntimeWarning")  # Ray starts its processes
def test_a_sweep_on_ray_gives_the_same_csv_and_a_killed_worker_loses_no_point(
    zones_sweep, tmp_path
):
    """The same sweep as Ray tasks on a local instance of 2 workers, the worker of the
    first point killed as soon as the point starts: Ray runs it again on another worker,
    and summary.csv is the local executor's, byte for byte (needs the ``ray`` extra)."""
    pytest.importorskip("ray")
    import os
    import signal
    import threading
    import time

    from devjax.run import sweep, sweep_point

    spec, _, local_csv = zones_sweep
    out = tmp_path / "ray"
    marker = out / sweep.point_name(0, {"stage1.zones": "separate"}) / sweep_point.MARKER
    killed = []

    def kill_first_worker():
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not killed:
            try:
                pid = json.loads(marker.read_text())["pid"]
            except (OSError, ValueError, KeyError):
                time.sleep(0.05)
                continue
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    killer = threading.Thread(target=kill_first_worker, daemon=True)
    killer.start()
    logs = []
    path = sweep.sweep(spec, out, stages=(1,), log=logs.append, progress=False,
                       executor="ray", workers=2)  # fmt: skip
    killer.join()
    assert killed, "the first point's worker was never seen"
    assert json.loads(marker.read_text())["pid"] != killed[0]  # another worker finished it
    assert path.read_text() == local_csv.read_text()
    assert sum("done:" in line for line in logs) == 2


def test_bad_executor_options(zones_sweep, tmp_path, monkeypatch):
    import sys

    from devjax.run import sweep

    spec, _, _ = zones_sweep
    for kw, match in (({"executor": "slurm"}, "executor must be one of"),
                      ({"workers": 2}, "are for --executor ray"),
                      ({"executor": "ray", "workers": 0}, "--workers must be >= 1")):  # fmt: skip
        with pytest.raises(ValueError, match=match):
            sweep.sweep(spec, tmp_path / "x", stages=(1,), progress=False, **kw)
    monkeypatch.setitem(sys.modules, "ray", None)  # Ray not installed: `import ray` fails
    with pytest.raises(ValueError, match=r"needs Ray: pip install 'devjax\[ray\]'"):
        sweep.sweep(spec, tmp_path / "x", stages=(1,), progress=False, executor="ray")
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize(
    "text, match",
    [
        ("grid: {seed: [0]}\npoints: [{seed: 1}]\n", "exactly one of grid or points"),
        ("grid: {seed: 3}\n", r"grid\.seed: expected a non-empty list"),
        ("colours: 1\ngrid: {seed: [0]}\n", "unknown key colours"),
        ("grid: {stage1.n: [8, oops]}\n", r"stage1\.n: expected an integer"),
    ],
)
def test_bad_sweeps(tmp_path, text, match):
    from devjax.run import sweep

    spec = tmp_path / "s.yaml"
    spec.write_text(text)
    with pytest.raises(ValueError, match=match):
        sweep.sweep(spec, tmp_path / "out", log=lambda s: None, progress=False)
    assert not (tmp_path / "out").exists()  # checked before any run


def test_shipped_sweeps_are_valid():
    from pathlib import Path

    from devjax.run import sweep, sweep_point

    for f in sorted(Path("configs").glob("sweep_*.yaml")):
        spec = config.read_yaml(f)
        base = config.read_yaml(f.parent / spec["base"]) if "base" in spec else {}
        for p in sweep.points(spec, str(f)):
            over = [f"{k}={sweep_point.text_of(v)}" for k, v in p.items()]
            config.from_dict(RunConfig, config.apply_overrides(base, over))


def test_cli_overrides_may_follow_the_options(tmp_path, capsys):
    spec = tmp_path / "s.yaml"
    spec.write_text("grid: {seed: [0]}\n")
    args = ["sweep", str(spec), "--out", str(tmp_path / "o"), "--stages", "1"]
    assert main([*args, "backend=cpu", "stage1.n=oops", "--quiet"]) == 2
    assert "stage1.n: expected an integer" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([*args, "--bogus"])
    assert "unrecognized arguments: --bogus" in capsys.readouterr().err


def test_stage1_without_the_camera_skips_its_channels(tmp_path):
    pipeline.run(tiny("stage1.perceive=false"), tmp_path, stages=[1], log=lambda s: None)
    channels = _read(tmp_path, "channels.json")
    assert "visibility" not in channels and "compact" in channels
    assert "| visibility | - |" in (tmp_path / "report.md").read_text()
