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


def _insert_rows(text: str, script: str, rows_md: str, title: str) -> str:
    """``text`` with ``rows_md`` appended to the table of the section whose heading names
    ``script`` (a new section, titled ``title``, at the end if there is none)."""
    lines = text.splitlines(keepends=True)
    head = next(
        (i for i, ln in enumerate(lines) if ln.startswith("## ") and f"`{script}`" in ln), None
    )
    if head is None:
        if not text.endswith("\n"):
            text += "\n"
        return text + f"\n## {title} (`{script}`)\n\n" + HEADER + rows_md
    end = next((i for i in range(head + 1, len(lines)) if lines[i].startswith("## ")), len(lines))
    body = lines[head + 1 : end]
    if not any(ln.startswith("| figure |") for ln in body):
        # The section's first table of figures, after its text (and any table of its own).
        while body and not body[-1].strip():
            body.pop()
        body.append("\n" + HEADER + rows_md + "\n")
    else:
        # Rows go after the section's last table row.
        last = max(i for i, ln in enumerate(body) if ln.startswith("|"))
        body.insert(last + 1, rows_md)
    return "".join(lines[: head + 1] + body + lines[end:])


def write(name: str, payload: dict, rows: list[tuple[str, str, str]], title: str = "") -> Path:
    """Save ``payload`` as JSON (``name`` heads the file name) and add ``rows`` of (figure,
    value, batch) to the section of RESULTS.md whose heading names the running script
    (created, titled ``title``, if missing)."""
    today = _dt.date.today().isoformat()
    RESULTS_DIR.mkdir(exist_ok=True)
    payload = {"machine": machine(), "card": card(), "date": today, "command": command(), **payload}
    path = RESULTS_DIR / f"{name}-{today}-{platform.node() or 'host'}.json"
    path.write_text(json.dumps(payload, indent=2) + "\n")
    text = RESULTS_MD.read_text() if RESULTS_MD.exists() else "# Benchmark results\n"
    rows_md = "".join(
        f"| {figure} | {value} | {payload['machine']} | {payload['card']} | {batch} | "
        f"{today} | `{payload['command']}` |\n"
        for figure, value, batch in rows
    )
    script = Path(sys.argv[0]).name
    RESULTS_MD.write_text(_insert_rows(text, script, rows_md, title or script))
    return path
