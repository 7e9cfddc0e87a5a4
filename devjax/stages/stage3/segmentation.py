"""Finding the pauses of a demonstration ("motionese", paper Sections III-D, IV-C and VI).

The robot watches the tutor move an object and sees its perceived centre once per camera
frame. From those positions:

- ``object_speed``: the object's speed, smoothed with a mean filter (the paper: "the speed
  trajectory is computed and smoothed with mean filter"). The positions are mean-filtered
  before they are differenced as well: the speed of a noisy position is biased upwards
  (|noise| is positive), and a mean filter of the speed alone keeps that bias, which at a
  camera's frame rate is larger than a slow tutor's speed.
- ``detect_pauses``: the paper's mechanism, a run of frames below a speed threshold that
  lasts at least the pause threshold (1 s, Section VI); the last such run before the
  return is the goal display (``goal_display``). The speed threshold (2 cm/s here;
  the paper gives none) must stand above the noise floor of the smoothed speed: on
  synthetic 20 Hz demonstrations with two pauses, a perceived centre jittering by 2 mm a
  frame gives a resting speed under 1 cm/s and every pause (50 of 50 seeds), 5 mm gives
  2 cm/s and a boundary F1 of 0.76, 1 cm hides every pause (tests/test_segmentation.py
  builds such demonstrations). The rest before the motion starts
  (the initial display) and after it ends (the goal display, then the return) are not
  pauses: a pause lies between two moving frames.
- ``local_minimum_pauses``: the Fig. 20 analysis, local minima of the smoothed speed below
  the threshold, for comparison.
- ``boundary_f1``: detected against known pauses, each pause's start and end a boundary,
  matched one to one within a tolerance.

scipy.ndimage's uniform filter is the mean filter (edges: nearest), and
scipy.signal.argrelmin finds the local minima. Everything here is one demonstration in
NumPy: a demonstration is a few hundred frames.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.optimize import linear_sum_assignment
from scipy.signal import argrelmin


class Pause(NamedTuple):
    """Frames [start, end) of one pause and its duration (s)."""

    start: int
    end: int
    seconds: float


def _check(positions: np.ndarray, dt: float) -> np.ndarray:
    p = np.asarray(positions, np.float64)
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise ValueError(f"positions must be (T, 3) (or (T, 2)), got {p.shape}")
    if len(p) < 2:
        raise ValueError(f"a demonstration needs at least two frames, got {len(p)}")
    bad = ~np.isfinite(p).all(axis=1)
    if bad.any():
        raise ValueError(
            f"positions are not finite at {int(bad.sum())} frame(s), the first "
            f"{int(np.argmax(bad))} (an object out of view: fill or cut those frames first)"
        )
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be > 0 s, got {dt}")
    return p


def object_speed(positions: np.ndarray, dt: float, smooth_s: float = 0.5) -> np.ndarray:
    """(T,) float64 speed (m/s) of one object over T frames ``dt`` seconds apart: the
    positions (T, 3) mean-filtered over ``smooth_s`` seconds, differenced (central, one-sided
    at the ends), and the speed mean-filtered over ``smooth_s`` again."""
    p = _check(positions, dt)
    w = max(1, int(round(smooth_s / dt)))
    smooth = uniform_filter1d(p, w, axis=0, mode="nearest")
    v = np.gradient(smooth, dt, axis=0)
    return uniform_filter1d(np.linalg.norm(v, axis=1), w, mode="nearest")


def motion_span(speed: np.ndarray, threshold: float = 0.02) -> tuple[int, int] | None:
    """Frames [first, last + 1) from the first to the last frame at or above ``threshold``
    (None when none is)."""
    moving = np.flatnonzero(speed >= threshold)
    return (int(moving[0]), int(moving[-1]) + 1) if len(moving) else None


def detect_pauses(
    speed: np.ndarray,
    dt: float,
    threshold: float = 0.02,
    min_pause_s: float = 1.0,
    returns: bool = True,
) -> list[Pause]:
    """The pauses of a demonstration: runs of frames whose ``speed`` (T,) is below
    ``threshold`` (m/s) for at least ``min_pause_s`` seconds, between the first and the last
    moving frame. With ``returns`` (the paper's protocol: the tutor moves the object back
    after the goal display) the last such run is the goal display, not a pause
    (``goal_display``). [] when the object never moves or never stops long enough."""
    speed = np.asarray(speed, np.float64)
    if min_pause_s < 0 or threshold <= 0:
        raise ValueError("threshold must be > 0 and min_pause_s >= 0")
    span = motion_span(speed, threshold)
    if span is None:
        return []
    first, last = span
    still = np.r_[False, speed[first:last] < threshold, False]
    edges = np.flatnonzero(np.diff(still.astype(np.int8)))
    out = []
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        seconds = (b - a) * dt
        if seconds >= min_pause_s:
            out.append(Pause(first + int(a), first + int(b), float(seconds)))
    return out[:-1] if returns else out


def goal_display(
    speed: np.ndarray, dt: float, threshold: float = 0.02, min_pause_s: float = 1.0
) -> Pause | None:
    """The goal display of a demonstration that ends with the return: the last run below
    ``threshold`` of at least ``min_pause_s`` between moving frames (None if there is
    none)."""
    runs = detect_pauses(speed, dt, threshold, min_pause_s, returns=False)
    return runs[-1] if runs else None


def local_minimum_pauses(
    speed: np.ndarray, dt: float, threshold: float = 0.02, order_s: float = 0.5
) -> list[int]:
    """Frames of the local minima of ``speed`` (T,) below ``threshold`` between the first
    and last moving frame (the Fig. 20 analysis): a minimum over ``order_s`` seconds on each
    side (scipy.signal.argrelmin); plateaus give their first frame."""
    speed = np.asarray(speed, np.float64)
    span = motion_span(speed, threshold)
    if span is None:
        return []
    order = max(1, int(round(order_s / dt)))
    # Ties (a plateau of equal values) are no minimum to argrelmin: nudge by frame index.
    nudged = speed + 1e-12 * np.arange(len(speed))
    minima = argrelmin(nudged, order=order, mode="clip")[0]
    first, last = span
    return [int(i) for i in minima if first <= i < last and speed[i] < threshold]


def boundary_f1(
    detected: list[Pause], truth: list[tuple[float, float]], dt: float, tolerance_s: float = 0.5
) -> float:
    """F1 of pause boundaries: every pause gives two (its start and end times, s), detected
    ones from frames (``dt`` apart), true ones as given; matched one to one (nearest first,
    by linear assignment) when within ``tolerance_s``. 1.0 when both are empty."""
    det = np.array([t for p in detected for t in (p.start * dt, p.end * dt)], np.float64)
    tru = np.array([t for pair in truth for t in pair], np.float64)
    if not len(det) and not len(tru):
        return 1.0
    if not len(det) or not len(tru):
        return 0.0
    cost = np.abs(det[:, None] - tru[None])
    rows, cols = linear_sum_assignment(cost)
    hits = int((cost[rows, cols] <= tolerance_s).sum())
    precision, recall = hits / len(det), hits / len(tru)
    return 0.0 if hits == 0 else 2 * precision * recall / (precision + recall)
