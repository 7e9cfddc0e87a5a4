"""Where the studies in benchmarks/ write: one JSON file under benchmarks/results/ per run,
then the summary at the top of RESULTS.md regenerated from all of them (summary.py). The
writer is the package's (devjax/bench/results.py), which ``devjax bench`` uses too."""

from __future__ import annotations

from pathlib import Path

import summary  # benchmarks/ is on sys.path when a script in it runs

from devjax.bench.results import card, command, machine  # noqa: F401 (the studies use them)
from devjax.bench.results import write as _write

RESULTS_DIR = summary.RESULTS_DIR


def write(name: str, payload: dict, rows: list[tuple[str, str, str]] = ()) -> Path:
    """Save ``payload`` as benchmarks/results/NAME-DATE-HOST.json (devjax.bench.results.write)
    and regenerate RESULTS.md's summary."""
    return _write(name, payload, rows, RESULTS_DIR)
