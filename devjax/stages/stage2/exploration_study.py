"""The exploration study (issue 51; ``devjax run --stages 5``, the ``exploration`` section):
random exploration against each active rule at equal budgets, every run of the study in
one engine batch a round (stages/stage2/active.py).

Per seed ``s`` of ``exploration.seeds``:

- ``stage2.test_objects`` objects are held out (a random order of the seed): no rule
  explores them. ``exploration.test_trials`` executions of each primitive on each (random
  placement and end, as Stage II.b's) are the seed's held-out set, the same for every rule.
- The other objects' candidate pool is perceived once (``candidate_pool``); every rule's
  run of the seed chooses from the same candidates, and round 0 is the same random batch.

The budget is ``budget_scale`` times the paper's Stage II.b executions on the training
objects (``effect_trials`` x objects x primitives), spent in ``rounds`` rounds. After each
round every run's learners (member 0 of its committees: committee.py) are scored on its
seed's held-out set: per primitive, the affordance accuracy (usable rows) and the effect
error (cm, between predicted and measured final position over the successful rows seen
after, as curves.py measures it; a primitive without a model predicts no motion).

With ``exploration.stage1``, Stage I's study first (``stage1_study``: when the four
kinds appear from random and from active swipes, stage1_active.py).

The summary: per rule and primitive the curves in executions (mean over seeds and the 95 %
t-interval), where each rule's mean curve first reaches random exploration's final value
(the share of the budget it took), the development order (the order in which each run's
primitives reach their plateau: the first round after which the curve stays within
``plateau`` of its whole improvement of its last value), and the rounds' overhead: the
choice and the learning over the physics.

With a ``Checkpoint`` (run/exploration.py keeps one in the run directory) the state after
every round is saved, and a study that stopped resumes from its last complete round to the
same result; its ``rounds_s`` is then the time since the resume.
"""

from __future__ import annotations

import time
from typing import Protocol

import jax
import numpy as np
from scipy import stats

from devjax.stages.config import RunConfig
from devjax.stages.stage2.active import (
    Pool,
    Run,
    candidate_pool,
    explore,
    learners_of,
    position_error_cm,
    primitive_table,
    restore,
    run_state,
)
from devjax.stages.stage2.curves import usable
from devjax.stages.stage2.trials import (
    Log,
    execute,
    executed_primitives,
    label_success,
    placements,
)
from devjax.world.swipe import take_params

STREAM_EXPLORE = 28  # the study's stream of the run's seed (trials.py lists Stage II's)
METRICS = ("affordance_accuracy", "effect_error_cm")


