"""Stage III: imitation with motionese (paper Sections III-D and IV-C).

- segmentation.py: a demonstration's object speed, its pauses (the paper's speed threshold
  held for the pause threshold, and the Fig. 20 analysis's local minima), and the boundary
  F1 of detected against known pauses.
"""

from devjax.stages.stage3.segmentation import (
    Pause,
    boundary_f1,
    detect_pauses,
    local_minimum_pauses,
    object_speed,
)

__all__ = ["Pause", "boundary_f1", "detect_pauses", "local_minimum_pauses", "object_speed"]
