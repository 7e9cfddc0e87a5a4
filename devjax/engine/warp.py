"""MJX's Warp implementation (MJWarp): what the ``mjx-warp`` engine needs, what it sizes,
and what it does not do.

mujoco-mjx ships MuJoCo Warp inside it (``mujoco.mjx.third_party.mujoco_warp``) and runs it
through the same ``mjx.Model`` / ``mjx.Data`` / ``mjx.step`` as its JAX implementation:
``put_model(m, impl="warp")``, a Data made with ``impl="warp"``, and ``jax.vmap`` over the
worlds, which MJX turns into one Warp launch over all of them (its custom batching rule).
The engine (engine/mjx.py, ``impl="warp"``) is the MJX engine with that implementation; the
controller, touch, chunking, sharding and perception are the same code.

Besides the model table's one static field (world/mjx_models.py), two things differ from
the JAX implementation, and both are handled here:

- **Fixed buffers.** MJWarp keeps the contacts of all the worlds of a call in one pool
  (``naconmax``) and each world's constraint rows in a buffer of ``njmax``. Both are sized
  per world (``Capacity``) times the worlds of a chunk. A world that runs out sets a bit of
  its ``overflow`` mask, and its physics is then wrong (contacts dropped). The engine
  reads the mask after every chunk and, if a capacity bit is set, doubles the capacity and
  runs the chunk again (``capacity_bits``; the solver's iteration-limit bits are not a
  capacity and are normal at this world's 6 iterations).
- **What it cannot do** (``fallbacks``): each part of the world that MJWarp does not apply,
  with what happens instead. MJWarp raises on a model feature it lacks at ``put_model``;
  the engine passes that on, naming the backend.

Warp itself is the ``[warp]`` extra (``pip install '.[warp]'``): ``require_warp`` raises a
clear error where it is missing. It runs on Warp's CPU device too (slowly: tests and
parity), and on an NVIDIA card, where it compiles its kernels at their first launch (cached
under Warp's kernel cache, ``WARP_CACHE_PATH``). Measured: docs/mjx-warp.md.
"""

from __future__ import annotations

import dataclasses

from devjax.world.scene import WorldConfig

INSTALL = "pip install '.[warp]'  (from a checkout; or: pip install 'devjax[warp]')"


class WarpMissing(ImportError, ValueError):
    """The ``mjx-warp`` backend was asked for where NVIDIA Warp is not installed: a missing
    package, and a setting this machine cannot honour (the command line reports it as it
    does every bad setting, before any work)."""


def warp_available() -> bool:
    """Whether MJX found NVIDIA Warp (``warp-lang``) and its MJWarp at import."""
    import importlib

    from devjax._mjx import mjx  # noqa: F401 (MJX first, its missing-Warp lines dropped)

    mjx_warp = importlib.import_module("mujoco.mjx.warp")
    return bool(mjx_warp.WARP_INSTALLED) and mjx_warp.mujoco_warp is not None


def require_warp() -> None:
    """Raise ``WarpMissing``, naming the extra to install, where Warp is absent."""
    if not warp_available():
        raise WarpMissing(
            "backend 'mjx-warp' runs MJX's Warp implementation and needs NVIDIA Warp "
            f"(warp-lang 1.18.0, which mujoco-mjx 3.17.0 pins), not installed here: {INSTALL}. "
            "Backends 'mjx' (MJX's JAX implementation) and 'cpu' (MuJoCo C) need no extra."
        )


@dataclasses.dataclass(frozen=True)
class Capacity:
    """MJWarp's buffers, per world: contacts (the pool is this x the chunk's worlds) and
    constraint rows (``njmax``). The defaults hold a Stage I swipe's largest counts with
    room to spare (docs/mjx-warp.md); the engine doubles them
    when a chunk overflows."""

    contacts: int = 48
    constraints: int = 256

    def __post_init__(self) -> None:
        for name in ("contacts", "constraints"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"Capacity.{name} must be a positive integer, got {v!r}")

    def doubled(self) -> Capacity:
        return Capacity(2 * self.contacts, 2 * self.constraints)


# Never raised above this per world: a world that needs more has a modelling problem.
MAX_CAPACITY = Capacity(contacts=1024, constraints=8192)


def capacity_bits() -> int:
    """The bits of MJWarp's per-world ``overflow`` mask that mean a buffer ran out (all but
    the solver's and line search's iteration limits)."""
    from mujoco.mjx.third_party.mujoco_warp._src.types import OverflowType as O

    return int(O.ALL & ~(O.ITERATIONS | O.LS_ITERATIONS))


def overflow_names(mask: int) -> list[str]:
    """The names of the overflow bits set in ``mask``."""
    from mujoco.mjx.third_party.mujoco_warp._src.types import OverflowType as O

    return [o.name for o in O if o.value and o.value & (o.value - 1) == 0 and mask & o.value]


def fallbacks(cfg: WorldConfig) -> list[str]:
    """What of ``cfg`` MJWarp does not apply, each with what happens instead (empty: it runs
    the world as the JAX implementation does). ``stages.simulation.simulate`` logs them once a
    call; docs/mjx-warp.md explains them."""
    out = []
    if cfg.max_contact_points is not None or cfg.max_geom_pairs is not None:
        out.append(
            "world.max_contact_points / max_geom_pairs (MJX-JAX's contact budget) are not "
            "applied: MJWarp keeps every contact its collision functions make, in a pool of "
            "Capacity.contacts per world"
        )
    out.append(
        "perception renders with MJX's JAX implementation (the same pass as backend 'mjx'): "
        "the depth images read only the poses the physics left"
    )
    return out
