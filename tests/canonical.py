"""The four hand-chosen swipes on the 5 cm box that give the paper's four tactile patterns,
shared by the engine tests."""

import numpy as np

from devjax.perception import Pattern
from devjax.world import as_swipe_params

INIT = (-0.10, -0.10, 0.05)
MIRROR = (0.10, -0.10, 0.05)
BOX_HALF = 0.025
ORIGIN = (0.0, 0.0, BOX_HALF)

# Four hand-chosen swipes on the 5 cm box: (target, end, open).
CANONICAL = {
    Pattern.NO_TOUCH: ((-0.06, -0.06, 0.06), INIT, -1.0),  # passes behind and above
    Pattern.PUSH: ((0.06, 0.02, -0.02), MIRROR, -1.0),  # fingertips lead into the box
    Pattern.GRASP: ((0.02, 0.02, -0.02), INIT, -1.0),  # palm meets the box: reflex grasp
    Pattern.RELEASE: ((0.02, 0.02, -0.02), INIT, 0.75),  # the same, opening on the way back
}


def canonical_params():
    """(patterns in row order, their batched SwipeParams)."""
    pats = list(CANONICAL)
    n = len(pats)
    params = as_swipe_params(
        np.tile(INIT, (n, 1)),
        [CANONICAL[p][0] for p in pats],
        [CANONICAL[p][1] for p in pats],
        -np.ones(n),
        [CANONICAL[p][2] for p in pats],
    )
    return pats, params


def grasp_params(n):
    """n copies of the canonical grasp swipe."""
    target = CANONICAL[Pattern.GRASP][0]
    return as_swipe_params(
        np.tile(INIT, (n, 1)),
        np.tile(target, (n, 1)),
        np.tile(INIT, (n, 1)),
        -np.ones(n),
        -np.ones(n),
    )


def poison_object_z(object_qpos, world):
    """An ``initial_qpos_hook`` that makes one world's object height NaN."""

    def hook(qpos):
        qpos = qpos.copy()
        qpos[world, object_qpos + 2] = np.nan
        return qpos

    return hook


# The tiny run of the orchestrator tests: 8 swipes of 1 s on the CPU engine, small k, no
# uncapped criteria beside X-means (tests/test_stage1.py runs those on its dataset).
TINY_RUN = [
    "backend=cpu",
    "world.duration=1.0",
    "stage1.n=8",
    "stage1.kmax=4",
    "stage1.dtw_kmax=3",
    "stage1.compare=false",
]

# The tiny Stage II of the orchestrator tests (4 boxes, few trials and splits).
TINY_STAGE2 = [
    *TINY_RUN,
    "stage2.objects=[box4,box5,box6,box8]",
    "stage2.study_object=box5",
    "stage2.test_objects=1",
    "stage2.affordance_trials=2",
    "stage2.effect_trials=2",
    "stage2.in_hand_trials=1",
    "stage2.splits=3",
    "stage2.train_sizes=[2,3]",
    "stage2.study_directions=3",
    "stage2.study_reaches=[0.06]",
    "ml.compare=true",  # off by default; its path stays tested here
    "ml.compare_splits=3",
]

# The tiny Stage III of the orchestrator tests (one task, two demonstrations, small plans).
TINY_STAGE3 = [
    *TINY_STAGE2,
    "stage3.seeds=1",
    "stage3.frame_rate=5",
    "stage3.rings=3",
    "stage3.directions=6",
    "stage3.levels=2",
    "stage3.depth=2",
    "stage3.beam=2",
    "stage3.max_steps=1",
    "stage3.emulation_goals=1",
    "stage3.exhaustive=[2,3,1]",
    "stage3.oracle_seeds=1",
    "stage3.sweep_demos=1",
    "stage3.sweep_noise=[0.01]",
    "stage3.sweep_tremor=[0.002]",
    "stage3.sweep_threshold=[0.02]",
    "stage3.tasks=[{name: task3, objects: [box5, box4], centres: [[0.0, -0.08], [0.0, 0.0]],"
    " goal: [0.0, 0.08], demos: [{name: naive, style: {path: arc, duration: 2.0, height: 0.07,"
    " plane: horizontal, return_s: 1.0}}, {name: motionese, style: {path:"
    " rectangle, duration: 4.0, height: 0.08, pauses: 2, return_s: 1.0}}]}]",
]


def tiny_stage3(*more: str):
    """The tiny three-stage run's config, with ``more`` overrides."""
    from devjax.run import config
    from devjax.stages import RunConfig

    return config.load(RunConfig, None, [*TINY_STAGE3, *more])
