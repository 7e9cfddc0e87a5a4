"""The batch contract: what a batch of swipes is on its way in (``Swipes``) and what it is
once an engine has run it (``Batch``). Every layer above the engine reads these two types
and nothing of an engine's internals.

Axes: N swipes, T control steps, F finger and thumb joints, K objects in a world, nq the
world's qpos size.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from devjax.world.scene import WorldIndex
from devjax.world.swipe import SwipeParams, check_swipe_params, stack_params, take_params


@dataclasses.dataclass(frozen=True)
class Swipes:
    """N swipes to run: in which world, on which of its objects, how, and from what state.
    Checked once, here.

    A swipe starts either from rest (``start`` None: the hand open at ``origin + init``,
    the world's one object upright at ``origin``) or from a given whole pose (``start``: a
    step of a sequence, a scene of several objects), at rest, with the hand open or closed
    (``hand_closed``: an object in the hand stays there).

    Attributes:
      object_index: (N,) int64 index into the object table (of objects or scenes) of the
        engine that runs them.
      params: batched swipe parameters (N).
      origin: (N, 3) float64 the acted-on object's centre (world) at the start, from which
        the offsets are measured (without ``start``, the object rests on the table there).
      actor: (N,) int64 which of the world's K objects the swipe acts on (its trajectory is
        recorded); default 0.
      start: (N, nq) float64 the whole start pose, or None.
      hand_closed: (N,) bool the hand starts closed (its controller then counts as closed
        from the start, ``close`` 0); default False.
    """

    object_index: np.ndarray
    params: SwipeParams
    origin: np.ndarray
    actor: np.ndarray | None = None
    start: np.ndarray | None = None
    hand_closed: np.ndarray | None = None

    def __post_init__(self) -> None:
        index = np.asarray(self.object_index)
        if index.ndim != 1 or not np.issubdtype(index.dtype, np.integer):
            raise ValueError(f"object_index must be a 1-D integer array, got {index.dtype}")
        check_swipe_params(self.params)
        origin = np.asarray(self.origin, np.float64)
        n = len(index)
        if origin.shape != (n, 3) or len(self.params.init) != n:
            raise ValueError(
                f"object_index, params and origin disagree on N: {n}, "
                f"{len(self.params.init)}, {origin.shape}"
            )
        if n and index.min() < 0:
            raise ValueError("object_index out of range of the object table")
        if not np.isfinite(origin).all():
            raise ValueError("origin must be finite")
        actor = np.zeros(n, np.int64) if self.actor is None else np.asarray(self.actor)
        if actor.shape != (n,) or not np.issubdtype(actor.dtype, np.integer):
            raise ValueError(f"actor must be ({n},) integers, got {actor.dtype} {actor.shape}")
        if n and actor.min() < 0:
            raise ValueError(f"actor[{int(np.argmin(actor))}] = {int(actor.min())} is negative")
        closed = np.zeros(n, bool) if self.hand_closed is None else np.asarray(self.hand_closed)
        if closed.shape != (n,) or closed.dtype != bool:
            raise ValueError(f"hand_closed must be ({n},) bool, got {closed.dtype} {closed.shape}")
        if self.start is not None:
            start = np.asarray(self.start, np.float64)
            if start.ndim != 2 or len(start) != n:
                raise ValueError(f"start must be (N, nq) with N = {n}, got {start.shape}")
            if not np.isfinite(start).all():
                raise ValueError(
                    f"start[{int(np.argmax(~np.isfinite(start).all(1)))}] is not finite"
                )
            object.__setattr__(self, "start", start)
        object.__setattr__(self, "object_index", index.astype(np.int64))
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "actor", actor.astype(np.int64))
        object.__setattr__(self, "hand_closed", closed)

    def __len__(self) -> int:
        return len(self.object_index)

    def check_objects(self, n_objects: int, index: WorldIndex | None = None) -> None:
        """ValueError unless every object index is in an object table of ``n_objects`` and,
        given the world's ``index``, every actor is one of its K objects."""
        if len(self) and self.object_index.max() >= n_objects:
            raise ValueError("object_index out of range of the object table")
        if index is None or not len(self):
            return
        k = index.n_objects
        if self.actor.max() >= k:
            i = int(np.argmax(self.actor >= k))
            raise ValueError(
                f"actor[{i}] = {int(self.actor[i])} is out of range: the world holds {k} object(s)"
            )

    def take(self, rows) -> Swipes:
        """The swipes at ``rows`` (indices or a slice)."""
        return Swipes(
            self.object_index[rows],
            take_params(self.params, rows),
            self.origin[rows],
            self.actor[rows],
            None if self.start is None else self.start[rows],
            self.hand_closed[rows],
        )

    @staticmethod
    def concatenate(parts: Sequence[Swipes]) -> Swipes:
        """The swipes of several batches, in order (all with start poses or none)."""
        starts = [p.start for p in parts]
        if any(s is None for s in starts) and not all(s is None for s in starts):
            raise ValueError("batches with and without start poses cannot be concatenated")
        return Swipes(
            np.concatenate([p.object_index for p in parts]),
            stack_params(*(p.params for p in parts)),
            np.concatenate([p.origin for p in parts]),
            np.concatenate([p.actor for p in parts]),
            None if starts[0] is None else np.concatenate(starts),
            np.concatenate([p.hand_closed for p in parts]),
        )


