"""Teaching as a population study (paper Section IV-C, Figs. 17-20): tutors who learn to
teach Stage III's robot a task, each until the robot succeeds or a budget of attempts.

One round = one attempt of every tutor still teaching, all of them demonstrated, watched
and imitated together (``stage.imitate_all``: one scene runner, the run's engine). After
it, each tutor sees its attempt's outcome (tutors.py ``Outcome``: nothing of the robot's
parse or plan) and changes its next demonstration by its rule. The rounds are the unit of
resumption: ``checkpoint`` gets the whole state after each one, and ``resume`` continues
from it, to the same result as a run never stopped (every draw is seeded by the tutor and
the round, not by what ran before in the process).

Per attempt the study keeps what Figs. 17-20 plot: the demonstration's duration (from
leaving the initial display to reaching the goal, pauses included), its median curvature
(the change of the tangent's angle per metre of path, on the demonstrated path smoothed
over 0.1 s and resampled every 5 mm), the pauses the robot detected and their lengths;
and whether teaching was "appropriate" by then (a rectangular demonstration with a pause
the robot detected, the paper's criterion).

Randomness: a tutor's prior from ``default_rng((seed, STREAM_TEACHING, rule, tutor))``,
its attempt k's placement, tremor and random subgoal from ``(..., k)``, its learning
draw from ``(..., k, 1)``; the camera's noise from the run's key folded with the stream
and the round.
"""

from __future__ import annotations

import dataclasses
import time
from collections import Counter
from collections.abc import Callable

import jax
import numpy as np
from scipy.ndimage import gaussian_filter1d

from devjax.stages.config import RunConfig
from devjax.stages.stage3.planner import Planner
from devjax.stages.stage3.tasks import Attempt, imitate_all, task_goal, task_placements
from devjax.stages.stage3.tutor import Demonstration, demonstrate
from devjax.stages.stage3.tutors import first, learn, outcome_of, stop_places, style_from_json

STREAM_TEACHING = 34
PAPER_ATTEMPTS = (14, 20, 18)  # the paper's three tutors: attempts to the robot's success
PAPER_APPROPRIATE = (9, 14, 13)  # ... and the attempt from which they taught appropriately
Log = Callable[[str], None]


def median_curvature(positions: np.ndarray, motion: tuple[float, float], dt: float,
                     step: float = 0.005, smooth_s: float = 0.1) -> float:  # fmt: skip
    """The median change of the tangent's angle per metre of path (1/m) over the motion
    (``motion``: (start, end) s) of a path (T, 3) sampled every ``dt`` s: smoothed over
    ``smooth_s``, resampled every ``step`` m of its length (pauses then take no room)."""
    a, b = int(round(motion[0] / dt)), int(round(motion[1] / dt)) + 1
    p = gaussian_filter1d(np.asarray(positions, np.float64), smooth_s / dt, axis=0)[a:b]
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    if s[-1] < 3 * step:
        return 0.0
    grid = np.arange(0.0, s[-1], step)
    q = np.stack([np.interp(grid, s, p[:, i]) for i in range(3)], axis=1)
    v = np.diff(q, axis=0)
    v /= np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)
    angle = np.arccos(np.clip((v[1:] * v[:-1]).sum(axis=1), -1.0, 1.0))
    return float(np.median(angle / step))


def attempt_metrics(style, demo: Demonstration, record: dict) -> dict:
    """What Figs. 17-20 plot of one attempt, and whether it was appropriate."""
    pauses = [b - a for a, b in record["pauses"]]
    return {
        "duration_s": float(demo.motion[1] - demo.motion[0]),
        "curvature": median_curvature(demo.positions, demo.motion, demo.dt),
        "pauses": len(pauses),
        "pause_s": float(np.mean(pauses)) if pauses else 0.0,
        "appropriate": bool(style.path == "rectangle" and len(pauses) > 0),
    }


def _rng(seed: int, rule: int, tutor: int, *more: int) -> np.random.Generator:
    return np.random.default_rng((seed, STREAM_TEACHING, rule, tutor, *more))


def robot_config(cfg: RunConfig) -> RunConfig:
    """The run's config with the robot's pause threshold and camera noise while it is
    taught (``teaching.robot_pause_s``, ``robot_depth_noise``; None: Stage III's)."""
    tc, s3 = cfg.teaching, cfg.stage3
    s3 = dataclasses.replace(
        s3,
        pause_s=s3.pause_s if tc.robot_pause_s is None else tc.robot_pause_s,
        depth_noise=s3.depth_noise if tc.robot_depth_noise is None else tc.robot_depth_noise,
    )
    return dataclasses.replace(cfg, stage3=s3)


