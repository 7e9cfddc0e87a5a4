"""Active exploration in Stage II (issue 51): executions in rounds, each round's batch
chosen where the learners know least, all runs of a study in one engine batch a round.

A **run** explores one set of objects by one rule (``stage2.active.rule``, config.py
``ACTIVE_RULES``) until its budget is spent. Every round of every run:

1. **Candidates.** The run's pool (``candidate_pool``: ``placements`` random placements of
   each object, perceived once, the hand at the swipe's start, as the execution's features
   before are) is crossed with every executed primitive and ``ends`` random ends
   (``random_ends``, Stage II.b's): objects x placements x primitives x ends candidates. A
   candidate's inputs are what the learners read: the perceived features (affordance) and
   the features and end (effect). The candidates of a round depend on the pool's seed and
   the round only, so every rule of a seed chooses from the same ones.
2. **Choice.** The first round, and every round of ``random``, picks uniformly. Else the
   candidates are scored (``scores``, each in [0, 1]) by the learners the last round
   left, and ``select_diverse`` picks the batch: score plus a bonus for distance from the
   batch's earlier picks (in the standardised inputs, primitives far apart).
3. **Execution.** Every run's batch runs as one ``trials.execute`` call (the engine's
   batch), success labelled as Stage II labels it.
4. **Learning.** Per primitive, the affordance committee learns success from the
   primitive's usable rows, the effect committee the change of visibility and position
   from its successful ones (curves.py ``effect_targets``; table starts only);
   committee.py. Learning progress reads each primitive's effect error on the round's
   new rows before they are learned (the robot's error on what it just did).

The study's held-out evaluation is the caller's (``evaluate``); the loop times its own
parts: the choice (candidates and scores) and the learning, beside the physics.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from devjax.perception.observe import row_keys
from devjax.stages.config import ActiveConfig, RunConfig
from devjax.stages.primitives import camera_of, primitive_params, random_ends
from devjax.stages.stage2.committee import Choice, Committee, bucket, fit_committee
from devjax.stages.stage2.curves import effect_targets, usable
from devjax.stages.stage2.trials import Log, execute, label_success, placements
from devjax.world.objects import ObjectSpec
from devjax.world.swipe import SwipeParams, take_params
from kernels.acquisition import (
    committee_spread,
    learning_progress,
    select_diverse,
    vote_disagreement,
)

FEATURES = 43
# Primitives sit this far apart (in standardised units) in the space the batch is kept
# diverse in: two candidates of different primitives never crowd each other.
PRIMITIVE_APART = 10.0


class Pool(NamedTuple):
    """P perceived placements: object index (P,), centre (P, 3), features (P, 43) of the
    object as the camera sees it with the hand at the swipe's start."""

    obj: np.ndarray
    origin: np.ndarray
    feat: np.ndarray


class Candidates(NamedTuple):
    """M candidate executions: placement (M,) into the pool, primitive (M,), end (M, 3);
    the affordance inputs (M, 43), the effect inputs (M, 46) and the diversity space
    (M, 46 + primitives)."""

    placement: np.ndarray
    prim: np.ndarray
    end: np.ndarray
    x_eff: np.ndarray
    x_div: np.ndarray

    @property
    def x_aff(self) -> np.ndarray:
        """(M, 43) the affordance inputs: the effect inputs' features."""
        return self.x_eff[:, :FEATURES]


def candidate_pool(cfg: RunConfig, objects: list[ObjectSpec], train: np.ndarray, key
                   ) -> Pool:  # fmt: skip
    """``stage2.active.placements`` random placements of each object in ``train``,
    perceived once; a placement the camera does not see is left out."""
    from devjax.stages.sequences import SceneRunner

    a = cfg.stage2.active
    obj = np.repeat(np.asarray(train, np.int64), a.placements)
    k_place, k_seen = jax.random.split(key)
    origin = placements(k_place, objects, obj, cfg)
    hand = origin + np.asarray(cfg.stage1.sampler.init, np.float32)
    with SceneRunner(cfg.world, objects, camera_of(cfg), cfg.perception, backend="cpu",
                     settle_steps=cfg.stage1.settle_steps, key=k_seen) as runner:  # fmt: skip
        q = runner.poses(obj, origin[:, None].astype(np.float64), hand)
        feat = runner.look(obj, q)[:, 0]
    seen = feat[:, 0] > 0.5
    return Pool(obj[seen].astype(np.int32), origin[seen], feat[seen].astype(np.float32))


