"""The exploration dataset: one .npz of arrays and a JSON sidecar (DESIGN.md, Contracts).

Arrays (N executions, T = 200 control steps):
  init, target, end (N, 3) float32; close, open (N,) float32 (close is the moment the hand
  actually closed, -1 if never); tactile (N, T, 2) bool; tactile_compact (N, 16) int32;
  obj_traj (N, T, 7) float32; hand_traj (N, T, 3) float32; obj_final (N, 7) float32 (after the
  scene settles); origin (N, 3) float32 object centre at the start; object (N,) int32 into the
  sidecar's ``objects``; rerun_of (N,) int32 (-1, or the execution this one re-runs with
  the hand opening); pattern (N,) int32 (tactile.Pattern, from physics); diverged (N,) bool.
Perception (perception/observe.py; absent when the sidecar's ``perceived`` is false):
visible (N, T) bool; feat_before, feat_after (N, 43) float32 (perception/features.py:
visibility, centre, size, shape); NaN rows for diverged executions.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

ARRAY_NAME = "explore.npz"
SIDECAR_NAME = "explore.json"

REQUIRED = (
    "init",
    "target",
    "end",
    "close",
    "open",
    "tactile",
    "tactile_compact",
    "obj_traj",
    "hand_traj",
    "obj_final",
    "origin",
    "object",
    "rerun_of",
    "pattern",
    "diverged",
)
PERCEPTION = ("visible", "feat_before", "feat_after")


def ensure_writable_dir(path: str | os.PathLike) -> Path:
    """Create ``path`` if needed and check a file can be written in it; ValueError otherwise."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=p, prefix=".probe-"):
            pass
    except OSError as e:
        raise ValueError(f"output folder {str(p)!r} is not writable: {e.strerror or e}") from None
    return p


def _atomic_write(path: Path, write) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def save(out_dir: str | os.PathLike, arrays: dict[str, np.ndarray], meta: dict) -> Path:
    """Write the dataset atomically into ``out_dir``; returns the .npz path."""
    required = REQUIRED + (PERCEPTION if meta.get("perceived", True) else ())
    missing = [k for k in required if k not in arrays]
    if missing:
        raise ValueError(f"dataset is missing arrays: {missing}")
    out = ensure_writable_dir(out_dir)
    npz = out / ARRAY_NAME

    def write_npz(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)

    _atomic_write(npz, write_npz)
    _atomic_write(
        out / SIDECAR_NAME,
        lambda tmp: tmp.write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n"),
    )
    return npz


def load(out_dir: str | os.PathLike) -> tuple[dict[str, np.ndarray], dict]:
    """(arrays, sidecar) of the dataset in ``out_dir``; ValueError naming the file that
    cannot be read."""
    out = Path(out_dir)
    try:
        with np.load(out / ARRAY_NAME) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as e:
        raise ValueError(f"{out / ARRAY_NAME}: not a readable dataset ({e})") from None
    try:
        meta = json.loads((out / SIDECAR_NAME).read_text())
    except (OSError, ValueError) as e:
        raise ValueError(f"{out / SIDECAR_NAME}: not a readable sidecar ({e})") from None
    return arrays, meta
