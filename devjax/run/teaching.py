"""Teaching in a run directory (stage 4, ``--stages 4``): tutors who learn to teach the
robot of the run's Stage II predictors (stages/stage3/teaching.py).

teaching/attempts.json   one row per attempt: rule, tutor, attempt, the style, what the
                         tutor saw (outcome), the failure, Figs. 17-20's metrics
teaching/tutors.json     each tutor: its rule, the attempt it succeeded at (or null), its
                         learner's final state
teaching/summary.json    per rule: attempts to success beside the paper's 14/20/18, the
                         attempt teaching became appropriate beside 9/14/13, how often the
                         robot imitated an appropriate demonstration, the medians per
                         attempt, the trends
teaching/fig17_20.png, fig_attempts.png, timings.json

A run killed mid-population resumes from its last complete round: the state after each
round is kept in ``DIR/.teaching.rounds.json`` (with the stage's config digest) until the
stage is complete. The ``teaching`` section is this stage's identity alone (rundir.py
STAGE_ONLY): another study on the same run's predictors runs no earlier stage again.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from devjax.run import figures
from devjax.run.rundir import TEACHING_CHECKPOINT, RunDir, read_json, write_json
from devjax.run.stage2 import NAME as STAGE2
from devjax.stages.config import RunConfig
from devjax.stages.predictors import load_predictors
from devjax.stages.stage3.stage import robot_of
from devjax.stages.stage3.teaching import summarize, teach

NAME = "teaching"


def _checkpoint(run: RunDir):
    path = run.path / TEACHING_CHECKPOINT

    def save(state: dict) -> None:
        tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}")
        tmp.write_text(json.dumps({"config": run.stage_digest(NAME), "state": state}))
        os.replace(tmp, path)

    def load() -> dict | None:
        if not path.exists():
            return None
        try:
            saved = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            return None
        return saved["state"] if saved.get("config") == run.stage_digest(NAME) else None

    return save, load, path


def execute(cfg: RunConfig, run: RunDir, out: Path, log, progress: bool) -> dict:
    """Teach with the run's Stage II predictors and write the study into ``out``."""
    del progress
    if not run.is_complete(STAGE2):
        raise ValueError(
            f"teaching needs stage 2's predictors in {run.path}; run stages 1 and 2 first "
            "(--stages 1,2,4)"
        )
    d2 = run.stage_dir(STAGE2)
    _, names, kinds, planner, swipes = robot_of(cfg, read_json(d2 / "executed.json"),
                                                load_predictors(d2), log)  # fmt: skip
    save, load, path = _checkpoint(run)
    resume = load()
    if resume is not None:
        log(f"teaching: resuming after round {resume['round']} ({path})")
    state, seconds = teach(cfg, planner, names, kinds, swipes, log, resume, save)
    summary = summarize(cfg, state)
    write_json(out / "attempts.json", state["attempts"])
    write_json(out / "tutors.json", state["tutors"])
    write_json(out / "summary.json", summary)
    write_json(out / "timings.json", seconds)
    figures.teaching_trends(summary, out / "fig17_20.png")
    figures.attempts_to_success(summary, out / "fig_attempts.png")
    path.unlink(missing_ok=True)  # the stage's own folder holds it all now
    return summary


def load_summary(d: Path) -> dict:
    return read_json(d / "summary.json")


def _fmt(v) -> str:
    return "-" if v is None else f"{v:g}"


def _imitated(r: dict) -> str:
    if not r.get("appropriate_attempts"):  # none, or a study summarized before the count
        return "-"
    return f"{r['appropriate_successes']} of {r['appropriate_attempts']}"


def report(d: Path) -> list[str]:
    """The teaching study's section of report.md."""
    s = load_summary(d)
    done = read_json(d / "done.json")
    paper = ", ".join(map(str, s["paper_attempts"]))
    lines = [
        "## Teaching: tutors who learn (Figs. 17-20)",
        "",
        f"{sum(r['tutors'] for r in s['rules'].values())} tutors taught {s['task']}, each "
        f"until the robot succeeded or {s['budget']} attempts, in {done['seconds']:.1f} s. "
        f"The paper's three tutors needed {paper} attempts and taught appropriately (a "
        f"paused rectangle) from the {', '.join(map(str, s['paper_appropriate']))}th.",
        "",
        "| rule | tutors | succeeded | median attempts (all; successes) | appropriate from "
        "(median) | appropriate attempts imitated | understood (tutors; median attempt) | "
        "duration trend | curvature trend | pauses trend |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, r in s["rules"].items():
        tr = r["trends"]
        rhos = [tr[m]["rho"] for m in ("duration_s", "curvature", "pauses")]
        cells = ["-" if rho is None else f"{rho:+.2f}" for rho in rhos]
        lines.append(
            f"| {name} ({r['rule']}) | {r['tutors']} | {r['succeeded']} | "
            f"{_fmt(r['median_attempts']) if r['median_attempts'] else '> budget'}; "
            f"{_fmt(r['median_attempts_of_successes'])} | {_fmt(r['median_appropriate'])} | "
            f"{_imitated(r)} | {len(r['understood_at'])}; {_fmt(r['median_understood'])} | "
            + " | ".join(cells)
            + " |"
        )
    lines += [
        "",
        "Trends: Spearman's rho of each metric against the attempt number over all the "
        "rule's attempts (the paper's: duration up, curvature down, pauses up). Appropriate "
        "attempts imitated: the robot's successes among the paused rectangles it was shown. "
        "Understood: the robot's object passed through every place a paused demonstration "
        "stopped at.",
        "",
        "![Figs. 17-20 analogues](teaching/fig17_20.png)",
        "",
        "![attempts to success](teaching/fig_attempts.png)",
        "",
    ]
    return lines