def round_candidates(cfg: RunConfig, pool: Pool, executed: list[dict], key) -> Candidates:
    """Every placement of the pool with every primitive and ``ends`` random ends."""
    a = cfg.stage2.active
    P, A, E = len(pool.obj), len(executed), a.ends
    placement = np.repeat(np.arange(P), A * E)
    prim = np.tile(np.repeat(np.arange(A), E), P).astype(np.int32)
    base = take_params(primitive_table(executed, cfg), prim)
    end = random_ends(key, base, cfg)
    x_eff = np.c_[pool.feat[placement], end].astype(np.float32)
    return Candidates(placement, prim, end, x_eff, _diversity_space(pool, x_eff, prim, A))


def primitive_table(executed: list[dict], cfg: RunConfig) -> SwipeParams:
    """(A,) the executed primitives' Table I swipes (``take_params`` gives one per row)."""
    one = [primitive_params(p, cfg.stage1.sampler.init, 1) for p in executed]
    return SwipeParams(*(np.concatenate(f) for f in zip(*one, strict=True)))


def _diversity_space(pool: Pool, x_eff, prim, n_prims) -> np.ndarray:
    """The effect inputs standardised by the pool's features (the end by its own spread),
    and each primitive's one-hot times ``PRIMITIVE_APART``."""
    mean = np.r_[pool.feat.mean(0), x_eff[:, FEATURES:].mean(0)]
    std = np.r_[pool.feat.std(0), x_eff[:, FEATURES:].std(0)]
    z = np.nan_to_num((x_eff - mean) / np.where(std > 1e-9, std, 1.0))
    return np.c_[z, PRIMITIVE_APART * np.eye(n_prims)[prim]].astype(np.float32)


@dataclass
class Learners:
    """One primitive's committees (None until it has rows) and their CV choices."""

    affordance: Committee | None = None
    effect: Committee | None = None
    choices: dict[str, Choice] = field(default_factory=dict)


@dataclass
class Run:
    """One run's state: its rule, pool, seed keys, the executions so far (``execute``'s
    arrays with ``success``), its learners per primitive, each round's effect errors on
    its new rows (rounds, primitives) and its history (one dict a round). ``group``: the
    caller's label of the run's pool and held-out set (the study's seed)."""

    name: str
    rule: str
    pool: Pool
    key: jax.Array
    group: int = 0
    data: dict[str, np.ndarray] | None = None
    learners: list[Learners] = field(default_factory=list)
    errors: list[np.ndarray] = field(default_factory=list)
    history: list[dict] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=lambda: {"choice_s": 0.0, "learn_s": 0.0,
                                                               "physics_s": 0.0})  # fmt: skip


def learners_of(run: Run, b: int) -> Learners:
    """Primitive b's learners in ``run`` (none yet before its first rows)."""
    return run.learners[b] if b < len(run.learners) else Learners()


def position_error_cm(effect: Committee | None, arrays: dict, rows: np.ndarray) -> float | None:
    """The mean distance (cm) between the final position member 0 of ``effect`` predicts
    and the measured one, over the (successful) ``rows`` seen after, as curves.py measures
    it; without a model, no motion is predicted. None where no row is seen after."""
    X, Y, measured = effect_targets(arrays, rows)
    pos = measured[1]
    if not pos.any():
        return None
    moved = effect.predict(X)[0, 1:4] if effect is not None else np.zeros((3, len(rows)))
    return float(100 * np.linalg.norm(moved - Y[1:4], axis=0)[pos].mean())


