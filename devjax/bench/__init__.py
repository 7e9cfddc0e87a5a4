"""``devjax bench``: the figures of merit, each beside its peer in the same run.

  devjax bench [rollout|perception|xmeans|svm|planning|acquisition|all]
      [--backend auto|cpu|mjx]
      [--worlds N ...] [--results DIR] [--no-write]

=========== ============================================= ===================================
benchmark   figure                                        peer (same run, same machine)
=========== ============================================= ===================================
rollout     swipes/s of the physics engine (rollout.py)   MuJoCo C on every core: bare
                                                          ``mujoco.rollout`` open loop, or the
                                                          CPU engine beside MJX
perception  the perception pass per swipe, range frames/s the swipe's physics; MuJoCo C's
            (perception.py)                               ray cast
xmeans      X-means time (xmeans.py)                      pyclustering (C++), scikit-learn
                                                          k-means swept over k with BIC
svm         SVM grid search and one fit (svm.py)          scikit-learn (libsvm)
planning    goals/s of eq. 7's grid search, the optax     NumPy, one goal at a time
            refinement, eq. 8's beam search (planning.py)
acquisition an active-exploration round: a committee's    NumPy, the same arithmetic
            vote entropy on 1e5 candidates and a diverse
            batch (acquisition.py)
=========== ============================================= ===================================

The defaults are small (all six in about a minute and a half on two cores); each benchmark takes the
options of its module for the sizes a card wants (benchmarks/run_gpu.sh). Compile time is
its own number, never in a timed figure; timed calls end in ``block_until_ready``. Each run
writes its JSON through ``results.write`` (benchmarks/results/ in a clone, whose
RESULTS.md summary it regenerates).
"""

from __future__ import annotations

import importlib

BENCHES = ("rollout", "perception", "xmeans", "svm", "planning", "acquisition")
HELP = {
    "all": "all six at their defaults (about a minute and a half on two cores)",
    "rollout": "swipes/s of the physics engine against MuJoCo C",
    "perception": "the perception pass and range frames/s against the physics and MuJoCo C",
    "xmeans": "X-means against pyclustering and scikit-learn",
    "svm": "SVM grid search and fit against scikit-learn",
    "planning": "Stage III's planners against NumPy",
    "acquisition": "an active-exploration round's scoring and batch against NumPy",
}


def module(name: str):
    """The benchmark's module, whose ``run(args) -> Report`` takes the options of
    options.py."""
    if name not in BENCHES:
        raise ValueError(f"benchmarks are {', '.join(BENCHES)} or all, got {name!r}")
    return importlib.import_module(f"devjax.bench.{name}")
