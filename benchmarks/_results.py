"""Where benchmarks write: one JSON file under benchmarks/results/ per run, then the summary
at the top of RESULTS.md regenerated from all of them (summary.py)."""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import summary  # benchmarks/ is on sys.path when a script in it runs

RESULTS_DIR = summary.RESULTS_DIR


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
        out = subprocess.run(
            ["nvidia-smi", "--query-gpu=name", "--format=csv,noheader"],
            capture_output=True,
            text=True,
            timeout=10,
        )
        if out.returncode == 0 and out.stdout.strip():
            return out.stdout.strip().splitlines()[0]
    except (OSError, subprocess.TimeoutExpired):
        pass
    return "none (CPU)"


def command() -> str:
    return " ".join(["python", *sys.argv])


def write(name: str, payload: dict, rows: list[tuple[str, str, str]] = ()) -> Path:
    """Save ``payload`` as JSON (``name`` heads the file name: NAME-DATE-HOST.json) with the
    machine, card, date and command, and the run's own ``rows`` of (figure, value, batch)
    (what it printed); then regenerate RESULTS.md's summary from every JSON there."""
    today = _dt.date.today().isoformat()
    RESULTS_DIR.mkdir(exist_ok=True)
    payload = {
        "machine": machine(),
        "card": card(),
        "date": today,
        "command": command(),
        **payload,
        "rows": [{"figure": f, "value": v, "batch": b} for f, v, b in rows],
    }
    path = RESULTS_DIR / f"{name}-{today}-{platform.node() or 'host'}.json"
    path.write_text(json.dumps(payload, indent=2) + "\n")
    summary.update()
    return path
