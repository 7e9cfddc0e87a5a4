"""Stage II: affordances and effects of the primitives on many objects (stage.py runs it;
trials.py, curves.py, models.py and study.py are its parts)."""

from devjax.stages.stage2.curves import (
    affordance_curves,
    compare_backends,
    curve_splits,
    effect_curves,
    effect_targets,
    usable,
)
from devjax.stages.stage2.models import fit_predictors
from devjax.stages.stage2.stage import (
    FELL_BELOW,
    Stage2Result,
    Stage2Summary,
    object_table,
    run_stage2,
)
from devjax.stages.stage2.study import follow_end, study
from devjax.stages.stage2.trials import (
    camera_of,
    execute,
    executed_primitives,
    judge_success,
    label_success,
    placements,
    plan_trials,
    primitive_params,
    signature_set,
)

__all__ = [
    "FELL_BELOW",
    "Stage2Result",
    "Stage2Summary",
    "affordance_curves",
    "camera_of",
    "compare_backends",
    "curve_splits",
    "effect_curves",
    "effect_targets",
    "execute",
    "executed_primitives",
    "fit_predictors",
    "follow_end",
    "judge_success",
    "label_success",
    "object_table",
    "placements",
    "plan_trials",
    "primitive_params",
    "run_stage2",
    "signature_set",
    "study",
    "usable",
]
