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


# The tiny run of the orchestrator tests: 8 swipes of 1 s on the CPU engine, small k.
TINY_RUN = [
    "backend=cpu",
    "world.duration=1.0",
    "stage1.n=8",
    "stage1.kmax=4",
    "stage1.dtw_kmax=3",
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
    "ml.compare_splits=3",
]