def start_poses(qpos0: np.ndarray, index: WorldIndex, swipes: Swipes) -> np.ndarray:
    """(N, nq) float64 start poses: ``swipes.start`` when given, else the reference point
    at origin + init, hand open, the one object upright at rest at origin.

    Args:
      qpos0: (nq,) the model's default pose (the same for every object: the object's part
        is overwritten).
      index: addresses into qpos.
      swipes: the N swipes.
    """
    nq = len(qpos0)
    if swipes.start is not None:
        if swipes.start.shape[1] != nq:
            raise ValueError(f"start poses have {swipes.start.shape[1]} values, the world {nq}")
        return swipes.start.copy()
    if index.n_objects > 1:
        raise ValueError(
            f"a world of {index.n_objects} objects starts from given poses (Swipes.start, "
            "e.g. from devjax.world.scene_start)"
        )
    origin = swipes.origin
    q = np.tile(np.asarray(qpos0, np.float64), (len(origin), 1))
    q[:, index.mount_qpos] = origin + np.asarray(swipes.params.init, np.float64)
    q[:, index.flex_qpos] = index.flex_open
    q[:, index.object_qpos : index.object_qpos + 3] = origin
    q[:, index.object_qpos + 3 : index.object_qpos + 7] = (1.0, 0.0, 0.0, 0.0)
    return q


@dataclasses.dataclass(frozen=True)
class Rollouts:
    """What the physics of N swipes produced (numpy arrays).

    Rows of a diverged world are NaN (trajectories, final pose); its tactile row is what
    was sensed before it diverged and should not be used.

    Attributes:
      tactile: (N, T, 2) bool palm / finger contact in each control interval.
      obj_traj: (N, T, 7) float32 object position and quaternion after each interval.
      hand_traj: (N, T, 3) float32 reference-point position after each interval (the
        mount's qpos).
      flex_traj: (N, T, F) float32 finger and thumb joint angles after each interval
        (WorldIndex.flex_qpos order): with obj_traj and hand_traj, the whole pose, which
        perception renders the scene from.
      obj_final: (N, 7) float32 object pose after the settling time that follows the swipe.
      qpos_final: (N, nq) float32 the whole pose after the settling time.
      close: (N,) float32 trajectory fraction at which the hand closed, or -1 (0 for a
        swipe that started with the hand closed).
      diverged: (N,) bool.
      hand_closed: (N,) bool the hand is closed at the end (told to close, never to open).
      touching: (N, K) bool each object touches the hand at the end of the settling time
        (the touch sense of the world, any zone): with ``hand_closed``, the object in the
        hand.

    ``obj_traj`` and ``obj_final`` are the acted-on object's (``Swipes.actor``); the other
    objects' final poses are in ``qpos_final``.
    """

    tactile: np.ndarray
    obj_traj: np.ndarray
    hand_traj: np.ndarray
    flex_traj: np.ndarray
    obj_final: np.ndarray
    qpos_final: np.ndarray
    close: np.ndarray
    diverged: np.ndarray
    hand_closed: np.ndarray
    touching: np.ndarray

    @staticmethod
    def concatenate(parts: Sequence[Rollouts]) -> Rollouts:
        """The rollouts of several batches, in order."""
        fields = zip(*(dataclasses.astuple(p) for p in parts), strict=True)
        return Rollouts(*(np.concatenate(f) for f in fields))

    def take(self, rows) -> Rollouts:
        """The rollouts at ``rows`` (indices or a slice)."""
        return Rollouts(*(a[rows] for a in dataclasses.astuple(self)))

    def quarantine(self) -> Rollouts:
        """The same rollouts with every diverged world's trajectories and poses set to NaN."""
        bad = self.diverged

        def nan_where_bad(a: np.ndarray) -> np.ndarray:
            return np.where(bad.reshape((-1,) + (1,) * (a.ndim - 1)), np.nan, a).astype(np.float32)

        names = ("obj_traj", "hand_traj", "flex_traj", "obj_final", "qpos_final")
        return dataclasses.replace(self, **{k: nan_where_bad(getattr(self, k)) for k in names})


@dataclasses.dataclass(frozen=True)
class Batch:
    """N swipes an engine has run: the one object perception and the stages read.

    Attributes:
      swipes: what was run (object, parameters, origin).
      qpos_start: (N, nq) float64 the start pose of every world, as the engine built it.
      rollouts: what the physics produced.
    """

    swipes: Swipes
    qpos_start: np.ndarray
    rollouts: Rollouts

    def __post_init__(self) -> None:
        n = len(self.swipes)
        if self.qpos_start.shape[0] != n or self.rollouts.diverged.shape[0] != n:
            raise ValueError(
                f"a batch of {n} swipes holds {self.qpos_start.shape[0]} start poses and "
                f"{self.rollouts.diverged.shape[0]} rollouts"
            )

    def __len__(self) -> int:
        return len(self.swipes)

    @property
    def executed_params(self) -> SwipeParams:
        """The parameters as executed: ``close`` is when the hand actually closed (the grasp
        reflex may close it before, or without, a commanded close), -1 if never."""
        return self.swipes.params._replace(close=self.rollouts.close)

    def take(self, rows) -> Batch:
        """The swipes at ``rows`` (indices or a slice)."""
        return Batch(self.swipes.take(rows), self.qpos_start[rows], self.rollouts.take(rows))

    @staticmethod
    def concatenate(parts: Sequence[Batch]) -> Batch:
        """The swipes of several batches, in order."""
        return Batch(
            Swipes.concatenate([p.swipes for p in parts]),
            np.concatenate([p.qpos_start for p in parts]),
            Rollouts.concatenate([p.rollouts for p in parts]),
        )
