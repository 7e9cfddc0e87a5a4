"""The choice of an engine.

Three backends run the same world and the same controller (controller.py):

- ``cpu`` (cpu.py): MuJoCo C, threaded, one control interval per ``rollout`` call;
- ``mjx`` (mjx.py): MuJoCo MJX's JAX implementation, ``jax.vmap`` over worlds and
  ``lax.scan`` over time, one jitted call per chunk of worlds;
- ``mjx-warp`` (mjx.py with ``impl="warp"``, warp.py): the same engine on MJX's MuJoCo Warp
  implementation, one Warp launch over a chunk's worlds per physics step; it needs NVIDIA
  Warp (``pip install '.[warp]'``).

``auto`` picks the CPU engine where JAX sees no accelerator. On an accelerator it picks
``mjx-warp`` where Warp is installed and ``mjx`` otherwise: on one H200, MJX-Warp ran 4.3x
MJX-JAX's swipes/s at 65,536 worlds with the closer contact patterns to MuJoCo C (98.8 %
against 96.3 % on 512 swipes; docs/mjx-warp.md).
"""

from __future__ import annotations

from collections.abc import Sequence

import jax

from devjax.engine.chunks import Engine
from devjax.engine.cpu import CpuEngine
from devjax.engine.mjx import MjxEngine
from devjax.engine.warp import require_warp, warp_available
from devjax.world.scene import Scene, WorldConfig

BACKENDS = ("auto", "cpu", "mjx", "mjx-warp")


def accelerator() -> str | None:
    """The platform of JAX's default device when it is an accelerator (gpu, tpu), else None."""
    platform = jax.default_backend()
    return None if platform == "cpu" else platform


def resolve_backend(backend: str) -> tuple[str, str]:
    """(engine name, why) for a requested backend: ``auto``, ``cpu``, ``mjx`` or
    ``mjx-warp`` (which must have Warp installed: ``warp.WarpMissing`` otherwise)."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend == "mjx-warp":
        require_warp()
    if backend != "auto":
        return backend, "requested"
    acc = accelerator()
    if acc is not None:
        seen = f"JAX sees an accelerator ({acc}: {jax.devices()[0].device_kind})"
        if warp_available():
            return "mjx-warp", f"auto: {seen} and Warp is installed"
        return "mjx", f"auto: {seen}; Warp is not installed (pip install '.[warp]': mjx-warp)"
    return "cpu", "auto: no accelerator visible to JAX, MuJoCo C on the CPU is faster there"


def make_engine(
    backend: str,
    cfg: WorldConfig,
    objects: Sequence[Scene],
    *,
    batch: int | None = None,
    nthread: int | None = None,
    devices: int | None = 1,
) -> Engine:
    """An engine of the named backend (``cpu``, ``mjx`` or ``mjx-warp``; resolve ``auto``
    first).

    ``batch`` None keeps the engine's own default; ``nthread`` is for the CPU engine only,
    ``devices`` (how many of JAX's devices a call's worlds are split over, None: all) for
    the MJX engines only."""
    kw = {} if batch is None else {"batch": batch}
    if backend == "cpu":
        return CpuEngine(cfg, objects, nthread=nthread, **kw)
    if backend in ("mjx", "mjx-warp"):
        impl = "jax" if backend == "mjx" else "warp"
        return MjxEngine(cfg, objects, devices=devices, impl=impl, **kw)
    raise ValueError(f"make_engine needs backend 'cpu', 'mjx' or 'mjx-warp', got {backend!r}")
