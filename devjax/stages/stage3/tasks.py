"""Stage III's tasks: every demonstration of a task (all kinds, all seeds) watched and
imitated at once, and what came of each.

The tutor demonstrates (tutor.py), the robot watches through its range camera
(watch.py), segments (subgoals.py), and imitates from the start arrangement (imitate.py)
in the scene world (stages/sequences.py, the run's engine). Success is the task's outcome
on the simulation's truth (success.py: the task config's ``success``), and beside it the
precise view: the moved object within ``goal_tolerance`` of where the tutor put it, every
other object within ``keep_tolerance`` of where it started. A demonstration the robot
cannot parse (segment's ValueError: nothing moved, two objects at once, no goal shown) is
a failed imitation with that reason, not a crash.

Randomness: each demonstration draws its placement, tremor and random subgoal from
``np.random.default_rng((seed, STREAM_TASKS, task, kind, i))``; the camera's noise from
the run's key folded with the stream and the task. The same config and seed give the
same plans and rates on the same engine.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import NamedTuple

import jax
import numpy as np

from devjax.perception.features import POSITION
from devjax.stages.config import RunConfig, Stage3Config, TaskConfig
from devjax.stages.primitives import camera_of
from devjax.stages.sequences import SceneRunner
from devjax.stages.stage3.imitate import ImitationSettings, imitate
from devjax.stages.stage3.oracle import oracle_imitate
from devjax.stages.stage3.planner import Planner
from devjax.stages.stage3.segmentation import boundary_f1
from devjax.stages.stage3.subgoals import Segmentation, segment
from devjax.stages.stage3.success import TOLERANCES, judge, tolerance_curve, wilson
from devjax.stages.stage3.tutor import Demonstration, demonstrate
from devjax.stages.stage3.watch import demonstration_centres, watch
from devjax.world.objects import get_object

Log = Callable[[str], None]
# Stage III's random streams of the run's seed, in one place so that none is used twice.
STREAM_TASKS, STREAM_EMULATION, STREAM_SWEEP = 31, 32, 33


# A failed condition of a task's outcome (success.judge), as a failure's reason.
FAILED_CONDITION = {
    "far_side": "not carried past the other object",
    "next_to": "not set down next to the other object",
    "progress": "not moved far enough",
    "goal": "goal missed",
}


def settings_of(s3: Stage3Config) -> ImitationSettings:
    return ImitationSettings(s3.tolerance, s3.max_steps, s3.subgoal_steps, s3.depth, s3.beam,
                             s3.refine, s3.step_cost, s3.min_gain, s3.plan_batch)  # fmt: skip


def scene_runner(cfg: RunConfig, scene: tuple, key, depth_noise: float | None = None
                 ) -> SceneRunner:  # fmt: skip
    """The scene runner of Stage III's worlds of ``scene``: the run's engine, Stage II's
    camera at Stage III's depth noise (or ``depth_noise``), Stage II's rule for a held
    object's offsets, Stage III's for where a held object out of view is and for where the
    hand is when the robot looks."""
    s3 = cfg.stage3
    noise = s3.depth_noise if depth_noise is None else depth_noise
    camera = dataclasses.replace(camera_of(cfg), depth_noise=noise)
    return SceneRunner(cfg.world, [scene], camera, cfg.perception, backend=cfg.backend,
                       batch=s3.batch, settle_steps=cfg.stage1.settle_steps, key=key,
                       devices=cfg.devices, in_hand_offsets=cfg.stage2.in_hand_offsets,
                       held_position=s3.held_position, withdraw_hand=s3.withdraw_hand)  # fmt: skip


def task_placements(cfg: RunConfig, task: TaskConfig, rng: np.random.Generator) -> np.ndarray:
    """(K, 3) the task's start centres, the arrangement moved as a whole by a random offset
    (z: on the table). One offset for all the objects: the gaps between them are the task's
    (jittered apart, two objects 2.5 cm apart came within 1 cm, where the camera sees them
    as one: docs/stage3.md)."""
    c = np.array([[x, y, np.nan] for x, y in task.centres], np.float64)
    c[:, :2] += rng.uniform(-cfg.stage3.jitter, cfg.stage3.jitter, 2)
    top = cfg.world.table_top
    c[:, 2] = [top + get_object(n).half_height for n in task.objects]
    return c


def task_goal(task: TaskConfig, start: np.ndarray) -> np.ndarray:
    """(3,) where the tutor puts object 0: the task's goal moved with the jittered start."""
    shift = start[0, :2] - np.asarray(task.centres[0])
    return np.r_[np.asarray(task.goal) + shift, start[0, 2]]


