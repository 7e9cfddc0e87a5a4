"""What every engine's ``run`` does around its physics: check the swipes against its
object table, build the start poses, cut the batch into chunks of at most ``batch``
worlds, and put the chunks' rollouts back together into one ``Batch``.

This is the one place where a batch is cut: an engine implements ``_run_chunk`` for one
chunk and never sees more than ``batch`` worlds at once.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Sequence

import mujoco
import numpy as np

from devjax.engine.batch import Batch, Rollouts, Swipes, start_poses
from devjax.world.scene import Scene, WorldConfig, WorldIndex, scene_objects

# Any joint speed above this (m/s or rad/s) means a world has blown up, on either engine.
MAX_SPEED = 1e3


def object_table(objects: Sequence[Scene]) -> tuple[Scene, ...]:
    """An engine's object table, checked: at least one entry, every entry one object or a
    scene of the same number of objects K (one world structure for the batch)."""
    table = tuple(objects)
    if not table:
        raise ValueError("an engine needs at least one object")
    sizes = {len(scene_objects(o)) for o in table}
    if len(sizes) != 1:
        raise ValueError(
            f"every world of an engine holds the same number of objects, got {sorted(sizes)}"
        )
    return table


class Engine(abc.ABC):
    """What both engines are: built for one world and one object table (objects, or scenes
    of K objects each: world/scene.py's ``Scene``), they run batches of swipes (``run``,
    here: everything but the physics) and are closed after use (a context manager).
    Subclasses set ``cfg``, ``objects``, ``batch``, ``models`` and
    ``index`` and implement ``_run_chunk``."""

    name: str
    cfg: WorldConfig
    objects: tuple[Scene, ...]
    batch: int
    models: Sequence[mujoco.MjModel]
    index: WorldIndex

    @abc.abstractmethod
    def _run_chunk(self, swipes: Swipes, qpos: np.ndarray, settle_steps: int) -> Rollouts:
        """The rollouts of one chunk of at most ``batch`` worlds from start poses (n, nq)."""

    def run(
        self,
        swipes: Swipes,
        *,
        settle_steps: int = 25,
        initial_qpos_hook: Callable[[np.ndarray], np.ndarray] | None = None,
        progress: Callable[[int], None] | None = None,
    ) -> Batch:
        """Run N swipes, ``batch`` worlds at a time.

        Args:
          swipes: the swipes; their object indices refer to this engine's object table.
          settle_steps: control intervals after the swipe, hand held still, before the
            final pose is read (the scene comes to rest).
          initial_qpos_hook: test hook ``f(qpos) -> qpos`` applied to the (N, nq) start poses.
          progress: called with the number of swipes each finished chunk held.
        """
        swipes.check_objects(len(self.objects), self.index)
        if settle_steps < 0:
            raise ValueError("settle_steps must be >= 0")
        qpos = start_poses(self.models[0].qpos0, self.index, swipes)
        if initial_qpos_hook is not None:
            qpos = initial_qpos_hook(qpos)
        parts = []
        for start in range(0, len(swipes), self.batch):
            rows = slice(start, start + self.batch)
            part = swipes.take(rows)
            parts.append(self._run_chunk(part, qpos[rows], settle_steps))
            if progress is not None:
                progress(len(part))
        return Batch(swipes, qpos, Rollouts.concatenate(parts))

    def close(self) -> None:  # noqa: B027 (a default, not abstract: MJX has nothing to free)
        """Release what the engine holds (threads, buffers)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
