"""devjax: staged development of robot skills (behaviour primitives, affordances,
imitation) at scale on MuJoCo and MJX.

The layers, each a subpackage that re-exports its public names (lower layers never import
higher ones): ``world`` (objects, the MJCF scene, the swipe) -> ``engine`` (batched
rollouts on MuJoCo C or MJX) -> ``perception`` (tactile, range camera, features) ->
``stages`` (exploration, Stages I and II, the learned predictors) -> ``run`` (the
orchestrator, run directories, sweeps). Pure JAX numerics live in the top-level
``kernels`` package.

What a user calls most is here, loaded on first use (importing devjax imports neither JAX
nor MuJoCo, so the command line answers at once)::

    import devjax
    cfg = devjax.load_config("configs/paper.yaml", ["stage1.n=512"])
    devjax.run(cfg, "runs/paper")
    pred = devjax.load_predictors("runs/paper")
"""

from __future__ import annotations

import importlib

# public name -> the module that defines it
_EXPORTS = {
    "RunConfig": "devjax.stages.config",
    "load_predictors": "devjax.stages.predictors",
    "Predictors": "devjax.stages.predictors",
    "explore": "devjax.stages.exploration",
    "run_stage1": "devjax.stages.stage1",
    "run_stage2": "devjax.stages.stage2",
    "simulate": "devjax.stages.simulation",
    "run": "devjax.run.pipeline",
    "sweep": "devjax.run.sweep",
    "Swipes": "devjax.engine.batch",
    "Batch": "devjax.engine.batch",
    "make_engine": "devjax.engine.backend",
}

__all__ = ["load_config", *sorted(_EXPORTS)]


def load_config(path=None, overrides=()):
    """The ``RunConfig`` of a YAML file (None: the built-in defaults) with ``a.b=value``
    overrides; a ``ConfigError`` naming the key path otherwise."""
    from devjax.run.config import load
    from devjax.stages.config import RunConfig

    return load(RunConfig, path, overrides)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'devjax' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
