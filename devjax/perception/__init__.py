"""The perception layer: what the robot senses of a batch of swipes.

- tactile.py: the raw and compact tactile encodings and the contact pattern of a swipe;
- camera.py: the simulated range camera (ray cast in JAX, the robot's own body removed);
- camera_mujoco.py: the same camera ray cast by MuJoCo C (the CPU engine's);
- features.py: a range image to 43-D object features (visibility, centre, size, shape);
- features_host.py: the same features executed in NumPy and SciPy (the CPU engine's);
- tracking.py: per-object features kept in their slots from frame to frame;
- observe.py: the perception pass over an engine's ``Batch`` (features before and after,
  visibility at every control step), in JAX on its device (the MJX engine's);
- observe_cpu.py: the same pass on MuJoCo C and NumPy, threaded (the CPU engine's).
"""

from devjax.perception.camera import CameraConfig, Frame, RangeCamera, check_sees_table
from devjax.perception.camera_mujoco import MujocoRangeCamera
from devjax.perception.features import (
    N_FEATURES,
    POSITION,
    SHAPE,
    SIZE,
    VISIBILITY,
    PerceptionConfig,
    image_features,
    visibility,
)
from devjax.perception.observe import Observation, Observer
from devjax.perception.observe_cpu import CpuObserver
from devjax.perception.tactile import (
    FINGER,
    PALM,
    Pattern,
    compact,
    compact_batch,
    contact_pattern,
    run_lengths,
)
from devjax.perception.tracking import order_by_position, remember, track

__all__ = [
    "FINGER",
    "N_FEATURES",
    "PALM",
    "POSITION",
    "SHAPE",
    "SIZE",
    "VISIBILITY",
    "CameraConfig",
    "CpuObserver",
    "Frame",
    "MujocoRangeCamera",
    "Observation",
    "Observer",
    "Pattern",
    "PerceptionConfig",
    "RangeCamera",
    "check_sees_table",
    "compact",
    "compact_batch",
    "contact_pattern",
    "image_features",
    "order_by_position",
    "remember",
    "run_lengths",
    "track",
    "visibility",
]