def _segment(cfg: RunConfig, watched, rng) -> tuple[Segmentation | None, str]:
    s3 = cfg.stage3
    try:
        seg = segment(watched, threshold=s3.speed_threshold, min_pause_s=s3.pause_s,
                      smooth_s=s3.smooth_s, move_min=s3.move_min, detector=s3.detector,
                      rng=rng)  # fmt: skip
        return seg, ""
    except ValueError as e:
        return None, str(e)


def _failure(ok: bool, parse_error: str, conditions: dict[str, bool], keep_err: np.ndarray,
             steps: list[dict], s3: Stage3Config) -> str:  # fmt: skip
    """Why an imitation failed ("" if it did not): the first of the task's conditions
    (success.judge) that does not hold, another object displaced first."""
    if ok:
        return ""
    if parse_error:
        return ("demonstration impossible" if parse_error.startswith("the tutor's path")
                else "demonstration not parsed")  # fmt: skip
    if not steps:
        return "no step planned"
    moved_others = keep_err > s3.keep_tolerance
    if not conditions["kept"] and moved_others.any():
        j = int(np.flatnonzero(moved_others)[0]) + 1
        acted = any(st["object"] == j for st in steps)
        if acted:
            return "the robot acted on another object"
        # Which of the robot's steps on object 0 displaced it, and how: object 0 pushed
        # into it (its path came within the two's half widths of it), or the hand or the
        # forearm swept it.
        worst = max(steps, key=lambda st: st["moved"][j])
        near = worst.get("path_gap", [np.inf] * (j + 1))[j] <= s3.contact_gap
        how = "the moved object shoved it" if near else "the hand or arm swept it"
        return f"another object displaced: {how} (a {worst['primitive']})"
    for name, why in FAILED_CONDITION.items():
        if not conditions.get(name, True):
            return why
    return "other"


class Attempt(NamedTuple):
    """One demonstration of a task to watch and imitate: its kind's name, its seed, the
    generator of its random subgoal, the start arrangement (K, 3), the goal (3,), and the
    tutor's demonstration."""

    kind: str
    seed: int
    rng: np.random.Generator
    start: np.ndarray
    goal: np.ndarray
    demo: Demonstration


def run_task(cfg: RunConfig, t: int, planner: Planner, names, kinds, swipes, log: Log,
             oracle: Planner | None = None):  # fmt: skip
    """Every demonstration of task ``t`` (all kinds, all seeds) and its imitation; the
    records, the examples and the wall times (watch, imitate). With ``oracle`` (a planner
    whose grids are the candidates: oracle.py), the first ``stage3.oracle_seeds``
    demonstrations of each kind are imitated again by the oracle, and their records
    follow as a fourth result (else an empty list)."""
    s3 = cfg.stage3
    task = s3.tasks[t]
    dt = 1.0 / s3.frame_rate
    key = jax.random.fold_in(jax.random.fold_in(jax.random.key(cfg.seed), STREAM_TASKS), t)
    attempts = []
    for d, demo_cfg in enumerate(task.demos):
        for i in range(task.seeds or s3.seeds):
            rng = np.random.default_rng((cfg.seed, STREAM_TASKS, t, d, i))
            start = task_placements(cfg, task, rng)
            goal = task_goal(task, start)
            demo = demonstrate(demo_cfg.style, start[0], goal, dt, rng)
            attempts.append(Attempt(demo_cfg.name, i, rng, start, goal, demo))
    records, seen, seconds = imitate_all(cfg, t, planner, names, kinds, swipes, attempts, key)
    examples = [_example(rec, a.demo, w, seg, dt)
                for rec, a, (w, seg) in zip(records, attempts, seen, strict=True)
                if a.seed == 0]  # fmt: skip
    best: list[dict] = []
    if oracle is not None and s3.oracle_seeds > 0:
        chosen = [a for a in attempts if a.seed < s3.oracle_seeds]
        best, _, secs = imitate_all(cfg, t, oracle, names, kinds, swipes, chosen, key,
                                    by_simulation=True)  # fmt: skip
        seconds["oracle_s"] = secs["imitate_s"]
    return records, examples, seconds, best


