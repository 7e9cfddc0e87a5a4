"""Rerun recordings of a run (``devjax run --record``, ``devjax view``), read back through
rerun's own reader (``rerun.chunk.RrdReader``): the recordings, entity paths, timelines
and counts of the tiny three-stage run; the replay's touch bits; recording off writes
nothing; a resume records what is missing without running a stage; the viewer's errors."""

import shutil
from collections import Counter

import numpy as np
import pytest
import rerun as rr

from canonical import tiny_stage3 as tiny
from devjax import cli
from devjax.record import viewer
from devjax.record.stream import SIM_TIME, application_id, read_json
from devjax.run import config, pipeline

RECORD = ["record.enabled=true", "record.frames=2"]
T = 50  # control steps of the tiny run's 1 s swipes


@pytest.fixture(scope="module")
def recorded(run_dir, tmp_path_factory):
    src, _ = run_dir
    out = tmp_path_factory.mktemp("recorded")
    shutil.copytree(src, out, dirs_exist_ok=True)
    logs = []
    pipeline.run(tiny(*RECORD), out, resume=True, log=logs.append)
    return out, logs


def _stores(path):
    reader = rr.chunk.RrdReader(path)
    return {e.recording_id: (e, reader.store(store=e)) for e in reader.recordings()}


def _rows(store) -> tuple[Counter, dict]:
    """Temporal rows per entity path, and the timelines each entity's chunks carry."""
    rows, timelines = Counter(), {}
    for chunk in store.stream():
        if chunk.is_static:
            continue
        rows[chunk.entity_path] += chunk.num_rows
        timelines.setdefault(chunk.entity_path, set()).update(chunk.timeline_names)
    return rows, timelines


def _static_instances(store, entity: str, column: str) -> int:
    """Instances of a static component (the points of a static Points2D, say)."""
    for chunk in store.stream():
        if chunk.is_static and chunk.entity_path == entity:
            batch = chunk.to_record_batch()
            names = [n for n in batch.schema.names if n.endswith(column)]
            if names:
                return len(batch.column(names[0])[0])
    raise AssertionError(f"no static {column} at {entity}")


# The recorded run costs 50 s (CI's 20 min): recording is opt-in, and CI keeps its settings
# and off-switch tests; ``-m slow`` runs these.
@pytest.mark.slow
def test_the_complete_stages_are_recorded_without_running_again(recorded):
    out, logs = recorded
    for s in (1, 2, 3):
        assert any(f"stage {s}: complete, skipped" in line for line in logs)
    assert sum(line.startswith("recording: stage") for line in logs) == 3
    assert (out / "recording.rrd").exists()
    for name in ("stage1", "stage2", "stage3"):
        assert (out / "recording" / f"{name}.rrd").exists()
    assert "## Recording" in (out / "report.md").read_text()


@pytest.mark.slow
def test_the_recording_reads_back_with_every_stage_its_entities_and_timelines(recorded):
    out, _ = recorded
    app = application_id(out)
    stores = _stores(out / "recording.rrd")
    assert set(stores) == {f"{app}-stage1", f"{app}-stage2", f"{app}-stage3"}
    assert {e.application_id for e, _ in stores.values()} == {app}
    info = read_json(out / "recording" / "recording.json")["stages"]

    # Stage I: every execution replayed (the run is below all_below), its motion, touch
    # bits, camera frames and log line; every execution on the cluster embedding.
    arrays = np.load(out / "stage1" / "explore" / "explore.npz")
    n = len(arrays["pattern"])
    counts = info["stage1"]["counts"]
    assert counts["replayed"] == n and counts["executions"] == n
    rows, timelines = _rows(stores[f"{app}-stage1"][1])
    ok = int((~arrays["diverged"]).sum())
    assert rows["/tactile/palm"] == rows["/tactile/finger"] == n * T
    assert rows["/world/hand/palm"] == rows["/world/objects/0/object"] == ok * (T + 2) + (n - ok)
    assert rows["/camera/depth"] == rows["/camera/segmentation"] == 2 * ok
    assert rows["/world/range_points"] == 2 * ok
    assert rows["/primitive"] == rows["/pattern"] == n
    assert timelines["/tactile/palm"] >= {SIM_TIME, "execution"}
    assert timelines["/world/hand/palm"] >= {SIM_TIME, "execution"}
    store1 = stores[f"{app}-stage1"][1]
    assert _static_instances(store1, "/clusters/pattern", "positions") == n
    clusters = np.load(out / "stage1" / "clusters.npz")
    assert _static_instances(store1, "/clusters/compact", "positions") == len(
        clusters["compact_rows"]
    )

    # Stage II: every execution of both data sets, the learning curves.
    rows, timelines = _rows(stores[f"{app}-stage2"][1])
    for name in ("affordance", "effect"):
        m = len(np.load(out / "stage2" / f"{name}.npz")["object"])
        assert info["stage2"]["counts"][name] == m
        assert rows[f"/{name}/outcome"] == rows[f"/{name}/effect/measured"] == m
        assert rows[f"/{name}/tactile/palm"] == m * T
    assert 0 < rows["/effect/effect/predicted"] <= info["stage2"]["counts"]["effect"]
    curves = read_json(out / "stage2" / "curves.json")
    for kind, per in curves.items():
        for b, curve in per.items():
            assert rows[f"/curves/{kind}/{b}/mean"] == len(curve["points"])
            assert "train_objects" in timelines[f"/curves/{kind}/{b}/mean"]

    # Stage III: the demonstration's frames, speed and pauses; each imitation's steps.
    rows, timelines = _rows(stores[f"{app}-stage3"][1])
    examples = read_json(out / "stage3" / "examples.json")
    records = read_json(out / "stage3" / "imitations.json")
    for ex in examples:
        root = f"/demo/{ex['task']}/{ex['kind']}"
        frames = len(ex["true_path"])
        assert rows[f"{root}/speed"] == rows[f"{root}/pause"] == rows[f"{root}/seen"] == frames
    for r in records:
        plan = f"/imitation/{r['task']}/{r['kind']}/plan"
        assert rows[plan] >= len(r["steps"]) + 2
        assert "imitation_step" in timelines[plan]


