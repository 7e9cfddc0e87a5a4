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

import pytest

from canonical import TINY_RUN
from devjax.cli import main
from devjax.run import config, integrity, pipeline
from devjax.run.rundir import ArtifactError, RunDir, RunDirError, load_npz, read_json
from devjax.stages import RunConfig


def tiny():
    return config.load(RunConfig, None, TINY_RUN)


@pytest.fixture(scope="module")
def run1(tmp_path_factory):
    """The tiny run's Stage I (8 swipes of 1 s on the CPU engine)."""
    out = tmp_path_factory.mktemp("run")
    pipeline.run(tiny(), out, stages=[1], log=lambda s: None)
    return out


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
