"""The run layer: ``devjax run`` and ``devjax sweep``.

- config.py: YAML configs mapped onto the typed dataclasses (errors name the key path);
- pipeline.py: the stages of a run, in order, in one run directory;
- rundir.py: the run directory (atomic stage folders, resumable);
- stage1.py, stage2.py: what each stage writes there, and its section of report.md;
- figures.py: the report's figures;
- sweep.py: ``sweep``, one run per point of a grid of overrides.
"""

from devjax.run.config import ConfigError, from_dict, load, to_dict
from devjax.run.pipeline import STAGES, Step, run
from devjax.run.rundir import RunDir, RunDirError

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
