"""The perception layer: what the robot senses of a batch of swipes.

- tactile.py: the raw and compact tactile encodings and the contact pattern of a swipe;
- camera.py: the simulated range camera (ray cast, the robot's own body removed);
- features.py: a range image to 43-D object features (visibility, centre, size, shape);
- tracking.py: per-object features kept in their slots from frame to frame;
- observe.py: the perception pass over an engine's ``Batch`` (features before and after,
  visibility at every control step).
"""

from devjax.perception.camera import CameraConfig, Frame, RangeCamera, check_sees_table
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
    "Frame",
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
