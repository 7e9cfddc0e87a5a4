"""Stage III of a run: every task taught with every kind of demonstration, ``seeds`` times;
the goal-emulation study; the pause detector's sweep.

One task at a time, all its demonstrations (every kind, every seed) at once: the tutor
demonstrates (tutor.py), the robot watches through its range camera (watch.py), segments
(subgoals.py), and imitates from the start arrangement (imitate.py) in the scene world
(stages/sequences.py, the run's engine). Success is judged on the simulation's truth:
the moved object within ``goal_tolerance`` of where the tutor put it and every other
object within ``keep_tolerance`` of where it started. A demonstration the robot cannot
parse (segment's ValueError: nothing moved, two objects at once, no goal shown) is a
failed imitation with that reason, not a crash.

Randomness: each demonstration draws its placement, tremor and random subgoal from
``np.random.default_rng((seed, STREAM, task, kind, i))``; the camera's noise from the
run's key folded with the stream and the task. The same config and seed give the same
plans and rates on the same engine.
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
from devjax.stages.predictors import Predictors
from devjax.stages.sequences import SceneRunner
from devjax.stages.stage1 import kind_of
from devjax.stages.stage2.trials import camera_of, primitive_params, random_ends
from devjax.stages.stage3.imitate import ImitationSettings, imitate
from devjax.stages.stage3.planner import Planner, best_step, make_planner, refine
from devjax.stages.stage3.segmentation import boundary_f1
from devjax.stages.stage3.subgoals import Segmentation, segment
from devjax.stages.stage3.tutor import Demonstration, demonstrate
from devjax.stages.stage3.watch import demonstration_centres, watch
from devjax.world.objects import get_object
from devjax.world.swipe import SwipeParams

Log = Callable[[str], None]
STREAM_TASKS, STREAM_EMULATION, STREAM_SWEEP = 31, 32, 33


@dataclasses.dataclass(frozen=True)
class Stage3Summary:
    """What Stage III found (``stage3/summary.json``): a function of config and seed.

    Attributes:
      tasks: per task, per kind of demonstration: ``success_rate``, ``n``, ``f1`` (the
        pause detector's mean boundary F1 against the tutor's pauses), ``steps`` (mean steps
        executed), ``failures`` (reason -> count).
      emulation: the goal-emulation study's medians (cm): executed error of the grid's
        choice, of the refined one, of the best end of the exhaustive simulation; their
        predicted errors; ``n``.
      sweep_f1: the pause detector's F1 at the default noise, tremor and threshold of the
        sweep (None without a sweep).
      primitives: the primitives planned with.
    """

    tasks: dict[str, dict[str, dict]]
    emulation: dict
    sweep_f1: float | None
    primitives: tuple[str, ...]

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
    """

    records: list[dict]
    examples: list[dict]
    emulation: list[dict]
    sweep: list[dict]
    summary: Stage3Summary
    seconds: dict[str, float]


def settings_of(s3: Stage3Config) -> ImitationSettings:
    return ImitationSettings(s3.tolerance, s3.max_steps, s3.subgoal_steps, s3.depth, s3.beam,
                             s3.refine, s3.step_cost, s3.min_gain, s3.plan_batch)  # fmt: skip


def planner_of(cfg: RunConfig, executed: list[dict], predictors: Predictors, grid=None) -> Planner:
    """The planner of Stage II's executed primitives on the ends Stage II.b drew from."""
    s3, s2 = cfg.stage3, cfg.stage2
    rings, directions, levels = grid or (s3.rings, s3.directions, s3.levels)
    heights = s2.end_height
    if heights is None:  # horizontal ends only: each primitive's own end height
        z = float(np.mean([p["params"]["end"][2] for p in executed]))
        heights, levels = (z, z), 1
    targets = {p["name"]: np.asarray(p["params"]["target"]) for p in executed}
    return make_planner(predictors, targets, s2.end_reach, heights, rings=rings,
                        directions=directions, levels=levels, vis_weight=s3.vis_weight,
                        held_heights=s2.in_hand_end_height)  # fmt: skip


def swipes_of(cfg: RunConfig, executed: list[dict]) -> SwipeParams:
    """(B) the executed primitives' Table I swipes."""
    parts = [primitive_params(p, cfg.stage1.sampler.init, 1) for p in executed]
    return SwipeParams(*(np.concatenate(f) for f in zip(*parts, strict=True)))


