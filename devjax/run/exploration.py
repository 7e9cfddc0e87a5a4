"""The exploration study in a run directory (stage 5, ``--stages 5``): random exploration
against each active rule on the run's Stage I primitives (stages/stage2/exploration_study.py).

exploration/summary.json   per rule: the curves in executions (mean, 95 % interval, per
                           seed), where each reaches random's final effect error, the
                           development order, the rounds' overhead
exploration/runs.json      each run's history: per round, its executions per primitive and
                           its held-out metrics; its seconds
exploration/fig_curves.png, timings.json
exploration/fig_stage1.png  Stage I's study (``exploration.stage1``): when the four kinds
                           appear from random and from active swipes

The ``exploration`` section is this stage's identity alone (rundir.py STAGE_ONLY): another
study on the same run's primitives runs no earlier stage again. A study killed mid-way
resumes from its last complete round to the same result: the state after each round
(every run's executions and CV choices, the pools and the held-out executions) is kept in
``DIR/.exploration.rounds.npz`` with the stage's config digest until the stage is complete.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from devjax.run import figures
from devjax.run.rundir import EXPLORATION_CHECKPOINT, RunDir, read_json, write_json
from devjax.run.stage1 import NAME as STAGE1
from devjax.stages.config import RunConfig
from devjax.stages.stage2.exploration_study import run_study

NAME = "exploration"
STATE_KEY = "state.json"  # the checkpoint's JSON state, beside its arrays


def execute(cfg: RunConfig, run: RunDir, out: Path, log, progress: bool) -> dict:
    """Run the study on the run's Stage I primitives and write it into ``out``."""
    del progress
    if not run.is_complete(STAGE1):
        raise ValueError(
            f"the exploration study needs stage 1's primitives in {run.path}; run stage 1 "
            "first (--stages 1,5)"
        )
    primitives = read_json(run.stage_dir(STAGE1) / "primitives.json")
    checkpoint = RoundsFile(run)
    summary, runs, seconds = run_study(cfg, primitives, log, checkpoint)
    write_json(out / "summary.json", summary)
    write_json(out / "runs.json", [{"name": r.name, "rule": r.rule, "seed": r.group,
                                    "history": r.history, "seconds": r.seconds}
                                   for r in runs])  # fmt: skip
    write_json(out / "timings.json", seconds)
    figures.exploration_curves(summary, out / "fig_curves.png")
    if "stage1" in summary:
        figures.exploration_stage1(summary["stage1"], out / "fig_stage1.png")
    checkpoint.path.unlink(missing_ok=True)  # the stage's own folder holds it all now
    return summary


class RoundsFile:
    """The study's checkpoint in the run directory (``DIR/.exploration.rounds.npz``): the
    state after its last complete round, with the stage's config digest; another config's
    is ignored (the study starts over)."""

    def __init__(self, run: RunDir):
        self.path = run.path / EXPLORATION_CHECKPOINT
        self.digest = run.stage_digest(NAME)

    def save(self, state: dict, arrays: dict[str, np.ndarray]) -> None:
        text = json.dumps({"config": self.digest, "state": state})
        tmp = self.path.with_name(f"{self.path.stem}.tmp-{os.getpid()}.npz")
        np.savez(tmp, **arrays, **{STATE_KEY: np.array(text)})
        os.replace(tmp, self.path)

    def load(self) -> tuple[dict, dict[str, np.ndarray]] | None:
        if not self.path.exists():
            return None
        try:
            with np.load(self.path, allow_pickle=False) as f:
                arrays = {k: f[k] for k in f.files}
            saved = json.loads(str(arrays.pop(STATE_KEY)))
        except (OSError, ValueError, KeyError):
            return None
        if saved.get("config") != self.digest:
            return None
        return saved["state"], arrays


def load_summary(d: Path) -> dict:
    return read_json(d / "summary.json")


def _cm(v) -> str:
    return "-" if v is None else f"{v:.2f}"


def report(d: Path) -> list[str]:
    """The study's section of report.md."""
    s = load_summary(d)
    names = s["primitives"]
    lines = [
        "## Exploration: random against active rules (issue 51)",
        "",
        f"{len(s['rules'])} rules x {s['seeds']} seeds, {s['budget']} executions each in "
        f"{s['rounds']} rounds, on {s['test_objects']} held-out objects a seed. Final "
        "values are the mean over seeds at the whole budget; 'reaches random' is where the "
        "rule's mean effect error first reaches random exploration's final one (share of "
        "the budget).",
        "",
        "| rule | "
        + " | ".join(f"{n} accuracy / error (cm)" for n in names)
        + " | "
        + " | ".join(f"{n} reaches random" for n in names)
        + " | effect plateau order (seeds) | overhead |",
        "| --- " * (2 + 2 * len(names)) + "| --- |",
    ]
    for rule in s["rules"]:
        c = s["curves"][rule]
        cells = [f"{100 * c['affordance_accuracy'][n]['mean'][-1]:.1f} % / "
                 f"{_cm(c['effect_error_cm'][n]['mean'][-1])}" for n in names]  # fmt: skip
        reach = s["reach"].get(rule, {})
        shares = []
        for n in names:
            r = reach.get(n, {})
            shares.append("-" if r.get("share_of_budget") is None
                          else f"{100 * r['share_of_budget']:.0f} %")  # fmt: skip
        o = s["development_order"][rule]["effect_error_cm"]
        lines.append(f"| {rule} | " + " | ".join(cells) + " | " + " | ".join(shares)
                     + f" | {o['modal'] or '-'} ({o['modal_seeds']}) | "
                     f"{100 * s['overhead'][rule]['overhead']:.0f} % |")  # fmt: skip
    lines += ["", "![exploration curves](exploration/fig_curves.png)", ""]
    if "stage1" in s:
        st = s["stage1"]
        lines += [
            f"Stage I: {st['n']} swipes in rounds of {st['batch']}, over the same seeds: how "
            "many seeds' clusters name the paper's four kinds (no-touch, push, grasp, "
            "release) at the end, and the median swipes at which they first did.",
            "",
            "| rule | four kinds at the end (seeds) | first at (median swipes) |",
            "| --- | --- | --- |",
        ]
        for rule, r in st["rules"].items():
            first = "-" if r["median_first_four"] is None else f"{r['median_first_four']:g}"
            lines.append(f"| {rule} | {r['four_at_end']} of {len(r['seeds'])} | {first} |")
        lines += ["", "![Stage I](exploration/fig_stage1.png)", ""]
    return lines
