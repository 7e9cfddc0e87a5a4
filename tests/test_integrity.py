"""A run directory proves its own integrity: each stage's done.json lists its artifacts
with size and sha256; a resume runs a damaged stage again and says which file and why;
``devjax check`` reports damage and exits non-zero; a failed read names the file and its
stage; one writer at a time, a killed writer's lock cleared; a write that fails mid-stage
leaves nothing marked complete, and the resume completes it."""

import errno
import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from canonical import TINY_RUN
from devjax.cli import main
from devjax.run import config, integrity, pipeline
from devjax.run.rundir import ArtifactError, RunDir, RunDirError, load_npz, read_json
from devjax.stages import RunConfig


def tiny():
    return config.load(RunConfig, None, TINY_RUN)


@pytest.fixture(scope="module")
def run1(tiny_run):
    """The tiny run's Stage I (conftest.py; read or copied here, never written)."""
    return tiny_run[0]


def _copy(run, tmp_path):
    return shutil.copytree(run, tmp_path / "copy")


def test_done_json_lists_every_artifact_with_size_and_sha256(run1):
    folder = run1 / "stage1"
    listed = read_json(folder / "done.json")["artifacts"]
    files = {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}
    assert set(listed) == files - {"done.json"} and "explore/explore.npz" in listed
    for name, a in listed.items():
        assert a == {"bytes": (folder / name).stat().st_size,
                     "sha256": integrity.sha256(folder / name)}, name  # fmt: skip
    assert integrity.damage(folder, listed) == []


def test_a_truncated_artifact_is_reported_by_check_and_run_again_by_resume(run1, tmp_path,
                                                                           capsys):  # fmt: skip
    d = _copy(run1, tmp_path)
    p = d / "stage1" / "primitives.json"
    whole = p.read_text()
    p.write_text(whole[:12])
    assert main(["check", str(d)]) == 1
    out = capsys.readouterr().out
    assert f"stage1: DAMAGED: primitives.json is 12 bytes, its stage wrote {len(whole):,}" in out
    assert out.strip().endswith("DAMAGED")
    logs = []
    pipeline.run(tiny(), d, stages=[1], resume=True, log=logs.append)
    assert any("primitives.json is 12 bytes" in line and "running it again" in line
               for line in logs), logs  # fmt: skip
    assert p.read_text() == whole  # the same stage, run again
    assert main(["check", str(d)]) == 0
    assert "stage1: ok" in capsys.readouterr().out


def test_a_changed_byte_and_a_missing_file_are_found(run1, tmp_path, capsys):
    d = _copy(run1, tmp_path)
    npz = d / "stage1" / "explore" / "explore.npz"
    data = bytearray(npz.read_bytes())
    data[len(data) // 2] ^= 0xFF  # same size, other content
    npz.write_bytes(bytes(data))
    (d / "stage1" / "table1.json").unlink()
    complete, why = RunDir.existing(d).stage_state("stage1")
    assert not complete
    assert "explore/explore.npz has changed since its stage wrote it" in why
    assert "table1.json is missing" in why
    assert main(["check", str(d)]) == 1
    assert "explore.npz has changed" in capsys.readouterr().out


def test_a_failed_read_names_the_file_and_the_stage_that_wrote_it(tmp_path):
    f = tmp_path / "stage2" / "summary.json"
    f.parent.mkdir()
    f.write_text('{\n  "tasks": ')
    with pytest.raises(ArtifactError, match=r"summary\.json: is not valid JSON .*artifact of "
                       r"stage2.*devjax check"):  # fmt: skip
        read_json(f)
    with pytest.raises(ArtifactError, match=r"missing \(an artifact of stage2"):
        read_json(f.with_name("curves.json"))
    (tmp_path / "stage2" / "models.npz").write_bytes(b"PK\x03\x04 not a zip")
    with pytest.raises(ArtifactError, match=r"models\.npz: is not a readable \.npz"):
        load_npz(tmp_path / "stage2" / "models.npz")


def test_check_of_a_folder_that_is_not_a_run_directory(tmp_path, capsys):
    assert main(["check", str(tmp_path)]) == 2
    assert "is not a run directory (no config.yaml)" in capsys.readouterr().err


def test_a_second_writer_fails_at_once_and_a_killed_writers_lock_is_cleared(tmp_path):
    d = tmp_path / "run"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\nfrom devjax.run.rundir import RunDir\n"
         "rd = RunDir(sys.argv[1], {}, lock=True)\nprint('locked', flush=True)\ntime.sleep(120)",
         str(d)], stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        for line in holder.stdout:  # (MJX's import may print first)
            if line.strip() == "locked":
                break
        with pytest.raises(RunDirError, match=rf"being written by another devjax run \(pid "
                           rf"{holder.pid} on "):  # fmt: skip
            RunDir(d, {}, lock=True)
        RunDir(d, {})  # a reader needs no lock
    finally:
        holder.kill()
        holder.wait()
    rd = RunDir(d, {}, lock=True)  # the kernel dropped the dead process's flock
    assert rd.cleared_lock["pid"] == holder.pid
    rd.unlock()
    assert RunDir(d, {}, lock=True).cleared_lock is None  # an unlocked run leaves none