def imitate_all(cfg: RunConfig, t: int, planner: Planner, names, kinds, swipes,
                attempts: list[Attempt], key, by_simulation: bool = False,
                ) -> tuple[list[dict], list[tuple], dict]:  # fmt: skip
    """Watch every attempt's demonstration of task ``t`` and imitate them all together in
    one scene runner (camera noise from ``key``). Returns one record per attempt (as in
    imitations.json), what the robot saw and made of each ((Watched, Segmentation), None
    where it saw or parsed nothing) and the wall times (watch, imitate). With
    ``by_simulation`` the steps are the oracle's (oracle.py: every end of the planner's
    grids simulated from the true state), not the predictors'."""
    s3 = cfg.stage3
    task = s3.tasks[t]
    scene = tuple(get_object(n) for n in task.objects)
    dt = 1.0 / s3.frame_rate
    n = len(attempts)
    centres = np.stack([a.start for a in attempts])
    seconds = {}
    with scene_runner(cfg, scene, key) as runner:
        t0 = time.perf_counter()
        # A tutor's path through another object cannot be demonstrated (a jittered
        # placement may put one in the way): that demonstration fails, the rest go on.
        blocked: dict[int, str] = {}
        for j, a in enumerate(attempts):
            try:
                runner.poses(np.zeros(len(a.demo.positions), np.int64),
                             demonstration_centres(a.start, 0, a.demo))  # fmt: skip
            except ValueError as e:
                blocked[j] = f"the tutor's path goes through another object ({e})"
        shown = [j for j in range(n) if j not in blocked]
        seen = [None] * n
        if shown:
            got = watch(runner, np.zeros(len(shown), np.int64), centres[shown],
                        np.zeros(len(shown), np.int64), [attempts[j].demo for j in shown],
                        require_seen=False)  # fmt: skip
            for j, w in zip(shown, got, strict=True):
                if w is None:
                    blocked[j] = ("the robot does not see every object at the start (one "
                                  "hidden, or too near another to be told apart)")  # fmt: skip
                seen[j] = w
        seconds["watch_s"] = time.perf_counter() - t0
        segs = [(None, blocked[j]) if j in blocked else _segment(cfg, seen[j], attempts[j].rng)
                for j in range(n)]  # fmt: skip
        t0 = time.perf_counter()
        # (an object the robot cannot see at the start takes an empty slot: its
        # demonstration was not parsed, and nothing is planned for it)
        state = runner.reset(np.zeros(n, np.int64), centres, require_seen=False)
        # A demonstration not parsed: nothing to imitate (its goal list is empty).
        goals = [seg.states[1:] if seg is not None else np.zeros((0, len(scene), 43))
                 for seg, _ in segs]  # fmt: skip
        movers = [seg.movers if seg is not None else () for seg, _ in segs]
        how = oracle_imitate if by_simulation else imitate
        final, logs = how(runner, planner, names, kinds, swipes, state, goals, movers=movers,
                          settings=settings_of(s3))  # fmt: skip
        seconds["imitate_s"] = time.perf_counter() - t0
        centre = runner.index.objects_qpos[:, None] + np.arange(3)
        truth = final.qpos[:, centre]  # (n, K, 3)
        start_truth = state.qpos[:, centre]
    records = []
    for j, (a, (seg, err)) in enumerate(zip(attempts, segs, strict=True)):
        goal_err = float(np.linalg.norm(truth[j, 0] - a.goal))
        keep = np.linalg.norm(truth[j, 1:] - start_truth[j, 1:], axis=1)
        kept = bool((keep <= s3.keep_tolerance).all())
        # The task's outcome (the paper's judgement) and the precise view beside it.
        conditions = judge(task.success, scene, start_truth[j], a.goal, truth[j],
                           s3.keep_tolerance)  # fmt: skip
        ok = not err and all(conditions.values())
        precise = not err and goal_err <= s3.goal_tolerance and kept
        f1 = boundary_f1(seg.pauses, a.demo.pauses, dt) if seg is not None else 0.0
        rec = {
            "task": task.name,
            "kind": a.kind,
            "seed": a.seed,
            "start": a.start.round(4).tolist(),
            "goal": a.goal.round(4).tolist(),
            "frames": len(a.demo.positions),
            "true_pauses": [list(p) for p in a.demo.pauses],
            "pauses": [] if seg is None else [[p.start * dt, p.end * dt] for p in seg.pauses],
            "subgoals": [] if seg is None else list(seg.kinds),
            "f1": f1,
            "parse_error": err,
            "success": ok,
            "conditions": conditions,
            "precise_success": precise,
            "kept": kept,
            "goal_error_cm": 100 * goal_err,
            "keep_error_cm": (100 * keep).round(2).tolist(),
            "steps": logs[j],
            "final": truth[j].round(4).tolist(),
        }
        rec["failure"] = _failure(ok, err, conditions, keep, logs[j], s3)
        records.append(rec)
    return records, [(w, seg) for w, (seg, _) in zip(seen, segs, strict=True)], seconds