def scores(run: Run, cand: Candidates, n_prims: int) -> dict[str, np.ndarray]:
    """(M,) each rule's score of the candidates in [0, 1] (higher: more wanted):
    ``margin`` 1 - |f| / max |f| of the affordance model; ``disagreement`` the affordance
    committee's vote entropy; ``spread`` the effect committee's spread of predicted
    displacement times its share of success votes, over the largest; ``combined`` their
    mean. A primitive without a model yet scores 1 (nothing is known of it)."""
    m = len(cand.prim)
    margin, entropy = np.ones(m), np.ones(m)
    spread, p_success = np.full(m, np.nan), np.ones(m)
    for b in range(n_prims):
        rows = np.flatnonzero(cand.prim == b)
        lr = learners_of(run, b)
        if lr.affordance is not None and len(rows):
            f = lr.affordance.predict(cand.x_aff[rows])[:, 0]  # (M_members, K)
            margin[rows] = np.abs(f[0])
            votes = f[1:] > 0
            entropy[rows] = np.asarray(vote_disagreement(jnp.asarray(votes)))
            p_success[rows] = votes.mean(0)
        if lr.effect is not None and len(rows):
            pos = lr.effect.predict(cand.x_eff[rows])[1:, 1:4]  # (members, 3, K) m
            spread[rows] = np.asarray(committee_spread(jnp.asarray(pos.transpose(0, 2, 1))))
    have = np.isfinite(spread)
    top = np.max(margin[np.isfinite(margin)], initial=0.0)
    margin_score = 1.0 - margin / top if top > 0 else np.ones(m)
    for b in range(n_prims):  # no affordance model: unknown, scores 1
        lr = learners_of(run, b)
        if lr.affordance is None:
            margin_score[cand.prim == b] = 1.0
    weighted = np.where(have, np.nan_to_num(spread) * p_success, 0.0)
    best = weighted.max(initial=0.0)
    spread_score = np.where(have, weighted / best if best > 0 else 0.0, 1.0)
    return {
        "margin": margin_score,
        "disagreement": entropy,
        "spread": spread_score,
        "combined": 0.5 * (entropy + spread_score),
    }


def arm_shares(errors: list[np.ndarray], window: int, floor: float) -> np.ndarray:
    """(A,) each primitive's share of the batch under ``progress``: ``floor`` spread
    evenly, the rest by the positive learning progress (kernels/acquisition.py) of the
    errors (rounds, A); evenly until there are 2 x ``window`` rounds of them."""
    n_arms = errors[0].shape[0] if errors else 1
    even = np.full(n_arms, 1.0 / n_arms)
    if len(errors) < 2 * window:
        return even
    e = np.stack(errors)
    # A round without a new row of an arm repeats its last error (no news, no progress).
    for r in range(1, len(e)):
        e[r] = np.where(np.isnan(e[r]), e[r - 1], e[r])
    prog = np.maximum(np.nan_to_num(np.asarray(learning_progress(jnp.asarray(e), window))), 0)
    if prog.sum() <= 0:
        return even
    return floor * even + (1 - floor) * prog / prog.sum()


def split_counts(shares: np.ndarray, batch: int) -> np.ndarray:
    """(A,) int counts summing to ``batch`` in proportion to ``shares`` (largest remainder,
    ties to the lower index)."""
    raw = shares * batch
    n = np.floor(raw).astype(int)
    rest = batch - n.sum()
    n[np.argsort(-(raw - n), kind="stable")[:rest]] += 1
    return n


def choose(run: Run, cand: Candidates, batch: int, round_index: int, cfg: ActiveConfig,
           key, n_prims: int) -> np.ndarray:  # fmt: skip
    """(B,) the candidate indices the run executes this round."""
    m = len(cand.prim)
    batch = min(batch, m)
    if round_index == 0 or run.rule == "random":
        return np.sort(np.asarray(jax.random.choice(key, m, (batch,), replace=False)))
    s = scores(run, cand, n_prims)
    size = bucket(m, 1024)
    X = np.zeros((size, cand.x_div.shape[1]), np.float32)
    X[:m] = cand.x_div

    def pick(score, valid, count):
        sc = np.zeros(size, np.float32)
        sc[:m] = score
        ok = np.zeros(size, bool)
        ok[:m] = valid
        picks, got = select_diverse(jnp.asarray(sc), jnp.asarray(X), batch,
                                    weight=cfg.diversity, radius=cfg.radius,
                                    valid=jnp.asarray(ok))  # fmt: skip
        picks, got = np.asarray(picks), np.asarray(got)
        return picks[got][:count]  # greedy: the first ``count`` of a batch are its best

    if run.rule != "progress":
        return pick(s[run.rule], np.ones(m, bool), batch)
    counts = split_counts(arm_shares(run.errors, cfg.window, cfg.floor), batch)
    out = [pick(s["combined"], cand.prim == b, counts[b]) for b in range(n_prims)]
    return np.concatenate(out)


def _arm_errors(run: Run, new: dict, n_prims: int) -> np.ndarray:
    """(A,) each primitive's effect error (cm) on the new rows, by the learners before
    they learn them (NaN: no successful new row seen after, or no model yet)."""
    err = np.full(n_prims, np.nan)
    ok = usable(new) & new["success"]
    for b in range(n_prims):
        rows = np.flatnonzero(ok & (new["primitive"] == b))
        effect = learners_of(run, b).effect
        if len(rows) and effect is not None:
            e = position_error_cm(effect, new, rows)
            err[b] = np.nan if e is None else e
    return err


