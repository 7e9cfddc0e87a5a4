"""What a benchmark leaves behind: one JSON file per run (the machine, card, date and
command, the benchmark's payload, and the rows of figures it printed), under the results
folder, and the figures as a table on the terminal.

In a clone of devjax the folder is benchmarks/results/, and writing a file regenerates the
summary that opens benchmarks/RESULTS.md (benchmarks/summary.py, which belongs to the clone:
the summary is the project's record, not the package's). Installed elsewhere, the folder is
``--results`` (default ./benchmarks/results) and nothing else is touched.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import runpy
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

RESULTS_DIR = Path("benchmarks") / "results"


class Figure(NamedTuple):
    """One printed figure of merit, with its peer measured in the same run.

    ratio: how many times faster than the peer (peer time / ours, or our rate / the
    peer's); None where there is no peer here (say why in ``peer``).
    """

    figure: str
    value: str
    peer: str
    ratio: float | None
    device: str
    compile_s: float | None


class Report(NamedTuple):
    """One benchmark's run: the results file's name head (``bench_rollout-cpu``), its JSON
    payload, its rows of (figure, value, batch) for RESULTS.md's summary, and the figures
    to print."""

    name: str
    payload: dict
    rows: list[tuple[str, str, str]]
    figures: list[Figure]


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores"


def card() -> str:
    try:
        out = subprocess.run(["nvidia-smi", "--query-gpu=name", "--format=csv,noheader"],
                             capture_output=True, text=True, timeout=10)  # fmt: skip
        if out.returncode == 0 and out.stdout.strip():
            return out.stdout.strip().splitlines()[0]
    except (OSError, subprocess.TimeoutExpired):
        pass
    return "none (CPU)"


def command() -> str:
    """The command line that ran: ``devjax bench ...``, or ``python benchmarks/x.py ...``."""
    if Path(sys.argv[0]).name in ("devjax", "cli.py", "__main__.py"):
        return " ".join(["devjax", *sys.argv[1:]])
    return " ".join(["python", *sys.argv])


def write(name: str, payload: dict, rows: list[tuple[str, str, str]] = (),
          results_dir: str | Path = RESULTS_DIR, cmd: str | None = None) -> Path:  # fmt: skip
    """Save ``payload`` as JSON (``name`` heads the file name: NAME-DATE-HOST.json) with the
    machine, card, date and command (``cmd``, else this process's), and the run's ``rows``
    of (figure, value, batch); then, in a clone, regenerate RESULTS.md's summary from every
    JSON there."""
    results_dir = Path(results_dir)
    today = _dt.date.today().isoformat()
    results_dir.mkdir(parents=True, exist_ok=True)
    payload = {
        "machine": machine(),
        "card": card(),
        "date": today,
        "command": cmd or command(),
        **payload,
        "rows": [{"figure": f, "value": v, "batch": b} for f, v, b in rows],
    }
    path = results_dir / f"{name}-{today}-{platform.node() or 'host'}.json"
    path.write_text(json.dumps(payload, indent=2) + "\n")
    summary = results_dir.parent / "summary.py"
    if summary.exists() and (results_dir.parent / "RESULTS.md").exists():
        runpy.run_path(str(summary))["update"]()
    return path


def table(figures: list[Figure]) -> list[str]:
    """The figures as an aligned text table."""
    head = ("figure", "value", "peer (same run)", "ratio", "device", "compile s")
    cells = [head] + [
        (
            f.figure,
            f.value,
            f.peer,
            "-" if f.ratio is None else f"{f.ratio:.2f}x",
            f.device,
            "-" if f.compile_s is None else f"{f.compile_s:.1f}",
        )  # fmt: skip
        for f in figures
    ]
    widths = [max(len(r[i]) for r in cells) for i in range(len(head))]
    out = []
    for i, r in enumerate(cells):
        out.append("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
        if i == 0:
            out.append("  ".join("-" * w for w in widths))
    return out
