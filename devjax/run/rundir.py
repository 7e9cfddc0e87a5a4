"""The run directory (DESIGN.md, Contracts): one folder per run, stage artifacts written
atomically, resumable.

  DIR/config.yaml        the resolved config (every value, defaults included)
  DIR/stage1/...         one folder per stage, complete or absent
  DIR/report.md          what the stages found

A stage writes into ``DIR/.stage1.partial-<pid>`` and, once everything is there, renames
it to ``DIR/stage1`` with a ``done.json`` inside (one ``os.replace``, atomic on a POSIX
file system). A run killed mid-stage leaves only a partial folder, which the next run
deletes, and the stage runs again from its inputs: stages are deterministic functions of
(config, earlier artifacts), so the result is that of a run never killed.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

import yaml

from devjax.stages.dataset import ensure_writable_dir

CONFIG_NAME = "config.yaml"


def write_json(path: Path, obj) -> None:
    """An artifact as indented JSON (the run directory's one JSON format)."""
    path.write_text(json.dumps(obj, indent=2) + "\n")


def read_json(path: Path):
    """An artifact written by ``write_json``."""
    return json.loads(path.read_text())


class RunDirError(ValueError):
    """A run directory that cannot be used as asked."""


def config_text(resolved: dict) -> str:
    return yaml.safe_dump(resolved, sort_keys=True)


# Config sections that change what is shown of a run or where it computes, not what it
# computes: left out of the run's identity, so that recording a finished run, or resuming
# it on another number of devices (docs/scale.md), does not make it another config's.
VIEW_ONLY = ("record", "devices")
# Sections only one stage reads: part of that stage's identity alone, so that (say) another
# teaching study on a run's predictors does not make its stages 1-3 another config's.
STAGE_ONLY = {"teaching": ("teaching",)}


def config_digest(resolved: dict, stage: str | None = None) -> str:
    """The identity of the run (``stage`` None) or of one of its stages: the resolved
    config without its VIEW_ONLY sections and the STAGE_ONLY sections of other stages."""
    drop = set(VIEW_ONLY) | {k for s, keys in STAGE_ONLY.items() if s != stage for k in keys}
    identity = {k: v for k, v in resolved.items() if k not in drop}
    return hashlib.sha256(config_text(identity).encode()).hexdigest()[:16]


class RunDir:
    """A run directory for one resolved config.

    Args:
      path: the folder (created if needed; must be writable).
      resolved: the resolved config as a plain mapping (config.to_dict).
      force: reuse a folder that holds another config's run (its stages are deleted).
    """

    def __init__(self, path: str | os.PathLike, resolved: dict, *, force: bool = False):
        try:
            self.path = ensure_writable_dir(path)
        except ValueError as e:
            raise RunDirError(str(e)) from None
        self.resolved = resolved
        self.digest = config_digest(resolved)
        cfg_file = self.path / CONFIG_NAME
        if cfg_file.exists():
            old = yaml.safe_load(cfg_file.read_text()) or {}
            if config_digest(old) != self.digest:
                if not force:
                    raise RunDirError(
                        f"{str(self.path)!r} holds the run of another config; choose another "
                        "--out, or --force to replace it"
                    )
                for child in self.path.iterdir():
                    if child.is_dir() and child.name.startswith(("stage", ".stage", "recording")):
                        shutil.rmtree(child)
                    elif child.name == "recording.rrd":
                        child.unlink()
        for stale in self.path.glob(".stage*.partial-*"):
            shutil.rmtree(stale, ignore_errors=True)
        self._write_text(cfg_file, config_text(resolved))

    def stage_dir(self, name: str) -> Path:
        return self.path / name

    def stage_digest(self, name: str) -> str:
        """The identity of stage ``name`` under this config (``config_digest``)."""
        return config_digest(self.resolved, name) if name in STAGE_ONLY else self.digest

    def is_complete(self, name: str) -> bool:
        """The stage's folder exists, is complete and was made for this config."""
        done = self.stage_dir(name) / "done.json"
        if not done.exists():
            return False
        try:
            return json.loads(done.read_text()).get("config") == self.stage_digest(name)
        except (OSError, json.JSONDecodeError):
            return False

    def begin(self, name: str) -> Path:
        """A fresh partial folder for the stage to write into."""
        tmp = self.path / f".{name}.partial-{os.getpid()}"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
        return tmp

    def commit(self, name: str, tmp: Path, info: dict | None = None) -> Path:
        """Mark the partial folder complete and move it into place atomically."""
        (tmp / "done.json").write_text(
            json.dumps({"config": self.stage_digest(name), **(info or {})}, indent=2) + "\n"
        )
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