def _example(rec: dict, demo: Demonstration, watched, seg: Segmentation | None, dt: float):
    """One demonstration for the report's figures."""
    return {
        "task": rec["task"],
        "kind": rec["kind"],
        "dt": dt,
        "true_path": demo.positions.round(4).tolist(),
        "seen_path": [] if watched is None else watched.features[:, :, POSITION].round(4).tolist(),
        "speed": [] if seg is None else seg.speed.round(4).tolist(),
        "pauses": rec["pauses"],
        "true_pauses": rec["true_pauses"],
        "subgoal_frames": [] if seg is None else seg.frames.tolist(),
        "subgoal_kinds": rec["subgoals"],
        "start": rec["start"],
        "goal": rec["goal"],
        "steps": rec["steps"],
        "final": rec["final"],
        "success": rec["success"],
    }


def summarize(records: list[dict], goal_tolerance: float) -> dict[str, dict[str, dict]]:
    """Per task and kind: the success rate (the task's outcome, with its 95 % Wilson
    interval), the precise rate (within ``goal_tolerance``, m), the goal error's quartiles,
    the rate against a tolerance of 1-10 cm (others kept), n, mean F1, mean steps, the
    failure reasons."""
    out: dict[str, dict[str, dict]] = {}
    for r in records:
        out.setdefault(r["task"], {}).setdefault(r["kind"], []).append(r)
    table = {}
    for task, kinds in out.items():
        table[task] = {}
        for kind, rs in kinds.items():
            fails: dict[str, int] = {}
            for r in rs:
                if r["failure"]:
                    fails[r["failure"]] = fails.get(r["failure"], 0) + 1
            won = int(sum(r["success"] for r in rs))
            err = np.array([r["goal_error_cm"] for r in rs]) / 100
            kept = np.array([r["kept"] for r in rs])
            table[task][kind] = {
                "success_rate": won / len(rs),
                "success_ci95": list(wilson(won, len(rs))),  # JSON's form
                "precise_rate": float(np.mean([r["precise_success"] for r in rs])),
                "precise_tolerance_cm": 100 * goal_tolerance,
                "goal_error_cm": {
                    q: float(100 * np.quantile(err, v))
                    for q, v in (("q25", 0.25), ("median", 0.5), ("q75", 0.75))
                },
                "tolerances_cm": [round(100 * t) for t in TOLERANCES],
                "rate_by_tolerance": tolerance_curve(err, kept),
                "n": len(rs),
                "f1": float(np.mean([r["f1"] for r in rs])),
                "steps": float(np.mean([len(r["steps"]) for r in rs])),
                "failures": fails,
            }
    return table