def test_a_write_that_fails_mid_stage_leaves_nothing_complete_and_resume_completes_it(
    run1, tmp_path, monkeypatch
):
    import devjax.run.stage1 as stage1_run

    real = stage1_run.write_json

    def disk_full(path, obj):
        if path.name == "channels.json":  # after primitives.json and table1.json
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        real(path, obj)

    monkeypatch.setattr(stage1_run, "write_json", disk_full)
    d = tmp_path / "full"
    with pytest.raises(OSError, match="No space left"):
        pipeline.run(tiny(), d, stages=[1], log=lambda s: None)
    assert not (d / "stage1").exists() and list(d.glob(".stage1.partial-*"))
    monkeypatch.setattr(stage1_run, "write_json", real)
    logs = []
    pipeline.run(tiny(), d, stages=[1], resume=True, log=logs.append)
    assert not list(d.glob(".stage1.partial-*"))
    for name in ("primitives.json", "table1.json", "channels.json"):
        assert (d / "stage1" / name).read_text() == (run1 / "stage1" / name).read_text()
    assert json.loads((d / "stage1" / "done.json").read_text())["artifacts"]


def _run_cli(out, stages, over):
    import os

    import jax

    cmd = [sys.executable, "-m", "devjax.cli", "run", "--out", str(out), "--stages", stages,
           "--resume", "--quiet", *over]  # fmt: skip
    # The tests' compilation cache: the run compiles nothing the suite has not.
    env = {**os.environ, "DEVJAX_JAX_CACHE": str(jax.config.jax_compilation_cache_dir)}
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env)  # fmt: skip


def _killed_at(out, stages, over, seconds, once=None):
    """Start a run, SIGKILL it ``seconds`` later (no cleanup of any kind), then resume it
    to the end; returns the resume's output. ``once``: a glob in ``out`` to wait for
    before the clock starts (a stage's partial folder: the run holds its lock then, however
    slowly a loaded machine started it)."""
    import time

    p = _run_cli(out, stages, over)
    deadline = time.monotonic() + 600
    while once and not list(out.glob(once)) and p.poll() is None:
        assert time.monotonic() < deadline, f"{once} never appeared in {out}"
        time.sleep(0.05)
    time.sleep(seconds)
    p.kill()
    # Its output pipe closes only when every process it started is gone too: a perception
    # worker outliving the run would hold it (and time this out).
    p.communicate(timeout=60)
    resumed = _run_cli(out, stages, over)
    text = resumed.communicate(timeout=1800)[0]
    assert resumed.returncode == 0, text
    return text


DETERMINISTIC = {
    "stage1": ("primitives.json", "channels.json", "table1.json"),
    "stage2": ("executed.json", "objects.json"),
    "stage3": ("imitations.json",),
}


# 30 s: slow for CI's 20 min. Kill and resume stay in CI (test_pipeline, test_stage3, test_active).
@pytest.mark.slow
def test_a_run_killed_mid_stage_resumes_to_the_same_artifacts(run1, tmp_path):
    """SIGKILLed while its Stage I runs (two seconds into the stage: the swipes or the
    clustering), the resumed run clears the dead run's lock and gives the uninterrupted
    run's result."""
    out = tmp_path / "killed"
    text = _killed_at(out, "1", TINY_RUN, 2.0, once=".stage1.partial-*")
    for name in DETERMINISTIC["stage1"]:
        assert (out / "stage1" / name).read_text() == (run1 / "stage1" / name).read_text()
    assert main(["check", str(out)]) == 0
    assert "cleared the lock" in text or "complete, skipped" in text, text


@pytest.fixture(scope="module")
def whole3(tmp_path_factory):
    """The tiny three-stage run by the command line, never interrupted: (dir, wall s)."""
    import time

    from canonical import TINY_STAGE3

    out = tmp_path_factory.mktemp("whole3")
    t0 = time.perf_counter()
    p = _run_cli(out, "1,2,3", TINY_STAGE3)
    text = p.communicate(timeout=1800)[0]
    assert p.returncode == 0, text
    return out, time.perf_counter() - t0


@pytest.mark.slow
@pytest.mark.parametrize("fraction", [0.1, 0.3, 0.5, 0.7, 0.9])
def test_a_three_stage_run_killed_anywhere_resumes_to_the_same_artifacts(fraction, whole3,
                                                                         tmp_path):  # fmt: skip
    """The tiny three-stage run SIGKILLed at a fraction of its uninterrupted wall time (so
    in each stage, at a different point each time), resumed: the uninterrupted run's
    artifacts, and a directory ``devjax check`` finds intact."""
    from canonical import TINY_STAGE3

    whole, wall = whole3
    out = tmp_path / "killed"
    _killed_at(out, "1,2,3", TINY_STAGE3, fraction * wall)
    for stage, names in DETERMINISTIC.items():
        for name in names:
            a = (out / stage / name).read_text()
            assert a == (whole / stage / name).read_text(), (fraction, stage, name)
    assert main(["check", str(out)]) == 0


def test_a_diverged_execution_is_counted_and_left_out_of_the_clusters(run1):
    """What the engines flag (tests/test_engine_cpu.py, test_engine_mjx.py: a world driven
    to diverge among others, the others bit for bit) Stage I counts and leaves out of
    every channel's clustering: the run's executions plus a diverged one give the run's
    clusters."""
    from devjax.stages import exploration
    from devjax.stages.stage1 import cluster_channels

    arrays = load_npz(run1 / "stage1" / "explore" / "explore.npz")
    n = len(arrays["diverged"])
    assert not arrays["diverged"].any()
    more = {k: np.concatenate([v, v[:1]]) for k, v in arrays.items()}
    more["diverged"][n] = True
    more["obj_traj"][n] = np.nan  # as an engine leaves a diverged world
    counts = exploration.summary(more)
    assert (counts["executions"], counts["diverged"]) == (n, 1)
    before, after = cluster_channels(arrays, tiny()), cluster_channels(more, tiny())
    for name, c in after.items():
        assert n not in c.rows, name
        np.testing.assert_array_equal(c.rows, before[name].rows)
        np.testing.assert_array_equal(c.labels, before[name].labels)
