"""A tutor's demonstration as the object's path (paper Sections III-D and IV-C, Fig. 15):
the tutor moves one object kinematically (no arm of the tutor in the scene), following the
paper's protocol: show the initial arrangement, perform the action, hold the goal
arrangement, move the object back.

A demonstration's style (``DemoStyle``) is its path (straight, a low arc, a triangle, a
vertical rectangle: up, over, down), the motion's duration, its amplitude (the height of the
arc, the triangle's apex or the rectangle's lift), pauses at the path's corners (or, on the
straight line and the arc, at equal fractions of it), corner rounding and hand tremor.
``demonstrate`` gives the object's centre at every camera frame and the ground truth (the
pauses' times, the displays), which tests and the pause detector's F1 read; the robot sees
only the rendered frames.
"""

from __future__ import annotations

import dataclasses
from typing import Literal, NamedTuple

import numpy as np
from scipy.ndimage import gaussian_filter1d

Path = Literal["straight", "arc", "triangle", "rectangle"]
Plane = Literal["vertical", "horizontal"]
# Which way a path bends: up, or (horizontal) towards the tutor, who faces the robot across
# the table (+x).
BEND = {"vertical": np.array([0.0, 0.0, 1.0]), "horizontal": np.array([1.0, 0.0, 0.0])}
# Interior corners of each path, where its pauses go (the arc and the line have none: their
# pauses are spread along them).
CORNERS = {"straight": 0, "arc": 0, "triangle": 1, "rectangle": 2}


