"""The run layer: ``devjax run`` and ``devjax sweep``.

- config.py: YAML configs mapped onto the typed dataclasses (errors name the key path);
- pipeline.py: the stages of a run, in order, in one run directory;
- rundir.py: the run directory (atomic stage folders, resumable);
- stage1.py, stage2.py: what each stage writes there, and its section of report.md;
- figures.py: the report's figures;
- sweep.py: ``sweep``, one run per point of a grid of overrides.
"""

from devjax._lazy import exports

# public name -> the module that defines it (loaded on first use: devjax/_lazy.py)
_EXPORTS = {
    "ConfigError": "devjax.run.config",
    "from_dict": "devjax.run.config",
    "load": "devjax.run.config",
    "to_dict": "devjax.run.config",
    "STAGES": "devjax.run.pipeline",
    "Step": "devjax.run.pipeline",
    "run": "devjax.run.pipeline",
    "RunDir": "devjax.run.rundir",
    "RunDirError": "devjax.run.rundir",
}

__all__ = [
    "STAGES",
    "ConfigError",
    "RunDir",
    "RunDirError",
    "Step",
    "from_dict",
    "load",
    "run",
    "to_dict",
]

__getattr__, __dir__ = exports("devjax.run", _EXPORTS, globals())
