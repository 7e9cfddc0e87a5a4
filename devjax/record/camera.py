"""What the robot's range camera saw, for a recording: the range image, its segmentation
(the objects the features are computed of, by slot), and the points in 3-D.

The images are rendered again from whole poses with MuJoCo's ray casting and segmented by
the CPU pipeline (perception/camera_mujoco.py, perception/features_host.py): the same
camera and pipeline as the run's, with depth noise from the recording's own draws (the
run's draws are not kept), so a noisy image is like, not identical to, the one the features
came from.
"""

from __future__ import annotations

import mujoco
import numpy as np
import rerun as rr

from devjax.perception import features_host
from devjax.perception.camera import CameraConfig, RangeCamera
from devjax.perception.camera_mujoco import MujocoRangeCamera
from devjax.perception.features import PerceptionConfig
from devjax.record.stream import at, rgb
from devjax.world.scene import WorldConfig


def slots(labels: np.ndarray, k: int) -> np.ndarray:
    """(H, W) uint8 segment classes: 1..k the k largest components in the features' slot
    order, k + 1 any smaller component, 0 no object (outside the region of interest)."""
    out = np.where(labels > 0, k + 1, 0).astype(np.uint8)
    chosen, _ = features_host.largest_components(labels, k)
    for slot, lab in enumerate(chosen):
        out[labels == lab] = slot + 1
    return out


class RangeView:
    """The range camera of a world (``model``) and the perception pipeline, logging frames.

    Args:
      world, camera, perception: the run's configs; model: the world.
      seed: the seed of the depth-noise draws (when ``camera.depth_noise`` > 0).
    """

    def __init__(self, world: WorldConfig, camera: CameraConfig, perception: PerceptionConfig,
                 model: mujoco.MjModel, seed: int = 0):  # fmt: skip
        self.world, self.perception, self.model = world, perception, model
        jax_camera = RangeCamera(camera, world, model)
        self.camera = MujocoRangeCamera(jax_camera, model)
        self.noisy = jax_camera.cfg.depth_noise > 0
        self.data = mujoco.MjData(model)
        self.eye = np.asarray(jax_camera.origin, np.float32)
        self.dirs = jax_camera.directions()
        self.rng = np.random.default_rng(seed)
        k = perception.max_objects
        self.annotation = rr.AnnotationContext(
            [(0, "none", (0, 0, 0))]
            + [(s + 1, f"slot {s}", tuple(int(c) for c in rgb(np.array([s]), 10)[0]))
               for s in range(k)]
            + [(k + 1, "small", (110, 110, 110))]
        )  # fmt: skip

    def log_static(self, rec: rr.RecordingStream, roots: tuple[str, ...] = ("camera", "world")
                   ) -> None:  # fmt: skip
        """The segment classes' names and colours, for the images and the 3-D points."""
        for root in roots:
            rec.log(root, self.annotation, static=True)

    def log(self, rec: rr.RecordingStream, qpos: np.ndarray, sim_time: np.ndarray,
            execution: int, root: str = "camera", world_root: str = "world") -> None:  # fmt: skip
        """Frames of F whole poses ``qpos`` (F, nq) at ``sim_time`` (F,) of ``execution``:
        ``<root>/depth`` (m), ``<root>/segmentation`` and ``<world_root>/range_points``."""
        h, w = self.dirs.shape[:2]
        noise = self.rng.standard_normal((len(qpos), h * w)) if self.noisy else None
        depth, _ = self.camera.render(self.model, self.data, qpos, 1, noise)
        k = self.perception.max_objects
        for f in range(len(qpos)):
            points, labels = features_host.segmentation(depth[f], self.dirs, self.eye,
                                                        self.perception, self.world)  # fmt: skip
            seg = slots(labels, k)
            at(rec, sim_time[f], execution)
            # Millimetres in uint16 (no data: 0): half the bytes of float32, finer than the
            # camera's noise; the 3-D points every second pixel.
            mm = np.round(np.clip(depth[f], 0.0, 65.0) * 1000.0).astype(np.uint16)
            rec.log(f"{root}/depth", rr.DepthImage(mm, meter=1000.0))
            rec.log(f"{root}/segmentation", rr.SegmentationImage(seg))
            hit = depth[f] > 0
            hit[1::2, :] = False
            hit[:, 1::2] = False
            rec.log(f"{world_root}/range_points",
                    rr.Points3D(points[hit], class_ids=seg[hit], radii=0.002))  # fmt: skip