def learn(run: Run, n_prims: int, members: int, ml, key, cv_growth: float) -> None:
    """Refit every primitive's committees on the run's rows (CV again where its rows have
    grown by ``cv_growth`` since the last choice)."""
    d = run.data
    ok = usable(d)
    while len(run.learners) < n_prims:
        run.learners.append(Learners())
    for b in range(n_prims):
        lr = run.learners[b]
        for task, rows in (
            ("svc", np.flatnonzero(ok & (d["primitive"] == b))),
            ("svr", np.flatnonzero(ok & d["success"] & (d["primitive"] == b))),
        ):
            if len(rows) < 2:
                continue
            if task == "svc":
                X, Y = d["feat_before"][rows], d["success"][rows][None].astype(float)
                measured = np.ones((1, len(rows)), bool)
            else:
                X, Y, measured = effect_targets(d, rows)
            last = lr.choices.get(task)
            again = last is None or len(rows) >= cv_growth * last.rows
            k = jax.random.fold_in(key, 2 * b + (task == "svr"))
            c = fit_committee(task, X, Y, measured, d["object"][rows], members, k, ml,
                              choice=None if again else last)  # fmt: skip
            lr.choices[task] = c.choice
            if task == "svc":
                lr.affordance = c
            else:
                lr.effect = c


def run_state(run: Run) -> tuple[dict, dict[str, np.ndarray]]:
    """(JSON-able state, arrays) of a run after a round: what ``restore`` needs to go on
    as if it had not stopped (its executions, its CV choices, its errors, its history)."""
    choices = [{task: {"C": c.C.tolist(), "gamma": c.gamma.tolist(),
                       "epsilon": c.epsilon.tolist(), "rows": c.rows}
                for task, c in lr.choices.items()} for lr in run.learners]  # fmt: skip
    state = {"name": run.name, "history": run.history, "seconds": run.seconds,
             "errors": [e.tolist() for e in run.errors], "choices": choices}  # fmt: skip
    return state, dict(run.data or {})


def restore(run: Run, state: dict, data: dict[str, np.ndarray], n_prims: int, cfg: RunConfig
            ) -> None:  # fmt: skip
    """Put a saved state (``run_state``) back into ``run`` (its name, rule and pool as
    made for the same config): its committees are refitted at the saved choices with the
    keys of its last round, so that they are the ones it had."""
    if state["name"] != run.name:
        raise ValueError(f"checkpoint of run {state['name']!r} given to {run.name!r}")
    run.history, run.seconds = state["history"], dict(state["seconds"])
    run.errors = [np.asarray(e, float) for e in state["errors"]]
    run.data = {k: np.asarray(v) for k, v in data.items()} or None
    f32 = partial(np.asarray, dtype=np.float32)
    run.learners = [Learners(choices={
        task: Choice(f32(c["C"]), f32(c["gamma"]), f32(c["epsilon"]), int(c["rows"]))
        for task, c in saved.items()}) for saved in state["choices"]]  # fmt: skip
    if run.data is not None and run.history:
        r = len(run.history) - 1
        a = cfg.stage2.active
        learn(run, n_prims, a.members, cfg.ml, jax.random.fold_in(run.key, 10_000 + r),
              a.cv_growth)  # fmt: skip


def _append(a: dict | None, b: dict) -> dict:
    return dict(b) if a is None else {k: np.concatenate([a[k], b[k]]) for k in a}


