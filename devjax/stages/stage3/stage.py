"""Stage III of a run: every task taught with every kind of demonstration, ``seeds`` times
(tasks.py); the goal-emulation study (emulation.py); the pause detector's sweep
(pause_sweep.py). This module holds what the robot imitates with (``robot_of``: the
planner of Stage II's predictors, the primitives' Table I swipes) and the stage's result.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from devjax.stages.config import RunConfig
from devjax.stages.predictors import Predictors
from devjax.stages.primitives import primitive_params
from devjax.stages.stage1 import kind_of
from devjax.stages.stage3.budget import error_budget
from devjax.stages.stage3.emulation import emulation_study, emulation_summary
from devjax.stages.stage3.pause_sweep import pause_sweep, sweep_f1
from devjax.stages.stage3.planner import Planner, make_planner
from devjax.stages.stage3.tasks import Log, run_task, summarize
from devjax.world.swipe import SwipeParams


@dataclasses.dataclass(frozen=True)
class Stage3Summary:
    """What Stage III found (``stage3/summary.json``): a function of config and seed.

    Attributes:
      tasks: per task, per kind of demonstration (tasks.summarize): ``success_rate`` (the
        task's outcome) and ``success_ci95``, ``precise_rate`` (within ``goal_tolerance``),
        ``goal_error_cm`` quartiles, ``rate_by_tolerance`` at ``tolerances_cm``, ``n``,
        ``f1`` (the pause detector's mean boundary F1 against the tutor's pauses),
        ``steps`` (mean steps executed), ``failures`` (reason -> count).
      emulation: the goal-emulation study's medians (cm): executed error of the grid's
        choice, of the refined one, of the best end of the exhaustive simulation; their
        predicted errors; ``n``.
      sweep_f1: the pause detector's F1 at the default noise, tremor and threshold of the
        sweep (None without a sweep).
      primitives: the primitives planned with.
      oracle: as ``tasks``, for the oracle's imitations (oracle.py; empty without:
        ``stage3.oracle_seeds``).
      budget: the error budget per step type (budget.py): ``all`` the tasks' steps
        together, then per task.
    """

    tasks: dict[str, dict[str, dict]]
    emulation: dict
    sweep_f1: float | None
    primitives: tuple[str, ...]
    oracle: dict = dataclasses.field(default_factory=dict)
    budget: dict = dataclasses.field(default_factory=dict)

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d["primitives"] = list(self.primitives)
        return d

    @classmethod
    def from_json(cls, d: dict) -> Stage3Summary:
        fields = {f.name for f in dataclasses.fields(cls)}
        kw = {k: v for k, v in d.items() if k in fields}
        return cls(**{**kw, "primitives": tuple(kw["primitives"])})


@dataclasses.dataclass(frozen=True)
class Stage3Result:
    """Everything Stage III computed.

    Attributes:
      records: one per demonstration: task, kind, seed, the segmentation, success, errors,
        the steps, the failure reason (``stage3/imitations.json``).
      examples: per task and kind, the first demonstration's speed profile, pauses,
        subgoal frames, true and perceived paths and the imitation's poses step by step
        (the report's figures).
      emulation: the goal-emulation study, one row per goal.
      sweep: the pause detector's sweep, one row per (noise, tremor, threshold).
      summary: the headline numbers; seconds: wall time of each part.
      oracle: the oracle's records, as ``records`` (``stage3/oracle.json``).
    """

    records: list[dict]
    examples: list[dict]
    emulation: list[dict]
    sweep: list[dict]
    summary: Stage3Summary
    seconds: dict[str, float]
    oracle: list[dict] = dataclasses.field(default_factory=list)


def planner_of(cfg: RunConfig, executed: list[dict], predictors: Predictors, grid=None) -> Planner:
    """The planner of Stage II's executed primitives on the ends Stage II.b drew from."""
    s3, s2 = cfg.stage3, cfg.stage2
    rings, directions, levels = grid or (s3.rings, s3.directions, s3.levels)
    heights = s2.end_height
    if heights is None:  # horizontal ends only: each primitive's own end height
        z = float(np.mean([p["params"]["end"][2] for p in executed]))
        heights, levels = (z, z), 1
    targets = {p["name"]: np.asarray(p["params"]["target"]) for p in executed}
    held_reach = s2.in_hand_end_reach if s2.in_hand_offsets == "hand" else None
    return make_planner(predictors, targets, s2.end_reach, heights, rings=rings,
                        directions=directions, levels=levels, vis_weight=s3.vis_weight,
                        held_heights=s2.in_hand_end_height,
                        held_reach=held_reach)  # fmt: skip


def swipes_of(cfg: RunConfig, executed: list[dict]) -> SwipeParams:
    """(B) the executed primitives' Table I swipes."""
    parts = [primitive_params(p, cfg.stage1.sampler.init, 1) for p in executed]
    return SwipeParams(*(np.concatenate(f) for f in zip(*parts, strict=True)))


def robot_of(cfg: RunConfig, executed: list[dict], predictors: Predictors, log: Log = print):
    """What the robot imitates with: the executed primitives that have both predictors,
    their names and kinds, the planner and their Table I swipes."""
    # A primitive without an effect predictor (too few successful executions in Stage II)
    # cannot be planned with: the robot imitates with the others.
    usable = [p for p in executed if p["name"] in predictors.effect
              and p["name"] in predictors.affordance]  # fmt: skip
    left_out = [p["name"] for p in executed if p not in usable]
    if left_out:
        log(f"stage 3: no effect predictor for {', '.join(left_out)}: planned without")
    if not usable:
        raise ValueError("Stage II learned no effect predictor: nothing to imitate with")
    names = [p["name"] for p in usable]
    kinds = [kind_of(n) for n in names]
    return usable, names, kinds, planner_of(cfg, usable, predictors), swipes_of(cfg, usable)


def run_stage3(
    cfg: RunConfig, executed: list[dict], predictors: Predictors, log: Log = print
) -> Stage3Result:
    """Everything of Stage III from Stage II's executed primitives and predictors."""
    s3 = cfg.stage3
    executed, names, kinds, planner, swipes = robot_of(cfg, executed, predictors, log)
    seconds: dict[str, float] = {}
    records, examples, best = [], [], []
    coarse = planner_of(cfg, executed, predictors, s3.exhaustive)  # the exhaustive ends
    for t, task in enumerate(s3.tasks):
        t0 = time.perf_counter()
        rec, ex, secs, top = run_task(cfg, t, planner, names, kinds, swipes, log, coarse)
        records += rec
        examples += ex
        best += top
        for k, v in secs.items():
            seconds[f"{task.name}_{k}"] = v
        rates = {
            d.name: [
                np.mean([r[f] for r in rec if r["kind"] == d.name])
                for f in ("success", "precise_success")
            ]
            for d in task.demos
        }
        log(
            f"stage 3: {task.name}: {len(rec)} imitations in {time.perf_counter() - t0:.1f} s; "
            + ", ".join(f"{k} {v:.2f} (precise {p:.2f})" for k, (v, p) in rates.items())
        )
        if top:
            won = {d.name: np.mean([r["success"] for r in top if r["kind"] == d.name])
                   for d in task.demos}  # fmt: skip
            log(f"stage 3: {task.name}: the oracle on {len(top)} demonstrations: "
                + ", ".join(f"{k} {v:.2f}" for k, v in won.items()))  # fmt: skip
    t0 = time.perf_counter()
    emulation = emulation_study(cfg, planner, coarse, names, kinds, swipes, log)
    seconds["emulation_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    sweep = pause_sweep(cfg, log)
    seconds["sweep_s"] = time.perf_counter() - t0
    oracle = summarize(best, s3.goal_tolerance) if best else {}
    budget = {"all": error_budget(records)}
    budget.update({t.name: error_budget([r for r in records if r["task"] == t.name])
                   for t in s3.tasks})  # fmt: skip
    summary = Stage3Summary(summarize(records, s3.goal_tolerance), emulation_summary(emulation),
                            sweep_f1(sweep, s3), tuple(names), oracle, budget)  # fmt: skip
    return Stage3Result(records, examples, emulation, sweep, summary, seconds, best)