@dataclasses.dataclass(frozen=True)
class DemoStyle:
    """How a tutor demonstrates. Lengths in metres, times in seconds.

    Attributes:
      path: the path's shape.
      duration: the motion from start to goal, pauses excluded.
      height: the arc's or the triangle's apex off the straight line, the rectangle's lift.
      plane: the path bends up (``vertical``) or along the table towards the tutor
        (``horizontal``: around an object rather than over it, the paper's first Task 3
        demonstration, Fig. 15a).
      pauses: pauses during the motion (at most the path's corners for the triangle and the
        rectangle; any number for the line and the arc, at equal fractions).
      pause_s: each pause's length.
      rounding: corners rounded over this long (a Gaussian of the moving path; 0: sharp).
      tremor: the standard deviation of the hand's tremor (band-limited noise, ~0.1 s).
      display_s: the initial and the goal displays (the object still; longer than the
        robot's pause threshold with the mean filter's width to spare, or the goal display
        is not told from the last pause: the paper's tutors held the arrangements, and
        longer pauses before and after an action are motionese's, Section II).
      return_s: moving the object back to its start after the goal display (along the
        path, reversed, without pauses: not through what the path went around).
    """

    path: Path = "arc"
    duration: float = 4.0
    height: float = 0.03
    plane: Plane = "vertical"
    pauses: int = 0
    pause_s: float = 1.2
    rounding: float = 0.0
    tremor: float = 0.0
    display_s: float = 2.0
    return_s: float = 1.5

    def __post_init__(self) -> None:
        if self.path not in CORNERS:
            raise ValueError(f"path must be one of {sorted(CORNERS)}, got {self.path!r}")
        if self.plane not in BEND:
            raise ValueError(f"plane must be one of {sorted(BEND)}, got {self.plane!r}")
        for name in ("duration", "pause_s", "display_s", "return_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0 s, got {getattr(self, name)}")
        for name in ("height", "rounding", "tremor"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        corners = CORNERS[self.path]
        if self.pauses < 0 or (corners and self.pauses > corners):
            raise ValueError(
                f"a {self.path} takes 0 to {corners or 'any number of'} pauses, got {self.pauses}"
            )


class Demonstration(NamedTuple):
    """The object's centre at every frame and what the tutor did.

    Fields:
      positions: (T, 3) float64 the demonstrated object's centre, frame by frame.
      dt: seconds between frames.
      pauses: the pauses' (start, end) times (s).
      motion: (start, end) time of the action (from leaving the initial display to
        reaching the goal).
      goal: (start, end) time of the goal display.
    """

    positions: np.ndarray
    dt: float
    pauses: list[tuple[float, float]]
    motion: tuple[float, float]
    goal: tuple[float, float]


def _waypoints(style: DemoStyle, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    up = style.height * BEND[style.plane]
    if style.path == "straight":
        return np.stack([start, goal])
    if style.path == "triangle":
        return np.stack([start, 0.5 * (start + goal) + up, goal])
    if style.path == "rectangle":
        return np.stack([start, start + up, goal + up, goal])
    u = np.linspace(0.0, 1.0, 33)  # the arc: a parabola through the apex, finely sampled
    return start + u[:, None] * (goal - start) + (4 * u * (1 - u))[:, None] * up


def _minjerk(n: int) -> np.ndarray:
    u = np.arange(1, n + 1) / n
    return 10 * u**3 - 15 * u**4 + 6 * u**5


def _path_points(waypoints: np.ndarray, n: int) -> np.ndarray:
    """(n, 3) points along the polyline at minimum-jerk arc length (rest to rest)."""
    seg = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    cum = np.r_[0.0, np.cumsum(seg)]
    s = _minjerk(n) * cum[-1]
    return np.stack([np.interp(s, cum, waypoints[:, k]) for k in range(3)], axis=1)


def demonstrate(
    style: DemoStyle,
    start,
    goal,
    dt: float = 0.05,
    rng: np.random.Generator | None = None,
) -> Demonstration:
    """The object's path from ``start`` to ``goal`` (3,) under ``style``, ``dt`` s a frame:
    initial display, the motion (its pauses included), goal display, the return."""
    if not dt > 0:
        raise ValueError(f"dt must be > 0 s, got {dt}")
    start, goal = (np.asarray(p, np.float64) for p in (start, goal))
    if start.shape != (3,) or goal.shape != (3,):
        raise ValueError("start and goal must be (3,) positions")
    way = _waypoints(style, start, goal)
    # The motion between stops, each piece's time proportional to its length: the first
    # ``pauses`` corners, or, on the line and the arc, equal fractions of their length.
    if CORNERS[style.path]:
        stops = list(range(1, len(way) - 1))[: style.pauses]
    else:
        way = np.r_[start[None], _path_points(way, 400 * (style.pauses + 1) + 1)]
        stops = np.linspace(0, len(way) - 1, style.pauses + 2).round().astype(int)[1:-1].tolist()
    bounds = [0, *stops, len(way) - 1]
    pieces = [way[a : b + 1] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    lengths = np.array([np.linalg.norm(np.diff(p, axis=0), axis=1).sum() for p in pieces])
    share = lengths / max(lengths.sum(), 1e-12)
    hold = int(round(style.display_s / dt))
    m = int(round(style.pause_s / dt))
    frames = [np.repeat(start[None], hold, axis=0)]
    k = hold  # frames so far
    pauses, moving = [], []  # pauses in frames [a, b); moving stretches in frames [a, b)
    for i, (piece, f) in enumerate(zip(pieces, share, strict=True)):
        n = max(2, int(round(f * style.duration / dt)))
        frames.append(_path_points(piece, n))
        moving.append((k, k + n))
        k += n
        if i < len(pieces) - 1:
            frames.append(np.repeat(frames[-1][-1:], m, axis=0))
            pauses.append((k, k + m))
            k += m
    frames.append(np.repeat(goal[None], hold, axis=0))
    back = int(round(style.return_s / dt))
    frames.append(_path_points(way[::-1], max(2, back)))  # back the way it came
    frames.append(np.repeat(start[None], hold // 2 or 1, axis=0))
    pos = np.concatenate(frames)
    if style.rounding > 0:  # round the corners of each moving stretch, its ends kept
        sigma = style.rounding / dt
        for a, b in moving:
            seg = pos[a:b]
            smooth = gaussian_filter1d(seg, sigma, axis=0, mode="nearest")
            w = np.minimum(np.arange(len(seg)), np.arange(len(seg))[::-1]) / max(sigma, 1e-9)
            blend = np.clip(w, 0, 1)[:, None]
            pos[a:b] = (1 - blend) * seg + blend * smooth
    if style.tremor > 0:
        rng = np.random.default_rng() if rng is None else rng
        noise = gaussian_filter1d(rng.normal(size=pos.shape), 0.1 / dt, axis=0)
        pos = pos + style.tremor * noise / max(noise.std(), 1e-12)
        # The table holds the object up: a trembling hand does not press it through.
        pos[:, 2] = np.maximum(pos[:, 2], min(start[2], goal[2]))
    seconds = [(a * dt, b * dt) for a, b in pauses]
    return Demonstration(pos, dt, seconds, (hold * dt, k * dt), (k * dt, (k + hold) * dt))