def initial_state(cfg: RunConfig) -> dict:
    """Every tutor before its first attempt: (rule, tutor) and its state."""
    tc = cfg.teaching
    tutors = []
    for r, rule in enumerate(tc.rules):
        for i in range(tc.tutors):
            tutors.append({"rule": r, "tutor": i, "success_at": None,
                           "state": first(rule, _rng(cfg.seed, r, i), tc.tremor)})  # fmt: skip
    return {"round": 0, "tutors": tutors, "attempts": []}


def round_attempts(cfg: RunConfig, state: dict, k: int) -> list[Attempt]:
    """Round ``k``'s attempts: every tutor still teaching demonstrates its current style
    (its placement, tremor and random subgoal drawn for this tutor and round)."""
    tc, s3 = cfg.teaching, cfg.stage3
    task = next(t for t in s3.tasks if t.name == tc.task)
    dt = 1.0 / s3.frame_rate
    out = []
    for tu in state["tutors"]:
        if tu["success_at"] is not None:
            continue
        rng = _rng(cfg.seed, tu["rule"], tu["tutor"], k)
        start = task_placements(cfg, task, rng)
        goal = task_goal(task, start)
        demo = demonstrate(style_from_json(tu["state"]["style"]), start[0], goal, dt, rng)
        out.append(Attempt(tc.rules[tu["rule"]].name, tu["tutor"], rng, start, goal, demo))
    return out


def round_key(cfg: RunConfig, k: int):
    """The camera noise's key of round ``k``."""
    return jax.random.fold_in(jax.random.fold_in(jax.random.key(cfg.seed), STREAM_TEACHING), k)


def teach(cfg: RunConfig, planner: Planner, names, kinds, swipes, log: Log = print,
          resume: dict | None = None, checkpoint: Callable[[dict], None] | None = None,
          ) -> tuple[dict, dict]:  # fmt: skip
    """Every round until each tutor succeeded or ``teaching.budget`` attempts. Returns the
    final state (``tutors``: each one's rule, index, the attempt it succeeded at or None,
    and its learner's state; ``attempts``: one row per attempt) and the wall times."""
    tc = cfg.teaching
    cfg = robot_config(cfg)
    s3 = cfg.stage3
    tasks = [t.name for t in s3.tasks]
    if tc.task not in tasks:
        raise ValueError(f"teaching.task {tc.task!r} is not one of stage3.tasks: {tasks}")
    t = tasks.index(tc.task)
    dt = 1.0 / s3.frame_rate
    state = resume if resume is not None else initial_state(cfg)
    seconds = {"rounds_s": 0.0, "watch_s": 0.0, "imitate_s": 0.0}
    while state["round"] < tc.budget:
        k = state["round"]
        active = [j for j, tu in enumerate(state["tutors"]) if tu["success_at"] is None]
        if not active:
            break
        t0 = time.perf_counter()
        attempts = round_attempts(cfg, state, k)
        records, _, secs = imitate_all(cfg, t, planner, names, kinds, swipes, attempts,
                                       round_key(cfg, k))  # fmt: skip
        tutors = [dict(tu) for tu in state["tutors"]]
        rows = list(state["attempts"])
        for j, a, rec in zip(active, attempts, records, strict=True):
            tu = tutors[j]
            rule = tc.rules[tu["rule"]]
            style = style_from_json(tu["state"]["style"])
            seen = outcome_of(rec, stop_places(a.demo.positions, a.demo.pauses, dt), rule.visit_cm)
            rows.append({"rule": rule.name, "tutor": tu["tutor"], "attempt": k + 1,
                         "style": dataclasses.asdict(style), "outcome": seen._asdict(),
                         "failure": rec["failure"], "subgoals": rec["subgoals"],
                         **attempt_metrics(style, a.demo, rec)})  # fmt: skip
            if seen.success:
                tu["success_at"] = k + 1
            tu["state"] = learn(rule, tu["state"], seen, _rng(cfg.seed, tu["rule"], tu["tutor"],
                                                              k, 1))  # fmt: skip
        state = {"round": k + 1, "tutors": tutors, "attempts": rows}
        seconds["rounds_s"] += time.perf_counter() - t0
        seconds["watch_s"] += secs["watch_s"]
        seconds["imitate_s"] += secs["imitate_s"]
        won = sum(tu["success_at"] is not None for tu in tutors)
        took = time.perf_counter() - t0
        log(f"teaching: round {k + 1}: {len(active)} attempts in {took:.1f} s; {won} of "
            f"{len(tutors)} tutors succeeded")  # fmt: skip
        if checkpoint is not None:
            checkpoint(state)
    return state, seconds


