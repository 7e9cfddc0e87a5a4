"""The robot watches a demonstration: the tutor's object path rendered through the range
camera frame by frame, every object's features tracked by identity (paper Section III-D:
the robot "focuses only on the trajectory of the objects").

The tutor moves one object kinematically (tutor.py): no arm of the tutor is in the scene,
so each frame is a whole pose of the scene world (``SceneRunner.poses``: the other objects
where they stand, the robot's hand waiting beside the table) imaged by the runner's camera
with its depth noise, each frame with its own draws. The frames of one demonstration are
tracked with ``tracking.track_frames`` (a jitted scan) and its slots tied to the scene's
objects in the first frame (``sequences.match_objects``), so that feature row k is scene
object k in every frame.

What the robot cannot see stays unseen: a slot whose object is hidden or out of view reads
visibility 0 in that frame (segmentation.py fills its position from the last frame that saw
it). A tutor's path through another object is a ValueError (``check_overlaps``), as a real
one cannot be demonstrated.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from devjax.perception.tracking import track_frames
from devjax.stages.sequences import SceneRunner, match_objects
from devjax.stages.stage3.tutor import Demonstration


class Watched(NamedTuple):
    """What the robot saw of one demonstration.

    Fields:
      features: (T, K, 43) float32 each scene object's perceived features in each frame
        (scene order; visibility 0 where the camera did not see it).
      dt: seconds between frames.
      actor: the scene object the tutor moved (ground truth, for tests and reports; the
        robot's segmentation does not read it).
    """

    features: np.ndarray
    dt: float
    actor: int


_track = jax.jit(jax.vmap(track_frames))


def demonstration_centres(centres: np.ndarray, actor: int, demo: Demonstration) -> np.ndarray:
    """(T, K, 3) every object's centre in every frame: the scene's ``centres`` (K, 3; NaN z:
    on the table) with the moved object's replaced by the demonstration's path."""
    c = np.asarray(centres, np.float64)
    frames = np.repeat(c[None], len(demo.positions), axis=0)
    frames[:, actor] = demo.positions
    return frames


def watch(
    runner: SceneRunner,
    scene_index: Sequence[int],
    centres: np.ndarray,
    actor: Sequence[int],
    demos: Sequence[Demonstration],
    *,
    require_seen: bool = True,
) -> list[Watched | None]:
    """Render and perceive D demonstrations at once.

    Args:
      runner: the scene runner whose worlds, camera and perception the robot watches with.
      scene_index: (D,) each demonstration's scene (a row of the runner's scene table).
      centres: (D, K, 3) the objects' centres before the demonstration (NaN z: on the
        table); the moved object's is replaced by its path.
      actor: (D,) the object each tutor moves.
      demos: D demonstrations (tutor.demonstrate), of any lengths.
      require_seen: a demonstration whose first frame does not show every object (one
        hidden behind another, or so near it that the two are one component) is a
        ValueError; False: its entry is None (the robot could not tell what it watched).

    Returns:
      one ``Watched`` per demonstration (or None, above).
    """
    scene_index = np.asarray(scene_index, np.int64)
    actor = np.asarray(actor, np.int64)
    centres = np.asarray(centres, np.float64)
    d = len(demos)
    if scene_index.shape != (d,) or actor.shape != (d,) or centres.shape[:1] != (d,):
        raise ValueError(
            f"scene_index, actor and centres must have one row per demonstration ({d}), got "
            f"{scene_index.shape}, {actor.shape}, {centres.shape}"
        )
    for i, demo in enumerate(demos):
        p = np.asarray(demo.positions)
        if p.ndim != 2 or p.shape[1] != 3 or len(p) < 2:
            raise ValueError(f"demonstration {i}: positions must be (T >= 2, 3), got {p.shape}")
        if not np.isfinite(p).all():
            raise ValueError(f"demonstration {i}: the tutor's path is not finite")
        if not 0 <= actor[i] < runner.k:
            raise ValueError(f"demonstration {i}: actor {actor[i]} is not an object of the scene")
    lengths = [len(demo.positions) for demo in demos]
    frames = np.concatenate([demonstration_centres(centres[i], int(actor[i]), demo)
                             for i, demo in enumerate(demos)])  # fmt: skip
    rows = np.repeat(scene_index, lengths)
    q = runner.poses(rows, frames)
    image = runner.look(rows, q)  # (sum T, M, 43)
    # One tracking call for all: each demonstration padded to the longest with its last
    # frame (one compiled shape), the padding cut afterwards.
    t_max = max(lengths)
    starts = np.r_[0, np.cumsum(lengths)[:-1]]
    pad = np.stack([image[np.minimum(s + np.arange(t_max), s + n - 1)]
                    for s, n in zip(starts, lengths, strict=True)])  # fmt: skip
    tracked = np.asarray(_track(jnp.asarray(pad)))  # (D, T_max, M, 43)
    truth = q[:, runner.index.objects_qpos[:, None] + np.arange(3)]  # (sum T, K, 3)
    out = []
    for i, (s, n) in enumerate(zip(starts, lengths, strict=True)):
        slot_of, missing = match_objects(truth[s], tracked[i, 0])
        if missing and not require_seen:
            out.append(None)
            continue
        if missing:
            raise ValueError(
                f"demonstration {i}: the camera does not see object(s) {missing} in the first "
                "frame (hidden, or off the table)"
            )
        out.append(Watched(tracked[i, :n][:, slot_of], float(demos[i].dt), int(actor[i])))
    return out
