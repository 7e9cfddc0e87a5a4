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
    devjax.run_stages(cfg, "runs/paper")
    pred = devjax.load_predictors("runs/paper")
"""

from __future__ import annotations

from devjax._lazy import exports

# public name -> the module that defines it
_EXPORTS = {
    "RunConfig": "devjax.stages.config",
    "load_predictors": "devjax.stages.predictors",
    "Predictors": "devjax.stages.predictors",
    "explore": "devjax.stages.exploration",
    "run_stage1": "devjax.stages.stage1",
    "run_stage2": "devjax.stages.stage2",
    "simulate": "devjax.stages.simulation",
    # Not "run": that name is the devjax.run subpackage, which any import of it (such as
    # load_config's) sets as this package's attribute.
    "run_stages": "devjax.run.pipeline:run",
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


__getattr__, __dir__ = exports("devjax", _EXPORTS, globals())
