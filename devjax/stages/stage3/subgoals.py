"""From what the robot saw of a demonstration to the states it must reach (paper Section
III-D, "Sequential subgoal emulation", and footnote 6).

- **Positions.** Each object's perceived centre per frame, a frame in which the camera did
  not see it as itself (``reliable_frames``: not at all, a visible part much smaller than
  usual, or joined with another object into one component) filled by interpolation between
  the frames around it that did (held before the first and after the last). An object
  never seen is an error.
- **Who moves.** An object moves when its perceived centre spans more than ``move_min``
  (a static object's centre wanders a few millimetres with the depth noise, and up to
  2 cm while the tutor's object hides part of it, which ``reliable_frames`` leaves out).
  Two objects moving at the same time are an error: the paper's tutors move one object at
  a time. Objects moved one after another
  are one demonstration: each subgoal is the whole scene.
- **Pauses** (segmentation.py) in the speed of the moving objects (the fastest of them,
  frame by frame); the last still run before the return is the goal display. With no pause,
  one random frame of the motion is the subgoal (footnote 6: the robot's feedback to the
  tutor), drawn from the caller's generator.
- **States.** S0 is the scene before the motion (the median of the frames before the first
  moving one), each subgoal the median over its pause's frames, Sg the median over the goal
  display; a random subgoal is its single frame. Medians, not means: a frame in which an
  object was half hidden is an outlier, not a shift.
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np

from devjax.perception.features import N_FEATURES, POSITION, SIZE, VISIBILITY
from devjax.stages.stage3.segmentation import (
    Pause,
    detect_pauses,
    goal_display,
    local_minimum_pauses,
    motion_span,
    object_speed,
)
from devjax.stages.stage3.watch import Watched

Kind = Literal["start", "pause", "random", "goal"]


class Segmentation(NamedTuple):
    """A demonstration as the robot parsed it.

    Fields:
      states: (G, K, 43) float32 S0, the subgoals, Sg (scene order).
      kinds: (G,) each state's origin: ``start``, ``pause``, ``random`` or ``goal``.
      frames: (G, 2) int64 the frames [a, b) each state is the median of.
      pauses: the detected pauses (frames).
      speed: (T,) float64 the speed the pauses were found in (m/s).
      movers: the objects that moved, in the order they started.
    """

    states: np.ndarray
    kinds: tuple[Kind, ...]
    frames: np.ndarray
    pauses: list[Pause]
    speed: np.ndarray
    movers: tuple[int, ...]


def filled_positions(features: np.ndarray) -> np.ndarray:
    """(T, K, 3) each object's perceived centre, a frame that did not see it
    (``reliable_frames``) filled by linear interpolation between the frames around it that
    did (before the first or after the last: that one's centre). An object hidden for a
    moment moved from where it was lost to where it came back: held in place instead, a
    moving object hidden for a second would read as a pause. ValueError for an object
    never seen or non-finite features."""
    f = np.asarray(features, np.float64)
    if f.ndim != 3 or f.shape[2] != N_FEATURES:
        raise ValueError(f"features must be (T, K, 43), got {f.shape}")
    if len(f) < 2:
        raise ValueError(f"a demonstration needs at least two frames, got {len(f)}")
    if not np.isfinite(f).all():
        bad = ~np.isfinite(f).all(axis=(1, 2))
        raise ValueError(
            f"features are not finite in {int(bad.sum())} frame(s), the first {int(np.argmax(bad))}"
        )
    seen = reliable_frames(f)  # (T, K)
    never = np.flatnonzero(~seen.any(axis=0))
    if len(never):
        raise ValueError(f"object(s) {never.tolist()} never seen in the demonstration")
    t = np.arange(len(f))
    out = np.empty(f.shape[:2] + (3,))
    for k in range(f.shape[1]):
        frames = np.flatnonzero(seen[:, k])
        centres = f[frames, k][:, POSITION]
        out[:, k] = np.stack([np.interp(t, frames, centres[:, j]) for j in range(3)], axis=1)
    return out


def reliable_frames(
    features: np.ndarray, min_share: float = 0.6, max_share: float = 1.6
) -> np.ndarray:
    """(T, K) bool: frames that saw each object as itself, well enough to place it:
    visible, with a bounding box (the product of its extents) between ``min_share`` and
    ``max_share`` of the object's median one. Smaller: a part hidden behind the tutor's
    object, the visible surface's centre centimetres off; larger: the tutor's object so
    near that the segmentation joined the two into one component (tests/test_subgoals.py
    builds both)."""
    f = np.asarray(features, np.float64)
    vis = f[:, :, VISIBILITY] > 0
    box = np.prod(np.maximum(f[:, :, SIZE], 1e-4), axis=2)  # (T, K)
    typical = np.array([np.median(box[vis[:, k], k]) if vis[:, k].any() else 0.0
                        for k in range(f.shape[1])])  # fmt: skip
    return vis & (box >= min_share * typical[None]) & (box <= max_share * typical[None])


def _span(pos: np.ndarray) -> float:
    """How far an object's centre travels: the largest extent of its 2nd-98th percentile
    box (a few outlier frames do not count)."""
    lo, hi = np.percentile(pos, [2, 98], axis=0)
    return float(np.max(hi - lo))


def segment(
    watched: Watched,
    *,
    threshold: float = 0.02,
    min_pause_s: float = 1.0,
    smooth_s: float = 0.5,
    move_min: float = 0.03,
    returns: bool = True,
    detector: str = "threshold",
    rng: np.random.Generator | None = None,
) -> Segmentation:
    """The start, the subgoals and the goal of one watched demonstration.

    Args:
      watched: what the robot saw (watch.py).
      threshold: the speed below which the object is still (m/s).
      min_pause_s: the pause threshold (s; the paper's 1 s).
      smooth_s: the mean filter's width (s).
      move_min: an object whose centre spans less than this (m) did not move.
      returns: the demonstration ends with the tutor moving the objects back (the paper's
        protocol): the last still run is the goal display.
      detector: ``threshold`` (the paper's pauses) or ``minima`` (each local minimum of
        the speed below ``threshold`` during the motion a one-frame subgoal, Fig. 20's
        analysis; the goal display is found as for ``threshold``).
      rng: draws the random subgoal of a demonstration without pauses.

    Raises ValueError for a demonstration in which nothing moves, two objects move at once,
    or the objects never come to rest at a goal.
    """
    f = np.asarray(watched.features, np.float32)
    dt = watched.dt
    pos = filled_positions(f)
    spans = np.array([_span(pos[:, k]) for k in range(pos.shape[1])])
    movers = np.flatnonzero(spans > move_min)
    if not len(movers):
        raise ValueError(
            f"no object moves in the demonstration (largest span {100 * spans.max():.1f} cm, "
            f"an object moves past {100 * move_min:.1f} cm)"
        )
    speeds = np.stack([object_speed(pos[:, k], dt, smooth_s) for k in movers])  # (n, T)
    busy = []
    for k, sp in zip(movers, speeds, strict=True):
        span = motion_span(sp, threshold)
        busy.append((int(k), span if span is not None else (0, 0)))
    busy.sort(key=lambda kv: kv[1][0])
    for (ka, (_, a1)), (kb, (b0, b1)) in zip(busy[:-1], busy[1:], strict=True):
        if b0 < a1:  # two objects' motions overlap in time
            raise ValueError(
                f"objects {ka} and {kb} move at once (frames {b0}-{min(a1, b1)}, "
                f"{b0 * dt:.1f}-{min(a1, b1) * dt:.1f} s): the tutor moves one object at a time"
            )
    speed = speeds.max(axis=0)
    span = motion_span(speed, threshold)
    if span is None:
        raise ValueError("the objects never move faster than the threshold")
    first, _ = span
    pauses = detect_pauses(speed, dt, threshold, min_pause_s, returns=returns)
    if detector == "minima":
        pauses = [Pause(i, i + 1, dt) for i in local_minimum_pauses(speed, dt, threshold)]
    elif detector != "threshold":
        raise ValueError(f"detector must be 'threshold' or 'minima', got {detector!r}")
    if returns:
        goal = goal_display(speed, dt, threshold, min_pause_s)
        if goal is None:
            raise ValueError("the demonstration shows no goal: the objects never rest "
                             f"{min_pause_s} s after moving")  # fmt: skip
        g0, g1 = goal.start, goal.end
    else:
        g0, g1 = span[1], len(speed)
        if g1 - g0 < 1:
            raise ValueError("the demonstration ends while the objects move: no goal shown")
    pauses = [p for p in pauses if p.end <= g0]  # the goal display is no subgoal
    windows = [(0, max(first, 1))]
    kinds: list[Kind] = ["start"]
    if pauses:
        windows += [(p.start, p.end) for p in pauses]
        kinds += ["pause"] * len(pauses)
    elif g0 - first > 2:
        rng = np.random.default_rng() if rng is None else rng
        i = int(rng.integers(first + 1, g0 - 1))
        windows.append((i, i + 1))
        kinds.append("random")
    windows.append((g0, g1))
    kinds.append("goal")
    states = np.stack([_median_state(f, pos, a, b) for a, b in windows])
    return Segmentation(states, tuple(kinds), np.array(windows, np.int64), pauses, speed,
                        tuple(k for k, _ in busy))  # fmt: skip


def _median_state(f: np.ndarray, pos: np.ndarray, a: int, b: int) -> np.ndarray:
    """(K, 43) the scene over frames [a, b): each object's median features over the frames
    that saw it (its filled position where none did, visibility 0)."""
    out = np.zeros(f.shape[1:], np.float32)
    for k in range(f.shape[1]):
        seen = f[a:b, k, VISIBILITY] > 0
        if seen.any():
            out[k] = np.median(f[a:b, k][seen], axis=0)
        else:
            out[k, POSITION] = pos[a, k]
    return out
