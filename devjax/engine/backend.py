"""The engines as one interface, and the choice of one.

Two engines run the same world and the same controller (controller.py):

- ``cpu`` (cpu.py): MuJoCo C, threaded, one control interval per ``rollout`` call;
- ``mjx`` (mjx.py): MuJoCo MJX, ``jax.vmap`` over worlds and ``lax.scan`` over time, one
  jitted call per chunk of worlds.

``auto`` picks MJX where JAX sees an accelerator and the CPU engine otherwise.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol

import jax
import numpy as np

from devjax.engine.batch import Batch, Swipes
from devjax.engine.cpu import CpuEngine
from devjax.engine.mjx import MjxEngine
from devjax.world.objects import ObjectSpec
from devjax.world.scene import WorldConfig

BACKENDS = ("auto", "cpu", "mjx")


class Engine(Protocol):
    """What both engines are: built for one world and one object table, they run batches
    of swipes (``run``) and are closed after use (a context manager)."""

    name: str
    objects: tuple[ObjectSpec, ...]
    batch: int

    def run(
        self,
        swipes: Swipes,
        *,
        settle_steps: int = 25,
        initial_qpos_hook: Callable[[np.ndarray], np.ndarray] | None = None,
        progress: Callable[[int], None] | None = None,
    ) -> Batch: ...

    def close(self) -> None: ...

    def __enter__(self) -> Engine: ...

    def __exit__(self, *exc) -> None: ...


def accelerator() -> str | None:
    """The platform of JAX's default device when it is an accelerator (gpu, tpu), else None."""
    platform = jax.default_backend()
    return None if platform == "cpu" else platform


def resolve_backend(backend: str) -> tuple[str, str]:
    """(engine name, why) for a requested backend: ``auto``, ``cpu`` or ``mjx``."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend != "auto":
        return backend, "requested"
    acc = accelerator()
    if acc is not None:
        return "mjx", f"auto: JAX sees an accelerator ({acc}: {jax.devices()[0].device_kind})"
    return "cpu", "auto: no accelerator visible to JAX, MuJoCo C on the CPU is faster there"


def make_engine(
    backend: str,
    cfg: WorldConfig,
    objects: Sequence[ObjectSpec],
    *,
    batch: int | None = None,
    nthread: int | None = None,
) -> Engine:
    """An engine of the named backend (``cpu`` or ``mjx``; resolve ``auto`` first).

    ``batch`` None keeps the engine's own default; ``nthread`` is for the CPU engine only."""
    kw = {} if batch is None else {"batch": batch}
    if backend == "cpu":
        return CpuEngine(cfg, objects, nthread=nthread, **kw)
    if backend == "mjx":
        return MjxEngine(cfg, objects, **kw)
    raise ValueError(f"make_engine needs backend 'cpu' or 'mjx', got {backend!r}")
