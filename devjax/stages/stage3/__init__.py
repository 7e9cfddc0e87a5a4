"""Stage III: imitation with motionese (paper Sections III-D and IV-C).

- segmentation.py: a demonstration's object speed, its pauses (the paper's speed threshold
  held for the pause threshold, and the Fig. 20 analysis's local minima), and the boundary
  F1 of detected against known pauses;
- tutor.py: a tutor's demonstration as the object's path (the paper's protocol and
  demonstration styles: path, duration, pauses, amplitude, rounding, tremor).
"""

from devjax.stages.stage3.segmentation import (
    Pause,
    boundary_f1,
    detect_pauses,
    goal_display,
    local_minimum_pauses,
    object_speed,
)
from devjax.stages.stage3.tutor import Demonstration, DemoStyle, demonstrate

__all__ = [
    "DemoStyle",
    "Demonstration",
    "Pause",
    "boundary_f1",
    "demonstrate",
    "detect_pauses",
    "goal_display",
    "local_minimum_pauses",
    "object_speed",
]
