"""One stage's recording: a rerun ``RecordingStream`` saved to a file, its timelines, and the
merge of a run's stage files into one ``recording.rrd``.

Every recording of a run shares one application id (``application_id``: the run
directory's name) and has its own recording id (``<application id>-<stage>``), so the
viewer lists a run's stages side by side. Timelines (every entity of every stage logs on
both, where they apply):

  sim_time    simulated seconds, as if the robot had done the recorded executions one after
              another (execution k of a stage starts where execution k-1 ended)
  execution   the execution's index in the stage's own data (a row of explore.npz, of
              affordance.npz / effect.npz, of imitations.json)

and where a stage has more: ``train_objects`` (Stage II's learning curves) and
``imitation_step`` (Stage III's steps). Wall-clock and tick timelines are off: the same
artifacts give the same recording.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import subprocess
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
import rerun as rr

SIM_TIME = "sim_time"
EXECUTION = "execution"


def application_id(run_dir: str | os.PathLike) -> str:
    """``devjax-<run directory name>``, reduced to the characters rerun keeps in an id."""
    name = re.sub(r"[^A-Za-z0-9_-]+", "-", Path(run_dir).resolve().name).strip("-")
    return f"devjax-{name or 'run'}"


@contextlib.contextmanager
def recording(path: Path, app_id: str, stage: str, title: str) -> Iterator[rr.RecordingStream]:
    """A recording stream saving to ``path`` (written through a temporary name and moved in
    place on success: a failed stage leaves no partial file)."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    rec = rr.RecordingStream(app_id, recording_id=f"{app_id}-{stage}", send_properties=False)
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    rec.save(tmp)
    rec.send_recording_name(title)
    try:
        yield rec
        rec.flush()
        rec.disconnect()
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def read_json(path: Path):
    """An artifact of a run directory (JSON, as run/rundir.py writes them)."""
    return json.loads(Path(path).read_text())


def time_columns(sim_time: np.ndarray, execution: np.ndarray) -> list[rr.TimeColumn]:
    """The two timelines for ``send_columns``: sim_time (R,) seconds, execution (R,)."""
    return [
        rr.TimeColumn(SIM_TIME, duration=np.asarray(sim_time, np.float64)),
        rr.TimeColumn(EXECUTION, sequence=np.asarray(execution, np.int64)),
    ]


def at(rec: rr.RecordingStream, sim_time: float, execution: int) -> None:
    """Set both timelines for the ``log`` calls that follow."""
    rec.set_time(SIM_TIME, duration=float(sim_time))
    rec.set_time(EXECUTION, sequence=int(execution))


def execution_period(world, settle_steps: int) -> float:
    """Simulated seconds one execution takes on ``sim_time``: the swipe and its settling."""
    return (world.n_control + settle_steps) * world.control_dt


def log_touch(rec: rr.RecordingStream, root: str, tactile: np.ndarray, t0: float, dt: float,
              execution: int) -> None:  # fmt: skip
    """An execution's touch bits (T, 2) as ``<root>/palm`` and ``<root>/finger`` series,
    one value per control step from ``t0 + dt``."""
    steps = time_columns(t0 + (np.arange(len(tactile)) + 1) * dt, np.full(len(tactile), execution))
    for z, zone in enumerate(("palm", "finger")):
        bits = rr.Scalars.columns(scalars=tactile[:, z].astype(np.float64))
        rec.send_columns(f"{root}/{zone}", indexes=steps, columns=bits)


def rerun_cli() -> list[str]:
    """The command of the rerun CLI that ships with rerun-sdk (rerun_cli)."""
    return [sys.executable, "-m", "rerun_cli"]


def merge(parts: Sequence[Path], out: Path) -> Path:
    """Merge stage recordings into one file with ``rerun rrd merge`` (each recording stays
    its own: the viewer lists them by recording id). Written through a temporary name."""
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    cmd = [*rerun_cli(), "rrd", "merge", *map(str, parts), "-o", str(tmp)]
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    done = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if done.returncode != 0 or not tmp.exists():
        tmp.unlink(missing_ok=True)
        raise RuntimeError(f"rerun rrd merge failed ({done.returncode}): {done.stderr[-2000:]}")
    os.replace(tmp, out)
    return out


def rgb(values: np.ndarray, n: int | None = None) -> np.ndarray:
    """(M, 3) uint8 colours of integer labels ``values`` (M,) from matplotlib's tab10/tab20
    (label -1: grey)."""
    import matplotlib

    values = np.asarray(values, np.int64)
    n = int(values.max(initial=0)) + 1 if n is None else n
    cmap = matplotlib.colormaps["tab10" if n <= 10 else "tab20"]
    out = (np.asarray([cmap(v % cmap.N)[:3] for v in values]) * 255).astype(np.uint8)
    out = out.reshape(len(values), 3)
    out[values < 0] = 128
    return out
