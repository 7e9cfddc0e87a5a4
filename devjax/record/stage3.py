"""Stage III in a recording: each demonstration with its speed profile, detected pauses
and subgoals, the plan, and the robot's imitation step by step.

From the complete Stage III folder alone: examples.json keeps the first demonstration of
each task and kind whole (the tutor's path, what the camera saw, the speed, the pauses, the
subgoal frames); imitations.json keeps every imitation's steps.

Entities (T: task, K: demonstration kind):
  demo/T/K/object/<k>        the objects as boxes: the moved one along the tutor's path
  demo/T/K/seen              the objects' positions as the camera saw them
  demo/T/K/speed             the object's speed (m/s); demo/T/K/pause, true_pause: 1 in a
                             detected / a demonstrated pause, else 0
  demo/T/K/subgoals          the subgoal states (median positions over their frames)
  imitation/T/K/object/<k>   where the objects are before and after each step, on the
                             ``imitation_step`` timeline (and ``execution``: the imitation)
  imitation/T/K/predicted    the step's predicted displacement of the acted-on object;
  imitation/T/K/moved        its measured displacement; imitation/T/K/goal the goal
  imitation/T/K/plan         a text log: the plan, the primitive run, the errors
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr

from devjax.record.stream import at, execution_period, read_json, rgb, time_columns
from devjax.stages.config import RecordConfig, RunConfig
from devjax.world.objects import get_object

IMITATION_STEP = "imitation_step"


def _half_sizes(cfg: RunConfig, task: str) -> np.ndarray:
    tasks = {t.name: t for t in cfg.stage3.tasks}
    if task not in tasks:
        raise ValueError(f"stage3 artifacts name task {task!r}, which the config does not hold")
    return np.array([np.asarray(get_object(n).size) / 2 for n in tasks[task].objects])


def _in_intervals(t: np.ndarray, intervals) -> np.ndarray:
    out = np.zeros(len(t))
    for a, b in intervals:
        out[(t >= a) & (t <= b)] = 1.0
    return out


def _log_demo(rec, cfg: RunConfig, ex: dict, execution: int, t0: float) -> float:
    """One whole demonstration from ``t0``; returns its end time."""
    root = f"demo/{ex['task']}/{ex['kind']}"
    half = _half_sizes(cfg, ex["task"])
    dt = float(ex["dt"])
    true = np.asarray(ex["true_path"], np.float64)
    seen = np.asarray(ex["seen_path"], np.float64)  # (F, K, 3)
    start = np.asarray(ex["start"], np.float64)
    f = len(true)
    t = t0 + np.arange(f) * dt
    cols = rgb(np.arange(len(half)), 10)
    # The moved object is the one the tutor's path starts at.
    mover = int(np.argmin(np.linalg.norm(start - true[0], axis=1)))
    at(rec, t0, execution)
    for k in range(len(half)):
        rec.log(f"{root}/object/{k}", rr.Boxes3D(half_sizes=[half[k]], colors=cols[k : k + 1]))
        if k != mover:
            rec.log(f"{root}/object/{k}", rr.Transform3D(translation=start[k]))
    times = time_columns(t, np.full(f, execution))
    rec.send_columns(f"{root}/object/{mover}", indexes=times,
                     columns=rr.Transform3D.columns(translation=true))  # fmt: skip
    # What the robot saw and made of it (nothing when it could not watch: a blocked path).
    watched = seen.ndim == 3 and len(seen) == f
    for i in range(f if watched else 0):
        at(rec, t[i], execution)
        ok = np.isfinite(seen[i]).all(axis=1)
        rec.log(f"{root}/seen", rr.Points3D(seen[i][ok], colors=cols[ok], radii=0.004))
    rel = t - t0
    series = [("pause", _in_intervals(rel, ex["pauses"])),
              ("true_pause", _in_intervals(rel, ex["true_pauses"]))]  # fmt: skip
    if len(ex["speed"]) == f:
        series.append(("speed", np.asarray(ex["speed"], np.float64)))
    for name, values in series:
        rec.send_columns(f"{root}/{name}", indexes=times,
                         columns=rr.Scalars.columns(scalars=values))  # fmt: skip
    goals = []
    for a, b in ex["subgoal_frames"]:
        part = seen[a : b + 1, mover] if watched and seen.shape[1] > mover else true[a : b + 1]
        part = part[np.isfinite(part).all(axis=1)]
        goals.append(np.median(part, axis=0) if len(part) else np.full(3, np.nan))
    goals = np.asarray(goals).reshape(-1, 3)
    ok = np.isfinite(goals).all(axis=1)
    at(rec, t0, execution)
    rec.log(
        f"{root}/subgoals",
        rr.Points3D(
            goals[ok],
            radii=0.008,
            colors=[(230, 180, 0)],
            labels=[k for k, good in zip(ex["subgoal_kinds"], ok, strict=True) if good],
        ),
    )
    return float(t[-1] + dt)


def _log_imitation(rec, cfg: RunConfig, r: dict, execution: int, t0: float) -> float:
    """One imitation's steps from ``t0``; returns its end time."""
    root = f"imitation/{r['task']}/{r['kind']}"
    half = _half_sizes(cfg, r["task"])
    cols = rgb(np.arange(len(half)), 10)
    period = execution_period(cfg.world, cfg.stage1.settle_steps)
    state = np.asarray(r["start"], np.float64)

    def objects(positions):
        for k in range(len(half)):
            rec.log(f"{root}/object/{k}", rr.Boxes3D(centers=[positions[k]],
                                                     half_sizes=[half[k]],
                                                     colors=cols[k : k + 1]))  # fmt: skip

    rec.set_time(IMITATION_STEP, sequence=0)
    at(rec, t0, execution)
    rec.log(root, rr.Clear(recursive=True))
    objects(state)
    rec.log(f"{root}/goal", rr.Points3D([r["goal"]], radii=0.01, colors=[(230, 180, 0)]))
    rec.log(
        f"{root}/plan",
        rr.TextLog(
            f"imitation {execution}: {r['task']} {r['kind']} seed {r['seed']}, subgoals "
            f"{', '.join(r['subgoals'])}"
        ),
    )
    for s, step in enumerate(r["steps"], start=1):
        rec.set_time(IMITATION_STEP, sequence=s)
        at(rec, t0 + s * period, execution)
        k = int(step["object"])
        before = state[k]
        if step.get("predicted_effect") is not None:
            rec.log(
                f"{root}/predicted",
                rr.Arrows3D(
                    origins=[before],
                    vectors=[np.asarray(step["predicted_effect"][1:])],
                    colors=[(200, 60, 200)],
                ),
            )
        if step.get("truth_after"):
            state = np.asarray(step["truth_after"], np.float64)
            rec.log(f"{root}/moved", rr.Arrows3D(origins=[before], vectors=[state[k] - before],
                                                 colors=[(40, 160, 40)]))  # fmt: skip
            objects(state)
        err = step.get("error_after")
        rec.log(
            f"{root}/plan",
            rr.TextLog(
                f"step {s}: plan {step.get('plan')}, ran {step['primitive']} on object {k} with "
                f"end {np.round(step['end'], 3).tolist()}; error after "
                f"{'-' if err is None else f'{100 * err:.1f} cm'}"
            ),
        )
    outcome = "succeeded" if r["success"] else f"failed ({r.get('failure', '')})"
    rec.log(f"{root}/plan", rr.TextLog(f"imitation {execution}: {outcome}"))
    return t0 + (len(r["steps"]) + 1) * period