def _runner(cfg: RunConfig, scene: tuple, key, depth_noise: float | None = None) -> SceneRunner:
    s3 = cfg.stage3
    noise = s3.depth_noise if depth_noise is None else depth_noise
    camera = dataclasses.replace(camera_of(cfg), depth_noise=noise)
    return SceneRunner(cfg.world, [scene], camera, cfg.perception, backend=cfg.backend,
                       batch=s3.batch, settle_steps=cfg.stage1.settle_steps, key=key,
                       devices=cfg.devices)  # fmt: skip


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


def _failure(ok: bool, parse_error: str, goal_err: float, keep_err: np.ndarray,
             steps: list[dict], s3: Stage3Config) -> str:  # fmt: skip
    """Why an imitation failed ("" if it did not)."""
    if ok:
        return ""
    if parse_error:
        return ("demonstration impossible" if parse_error.startswith("the tutor's path")
                else "demonstration not parsed")  # fmt: skip
    if not steps:
        return "no step planned"
    moved_others = keep_err > s3.keep_tolerance
    if moved_others.any():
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
    if goal_err > s3.goal_tolerance:
        return "goal missed"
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


def run_task(cfg: RunConfig, t: int, planner: Planner, names, kinds, swipes, log: Log):
    """Every demonstration of task ``t`` (all kinds, all seeds) and its imitation; the
    records, the examples and the wall times (watch, imitate)."""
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
    return records, examples, seconds


def imitate_all(cfg: RunConfig, t: int, planner: Planner, names, kinds, swipes,
                attempts: list[Attempt], key) -> tuple[list[dict], list[tuple], dict]:  # fmt: skip
    """Watch every attempt's demonstration of task ``t`` and imitate them all together in
    one scene runner (camera noise from ``key``). Returns one record per attempt (as in
    imitations.json), what the robot saw and made of each ((Watched, Segmentation), None
    where it saw or parsed nothing) and the wall times (watch, imitate)."""
    s3 = cfg.stage3
    task = s3.tasks[t]
    scene = tuple(get_object(n) for n in task.objects)
    dt = 1.0 / s3.frame_rate
    n = len(attempts)
    centres = np.stack([a.start for a in attempts])
    seconds = {}
    with _runner(cfg, scene, key) as runner:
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
        final, logs = imitate(runner, planner, names, kinds, swipes, state, goals,
                              settings_of(s3), movers)  # fmt: skip
        seconds["imitate_s"] = time.perf_counter() - t0
        centre = runner.index.objects_qpos[:, None] + np.arange(3)
        truth = final.qpos[:, centre]  # (n, K, 3)
        start_truth = state.qpos[:, centre]
    records = []
    for j, (a, (seg, err)) in enumerate(zip(attempts, segs, strict=True)):
        goal_err = float(np.linalg.norm(truth[j, 0] - a.goal))
        keep = np.linalg.norm(truth[j, 1:] - start_truth[j, 1:], axis=1)
        ok = not err and goal_err <= s3.goal_tolerance and bool((keep <= s3.keep_tolerance).all())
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
            "goal_error_cm": 100 * goal_err,
            "keep_error_cm": (100 * keep).round(2).tolist(),
            "steps": logs[j],
            "final": truth[j].round(4).tolist(),
        }
        rec["failure"] = _failure(ok, err, goal_err, keep, logs[j], s3)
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


def summarize(records: list[dict]) -> dict[str, dict[str, dict]]:
    """Per task and kind: success rate, n, mean F1, mean steps, failure reasons."""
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
            table[task][kind] = {
                "success_rate": float(np.mean([r["success"] for r in rs])),
                "n": len(rs),
                "f1": float(np.mean([r["f1"] for r in rs])),
                "steps": float(np.mean([len(r["steps"]) for r in rs])),
                "failures": fails,
            }
    return table


