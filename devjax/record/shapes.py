"""A MuJoCo world as rerun 3-D shapes: each geom its own entity, its shape logged once in
the geom's frame (static) and its pose per time as ``Transform3D`` columns.

Entities: ``<root>/table/<geom>``, ``<root>/hand/<geom>``, ``<root>/objects/<k>/<geom>``
(the floor plane is left out). Poses come from ``mj_kinematics`` on whole poses (qpos), so
the same code shows an exploration's replay, a Stage III scene or any pose an engine gives.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import rerun as rr

from devjax.record.stream import time_columns

_T = mujoco.mjtGeom


@dataclasses.dataclass(frozen=True)
class _Geom:
    index: int
    entity: str
    shape: object  # a rerun archetype


def _shape(model: mujoco.MjModel, g: int):
    """The rerun archetype of geom ``g`` in its own frame, coloured by its rgba."""
    kind, size = int(model.geom_type[g]), model.geom_size[g]
    colour = (np.asarray(model.geom_rgba[g]) * 255).astype(np.uint8)[None]
    if kind == _T.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], colors=colour, fill_mode="solid")
    if kind == _T.mjGEOM_CAPSULE:  # rerun's capsule runs from 0 to +length along z
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]],
                             translations=[[0.0, 0.0, -size[1]]], colors=colour)  # fmt: skip
    if kind == _T.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=colour, fill_mode="solid")
    if kind == _T.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size], colors=colour, fill_mode="solid")
    if kind == _T.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=colour,
                              fill_mode="solid")  # fmt: skip
    if kind == _T.mjGEOM_MESH:
        m = int(model.geom_dataid[g])
        v0, nv = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
        f0, nf = int(model.mesh_faceadr[m]), int(model.mesh_facenum[m])
        return rr.Mesh3D(vertex_positions=model.mesh_vert[v0 : v0 + nv],
                         triangle_indices=model.mesh_face[f0 : f0 + nf],
                         albedo_factor=colour[0])  # fmt: skip
    raise ValueError(f"geom {g} has a type ({kind}) the recording does not draw")


def _quat_xyzw(xmat: np.ndarray) -> np.ndarray:
    """(G, 4) rerun (x, y, z, w) quaternions of (G, 9) rotation matrices."""
    out = np.zeros((len(xmat), 4))
    q = np.zeros(4)
    for i, m in enumerate(xmat):
        mujoco.mju_mat2Quat(q, m)
        out[i] = (q[1], q[2], q[3], q[0])
    return out


class WorldShapes:
    """The geoms of one world (``model``), drawn under ``root``.

    Args:
      model: the world; root: the entity path its geoms go under.
    """

    def __init__(self, model: mujoco.MjModel, root: str = "world"):
        self.model, self.root = model, root
        self.data = mujoco.MjData(model)
        geoms = []
        objects: dict[int, int] = {}  # body id -> object slot
        for g in range(model.ngeom):
            if model.geom_type[g] == _T.mjGEOM_PLANE:
                continue
            body = int(model.geom_bodyid[g])
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
            bname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or ""
            if body == 0:
                group = "table"
            elif bname.startswith("object"):
                group = f"objects/{objects.setdefault(body, len(objects))}"
            else:
                group = "hand"
            geoms.append(_Geom(g, f"{root}/{group}/{name}", _shape(model, g)))
        self.geoms = geoms
        # The geoms that move (not the table's), in the order ``poses`` gives them.
        self.moving = [gm for gm in geoms if model.geom_bodyid[gm.index] != 0]
        self._moving = np.array([gm.index for gm in self.moving])

    def log_static(self, rec: rr.RecordingStream) -> None:
        """Every geom's shape (once) and the table's pose."""
        rec.log(self.root, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.data.qpos[:] = self.model.qpos0
        mujoco.mj_kinematics(self.model, self.data)
        for gm in self.geoms:
            rec.log(gm.entity, gm.shape, static=True)
            if self.model.geom_bodyid[gm.index] == 0:
                q = _quat_xyzw(self.data.geom_xmat[gm.index][None])[0]
                rec.log(gm.entity, rr.Transform3D(translation=self.data.geom_xpos[gm.index],
                                                  quaternion=q), static=True)  # fmt: skip

    def poses(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World positions (F, G, 3) and (x, y, z, w) quaternions (F, G, 4) of the moving
        geoms at F whole poses ``qpos`` (F, nq)."""
        idx = self._moving
        pos = np.zeros((len(qpos), len(idx), 3))
        quat = np.zeros((len(qpos), len(idx), 4))
        for f, q in enumerate(qpos):
            self.data.qpos[:] = q
            mujoco.mj_kinematics(self.model, self.data)
            pos[f] = self.data.geom_xpos[idx]
            quat[f] = _quat_xyzw(self.data.geom_xmat[idx])
        return pos, quat

    def log_motion(
        self, rec: rr.RecordingStream, qpos: np.ndarray, sim_time: np.ndarray, execution: int
    ) -> None:
        """The moving geoms at F poses ``qpos`` (F, nq), at ``sim_time`` (F,) seconds, all
        of execution ``execution``."""
        pos, quat = self.poses(qpos)
        times = time_columns(sim_time, np.full(len(qpos), execution))
        for j, gm in enumerate(self.moving):
            rec.send_columns(
                gm.entity,
                indexes=times,
                columns=rr.Transform3D.columns(translation=pos[:, j], quaternion=quat[:, j]),
            )