def record(rec: rr.RecordingStream, cfg: RunConfig, d: Path, settings: RecordConfig) -> dict:
    """Log Stage III of the complete folder ``d``; returns what was logged (counts)."""
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    examples = read_json(d / "examples.json")
    records = read_json(d / "imitations.json")
    t = 0.0
    first = {}
    for i, r in enumerate(records):
        first.setdefault((r["task"], r["kind"]), i)
    for ex in examples:
        t = _log_demo(rec, cfg, ex, first.get((ex["task"], ex["kind"]), -1), t)
    rows = np.arange(len(records))
    if len(rows) > settings.imitations_max:
        rows = np.sort(np.random.default_rng(cfg.seed).choice(rows, settings.imitations_max,
                                                              replace=False))  # fmt: skip
    for i in rows:
        t = _log_imitation(rec, cfg, records[i], int(i), t)
    return {"demonstrations": len(examples), "imitations": int(len(rows))}


def blueprint():
    """The viewer's layout for Stage III: the demonstrations (scene, speed and pauses), the
    imitations (scene and plan log)."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(name="demonstrations", origin="demo"),
                rrb.TimeSeriesView(name="speed and pauses", origin="demo"),
            ),
            rrb.Vertical(
                rrb.Spatial3DView(name="imitations", origin="imitation"),
                rrb.TextLogView(name="plans", origin="imitation"),
            ),
        ),
        rrb.TimePanel(timeline="sim_time"),
    )