def emulation_study(cfg: RunConfig, planner: Planner, coarse: Planner, names, kinds, swipes,
                    log: Log):  # fmt: skip
    """Goal emulation alone (eq. 7) on held-out single-step goals: each goal is where a
    random execution (random primitive, Stage II.b's random end) left the first task's
    moved object from a random placement; the robot, reset to that placement, plans the
    step (the grid's choice and the refined one) and executes each; the exhaustive
    simulation runs every end of a coarse grid (``exhaustive``) of every primitive from the
    same start (``coarse``: the planner on that grid). Errors are the truth's (the object's
    final centre against the goal's)."""
    s3 = cfg.stage3
    m = s3.emulation_goals
    if m < 1:
        return []
    scene = (get_object(s3.tasks[0].objects[0]),)
    key = jax.random.fold_in(jax.random.key(cfg.seed), STREAM_EMULATION)
    rng = np.random.default_rng((cfg.seed, STREAM_EMULATION))
    half = 0.5 * np.asarray(cfg.world.placement_area)
    xy = rng.uniform(-0.5, 0.5, (m, 2)) * half  # the placement area's middle half
    centres = np.c_[xy, np.full(m, np.nan)][:, None]
    b = rng.integers(0, len(names), m)
    params = SwipeParams(*(np.asarray(f)[b] for f in swipes))
    params = params._replace(end=random_ends(jax.random.fold_in(key, 1), params, cfg))
    rows = []
    with _runner(cfg, scene, key) as runner:
        idx = np.zeros(m, np.int64)
        start = runner.reset(idx, centres)
        after, _ = runner.step(start, idx, [kinds[i] for i in b], params)
        centre = runner.index.objects_qpos[0] + np.arange(3)
        goal_true = after.qpos[:, centre]
        goal_seen = after.remembered()
        f0 = start.remembered()
        rest_z = f0[:, :, 3]
        grid, fine = [], []
        for i in range(m):
            s = best_step(planner, f0[i], goal_seen[i], np.int32(-1), rest_z[i])
            grid.append(jax.tree.map(np.asarray, s))
            r = refine(planner, s, f0[i], goal_seen[i], rest_z[i], np.int32(-1))
            fine.append(jax.tree.map(np.asarray, r))
        # Execute both choices, then every coarse end, from the same start.
        plans = grid + fine
        prim = np.array([int(p.primitive) for p in plans])
        ends = np.stack([p.end for p in plans])
        ex = np.asarray(coarse.ends)  # (B, E, 3)
        n_ends = ex.shape[1]
        all_b = np.repeat(np.arange(len(names)), n_ends)
        all_end = ex.reshape(-1, 3)
        rep = np.r_[np.tile(np.arange(m), 2), np.repeat(np.arange(m), len(all_b))]
        pb = np.r_[prim, np.tile(all_b, m)]
        pe = np.r_[ends, np.tile(all_end, (m, 1))].astype(np.float32)
        run_params = SwipeParams(*(np.asarray(f)[pb] for f in swipes))._replace(end=pe)
        t0 = time.perf_counter()
        done, _ = runner.step(start.take(rep), np.zeros(len(rep), np.int64),
                              [kinds[i] for i in pb], run_params)  # fmt: skip
        log(f"stage 3: goal emulation: {m} goals, {len(rep)} executions in "
            f"{time.perf_counter() - t0:.1f} s")  # fmt: skip
        err = np.linalg.norm(done.qpos[:, centre] - goal_true[rep], axis=1)
    ex_err = err[2 * m :].reshape(m, -1)
    moved = np.linalg.norm(goal_true - start.qpos[:, centre], axis=1)

    def choice(step, executed_cm):
        return {"primitive": names[int(step.primitive)], "end": step.end.round(4).tolist(),
                "predicted_cm": float(100 * step.error), "executed_cm": executed_cm}  # fmt: skip

    for i in range(m):
        best = int(np.argmin(ex_err[i]))
        rows.append({
            "goal_primitive": names[int(b[i])],
            "goal_displacement_cm": float(100 * moved[i]),
            "grid": choice(grid[i], float(100 * err[i])),
            "refined": choice(fine[i], float(100 * err[m + i])),
            "exhaustive": {"primitive": names[int(all_b[best])],
                           "end": all_end[best].round(4).tolist(),
                           "executed_cm": float(100 * ex_err[i, best])},
        })  # fmt: skip
    return rows


