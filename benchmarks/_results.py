"""Where benchmarks write: a JSON file under benchmarks/results/ and a row in RESULTS.md."""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS_MD = HERE / "RESULTS.md"
RESULTS_DIR = HERE / "results"
HEADER = (
    "| figure | value | machine | card | batch | date | command |\n"
    "| --- | --- | --- | --- | --- | --- | --- |\n"
)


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


def write(name: str, payload: dict, rows: list[tuple[str, str, str]]) -> Path:
    """Save ``payload`` as JSON and append ``rows`` of (figure, value, batch) to RESULTS.md."""
    today = _dt.date.today().isoformat()
    RESULTS_DIR.mkdir(exist_ok=True)
    payload = {"machine": machine(), "card": card(), "date": today, "command": command(), **payload}
    path = RESULTS_DIR / f"{name}-{today}-{platform.node() or 'host'}.json"
    path.write_text(json.dumps(payload, indent=2) + "\n")
    text = RESULTS_MD.read_text() if RESULTS_MD.exists() else "# Benchmark results\n\n" + HEADER
    if HEADER not in text:
        text += "\n" + HEADER
    for figure, value, batch in rows:
        text += (
            f"| {figure} | {value} | {payload['machine']} | {payload['card']} | {batch} | "
            f"{today} | `{payload['command']}` |\n"
        )
    RESULTS_MD.write_text(text)
    return path