def study_budget(cfg: RunConfig, n_prims: int) -> tuple[int, int]:
    """(budget, batch) of each run: ``budget_scale`` x the paper's Stage II.b executions
    on the training objects, in ``rounds`` rounds."""
    s2, ex = cfg.stage2, cfg.exploration
    budget = ex.budget_scale * s2.effect_trials * (s2.n_objects - s2.test_objects) * n_prims
    return budget, -(-budget // ex.rounds)


def split_objects(cfg: RunConfig, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(test objects, training objects) of the study's seed ``seed``."""
    rng = np.random.default_rng([cfg.seed, STREAM_EXPLORE, seed])
    order = rng.permutation(cfg.stage2.n_objects)
    return np.sort(order[: cfg.stage2.test_objects]), np.sort(order[cfg.stage2.test_objects :])


def held_out(cfg: RunConfig, objects, executed, primitives, tests: list[np.ndarray], key):
    """Each seed's held-out executions (one engine call for all): ``test_trials`` of each
    primitive on each test object, random placement and end."""
    from devjax.stages.primitives import random_ends

    n_prims, trials = len(executed), cfg.exploration.test_trials
    obj = np.concatenate([np.repeat(t, n_prims * trials) for t in tests]).astype(np.int32)
    prim = np.concatenate([np.tile(np.repeat(np.arange(n_prims), trials), len(t))
                           for t in tests]).astype(np.int32)  # fmt: skip
    k_place, k_end, k_seen = jax.random.split(key, 3)
    params = take_params(primitive_table(executed, cfg), prim)
    params = params._replace(end=random_ends(k_end, params, cfg))
    origin = placements(k_place, objects, obj, cfg)
    arrays = execute(cfg, objects, obj, prim, params, origin, k_seen)
    label_success(arrays, executed, primitives, cfg)
    start = np.cumsum([0] + [len(t) * n_prims * trials for t in tests])
    return [{k: v[start[i] : start[i + 1]] for k, v in arrays.items()} for i in range(len(tests))]


def evaluate(run: Run, test: dict, executed: list[dict]) -> dict:
    """The run's learners on its held-out set: per primitive name, the affordance accuracy
    and the effect error (cm)."""
    ok = usable(test)
    acc, err = {}, {}
    for b, p in enumerate(executed):
        rows = np.flatnonzero(ok & (test["primitive"] == b))
        lr = learners_of(run, b)
        y = test["success"][rows]
        if lr.affordance is not None and len(rows):
            pred = lr.affordance.predict(test["feat_before"][rows])[0, 0] > 0
        else:
            pred = np.zeros(len(rows), bool)
        acc[p["name"]] = float((pred == y).mean()) if len(rows) else None
        err[p["name"]] = position_error_cm(lr.effect, test, rows[y])
    return {"affordance_accuracy": acc, "effect_error_cm": err}


def round_line(runs: list[Run], rules, executed: list[dict]) -> str:
    """The last round's mean effect error (cm) of each rule and primitive over its seeds:
    a study cut off mid-way still says how far each rule got."""
    parts = []
    for rule in rules:
        last = [r.history[-1]["effect_error_cm"] for r in runs if r.rule == rule]
        cells = []
        for p in executed:
            v = [h[p["name"]] for h in last if h[p["name"]] is not None]
            cells.append(f"{p['name']} {np.mean(v):.2f}" if v else f"{p['name']} -")
        parts.append(f"{rule} " + ", ".join(cells))
    return "explore: effect error (cm) " + "; ".join(parts)


def _interval(values: np.ndarray) -> tuple[float, float, float]:
    """(mean, low, high): the mean over seeds (rows) and its 95 % t-interval."""
    v = values[np.isfinite(values)]
    if not len(v):
        return (float("nan"),) * 3
    mean = float(v.mean())
    if len(v) < 2:
        return mean, mean, mean
    half = float(stats.t.ppf(0.975, len(v) - 1) * v.std(ddof=1) / np.sqrt(len(v)))
    return mean, mean - half, mean + half


def plateau_at(executions: list[int], values: list[float], share: float,
               higher_better: bool = False) -> int | None:  # fmt: skip
    """The executions at which a curve reached its plateau: the first point after which it
    stays within ``share`` of its whole improvement (first point to last) of its last
    value; the first point where it never improved; None for a curve with gaps."""
    v = np.asarray(values, float)
    if not len(v) or not np.isfinite(v).all():
        return None
    if higher_better:
        v = -v
    gain = v[0] - v[-1]
    if gain <= 0:
        return int(executions[0])
    within = v - v[-1] <= share * gain
    # the first index from which every later point is within
    later = np.flip(np.cumprod(np.flip(within))).astype(bool)
    return int(executions[int(np.argmax(later))])


def summarize(cfg: RunConfig, runs: list[Run], executed: list[dict], budget: int) -> dict:
    """The study's summary (module docstring)."""
    ex = cfg.exploration
    names = [p["name"] for p in executed]
    executions = [h["executions"] for h in runs[0].history]
    curves, reach, order, overhead = {}, {}, {}, {}
    for rule in ex.rules:
        mine = [r for r in runs if r.rule == rule]
        curves[rule] = {}
        for metric in METRICS:
            curves[rule][metric] = {}
            for name in names:
                table = np.array([[np.nan if h[metric][name] is None else h[metric][name]
                                   for h in r.history] for r in mine], float)  # fmt: skip
                cells = [_interval(table[:, i]) for i in range(table.shape[1])]
                curves[rule][metric][name] = {
                    "mean": [c[0] for c in cells], "low": [c[1] for c in cells],
                    "high": [c[2] for c in cells], "per_seed": np.round(table, 4).tolist(),
                }  # fmt: skip
        orders = {}
        for metric in METRICS:
            seeds = []
            for r in mine:
                at = {n: plateau_at(executions, [h[metric][n] for h in r.history], ex.plateau,
                                    metric == "affordance_accuracy")
                      for n in names}  # fmt: skip
                known = sorted((v, n) for n, v in at.items() if v is not None)
                seeds.append({"plateau_at": at, "order": [n for _, n in known]})
            counts: dict[str, int] = {}
            for s in seeds:
                counts[" < ".join(s["order"])] = counts.get(" < ".join(s["order"]), 0) + 1
            modal = max(counts.items(), key=lambda kv: kv[1]) if counts else ("", 0)
            orders[metric] = {"per_seed": seeds, "orders": counts, "modal": modal[0],
                              "modal_seeds": modal[1]}  # fmt: skip
        order[rule] = orders
        sec = {k: sum(r.seconds[k] for r in mine) for k in ("choice_s", "learn_s", "physics_s")}
        sec["overhead"] = (sec["choice_s"] + sec["learn_s"]) / max(sec["physics_s"], 1e-9)
        overhead[rule] = sec
    if "random" in ex.rules:
        for rule in ex.rules:
            reach[rule] = {}
            for name in names:
                target = curves["random"]["effect_error_cm"][name]["mean"][-1]
                mean = np.asarray(curves[rule]["effect_error_cm"][name]["mean"], float)
                hit = np.flatnonzero(np.isfinite(mean) & (mean <= target))
                at = int(executions[hit[0]]) if len(hit) else None
                reach[rule][name] = {
                    "random_final_cm": target,
                    "executions": at,
                    "share_of_budget": None if at is None else at / budget,
                }
    return {
        "rules": list(ex.rules), "seeds": ex.seeds, "budget": budget,
        "budget_scale": ex.budget_scale, "rounds": len(executions), "executions": executions,
        "primitives": names, "test_objects": cfg.stage2.test_objects,
        "test_trials": ex.test_trials, "curves": curves, "reach": reach,
        "development_order": order, "overhead": overhead,
    }  # fmt: skip


def stage1_study(cfg: RunConfig, log: Log = print) -> dict:
    """Stage I's study: per seed, ``stage1.n`` swipes at random and actively
    (stage1_active.py), each round's kinds; per rule, when the paper's four kinds first
    appeared and from when they stayed (None: not at the last round)."""
    from devjax.stages.stage1_active import RULES, active_swipes

    out = {"n": cfg.stage1.n, "batch": cfg.stage1.active.batch, "rules": {}}
    for rule in RULES:
        seeds = []
        for s in range(cfg.exploration.seeds):
            _, history = active_swipes(cfg, rule, seed=cfg.seed + s)
            four = [h["paper_kinds"] for h in history]
            swipes = [h["swipes"] for h in history]
            first = next((n for n, ok in zip(swipes, four, strict=True) if ok), None)
            stays = np.flip(np.cumprod(np.flip(four))).astype(bool)
            seeds.append({"seed": cfg.seed + s, "history": history, "first_four": first,
                          "four_from": int(swipes[int(np.argmax(stays))]) if stays.any()
                          else None})  # fmt: skip
        at_end = [s["history"][-1]["paper_kinds"] for s in seeds]
        firsts = [s["first_four"] for s in seeds if s["first_four"] is not None]
        out["rules"][rule] = {
            "seeds": seeds,
            "four_at_end": int(sum(at_end)),
            "median_first_four": float(np.median(firsts)) if firsts else None,
            "share_with_four": [
                float(np.mean([s["history"][r]["paper_kinds"] for s in seeds]))
                for r in range(len(seeds[0]["history"]))
            ],  # fmt: skip
            "swipes": [h["swipes"] for h in seeds[0]["history"]],
        }
        log(f"explore: stage 1 {rule}: the four kinds at {cfg.stage1.n} swipes in "
            f"{sum(at_end)} of {len(seeds)} seeds, first at a median of "
            f"{out['rules'][rule]['median_first_four']} swipes")  # fmt: skip
    return out


class Checkpoint(Protocol):
    """Where a study keeps its state between rounds: ``save(state, arrays)`` after each
    round, ``load()`` at the start (None: begin afresh). run/exploration.py keeps it in
    the run directory, one file replaced atomically."""

    def save(self, state: dict, arrays: dict[str, np.ndarray]) -> None: ...

    def load(self) -> tuple[dict, dict[str, np.ndarray]] | None: ...


SEP = "__"  # a saved array's name: the part it belongs to, SEP, its field


def _unpack(arrays: dict[str, np.ndarray], prefix: str) -> dict[str, np.ndarray]:
    return {k.split(SEP, 1)[1]: v for k, v in arrays.items() if k.split(SEP, 1)[0] == prefix}


def run_study(cfg: RunConfig, primitives: list[dict], log: Log = print,
              checkpoint: Checkpoint | None = None) -> tuple[dict, list[Run], dict]:  # fmt: skip
    """(summary, runs, seconds) of the study of ``cfg.exploration`` on Stage I's
    ``primitives``. With a ``checkpoint``, the state after every round is saved there, and
    a study that stopped goes on from its last complete round to the same result."""
    ex = cfg.exploration
    objects = list(cfg.stage2.object_specs())
    executed = executed_primitives(primitives)
    if not executed:
        raise ValueError("Stage I found no primitive but no-touch: nothing to explore")
    budget, batch = study_budget(cfg, len(executed))
    key = jax.random.fold_in(jax.random.key(cfg.seed), STREAM_EXPLORE)
    saved = checkpoint.load() if checkpoint is not None else None
    seconds = {} if saved is None else dict(saved[0]["seconds"])
    if saved is None:
        first = None
        if ex.stage1:
            t0 = time.perf_counter()
            first = stage1_study(cfg, log)
            seconds["stage1_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        splits = [split_objects(cfg, s) for s in range(ex.seeds)]
        pools = [candidate_pool(cfg, objects, train, jax.random.fold_in(key, 3 * s))
                 for s, (_, train) in enumerate(splits)]  # fmt: skip
        seconds["pools_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        tests = held_out(cfg, objects, executed, primitives, [t for t, _ in splits],
                         jax.random.fold_in(key, 1_000_003))  # fmt: skip
        seconds["held_out_s"] = time.perf_counter() - t0
        log(f"explore: {ex.seeds} seeds, {sum(len(p.obj) for p in pools)} placements "
            f"perceived in {seconds['pools_s']:.1f} s; {sum(len(t['object']) for t in tests)} "
            f"held-out executions in {seconds['held_out_s']:.1f} s")  # fmt: skip
    else:
        state, arrays = saved
        first = state["stage1"]
        pools = [Pool(**_unpack(arrays, f"pool{s}")) for s in range(ex.seeds)]
        tests = [_unpack(arrays, f"test{s}") for s in range(ex.seeds)]
    runs = [Run(f"{rule}/{s}", rule, pools[s], jax.random.fold_in(key, 3 * s + 1), group=s)
            for s in range(ex.seeds) for rule in ex.rules]  # fmt: skip
    if saved is not None:
        for j, run in enumerate(runs):
            restore(run, state["runs"][j], _unpack(arrays, f"run{j}"), len(executed), cfg)
        log(f"explore: resuming after round {len(runs[0].history)} of the checkpoint")
    fixed = {f"pool{s}{SEP}{k}": v for s, pool in enumerate(pools)
             for k, v in pool._asdict().items()}  # fmt: skip
    fixed.update({f"test{s}{SEP}{k}": v for s, t in enumerate(tests) for k, v in t.items()})

    def after_round(runs: list[Run]) -> None:
        log(round_line(runs, ex.rules, executed))
        if checkpoint is None:
            return
        states, arrays = [], dict(fixed)
        for j, run in enumerate(runs):
            st, data = run_state(run)
            states.append(st)
            arrays.update({f"run{j}{SEP}{k}": v for k, v in data.items()})
        checkpoint.save({"stage1": first, "seconds": seconds, "runs": states}, arrays)

    t0 = time.perf_counter()
    explore(cfg, objects, executed, primitives, runs, budget, batch,
            evaluate=lambda run: evaluate(run, tests[run.group], executed), log=log,
            on_round=after_round)  # fmt: skip
    seconds["rounds_s"] = seconds.get("rounds_s", 0.0) + time.perf_counter() - t0
    summary = summarize(cfg, runs, executed, budget)
    if first is not None:
        summary["stage1"] = first
    return summary, runs, seconds
