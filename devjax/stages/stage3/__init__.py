"""Stage III: imitation with motionese (paper Sections III-D and IV-C).

- tutor.py: a tutor's demonstration as the object's path (the paper's protocol and
  demonstration styles: path, duration, pauses, amplitude, rounding, tremor);
- watch.py: the robot watches it through the range camera, every object tracked;
- segmentation.py: a demonstration's object speed, its pauses (the paper's speed threshold
  held for the pause threshold, and the Fig. 20 analysis's local minima), and the boundary
  F1 of detected against known pauses;
- subgoals.py: from what the robot saw to S0, the subgoals and Sg;
- planner.py: goal emulation with the learned predictors (eq. 7's grid search, optax
  refinement, eq. 8's forward chaining as a beam search);
- imitate.py: the subgoals reached one by one in the scene world, re-planning every step;
- success.py: when an imitation has done its task (the task's outcome, as the paper
  judges it) and the precise view beside it (the rate within 1-10 cm);
- tasks.py: every demonstration of a task watched and imitated, and what came of each;
- emulation.py: the goal-emulation study (one step to a reachable goal, against an
  exhaustive simulation);
- pause_sweep.py: the pause detector against depth noise, tremor and threshold;
- stage.py: Stage III of a run (what the robot imitates with; the three above in turn);
- tutors.py, teaching.py: tutors who learn to teach (stage 4, docs/teaching.md).

stage.py, tasks.py, emulation.py and pause_sweep.py read the run's config
(stages/config.py), which names the tutor's styles and the tasks' outcomes: they are
imported by ``devjax.stages``, not here, so that the config can import tutor.py and
success.py.
"""

from devjax.stages.stage3.imitate import ImitationSettings, imitate, planning_state
from devjax.stages.stage3.planner import (
    Planner,
    Step,
    beam_search,
    best_step,
    end_grid,
    make_planner,
    refine,
    state_error,
)
from devjax.stages.stage3.segmentation import (
    Pause,
    boundary_f1,
    detect_pauses,
    goal_display,
    local_minimum_pauses,
    motion_span,
    object_speed,
)
from devjax.stages.stage3.subgoals import Segmentation, filled_positions, reliable_frames, segment
from devjax.stages.stage3.tutor import Demonstration, DemoStyle, demonstrate
from devjax.stages.stage3.watch import Watched, watch

__all__ = [
    "DemoStyle",
    "Demonstration",
    "ImitationSettings",
    "Pause",
    "Planner",
    "Segmentation",
    "Step",
    "Watched",
    "beam_search",
    "best_step",
    "boundary_f1",
    "demonstrate",
    "detect_pauses",
    "end_grid",
    "filled_positions",
    "goal_display",
    "imitate",
    "local_minimum_pauses",
    "make_planner",
    "motion_span",
    "object_speed",
    "planning_state",
    "refine",
    "reliable_frames",
    "segment",
    "state_error",
    "watch",
]
