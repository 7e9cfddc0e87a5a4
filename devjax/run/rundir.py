"""The run directory (DESIGN.md, Contracts): one folder per run, stage artifacts written
atomically, resumable.

  DIR/config.yaml        the resolved config (every value, defaults included)
  DIR/stage1/...         one folder per stage, complete or absent
  DIR/report.md          what the stages found
  DIR/.teaching.rounds.json  the teaching study's state after its last complete round,
                         until its stage is complete (run/teaching.py; hours at scale)
  DIR/.exploration.rounds.npz  the exploration study's, likewise (run/exploration.py)

A stage writes into ``DIR/.stage1.partial-<pid>`` and, once everything is there, renames
it to ``DIR/stage1`` with a ``done.json`` inside (one ``os.replace``, atomic on a POSIX
file system). A run killed mid-stage leaves only a partial folder, which the next run
deletes, and the stage runs again from its inputs: stages are deterministic functions of
(config, earlier artifacts), so the result is that of a run never killed.

done.json lists the stage's artifacts with size and sha256 (integrity.py): a stage is
complete only while they are all there, unchanged, so a resume runs a damaged stage again
and says which file was damaged, and ``devjax check DIR`` verifies a whole directory. One
process writes a run directory at a time: ``RunDir.lock`` holds ``DIR/.lock`` (an
``flock``, which the kernel drops when its process dies, so a killed run's lock is cleared
by the next run, which says so).
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
import socket
import time
from pathlib import Path

import yaml

from devjax.run import integrity
from devjax.stages.dataset import ensure_writable_dir

TEACHING_CHECKPOINT = ".teaching.rounds.json"
EXPLORATION_CHECKPOINT = ".exploration.rounds.npz"

CONFIG_NAME = "config.yaml"
LOCK_NAME = ".lock"


def write_json(path: Path, obj) -> None:
    """An artifact as indented JSON (the run directory's one JSON format)."""
    path.write_text(json.dumps(obj, indent=2) + "\n")


class RunDirError(ValueError):
    """A run directory that cannot be used as asked."""


class ArtifactError(RunDirError):
    """An artifact that cannot be read: the message names the file and its stage."""


def _stage_of(path: Path) -> tuple[str, Path | None]:
    """The stage folder an artifact lies in (``stage1``, ``teaching``, ...) and the run
    directory holding it, by its path (``("no stage", None)`` outside one)."""
    p = Path(path).resolve()
    for folder in p.parents:
        if folder.name.startswith(
            ("stage", "teaching", "exploration", ".stage", ".teaching", ".exploration")
        ):
            return folder.name.lstrip(".").split(".partial")[0], folder.parent
    return "no stage", None


def unreadable(path: Path, why: str) -> ArtifactError:
    """The error of an artifact that could not be read: the file, its stage, the remedy."""
    stage, run = _stage_of(path)
    where = f"`devjax check {run}` says what else; " if run is not None else ""
    return ArtifactError(
        f"{path}: {why} (an artifact of {stage}). The run directory is damaged: {where}"
        "--resume runs a damaged stage again"
    )


def read_json(path: Path):
    """An artifact written by ``write_json``; ArtifactError (naming the file and the stage
    that wrote it) when it is missing or not JSON."""
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise unreadable(path, "missing") from None
    except (OSError, UnicodeDecodeError) as e:
        raise unreadable(path, f"cannot be read ({e})") from None
    except json.JSONDecodeError as e:
        raise unreadable(path, f"is not valid JSON ({e})") from None


def load_npz(path: Path) -> dict:
    """A .npz artifact read whole into {name: array}; ArtifactError as ``read_json``."""
    import zipfile

    import numpy as np

    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise unreadable(path, "missing") from None
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as e:
        raise unreadable(path, f"is not a readable .npz ({e})") from None


def config_text(resolved: dict) -> str:
    return yaml.safe_dump(resolved, sort_keys=True)


# Config sections that change what is shown of a run or where it computes, not what it
# computes: left out of the run's identity, so that recording a finished run, or resuming
# it on another number of devices (docs/scale.md), does not make it another config's.
VIEW_ONLY = ("record", "devices")
# Sections only one stage reads: part of that stage's identity alone, so that (say) another
# teaching study on a run's predictors does not make its stages 1-3 another config's.
STAGE_ONLY = {"teaching": ("teaching",), "exploration": ("exploration",)}


def config_digest(resolved: dict, stage: str | None = None) -> str:
    """The identity of the run (``stage`` None) or of one of its stages: the resolved
    config without its VIEW_ONLY sections and the STAGE_ONLY sections of other stages."""
    drop = set(VIEW_ONLY) | {k for s, keys in STAGE_ONLY.items() if s != stage for k in keys}
    identity = {k: v for k, v in resolved.items() if k not in drop}
    return hashlib.sha256(config_text(identity).encode()).hexdigest()[:16]


def _lock_info(text: str) -> dict | None:
    try:
        return json.loads(text) if text.strip() else None
    except json.JSONDecodeError:
        return None


class RunDir:
    """A run directory for one resolved config.

    Args:
      path: the folder (created if needed; must be writable).
      resolved: the resolved config as a plain mapping (config.to_dict).
      force: reuse a folder that holds another config's run (its stages are deleted).
      lock: become its one writer first (``lock``): what runs stages does; a reader (a
        sweep checking what it can reuse) does not.
    """

    def __init__(self, path: str | os.PathLike, resolved: dict, *, force: bool = False,
                 lock: bool = False):  # fmt: skip
        try:
            self.path = ensure_writable_dir(path)
        except ValueError as e:
            raise RunDirError(str(e)) from None
        self.resolved = resolved
        self.digest = config_digest(resolved)
        self._lock = None
        self.cleared_lock: dict | None = None  # what a killed run's lock said, if one was
        if lock:
            self.lock()
        cfg_file = self.path / CONFIG_NAME
        if cfg_file.exists():
            try:
                old = yaml.safe_load(cfg_file.read_text()) or {}
            except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
                self.unlock()
                raise RunDirError(f"{cfg_file}: cannot be read ({e}); --force replaces the "
                                  "run directory") from None  # fmt: skip
            if config_digest(old) != self.digest:
                if not force:
                    self.unlock()
                    raise RunDirError(
                        f"{str(self.path)!r} holds the run of another config; choose another "
                        "--out, or --force to replace it"
                    )
                for child in self.path.iterdir():
                    if child.is_dir() and child.name.startswith(("stage", ".stage", "recording")):
                        shutil.rmtree(child)
                    elif child.name == "recording.rrd":
                        child.unlink()
        self._write_text(cfg_file, config_text(resolved))

    @classmethod
    def existing(cls, path: str | os.PathLike) -> RunDir:
        """The run directory at ``path`` as it is, to read or verify: its config.yaml read,
        nothing written, no lock taken. RunDirError when it is not one."""
        path = Path(path)
        cfg_file = path / CONFIG_NAME
        if not cfg_file.is_file():
            raise RunDirError(f"{str(path)!r} is not a run directory (no {CONFIG_NAME})")
        try:
            resolved = yaml.safe_load(cfg_file.read_text()) or {}
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
            raise RunDirError(f"{cfg_file}: cannot be read ({e})") from None
        rd = cls.__new__(cls)
        rd.path, rd.resolved, rd.digest = path, resolved, config_digest(resolved)
        rd._lock, rd.cleared_lock = None, None
        return rd

    def lock(self) -> None:
        """Become the one writer of this run directory (until ``unlock`` or exit), and
        clear what an earlier writer left half-done. RunDirError at once if another live
        process holds it."""
        f = open(self.path / LOCK_NAME, "a+")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.seek(0)
            held = _lock_info(f.read())
            f.close()
            who = (f"pid {held.get('pid')} on {held.get('host')}, since {held.get('since')}"
                   if held else "another process")  # fmt: skip
            raise RunDirError(
                f"{str(self.path)!r} is being written by another devjax run ({who}); wait "
                "for it to end, or choose another --out"
            ) from None
        f.seek(0)
        old = _lock_info(f.read())
        if old and old.get("pid") != os.getpid():
            self.cleared_lock = old  # its process is gone: the kernel let go of its flock
        f.seek(0)
        f.truncate()
        f.write(json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                            "since": time.strftime("%Y-%m-%d %H:%M:%S")}) + "\n")  # fmt: skip
        f.flush()
        self._lock = f
        for stale in self.path.glob(".*.partial-*"):  # only the lock holder may clear them
            shutil.rmtree(stale, ignore_errors=True)

    def unlock(self) -> None:
        """Let another run write this directory (the lock file stays, emptied)."""
        if self._lock is not None:
            self._lock.seek(0)
            self._lock.truncate()
            fcntl.flock(self._lock, fcntl.LOCK_UN)
            self._lock.close()
            self._lock = None

    def stage_dir(self, name: str) -> Path:
        return self.path / name

    def stage_digest(self, name: str) -> str:
        """The identity of stage ``name`` under this config (``config_digest``)."""
        return config_digest(self.resolved, name) if name in STAGE_ONLY else self.digest

    def is_complete(self, name: str) -> bool:
        """The stage's folder exists, is complete, was made for this config and holds its
        artifacts as it wrote them."""
        return self.stage_state(name)[0]

    def stage_state(self, name: str) -> tuple[bool, str | None]:
        """(complete, why not): why is None for a stage never completed, else a sentence
        naming what is wrong (another config's, a damaged file); complete with a why for a
        stage whose record lists no artifacts (written before the lists: trusted)."""
        folder = self.stage_dir(name)
        done = folder / integrity.DONE
        if not done.exists():
            return False, None
        try:
            record = json.loads(done.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            return False, f"its done.json cannot be read ({e})"
        if record.get("config") != self.stage_digest(name):
            return False, "it was made for another config"
        if "artifacts" not in record:
            return True, "its done.json lists no artifacts (written before they were listed)"
        damaged = integrity.damage(folder, record["artifacts"])
        return (False, "; ".join(damaged)) if damaged else (True, None)

    def begin(self, name: str) -> Path:
        """A fresh partial folder for the stage to write into."""
        tmp = self.path / f".{name}.partial-{os.getpid()}"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
        return tmp

    def commit(self, name: str, tmp: Path, info: dict | None = None) -> Path:
        """Mark the partial folder complete and move it into place atomically."""
        record = {"config": self.stage_digest(name), **(info or {}),
                  "artifacts": integrity.manifest(tmp)}  # fmt: skip
        (tmp / integrity.DONE).write_text(json.dumps(record, indent=2) + "\n")
        final = self.stage_dir(name)
        if final.exists():
            shutil.rmtree(final)
        os.replace(tmp, final)
        return final

    def _write_text(self, path: Path, text: str) -> None:
        tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
        tmp.write_text(text)
        os.replace(tmp, path)

    def write_report(self, text: str) -> Path:
        out = self.path / "report.md"
        self._write_text(out, text)
        return out
