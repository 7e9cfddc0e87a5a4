"""A table of objects' MJX models as few compiled structures: what lets one jitted function
serve a batch of worlds whose objects differ.

MJX fixes at trace time everything that decides which collision functions run (geom types,
meshes) and keeps the rest as arrays. Objects are grouped by the structure of their
``mjx.Model`` (its pytree definition): within a group, the model arrays that differ between
objects (sizes, masses, inertias, friction, bounding volumes, ...) are stacked along a
leading object axis and each world gathers its object's row (``gather_model``), so all
boxes of the library (any size, mass, friction) share one compiled function, all spheres
another, and each prism-mesh cylinder has its own (mesh vertices are static in MJX). An
object turned in its body (a yawed box, a lying cylinder) has its inertia off the body's
axes, which changes the sparsity of MuJoCo's mass matrix (``nC``): turned boxes are one more
structure, and a mesh upright and lying are two. The
rollout engine (engine/mjx.py) and the perception pass (perception/observe.py) both use it.

The table serves either of MJX's implementations (``impl``): ``jax``, or ``warp`` (MJWarp,
engine/warp.py). Grouping and gathering are the same for both: every model field that
differs between the library's objects is one MJWarp batches per world. What differs is the
Data: MJWarp's holds fixed contact and constraint buffers sized by the worlds of a call, so
it is made per chunk size (``data``), not once per group.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from jax import Array


@dataclasses.dataclass(frozen=True)
class ModelGroup:
    """Objects whose MJX models share one structure, and so one compiled function.

    Attributes:
      members: indices into the object table, in stacking order.
      treedef: the pytree definition shared by the members' models (a jit static arg).
      shared: leaves equal for every member (or their first member's, when varying).
      varying: positions (into the leaf list) of the leaves that differ between members
        (a jit static arg).
      stacked: for each varying leaf, the members' values stacked (n_members, ...).
      data: an mjx.Data of the structure, its state to be overwritten per world.
    """

    members: tuple[int, ...]
    treedef: object
    shared: list
    varying: tuple[int, ...]
    stacked: list
    data: object


MIN_CHUNK = 8


def padded_size(n: int, batch: int) -> int:
    """The fixed size a chunk of ``n`` worlds is padded to: ``batch`` when full, else the
    next power of two (at least MIN_CHUNK), so that few shapes are ever compiled."""
    return batch if n >= batch else min(batch, max(MIN_CHUNK, 1 << (n - 1).bit_length()))


IMPLS = ("jax", "warp")


def _normalized(model, impl: str = "jax"):
    """The mjx.Model with the static fields that differ with every object's size but that
    this world never reads set to one value, so that objects of one shape share one
    compile. Static fields are part of the compiled code's identity.

    - ``jax``: ``_impl.geom_rbound_hfield``, read only for height fields (this world has none).
    - ``warp``: ``_impl.dof_length``, read only by MJWarp's sleeping, which this world never
      enables (``WorldConfig`` builds no sleep flag; checked here). Its warning prints are
      off too (``opt._impl.warn_overflow``): the engine reads the overflow mask itself.
    """
    if impl == "jax":
        return model.tree_replace({"_impl.geom_rbound_hfield": np.zeros(model.ngeom)})
    if model.opt.enableflags & int(mujoco.mjtEnableBit.mjENBL_SLEEP):
        raise ValueError("MJWarp models with sleeping enabled cannot share a compile")
    return model.tree_replace({
        "_impl.dof_length": np.ones_like(model._impl.dof_length),
        "opt._impl.warn_overflow": 0,
    })  # fmt: skip


def gather_model(treedef, varying: tuple[int, ...], shared: list, stacked: list, row: Array):
    """The mjx.Model of one member (``row``, traced or not) of a group."""
    leaves = list(shared)
    for k, arr in zip(varying, stacked, strict=True):
        leaves[k] = arr[row]
    return jax.tree_util.tree_unflatten(treedef, leaves)


class ModelTable:
    """The MJX models of an object table, grouped by structure.

    Args:
      models: one compiled MjModel per object (the same world around each object).
      impl: MJX's implementation, ``jax`` or ``warp`` (MJWarp: needs NVIDIA Warp).

    Attributes:
      groups: the ModelGroups (``data`` None for ``warp``: see ``data``).
      group_of: (n_objects,) int64 the group of each object.
      row_of: (n_objects,) int32 each object's row in its group's stacked leaves.
    """

    def __init__(self, models: Sequence[mujoco.MjModel], impl: str = "jax"):
        from devjax._mjx import mjx

        if not models:
            raise ValueError("a model table needs at least one model")
        if impl not in IMPLS:
            raise ValueError(f"impl must be one of {IMPLS}, got {impl!r}")
        self.impl = impl
        self._mj = list(models)
        # On this process's first device: MJX's default, jax.devices()[0], is process 0's
        # in a multi-host run (docs/scale.md), which other processes cannot read.
        local = self._device = jax.local_devices()[0]
        mx_models = [_normalized(mjx.put_model(m, impl=impl, device=local), impl) for m in models]
        by_key: dict[object, list[int]] = {}
        for i, m in enumerate(mx_models):
            by_key.setdefault(jax.tree_util.tree_structure(m), []).append(i)
        self.groups: list[ModelGroup] = []
        for members in by_key.values():
            first = mx_models[members[0]]
            leaves, treedef = jax.tree_util.tree_flatten(first)
            others = [jax.tree_util.tree_leaves(mx_models[j]) for j in members]
            varying = tuple(
                k
                for k, leaf in enumerate(leaves)
                if any(not np.array_equal(np.asarray(o[k]), np.asarray(leaf)) for o in others)
            )
            self.groups.append(
                ModelGroup(
                    members=tuple(members),
                    treedef=treedef,
                    shared=leaves,
                    varying=varying,
                    stacked=[jnp.stack([o[k] for o in others]) for k in varying],
                    data=mjx.make_data(first, device=local) if impl == "jax" else None,
                )
            )
        self._mesh = None
        self._warp_data: dict = {}
        self.group_of = np.empty(len(models), np.int64)
        self.row_of = np.empty(len(models), np.int32)
        for g, group in enumerate(self.groups):
            for r, obj in enumerate(group.members):
                self.group_of[obj], self.row_of[obj] = g, r

    def __len__(self) -> int:
        return len(self.groups)

    def data(self, g: int, worlds: int = 1, contacts: int = 0, constraints: int = 0):
        """An mjx.Data of group ``g``'s structure, its state to be overwritten per world.

        ``jax``: the group's one Data, whatever the arguments. ``warp``: a Data whose
        buffers hold ``worlds`` worlds (one device's share of a chunk) of ``contacts``
        contacts (the pool, ``naconmax``, is their product) and ``constraints`` constraint
        rows each (``njmax``); made once per such size and kept."""
        if self.impl == "jax":
            return self.groups[g].data
        key = (g, worlds, contacts, constraints)
        if key not in self._warp_data:
            from devjax._mjx import mjx

            m = self._mj[self.groups[g].members[0]]
            d = mjx.make_data(m, impl="warp", device=self._device,
                              naconmax=worlds * contacts, njmax=constraints)  # fmt: skip
            if self._mesh is not None:
                from kernels import sharding

                d = sharding.replicated_tree(d, self._mesh)
            self._warp_data[key] = d
        return self._warp_data[key]

    def replicate(self, mesh) -> None:
        """Put every group's model leaves and data whole on each device of ``mesh``
        (kernels/sharding.py), once, so that a split call sends none of them."""
        from kernels import sharding

        self._mesh = mesh
        self.groups = [
            dataclasses.replace(g, **{f: sharding.replicated_tree(getattr(g, f), mesh)
                                      for f in ("shared", "stacked", "data")})
            for g in self.groups
        ]  # fmt: skip