def _median(values) -> float | None:
    return float(np.median(values)) if len(values) else None


def _trend(rows: list[dict], metric: str) -> dict:
    """Spearman's rank correlation of a metric with the attempt number (scipy)."""
    from scipy.stats import spearmanr

    x = np.array([r["attempt"] for r in rows], float)
    y = np.array([r[metric] for r in rows], float)
    if len(x) < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return {"rho": None, "p": None}
    res = spearmanr(x, y)
    return {"rho": float(res.statistic), "p": float(res.pvalue)}


def summarize(cfg: RunConfig, state: dict) -> dict:
    """Per rule: the attempts to success (successes and those still failing at the budget),
    the attempt from which teaching was appropriate, the first attempt whose stops the
    robot's object all passed through ("understood"), the per-attempt medians of Figs.
    17-20, the trends (Spearman) beside the paper's, and each tutor's own row
    (``per_tutor``: the attempt it succeeded at or censored, appropriate from, understood
    at)."""
    tc = cfg.teaching
    out = {"task": tc.task, "budget": tc.budget, "paper_attempts": list(PAPER_ATTEMPTS),
           "paper_appropriate": list(PAPER_APPROPRIATE), "rules": {}}  # fmt: skip
    for r, rule in enumerate(tc.rules):
        tutors = [tu for tu in state["tutors"] if tu["rule"] == r]
        rows = [a for a in state["attempts"] if a["rule"] == rule.name]
        won = [tu["success_at"] for tu in tutors if tu["success_at"] is not None]
        appropriate, understood, per_tutor = [], [], []
        for tu in tutors:
            mine = [a for a in rows if a["tutor"] == tu["tutor"]]
            ok = [a["attempt"] for a in mine if a["appropriate"]]
            appropriate.append(min(ok) if ok else None)
            # The robot took the object through every place the tutor stopped at.
            got = [a["attempt"] for a in mine
                   if a["style"]["pauses"] and a["outcome"]["stops_visited"] >= 1.0]  # fmt: skip
            understood.append(min(got) if got else None)
            # A reader checks the tables from these (success_at None: censored at the
            # attempts taught, the budget for a finished study).
            per_tutor.append({"tutor": tu["tutor"], "success_at": tu["success_at"],
                              "censored": tu["success_at"] is None, "attempts": len(mine),
                              "appropriate_from": appropriate[-1],
                              "understood_at": understood[-1]})  # fmt: skip
        # The median of all tutors' attempts to success, counting those that never
        # succeeded as beyond the budget: defined while at least half succeeded.
        ranked = sorted(won) + [None] * (len(tutors) - len(won))
        mid = ranked[(len(ranked) - 1) // 2] if ranked else None
        # How often the robot imitated an appropriate demonstration: what a tutor who
        # already teaches well still waits on (attempts to success ~ 1 / this).
        shown = [bool(a["outcome"]["success"]) for a in rows if a["appropriate"]]
        per_attempt = {}
        for k in range(1, tc.budget + 1):
            at = [a for a in rows if a["attempt"] == k]
            if not at:
                break
            per_attempt[k] = {
                "n": len(at),
                "duration_s": _median([a["duration_s"] for a in at]),
                "curvature": _median([a["curvature"] for a in at]),
                "pauses": float(np.mean([a["pauses"] for a in at])),
                "pause_s": _median([a["pause_s"] for a in at if a["pauses"]]),
                "success": float(np.mean([a["outcome"]["success"] for a in at])),
                "appropriate": float(np.mean([a["appropriate"] for a in at])),
            }
        out["rules"][rule.name] = {
            "rule": rule.rule,
            "tutors": len(tutors),
            "succeeded": len(won),
            "attempts_to_success": won,
            "median_attempts": mid,
            "median_attempts_of_successes": _median(won),
            "appropriate_at": [a for a in appropriate if a is not None],
            "median_appropriate": _median([a for a in appropriate if a is not None]),
            "appropriate_attempts": len(shown),
            "appropriate_successes": sum(shown),
            "appropriate_success": float(np.mean(shown)) if shown else None,
            "understood_at": [a for a in understood if a is not None],
            "median_understood": _median([a for a in understood if a is not None]),
            "per_attempt": per_attempt,
            "trends": {m: _trend(rows, m) for m in ("duration_s", "curvature", "pauses")},
            "failures": dict(Counter(a["failure"] for a in rows if a["failure"])),
            "per_tutor": per_tutor,
        }
    return out
