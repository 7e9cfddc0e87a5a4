"""Stage II's trials: which primitives run, on what, how, and whether each succeeded.

- **Executed primitives**: the largest Stage I primitive of each kind (the name its
  signature gives, ``grasp-2`` being of kind ``grasp``), except no-touch. Each runs with
  its Table I parameters (eq. 3): Stage I's ``init``, the mean ``target`` and ``end``, and
  ``close`` / ``open`` where the primitive has them (a commanded close, the grasp reflex
  staying on).
- **Planning**: every executed primitive on every object, a number of times at random
  placements; with a random ``end`` for Stage II.b (``random_ends``: the target plus a
  horizontal offset of random direction and length in ``end_reach``, at a random height in
  ``end_height`` above the object's centre, or the primitive's own).
- **Execution** (``simulate``) with the features before and after each one.
- **In the hand** (Stage II.b, ``in_hand_trials``): the grasp primitive picks the object up
  (to a random height in ``end_height``), then the primitive runs with a random end from the
  state it left
  (stages/sequences.py), so that the effect predictors see lifts, carries and put-downs
  of a held object. The rows are Stage II.b's, flagged ``in_hand``.
- **Success** is the paper's result equation: the nearest signature (sum of squared
  differences of the T x Z tactile trajectory) is of the executed primitive's kind, among
  all Stage I signatures (``signatures: all``) or one per kind.

Perception: ``stage2.self_padding`` tightens the camera's self-filter, so that an object
held in the hand is seen where the hand carried it (Stage I's padded filter hides it, as
the paper's robot lost grasped objects from view; Figs. 12-13 need where grasp put the
object).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import jax
import numpy as np

from devjax.engine.batch import Swipes
from devjax.perception.tactile import contact_pattern
from devjax.stages.config import RunConfig
from devjax.stages.primitives import camera_of, primitive_params, random_ends
from devjax.stages.simulation import simulate
from devjax.stages.stage1 import kind_of, zone_tactile
from devjax.world.objects import ObjectSpec
from devjax.world.swipe import SwipeParams

Log = Callable[[str], None]
# Stage II's random streams of the run's seed, in one place so that none is used twice.
STREAM_AFF, STREAM_EFF, STREAM_STUDY, STREAM_SPLITS, STREAM_FOLDS = 21, 22, 23, 24, 25
STREAM_PERCEPTION = 26
STREAM_IN_HAND = 27


def executed_primitives(primitives: list[dict]) -> list[dict]:
    """The largest primitive of each kind except no-touch, in Stage I's order (largest
    first); each named by its kind."""
    out, seen = [], set()
    for p in primitives:
        k = kind_of(p["name"])
        if k in seen or k == "no-touch":
            continue
        seen.add(k)
        out.append({**p, "name": k, "stage1_name": p["name"]})
    return out


def signature_set(primitives: list[dict], mode: str) -> tuple[np.ndarray, list[str]]:
    """(P, T, Z) float32 signatures success is judged against, and their kinds."""
    chosen = primitives if mode == "all" else []
    if mode == "representatives":
        seen = set()
        for p in primitives:
            if kind_of(p["name"]) not in seen:
                seen.add(kind_of(p["name"]))
                chosen.append(p)
    sigs = np.asarray([p["signature"] for p in chosen], np.float32)
    return sigs, [kind_of(p["name"]) for p in chosen]


def judge_success(
    tactile: np.ndarray, executed: np.ndarray, sigs: np.ndarray, kinds: list[str]
) -> np.ndarray:
    """(N,) bool the paper's result: the signature nearest to each tactile trajectory
    (N, T, Z) is of the executed kind (N,) str."""
    t = np.asarray(tactile, np.float32)
    d = ((t[:, None] - sigs[None]) ** 2).sum((2, 3))  # (N, P)
    nearest = np.asarray(kinds)[np.argmin(d, axis=1)]
    return nearest == np.asarray(executed)


def placements(key, objects: list[ObjectSpec], object_index: np.ndarray, cfg: RunConfig):
    """(N, 3) float32 object centres: uniform in the placement area, resting on the table."""
    half = 0.5 * np.asarray(cfg.world.placement_area, np.float32)
    xy = np.asarray(jax.random.uniform(key, (len(object_index), 2), minval=-half, maxval=half))
    z = cfg.world.table_top + np.array([objects[i].half_height for i in object_index])
    return np.c_[xy, z].astype(np.float32)


def plan_trials(
    cfg: RunConfig, executed: list[dict], objects: list[ObjectSpec], trials: int, key,
    random_end: bool,
) -> tuple[np.ndarray, np.ndarray, SwipeParams, np.ndarray]:  # fmt: skip
    """Every executed primitive on every object ``trials`` times: (object_index (N,),
    primitive_index (N,), params, origin (N, 3)); with ``random_end`` the end is the target
    plus a random horizontal offset (Stage II.b)."""
    n_obj, n_prim = len(objects), len(executed)
    obj = np.repeat(np.arange(n_obj), n_prim * trials).astype(np.int32)
    prim = np.tile(np.repeat(np.arange(n_prim), trials), n_obj).astype(np.int32)
    k_place, k_end = jax.random.split(key)
    parts = [primitive_params(executed[b], cfg.stage1.sampler.init, 1) for b in prim]
    params = SwipeParams(*(np.concatenate(f) for f in zip(*parts, strict=True)))
    if random_end:
        params = params._replace(end=random_ends(k_end, params, cfg))
    return obj, prim, params, placements(k_place, objects, obj, cfg)


def execute(
    cfg: RunConfig,
    objects: list[ObjectSpec],
    obj: np.ndarray,
    prim: np.ndarray,
    params: SwipeParams,
    origin: np.ndarray,
    key,
    progress: bool = False,
    seconds: dict[str, float] | None = None,
    log: Log | None = None,
) -> dict[str, np.ndarray]:
    """Run and perceive the executions (simulation.py, the features before and after only);
    the arrays of a Stage II dataset. ``seconds``, when given, gets the wall time of the
    rollouts (``rollout_s``, engine build and compilation included) and of the perception
    (``perception_s``)."""
    run = simulate(
        cfg.world,
        objects,
        Swipes(obj, params, origin),
        backend=cfg.backend,
        batch=cfg.stage2.batch,
        devices=cfg.devices,
        settle_steps=cfg.stage1.settle_steps,
        camera=camera_of(cfg),
        perception=cfg.perception,
        visibility=False,
        key=key,
        progress=progress,
        log=log,
        label="stage 2",
    )
    rolls, seen = run.batch.rollouts, run.seen
    if seconds is not None:
        seconds["rollout_s"] = run.physics_s
        seconds["perception_s"] = run.perception_s
    return {
        "object": obj,
        "primitive": prim,
        "init": params.init,
        "target": params.target,
        "end": params.end,
        "close": rolls.close,
        "open": params.open,
        "tactile": rolls.tactile,
        "obj_final": rolls.obj_final,
        "origin": origin,
        "pattern": contact_pattern(rolls.tactile),
        "diverged": rolls.diverged,
        "feat_before": seen.feat_before,
        "feat_after": seen.feat_after,
    }


def label_success(
    arrays: dict, executed: list[dict], primitives: list[dict], cfg: RunConfig
) -> None:
    """Sets ``arrays["success"]`` (N,) bool: the paper's result (``judge_success``) of each
    execution that did not diverge."""
    sigs, kinds = signature_set(primitives, cfg.stage2.signatures)
    names = np.asarray([p["name"] for p in executed])
    tac = zone_tactile(arrays["tactile"], cfg.stage1.zones)
    arrays["success"] = judge_success(tac, names[arrays["primitive"]], sigs, kinds)
    arrays["success"] &= ~arrays["diverged"]


def execute_in_hand(
    cfg: RunConfig,
    objects: list[ObjectSpec],
    executed: list[dict],
    trials: int,
    key,
    seconds: dict[str, float] | None = None,
    log: Log | None = None,
) -> dict[str, np.ndarray] | None:
    """Stage II.b's executions that start with the object in the hand: every executed
    primitive on every object ``trials`` times, each a sequence of two steps in a world of
    that object (stages/sequences.py): the grasp primitive (its Table I parameters, the end
    at a random height of ``end_height``) at a random placement, then the primitive with a
    random end (``random_ends``; where the object is held, about the hand, out to
    ``in_hand_end_reach``, at a height in ``in_hand_end_height``: ``in_hand_offsets``)
    from where the grasp left the object. The arrays of
    ``execute`` for the second steps, with ``in_hand`` (N,) bool: the object was in the hand
    at the second step's start (a grasp that did not hold leaves an ordinary execution from
    where the object lies, ``in_hand`` False). None when Stage I found no grasp."""
    from devjax.stages.sequences import SceneRunner

    names = [p["name"] for p in executed]
    if "grasp" not in names or trials < 1:
        return None
    t0 = time.perf_counter()
    obj, prim, params, origin = plan_trials(cfg, executed, objects, trials, key, True)
    n = len(obj)
    grasp = primitive_params(executed[names.index("grasp")], cfg.stage1.sampler.init, n)
    if cfg.stage2.end_height is not None:
        # The pick-up lifts to a random height of the ends' range, so that the held starts
        # span the heights Stage III's plans reach (Table I's end alone is one height).
        # (At least 3 cm: a grasp that ends at the object's centre height lifts nothing.)
        lo, hi = cfg.stage2.end_height
        lo = min(max(lo, 0.03), hi)
        lift = jax.random.uniform(jax.random.fold_in(key, 1), (n,), minval=lo, maxval=hi)
        grasp.end[:, 2] = np.asarray(lift)
    kinds = np.array([kind_of(names[b]) for b in prim])
    centres = origin[:, None].astype(np.float64)  # (N, 1, 3): one object a world
    s2 = cfg.stage2
    with SceneRunner(cfg.world, objects, camera_of(cfg), cfg.perception, backend=cfg.backend,
                     batch=s2.batch, settle_steps=cfg.stage1.settle_steps,
                     devices=cfg.devices, key=jax.random.fold_in(key, STREAM_PERCEPTION),
                     in_hand_offsets=s2.in_hand_offsets) as run:  # fmt: skip
        # An object the camera misses at its placement is not acted on (its steps skip).
        state = run.reset(obj.astype(np.int64), centres, require_seen=False)
        state, _ = run.step(state, np.zeros(n, np.int64), ["grasp"] * n, grasp)
        start = state.qpos[:, run.index.objects_qpos[0] + np.arange(3)]
        held = state.held == 0
        if s2.in_hand_offsets == "hand":
            # A held object's end is an offset from the hand (sequences.py): about the
            # hand, not the target, and out to in_hand_end_reach (a put-down in place too).
            zero = params._replace(target=np.zeros_like(params.target))
            ends = random_ends(jax.random.fold_in(key, 3), zero, cfg, s2.in_hand_end_reach)
            params.end[held] = ends[held]
        if s2.in_hand_end_height is not None:
            # A held object's end may lie below it (a put-down); one on the table keeps
            # ends above its centre, as the hand cannot go through the table.
            lo, hi = s2.in_hand_end_height
            z = jax.random.uniform(jax.random.fold_in(key, 2), (n,), minval=lo, maxval=hi)
            params.end[held, 2] = np.asarray(z)[held]
        state, res = run.step(state, np.zeros(n, np.int64), kinds, params)
    # A second step whose object the camera lost (a grasp that knocked it off the table)
    # did not run: it is left out.
    rows = np.flatnonzero(res.ran)
    if not len(rows):
        return None
    r, ex = res.batch.rollouts, res.batch.swipes.params
    if seconds is not None:
        seconds["in_hand_s"] = time.perf_counter() - t0
    held = res.held_before[rows] == 0
    if log is not None:
        log(f"stage 2: in-hand: {n} grasp-then-primitive sequences in "
            f"{time.perf_counter() - t0:.1f} s; {len(rows)} ran, {held.mean():.2f} of them "
            "with the object in the hand")  # fmt: skip
    return {
        "object": obj[rows],
        "primitive": prim[rows],
        "init": ex.init,
        "target": ex.target,
        "end": ex.end,
        "close": r.close,
        "open": ex.open,
        "tactile": r.tactile,
        "obj_final": r.obj_final,
        "origin": start[rows].astype(np.float32),
        "pattern": contact_pattern(r.tactile),
        "diverged": r.diverged,
        "feat_before": res.feat_before[rows, 0],
        "feat_after": res.feat_after[rows, 0],
        "in_hand": held,
    }