@pytest.mark.slow
def test_the_replay_on_the_cpu_engine_feels_what_the_run_felt(recorded):
    out, _ = recorded
    counts = read_json(out / "recording" / "stage1.json")["counts"]
    assert counts["engine"] == "cpu"
    assert counts["replay_same_touch"] == counts["replayed"]


def test_recording_off_writes_nothing(run_dir):
    out, _ = run_dir
    assert not (out / "recording.rrd").exists() and not (out / "recording").exists()
    assert "## Recording" not in (out / "report.md").read_text()


@pytest.mark.slow
def test_a_resume_reuses_current_parts_and_new_settings_record_again(recorded, tmp_path):
    out, _ = recorded
    shutil.copytree(out, tmp_path, dirs_exist_ok=True)
    logs = []
    pipeline.run(tiny(*RECORD), tmp_path, resume=True, log=logs.append)
    assert not any(line.startswith("recording: stage") for line in logs)  # all current
    logs = []
    sample = ["record.all_below=0", "record.per_cluster=1"]
    pipeline.run(tiny(*RECORD, *sample), tmp_path, resume=True, log=logs.append)
    assert [line.split()[1] for line in logs if line.startswith("recording: stage")] == [
        "stage1", "stage2", "stage3"
    ]  # fmt: skip
    labels = np.load(tmp_path / "stage1" / "clusters.npz")["compact_labels"]
    counts = read_json(tmp_path / "recording" / "stage1.json")["counts"]
    assert counts["replayed"] == len(np.unique(labels))  # one execution of each cluster


@pytest.mark.slow
def test_view_says_how_without_a_display_or_a_recording(recorded, run_dir, monkeypatch, capsys):
    out, _ = recorded
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(viewer.sys, "platform", "linux")
    assert cli.main(["view", str(out)]) == 2
    err = capsys.readouterr().err
    assert "no display" in err and "--web" in err and "ssh -L" in err
    assert cli.main(["view", str(run_dir[0])]) == 2
    assert "--record" in capsys.readouterr().err
    assert cli.main(["view", str(out / "nowhere")]) == 2
    assert "not a run directory" in capsys.readouterr().err
    cmd = viewer.command(out / "recording.rrd", web=True, web_port=9191, grpc_port=9292)
    assert "--web-viewer" in cmd and "9191" in cmd and "9292" in cmd
    assert "9191" in viewer.web_url(9191, 9292) and "9292" in viewer.web_url(9191, 9292)


def test_bad_record_settings_name_the_key():
    with pytest.raises(config.ConfigError, match="record"):
        tiny("record.frames=-1")
    with pytest.raises(config.ConfigError, match="record"):
        tiny("record.per_cluster=0")
    with pytest.raises(config.ConfigError, match="record.enabled"):
        tiny("record.enabled=3")


def test_with_recording_off_nothing_of_rerun_is_loaded():
    import subprocess
    import sys

    code = (
        "import sys; import devjax.cli, devjax.run.pipeline, devjax.run.sweep; "
        "print(sorted(m for m in sys.modules if m == 'rerun' or m.startswith('devjax.record')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"  # (MJX may print before it)
