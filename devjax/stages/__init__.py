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

from devjax._lazy import exports

# public name -> the module that defines it (loaded on first use: devjax/_lazy.py)
_EXPORTS = {
    "MLConfig": "devjax.stages.config",
    "RunConfig": "devjax.stages.config",
    "Stage1Config": "devjax.stages.config",
    "Stage2Config": "devjax.stages.config",
    "Stage3Config": "devjax.stages.config",
    "Predictors": "devjax.stages.predictors",
    "apply_effect": "devjax.stages.predictors",
    "load_predictors": "devjax.stages.predictors",
    "SceneRunner": "devjax.stages.sequences",
    "SceneState": "devjax.stages.sequences",
    "StepResult": "devjax.stages.sequences",
    "Simulated": "devjax.stages.simulation",
    "Stage1Result": "devjax.stages.stage1",
    "Stage1Summary": "devjax.stages.stage1",
    "kind_of": "devjax.stages.stage1",
    "run_stage1": "devjax.stages.stage1",
    "Stage2Result": "devjax.stages.stage2",
    "Stage2Summary": "devjax.stages.stage2",
    "run_stage2": "devjax.stages.stage2",
    "Stage3Result": "devjax.stages.stage3.stage",
    "Stage3Summary": "devjax.stages.stage3.stage",
    "run_stage3": "devjax.stages.stage3.stage",
}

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

__getattr__, __dir__ = exports("devjax.stages", _EXPORTS, globals())