def pause_sweep(cfg: RunConfig, log: Log) -> list[dict]:
    """The pause detector against depth noise, tremor and speed threshold: ``sweep_demos``
    demonstrations of the last task's last kind (motionese) per (noise, tremor), rendered
    and segmented at each threshold; the mean boundary F1 and the pauses found."""
    s3 = cfg.stage3
    if s3.sweep_demos < 1:
        return []
    task = s3.tasks[-1]
    style = task.demos[-1].style
    scene = tuple(get_object(n) for n in task.objects)
    dt = 1.0 / s3.frame_rate
    rows = []
    for a, noise in enumerate(s3.sweep_noise):
        key = jax.random.fold_in(jax.random.fold_in(jax.random.key(cfg.seed), STREAM_SWEEP), a)
        demos, starts = [], []
        for tremor_i, tremor in enumerate(s3.sweep_tremor):
            for i in range(s3.sweep_demos):
                rng = np.random.default_rng((cfg.seed, STREAM_SWEEP, a, tremor_i, i))
                start = task_placements(cfg, task, rng)
                st = dataclasses.replace(style, tremor=tremor)
                demos.append(demonstrate(st, start[0], task_goal(task, start), dt, rng))
                starts.append(start)
        n = len(demos)
        with _runner(cfg, scene, key, depth_noise=noise) as runner:
            seen = watch(runner, np.zeros(n, np.int64), np.stack(starts), np.zeros(n, np.int64),
                         demos, require_seen=False)  # fmt: skip
        for threshold in s3.sweep_threshold:
            per = {tr: [] for tr in s3.sweep_tremor}
            found = {tr: [] for tr in s3.sweep_tremor}
            for j, (w, demo) in enumerate(zip(seen, demos, strict=True)):
                tremor = s3.sweep_tremor[j // s3.sweep_demos]
                try:
                    if w is None:  # the camera could not tell the objects apart at the start
                        raise ValueError("not seen")
                    seg = segment(w, threshold=threshold, min_pause_s=s3.pause_s,
                                  smooth_s=s3.smooth_s, move_min=s3.move_min)  # fmt: skip
                    per[tremor].append(boundary_f1(seg.pauses, demo.pauses, dt))
                    found[tremor].append(len(seg.pauses))
                except ValueError:
                    per[tremor].append(0.0)
                    found[tremor].append(0)
            for tremor in s3.sweep_tremor:
                rows.append({"depth_noise": noise, "tremor": tremor, "threshold": threshold,
                             "f1": float(np.mean(per[tremor])),
                             "pauses_found": float(np.mean(found[tremor])),
                             "true_pauses": style.pauses, "n": len(per[tremor])})  # fmt: skip
        log(f"stage 3: pause sweep: depth noise {noise} m done")
    return rows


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
    records, examples = [], []
    for t, task in enumerate(s3.tasks):
        t0 = time.perf_counter()
        rec, ex, secs = run_task(cfg, t, planner, names, kinds, swipes, log)
        records += rec
        examples += ex
        for k, v in secs.items():
            seconds[f"{task.name}_{k}"] = v
        rates = {d.name: np.mean([r["success"] for r in rec if r["kind"] == d.name])
                 for d in task.demos}  # fmt: skip
        log(f"stage 3: {task.name}: {len(rec)} imitations in {time.perf_counter() - t0:.1f} s; "
            + ", ".join(f"{k} {v:.2f}" for k, v in rates.items()))  # fmt: skip
    t0 = time.perf_counter()
    coarse = planner_of(cfg, executed, predictors, s3.exhaustive)  # the exhaustive ends
    emulation = emulation_study(cfg, planner, coarse, names, kinds, swipes, log)
    seconds["emulation_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    sweep = pause_sweep(cfg, log)
    seconds["sweep_s"] = time.perf_counter() - t0
    summary = Stage3Summary(summarize(records), _emulation_summary(emulation),
                            _sweep_f1(sweep, s3), tuple(names))  # fmt: skip
    return Stage3Result(records, examples, emulation, sweep, summary, seconds)


def _emulation_summary(rows: list[dict]) -> dict:
    if not rows:
        return {}
    med = {
        f"{part}_{what}": float(np.median([r[part][what] for r in rows]))
        for part, what in (("grid", "executed_cm"), ("refined", "executed_cm"),
                           ("exhaustive", "executed_cm"), ("grid", "predicted_cm"),
                           ("refined", "predicted_cm"))
    }  # fmt: skip
    return {**med, "n": len(rows)}


def _sweep_f1(rows: list[dict], s3: Stage3Config) -> float | None:
    hit = [r["f1"] for r in rows if r["depth_noise"] == s3.depth_noise
           and r["threshold"] == s3.speed_threshold
           and r["tremor"] == s3.tasks[-1].demos[-1].style.tremor]  # fmt: skip
    return float(hit[0]) if hit else None
