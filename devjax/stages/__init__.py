"""The stages layer: what the robot does and learns.

- config.py: the typed config of a run (``RunConfig`` and the stages' sections);
- simulation.py: run and perceive a batch of swipes, as every stage does;
- exploration.py, dataset.py: Stage I's exploration and its dataset;
- stage1.py: Stage I, behaviour primitives from X-means on the tactile channels;
- stage2/: Stage II, affordance detectors and effect predictors on many objects;
- learners.py, predictors.py: Stage II's learners, and the learned predictors as an API;
- sequences.py: swipe sequences in scenes of several objects (Stage II.b's in-hand starts,
  Stage III's plans);
- stage3/: Stage III, imitation with motionese (tutor, watching, subgoals, planner,
  imitation; stage3/stage.py runs it).
"""

from devjax.stages.config import MLConfig, RunConfig, Stage1Config, Stage2Config, Stage3Config
from devjax.stages.predictors import Predictors, apply_effect, load_predictors
from devjax.stages.sequences import SceneRunner, SceneState, StepResult
from devjax.stages.simulation import Simulated
from devjax.stages.stage1 import Stage1Result, Stage1Summary, kind_of, run_stage1
from devjax.stages.stage2 import Stage2Result, Stage2Summary, run_stage2
from devjax.stages.stage3.stage import Stage3Result, Stage3Summary, run_stage3

__all__ = [
    "MLConfig",
    "Predictors",
    "RunConfig",
    "SceneRunner",
    "SceneState",
    "Simulated",
    "Stage1Config",
    "Stage1Result",
    "Stage1Summary",
    "Stage2Config",
    "Stage2Result",
    "Stage2Summary",
    "Stage3Config",
    "Stage3Result",
    "Stage3Summary",
    "StepResult",
    "apply_effect",
    "kind_of",
    "load_predictors",
    "run_stage1",
    "run_stage2",
    "run_stage3",
]
