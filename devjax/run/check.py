"""``devjax check RUN_DIR``: verify a whole run directory against its own records.

Every stage folder's artifacts against the sizes and sha256 its done.json lists
(integrity.py), its done.json against the run's config.yaml, and what a killed run left
(partial folders, which the next run deletes: not damage). One line a stage; the exit
status is 0 when every stage present is intact, 1 when one is damaged, 2 when the folder
is not a run directory.
"""

from __future__ import annotations

import json
from pathlib import Path

from devjax.run import integrity
from devjax.run.rundir import CONFIG_NAME, TEACHING_CHECKPOINT, RunDir, RunDirError

STAGE_DIRS = ("stage1", "stage2", "stage3", "teaching", "exploration")


def check(path: str | Path) -> tuple[list[str], bool]:
    """(one line a stage and leftover, intact?) of the run directory ``path``; RunDirError
    when it is not one (no readable config.yaml)."""
    path = Path(path)
    if not (path / CONFIG_NAME).is_file():
        raise RunDirError(f"{str(path)!r} is not a run directory (no {CONFIG_NAME})")
    try:
        rd = RunDir.existing(path)
    except RunDirError as e:
        return [f"{CONFIG_NAME}: DAMAGED: {e}"], False
    lines, ok = [], True
    for name in STAGE_DIRS:
        folder = path / name
        if not folder.exists():
            continue
        complete, why = rd.stage_state(name)
        if complete and why:  # a record from before the artifact lists
            lines.append(f"{name}: complete, not verified: {why}")
        elif complete:
            listed = _listed(folder)
            size = sum(a["bytes"] for a in listed.values())
            lines.append(f"{name}: ok, {len(listed)} artifacts, {size / 1e6:.1f} MB")
        elif why is None:
            ok = False
            lines.append(f"{name}: DAMAGED: no done.json (a stage folder is complete or absent)")
        else:
            ok = False
            lines.append(f"{name}: DAMAGED: {why}")
    lines += _teaching_progress(rd)
    for partial in sorted(path.glob(".*.partial-*")):
        if _alive(partial.name.rsplit("-", 1)[-1]):
            lines.append(f"{partial.name}: being written now (its process is running here)")
        else:
            lines.append(f"{partial.name}: left by a run killed mid-stage (the next run "
                         "deletes it)")  # fmt: skip
    if not lines:
        lines.append("no stage complete yet")
    return lines, ok


def _teaching_progress(rd: RunDir) -> list[str]:
    """A line on the teaching study's checkpoint, where a study is under way (hours at
    scale: docs/teaching.md): the rounds done, the tutors who succeeded so far, and whether
    the run's teaching section is still the one it was made for (else the next run starts
    the study over)."""
    file, over = rd.path / TEACHING_CHECKPOINT, "the next run of stage 4 starts the study over"
    if not file.exists():
        return []
    try:
        saved = json.loads(file.read_text())
        state = saved["state"]
        done, tutors = state["round"], state["tutors"]
        succeeded = sum(t["success_at"] is not None for t in tutors)
    except (OSError, ValueError, KeyError, TypeError):
        return [f"{TEACHING_CHECKPOINT}: unreadable ({over})"]
    budget = rd.resolved.get("teaching", {}).get("budget", "?")
    if saved.get("config") != rd.stage_digest("teaching"):
        return [f"{TEACHING_CHECKPOINT}: {done} rounds of another teaching config ({over})"]
    return [
        f"teaching: under way, {done} of {budget} rounds done, {succeeded} of {len(tutors)} "
        f"tutors succeeded so far ({TEACHING_CHECKPOINT}; --stages 4 --resume continues it)"
    ]


def _alive(pid: str) -> bool:
    """Whether the process of that pid (a partial folder's suffix) runs on this host."""
    import os

    try:
        os.kill(int(pid), 0)
    except (ValueError, ProcessLookupError):
        return False
    except PermissionError:  # another user's: alive
        return True
    return True


def _listed(folder: Path) -> dict:
    try:
        return json.loads((folder / integrity.DONE).read_text()).get("artifacts", {})
    except (OSError, ValueError):
        return {}