def explore(
    cfg: RunConfig,
    objects: list[ObjectSpec],
    executed: list[dict],
    primitives: list[dict],
    runs: list[Run],
    budget: int,
    batch: int,
    evaluate: Callable[[Run], dict] | None = None,
    log: Log | None = None,
    on_round: Callable[[list[Run]], None] | None = None,
) -> list[Run]:
    """Spend ``budget`` executions of every run in rounds of ``batch`` (the last round the
    rest), all runs' batches in one engine call a round. ``evaluate(run)``, after each
    round's learning, gives the metrics its history keeps; ``on_round(runs)`` is called
    after each round (the study logs its metrics so far). A run's ``key`` seeds its
    candidates, its round 0, its depth noise and its committees' resamples: runs of one
    key choose from the same candidates, and a run's executions are the same whatever
    runs share its rounds."""
    a = cfg.stage2.active
    n_prims = len(executed)
    rounds = -(-budget // batch)
    # Runs restored from a checkpoint (``restore``) go on after the rounds they hold.
    for r in range(len(runs[0].history), rounds):
        size = min(batch, budget - r * batch)
        t0 = time.perf_counter()
        picks, parts = [], []
        for run in runs:
            t1 = time.perf_counter()
            k = jax.random.fold_in(run.key, r)
            cand = round_candidates(cfg, run.pool, executed, jax.random.fold_in(k, 0))
            chosen = choose(run, cand, size, r, a, jax.random.fold_in(k, 1), n_prims)
            picks.append((cand, chosen))
            run.seconds["choice_s"] += time.perf_counter() - t1
            parts.append(len(chosen))
        where = [(run.pool, c.placement[i]) for run, (c, i) in zip(runs, picks, strict=True)]
        obj = np.concatenate([pool.obj[p] for pool, p in where])
        origin = np.concatenate([pool.origin[p] for pool, p in where])
        prim = np.concatenate([c.prim[i] for c, i in picks]).astype(np.int32)
        end = np.concatenate([c.end[i] for c, i in picks]).astype(np.float32)
        params = take_params(primitive_table(executed, cfg), prim)._replace(end=end)
        t1 = time.perf_counter()
        # Each run's worlds draw their depth noise from its own key (not from their place
        # in the round's batch): a run's executions do not depend on the runs beside it.
        keys = jnp.concatenate([
            row_keys(jax.random.fold_in(jax.random.fold_in(run.key, r), 2), np.arange(n))
            for run, n in zip(runs, parts, strict=True)
        ])  # fmt: skip
        arrays = execute(cfg, objects, obj.astype(np.int32), prim, params, origin, keys)
        label_success(arrays, executed, primitives, cfg)
        physics = time.perf_counter() - t1
        start = np.cumsum([0, *parts])
        for j, run in enumerate(runs):
            new = {k: v[start[j] : start[j + 1]] for k, v in arrays.items()}
            run.seconds["physics_s"] += physics * parts[j] / max(start[-1], 1)
            t1 = time.perf_counter()
            if run.rule == "progress":
                run.errors.append(_arm_errors(run, new, n_prims))
            run.data = _append(run.data, new)
            learn(run, n_prims, a.members, cfg.ml, jax.random.fold_in(run.key, 10_000 + r),
                  a.cv_growth)  # fmt: skip
            run.seconds["learn_s"] += time.perf_counter() - t1
            entry = {"round": r, "executions": int(len(run.data["object"])),
                     "per_primitive": np.bincount(run.data["primitive"],
                                                  minlength=n_prims).tolist()}  # fmt: skip
            if evaluate is not None:
                entry.update(evaluate(run))
            run.history.append(entry)
        if log is not None:
            done = runs[0].history[-1]["executions"]
            log(
                f"explore: round {r + 1}/{rounds}, {len(runs)} runs at {done} executions, "
                f"{start[-1]} swipes in {physics:.1f} s, round {time.perf_counter() - t0:.1f} s"
            )
        if on_round is not None:
            on_round(runs)
    return runs


def explore_stage2(
    cfg: RunConfig,
    objects: list[ObjectSpec],
    executed: list[dict],
    primitives: list[dict],
    key,
    seconds: dict[str, float] | None = None,
    log: Log | None = None,
) -> tuple[dict[str, np.ndarray], list[dict]]:
    """Stage II.b's executions with a random end, chosen actively (``stage2.explore:
    active``): as many as random exploration runs (``effect_trials`` x objects x
    primitives), in rounds of ``stage2.active.batch``, from every object's pool. Returns
    ``execute``'s arrays of them (in the order they ran) and the run's history. The
    learning curves and models that follow learn from them as from random ones; their
    held-out objects were explored actively too (the study holds its test objects out:
    exploration_study.py)."""
    s2 = cfg.stage2
    budget = s2.effect_trials * len(objects) * len(executed)
    pool = candidate_pool(cfg, objects, np.arange(len(objects)), jax.random.fold_in(key, 0))
    run = Run("stage2", s2.active.rule, pool, jax.random.fold_in(key, 1))
    explore(cfg, objects, executed, primitives, [run], budget, s2.active.batch, log=log)
    if seconds is not None:
        seconds.update({f"active_{k}": v for k, v in run.seconds.items()})
    data = {k: v for k, v in run.data.items() if k != "success"}  # labelled again by the caller
    return data, run.history
