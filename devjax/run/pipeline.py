"""The orchestrator: the stages of a run, in order, in one run directory.

Each stage is a ``Step`` (run/stage1.py, run/stage2.py, run/stage3.py): a function of
(config, run directory, partial folder, log, progress) that reads the artifacts of earlier
stages from the directory and writes its own into the partial folder, which the run
directory commits atomically (rundir.py), and its section of the report. ``resume`` skips
stages already complete for this config. The pipeline only assembles: the report is the
sections of the complete stages, in order.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from contextlib import nullcontext
from pathlib import Path
from typing import NamedTuple

from devjax.run import config as config_mod
from devjax.run import exploration, recording, stage1, stage2, stage3, teaching
from devjax.run.rundir import RunDir
from devjax.stages.config import RunConfig

Log = Callable[[str], None]


class Step(NamedTuple):
    """One stage of a run: its folder's name, what runs it, how its summary is read back
    from a complete folder, and its section of report.md."""

    name: str
    execute: Callable
    load_summary: Callable[[Path], object]
    report: Callable[[Path], list[str]]


STAGES: dict[int, Step] = {
    1: Step(stage1.NAME, stage1.execute, stage1.load_summary, stage1.report),
    2: Step(stage2.NAME, stage2.execute, stage2.load_summary, stage2.report),
    3: Step(stage3.NAME, stage3.execute, stage3.load_summary, stage3.report),
    # Not among the default stages: tutors who learn, a population study (--stages 4).
    4: Step(teaching.NAME, teaching.execute, teaching.load_summary, teaching.report),
    # Nor this: random exploration against active rules, a study on Stage I's primitives
    # (--stages 1,5).
    5: Step(exploration.NAME, exploration.execute, exploration.load_summary, exploration.report),
}


def run(
    cfg: RunConfig,
    out: str | Path,
    *,
    stages: Sequence[int] = (1, 2, 3),
    resume: bool = False,
    force: bool = False,
    log: Log = print,
    progress: bool = False,
    profile=None,
) -> dict[int, object]:
    """Run the chosen stages, in order; returns each stage's summary (``Stage1Summary``,
    ``Stage2Summary``, ``Stage3Summary``; the teaching and exploration studies' as dicts).
    ``profile``: a ``run.profile.RunProfile`` entered around the call, told which stage
    runs."""
    bad = [s for s in stages if s not in STAGES]
    if bad:
        raise ValueError(f"stages are 1, 2, 3, 4 (teaching) and 5 (exploration), got {bad}")
    if cfg.backend == "mjx-warp":  # before the run directory is touched: nothing to lose
        from devjax.engine.warp import require_warp

        require_warp()
    rd = RunDir(out, config_mod.to_dict(cfg), force=force, lock=True)
    try:
        if rd.cleared_lock:
            c = rd.cleared_lock
            log(f"run directory: cleared the lock of a run that is no longer running (pid "
                f"{c.get('pid')} on {c.get('host')}, since {c.get('since')})")  # fmt: skip
        summaries = {}
        for s in sorted(set(stages)):
            step = STAGES[s]
            if resume:
                complete, why = rd.stage_state(step.name)
                if complete:
                    note = f" ({why})" if why else ""
                    log(f"stage {s}: complete, skipped (--resume){note}")
                    summaries[s] = step.load_summary(rd.stage_dir(step.name))
                    continue
                if why:
                    log(f"stage {s}: {rd.stage_dir(step.name)} is not usable: {why}; "
                        "running it again")  # fmt: skip
            t0 = time.perf_counter()
            tmp = rd.begin(step.name)
            with profile.stage(step.name) if profile else nullcontext():
                summaries[s] = step.execute(cfg, rd, tmp, log, progress)
            rd.commit(step.name, tmp, {"seconds": time.perf_counter() - t0})
            log(f"stage {s}: done in {time.perf_counter() - t0:.1f} s -> "
                f"{rd.stage_dir(step.name)}")  # fmt: skip
        recording.record(cfg, rd, log)  # after the stages, from their artifacts (off: nothing)
        rd.write_report(report(cfg, rd))
        return summaries
    finally:
        rd.unlock()


def report(cfg: RunConfig, rd: RunDir) -> str:
    """report.md from the complete stages of the run directory."""
    lines = ["# devjax run", "", f"Config: `{rd.path / 'config.yaml'}` (seed {cfg.seed}).", ""]
    for s, step in STAGES.items():
        if rd.is_complete(step.name):
            lines += step.report(rd.stage_dir(step.name))
        elif s == 1:
            lines += ["Stage I has not run in this directory.", ""]
    lines += recording.report(rd)
    return "\n".join(lines) + "\n"
