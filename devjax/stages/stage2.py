"""Stage II: affordances and effects of the primitives on many objects (paper Sections
III-C and IV-B, Figs. 11-13).

1. **Executed primitives**: the largest Stage I primitive of each kind (the name its
   signature gives, ``grasp-2`` being of kind ``grasp``), except no-touch. Each runs with
   its Table I parameters (eq. 3): Stage I's ``init``, the mean ``target`` and ``end``, and
   ``close`` / ``open`` where the primitive has them (a commanded close, the grasp reflex
   staying on).
2. **Stage II.a**: every executed primitive on every object, ``affordance_trials`` times at
   random placements. Success is the paper's result equation: the nearest signature (sum
   of squared differences of the T x Z tactile trajectory) is of the executed primitive's
   kind, among all Stage I signatures (``signatures: all``) or one per kind. Per primitive
   an RBF C-SVC ``aff_b(f)`` on the 43 features before.
3. **Stage II.b**: every executed primitive on every object, ``effect_trials`` times with
   a random ``end``: the target plus a horizontal offset of random direction and length in
   ``end_reach``, at the primitive's end height. Per primitive four epsilon-SVRs
   ``eff_b(f, end)`` predict the change of visibility and position (paper footnote 5),
   trained on the afforded (successful) executions; the position targets only on those
   where the object is seen afterwards (an unseen object has no measured position).
4. **Learning curves** (Figs. 11, 12): for each number of training objects, ``splits``
   random splits, each holding out ``test_objects`` objects: accuracy of aff_b, and the
   error (cm) between predicted and measured final position of eff_b, on the held-out
   objects (learners.py: standardised inputs, hyper-parameters by object-grouped CV).
5. **Models**: aff_b and eff_b refitted on every object, stored for ``load_predictors``.
6. **The Fig. 13 study**: the effect predictors of grasp and push on one box at the table's
   centre for end directions all around, beside what the physics did with those ends.

Perception: the features before and after every execution (observe.py, without the
visibility frames). ``stage2.self_padding`` tightens the camera's self-filter, so that an
object held in the hand is seen where the hand carried it (Stage I's padded filter hides
it, as the paper's robot lost grasped objects from view; Figs. 12-13 need where grasp put
the object).
"""

from __future__ import annotations

import dataclasses
import re
import time
from collections.abc import Callable

import jax
import numpy as np

from devjax.camera import CameraConfig
from devjax.engine import make_engine, resolve_backend
from devjax.learners import fit_curve_point, fit_models, grouped_folds
from devjax.objects import ObjectSpec, get_object
from devjax.observe import Observer
from devjax.predictors import Predictors
from devjax.run_config import RunConfig
from devjax.stages.stage1 import zone_tactile
from devjax.swipe import SwipeParams
from devjax.tactile import contact_pattern

Log = Callable[[str], None]
_STREAM_AFF, _STREAM_EFF, _STREAM_STUDY, _STREAM_SPLITS, _STREAM_FOLDS = 21, 22, 23, 24, 25
_STREAM_PERCEPTION = 26
FELL_BELOW = 0.05  # m under the table top: the object fell off the table


def kind_of(name: str) -> str:
    """A primitive's kind: its name without the ``-N`` of a second cluster of that kind."""
    return re.sub(r"-\d+$", "", name)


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


def primitive_params(p: dict, init, n: int) -> SwipeParams:
    """n copies of primitive p's swipe (eq. 3), starting at ``init``."""
    par = p["params"]

    def rows(v, width=None):
        a = np.asarray(v, np.float32)
        return np.broadcast_to(a, (n, width) if width else (n,)).copy()

    return SwipeParams(
        rows(init, 3), rows(par["target"], 3), rows(par["end"], 3), rows(par["close"]),
        rows(par["open"]),
    )  # fmt: skip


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
    k_place, k_dir, k_len = jax.random.split(key, 3)
    parts = [primitive_params(executed[b], cfg.stage1.sampler.init, 1) for b in prim]
    params = SwipeParams(*(np.concatenate(f) for f in zip(*parts, strict=True)))
    if random_end:
        n = len(obj)
        theta = np.asarray(jax.random.uniform(k_dir, (n,), maxval=2 * np.pi))
        lo, hi = cfg.stage2.end_reach
        reach = np.asarray(jax.random.uniform(k_len, (n,), minval=lo, maxval=hi))
        end = params.end.copy()
        end[:, 0] = params.target[:, 0] + reach * np.cos(theta)
        end[:, 1] = params.target[:, 1] + reach * np.sin(theta)
        params = params._replace(end=end.astype(np.float32))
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
) -> dict[str, np.ndarray]:
    """Run and perceive the executions; the arrays of a Stage II dataset. ``seconds``, when
    given, gets the wall time of the rollouts (``rollout_s``, engine build and compilation
    included) and of the perception (``perception_s``)."""
    backend, _ = resolve_backend(cfg.backend)
    t0 = time.perf_counter()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(obj), unit="swipe", desc="stage 2", leave=False)
    with make_engine(backend, cfg.world, objects, batch=cfg.stage2.batch) as engine:
        rolls = engine.run(
            obj, params, origin, settle_steps=cfg.stage1.settle_steps,
            progress=bar.update if bar else None,
        )  # fmt: skip
    if bar is not None:
        bar.close()
    t1 = time.perf_counter()
    seen = Observer(cfg.world, objects, camera_of(cfg), cfg.perception, visibility=False).observe(
        obj, params, origin, rolls, key
    )
    if seconds is not None:
        seconds["rollout_s"] = t1 - t0
        seconds["perception_s"] = time.perf_counter() - t1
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


def _label(arrays: dict, executed: list[dict], primitives: list[dict], cfg: RunConfig) -> None:
    sigs, kinds = signature_set(primitives, cfg.stage2.signatures)
    names = np.asarray([p["name"] for p in executed])
    tac = zone_tactile(arrays["tactile"], cfg.stage1.zones)
    arrays["success"] = judge_success(tac, names[arrays["primitive"]], sigs, kinds)
    arrays["success"] &= ~arrays["diverged"]


def curve_splits(cfg: RunConfig, n_objects: int) -> np.ndarray:
    """(splits, n_objects) int: each row a random order of the objects; the first
    ``test_objects`` are that split's test objects, the next m its m training objects."""
    rng = np.random.default_rng([cfg.seed, _STREAM_SPLITS])
    return np.stack([rng.permutation(n_objects) for _ in range(cfg.stage2.splits)])


def _split_masks(groups, orders, n_test, m, n_folds):
    """Training masks (S, N), test masks (S, N) and folds (S, N) for m training objects."""
    train = np.stack([np.isin(groups, o[n_test : n_test + m]) for o in orders])
    test = np.stack([np.isin(groups, o[:n_test]) for o in orders])
    folds = np.stack([grouped_folds(groups, o[n_test : n_test + m], n_folds) for o in orders])
    return train, test, folds


def _effect_targets(arrays: dict, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inputs (N, 46) = (f, end), targets (4, N) = (d visibility, dx, dy, dz), and which
    targets were measured (4, N): position only where the object is seen after."""
    fb, fa = arrays["feat_before"][rows], arrays["feat_after"][rows]
    X = np.c_[fb, arrays["end"][rows]]
    Y = (fa[:, :4] - fb[:, :4]).T
    seen_after = fa[:, 0] > 0.5
    measured = np.stack([np.ones(len(rows), bool)] + [seen_after] * 3)
    return X, Y, measured


def _usable(arrays: dict) -> np.ndarray:
    """Executions that did not diverge and began with the object in view."""
    fb = arrays["feat_before"]
    return ~arrays["diverged"] & np.isfinite(fb).all(1) & (fb[:, 0] > 0.5)


def affordance_curves(arrays, executed, cfg, backend=None, orders=None, sizes=None) -> dict:
    """Per primitive: accuracy on held-out objects for each number of training objects."""
    s2, ml = cfg.stage2, cfg.ml
    orders = curve_splits(cfg, s2.n_objects) if orders is None else orders
    out = {}
    for b, p in enumerate(executed):
        rows = np.flatnonzero(_usable(arrays) & (arrays["primitive"] == b))
        X, y, groups = arrays["feat_before"][rows], arrays["success"][rows], arrays["object"][rows]
        points, secs = [], 0.0
        for m in sizes or s2.sizes:
            train, test, folds = _split_masks(groups, orders, s2.test_objects, m, ml.folds)
            ok = train.sum(1) > 0  # a split whose training objects left no usable row
            if not ok.any():
                continue
            train, test, folds = train[ok], test[ok], folds[ok]
            fit = fit_curve_point("svc", X, y[None].astype(int), train[:, None], folds, ml, backend)
            hit = (fit.pred[:, 0] == y[None]) & test
            acc = hit.sum(1) / np.maximum(test.sum(1), 1)
            base = np.array([max(y[t].mean(), 1 - y[t].mean()) for t in test])
            points.append(_point(m, acc, base=base))
            secs += fit.seconds
        out[p["name"]] = {"points": points, "seconds": secs, "success_rate": float(y.mean())}
    return out


def effect_curves(arrays, executed, cfg, backend=None, orders=None, sizes=None) -> dict:
    """Per primitive: error (cm) between predicted and measured final position on held-out
    objects, and the visibility prediction accuracy, for each number of training objects."""
    s2, ml = cfg.stage2, cfg.ml
    orders = curve_splits(cfg, s2.n_objects) if orders is None else orders
    out = {}
    for b, p in enumerate(executed):
        rows = np.flatnonzero(_usable(arrays) & arrays["success"] & (arrays["primitive"] == b))
        n_obj = len(np.unique(arrays["object"][rows]))
        if n_obj < s2.test_objects + 1:  # no split could hold out test objects and train
            out[p["name"]] = {"points": [], "seconds": 0.0, "n": int(len(rows)), "objects": n_obj}
            continue
        X, Y, measured = _effect_targets(arrays, rows)
        groups = arrays["object"][rows]
        points, secs = [], 0.0
        for m in sizes or s2.sizes:
            train, test, folds = _split_masks(groups, orders, s2.test_objects, m, ml.folds)
            masks = train[:, None] & measured[None]
            ok = masks.sum(-1).min(1) > 0
            if not ok.any():
                continue
            fit = fit_curve_point("svr", X, Y, masks[ok], folds[ok], ml, backend)
            err, vis, still = _effect_errors(fit.pred, Y, measured, test[ok])
            # (splits left out above: their training objects gave no measured row)
            points.append(_point(m, err, visibility_accuracy=vis, no_motion_cm=still))
            secs += fit.seconds
        out[p["name"]] = {"points": points, "seconds": secs, "n": int(len(rows))}
    return out


def _effect_errors(pred, Y, measured, test):
    """Per split: mean |predicted - measured| final position (cm) over held-out rows seen
    after; visibility accuracy over held-out rows; the error of predicting no motion."""
    pos = test & measured[1][None]
    d = np.linalg.norm(pred[:, 1:4] - Y[None, 1:4], axis=1) * 100  # (S, N)
    still = np.linalg.norm(Y[1:4], axis=0) * 100  # (N,)
    n = np.maximum(pos.sum(1), 1)
    err = np.where(pos, d, 0).sum(1) / n
    still_err = np.where(pos, still[None], 0).sum(1) / n
    vis_hit = ((pred[:, 0] > -0.5) == (Y[None, 0] > -0.5)) & test
    vis = vis_hit.sum(1) / np.maximum(test.sum(1), 1)
    return err, vis, still_err


def _point(m: int, values: np.ndarray, **extra) -> dict:
    out = {
        "train_objects": int(m),
        "mean": float(np.mean(values)),
        "std": float(np.std(values)),
        "per_split": np.round(values, 5).tolist(),
    }
    for k, v in extra.items():
        out[k] = float(np.mean(v))
    return out


def fit_predictors(aff_arrays, eff_arrays, executed, cfg, backend=None) -> tuple[Predictors, dict]:
    """aff_b and eff_b of every executed primitive on every object (hyper-parameters by
    object-grouped CV); (predictors, the grid points chosen and fit times)."""
    ml = cfg.ml
    order = np.random.default_rng([cfg.seed, _STREAM_FOLDS]).permutation(cfg.stage2.n_objects)
    aff, eff, info = {}, {}, {}
    for b, p in enumerate(executed):
        rows = np.flatnonzero(_usable(aff_arrays) & (aff_arrays["primitive"] == b))
        folds = grouped_folds(aff_arrays["object"][rows], order, ml.folds)
        y = aff_arrays["success"][rows].astype(int)[None]
        model, best, secs = fit_models(
            "svc", aff_arrays["feat_before"][rows], y, np.ones_like(y, bool), folds, ml, backend
        )
        aff[p["name"]] = model
        info[p["name"]] = {"affordance_grid_index": best[0].tolist(), "affordance_s": secs}
        rows = np.flatnonzero(
            _usable(eff_arrays) & eff_arrays["success"] & (eff_arrays["primitive"] == b)
        )
        if len(rows) < ml.folds or not (eff_arrays["feat_after"][rows, 0] > 0.5).any():
            continue
        X, Y, measured = _effect_targets(eff_arrays, rows)
        folds = grouped_folds(eff_arrays["object"][rows], order, ml.folds)
        model, best, secs = fit_models("svr", X, Y, measured, folds, ml, backend)
        eff[p["name"]] = model
        info[p["name"]].update(effect_grid_index=best.tolist(), effect_s=secs)
    return Predictors(aff, eff, {"fits": info}), info


def study(cfg: RunConfig, executed: list[dict], predictors: Predictors, key) -> dict:
    """The Fig. 13 study: for grasp and push, ends all around on the study object at the
    table's centre; the predicted and the measured displacement of each."""
    s2 = cfg.stage2
    names = [p["name"] for p in executed]
    chosen = [b for b in ("grasp", "push") if b in names and b in predictors.effect]
    if not chosen:
        return {}
    obj = get_object(s2.study_object)
    theta = 2 * np.pi * np.arange(s2.study_directions) / s2.study_directions
    th, rr = (a.ravel() for a in np.meshgrid(theta, np.asarray(s2.study_reaches)))
    n = len(th)
    out = {}
    for i, b in enumerate(chosen):
        p = executed[names.index(b)]
        params = primitive_params(p, cfg.stage1.sampler.init, n)
        end = params.end.copy()
        end[:, 0] = params.target[:, 0] + rr * np.cos(th)
        end[:, 1] = params.target[:, 1] + rr * np.sin(th)
        params = params._replace(end=end)
        origin = np.tile([0.0, 0.0, cfg.world.table_top + obj.half_height], (n, 1))
        arrays = execute(cfg, [obj], np.zeros(n, np.int32), np.zeros(n, np.int32), params,
                         origin.astype(np.float32), jax.random.fold_in(key, i))  # fmt: skip
        fb = np.nan_to_num(arrays["feat_before"])
        pred = np.asarray(predictors.eff(b, fb, end))
        measured = arrays["feat_after"][:, 1:4] - arrays["feat_before"][:, 1:4]
        seen = arrays["feat_after"][:, 0] > 0.5
        offset = end[:, :2] - params.target[:, :2]
        out[b] = {
            "theta_deg": np.degrees(th).round(2).tolist(),
            "reach": rr.round(4).tolist(),
            "end_offset": offset.round(4).tolist(),
            "predicted": pred[:, 1:4].round(4).tolist(),
            "measured": np.where(seen[:, None], measured, np.nan).round(4).tolist(),
            "start": arrays["feat_before"][:, 1:4].round(4).tolist(),
            "predicted_afforded": np.asarray(predictors.aff(b, fb)).tolist(),
            "predicted_follow": follow_end(pred[:, 1:3], offset),
            "measured_follow": follow_end(measured[seen, :2], offset[seen]),
        }
    return out


def follow_end(moves: np.ndarray, offset: np.ndarray) -> dict | None:
    """How displacements (M, 2) follow the end offsets (M, 2) they were made with, about
    their mean (the part every end shares, such as the push on the way to the target):
    ``cos`` the mean cosine between a displacement's deviation and its offset's direction
    (1: carried along the end), ``gain`` the deviations' mean length over the offsets' (1:
    carried as far as the hand went, 0: the same whatever the end), ``mean`` the shared
    part (m)."""
    if len(moves) < 3:
        return None
    dev = moves - moves.mean(0)
    norm = np.linalg.norm(dev, axis=1)
    reach = np.linalg.norm(offset, axis=1)
    cos = (dev * offset).sum(1) / np.maximum(norm * reach, 1e-12)
    return {
        "cos": float(cos.mean()),
        "gain": float(norm.mean() / max(reach.mean(), 1e-12)),
        "mean": moves.mean(0).round(4).tolist(),
    }


def object_table(aff: dict, eff: dict, executed: list[dict], objects: list[ObjectSpec], world):
    """Per object: its spec, the success rate of each primitive (II.a), how far each moved
    it on average, and how often it fell off the table (II.a and II.b together)."""
    rows = []
    for o, spec in enumerate(objects):
        row = {"object": spec.name, "spec": spec.to_json()}
        for b, p in enumerate(executed):
            a = (aff["object"] == o) & (aff["primitive"] == b) & ~aff["diverged"]
            row[f"{p['name']}_success"] = float(aff["success"][a].mean()) if a.any() else None
            both = [(d["obj_final"][:, :3] - d["origin"])[m] for d, m in
                    ((aff, a), (eff, (eff["object"] == o) & (eff["primitive"] == b)
                                & ~eff["diverged"]))]  # fmt: skip
            moved = np.linalg.norm(np.concatenate(both)[:, :2], axis=1)
            row[f"{p['name']}_moved_cm"] = float(100 * moved.mean()) if len(moved) else None
        finals = [d["obj_final"][(d["object"] == o) & ~d["diverged"], 2] for d in (aff, eff)]
        z = np.concatenate(finals)
        row["fell_off"] = float((z < world.table_top - FELL_BELOW).mean()) if len(z) else None
        rows.append(row)
    return rows


def run_stage2(
    cfg: RunConfig, primitives: list[dict], log: Log = print, progress: bool = False
) -> dict:
    """Everything of Stage II from Stage I's primitives; a dict of arrays and JSON-ready
    results (see pipeline.stage2 for what is written)."""
    s2 = cfg.stage2
    objects = list(s2.object_specs())
    executed = executed_primitives(primitives)
    if not executed:
        raise ValueError("Stage I found no primitive but no-touch: nothing to run in Stage II")
    key = jax.random.key(cfg.seed)
    timings = {}
    data = {}
    for name, trials, stream, random_end in (
        ("affordance", s2.affordance_trials, _STREAM_AFF, False),
        ("effect", s2.effect_trials, _STREAM_EFF, True),
    ):
        t0 = time.perf_counter()
        k = jax.random.fold_in(key, stream)
        obj, prim, params, origin = plan_trials(cfg, executed, objects, trials, k, random_end)
        parts = {}
        arrays = execute(cfg, objects, obj, prim, params, origin,
                         jax.random.fold_in(k, _STREAM_PERCEPTION), progress, parts)  # fmt: skip
        _label(arrays, executed, primitives, cfg)
        data[name] = arrays
        timings[f"{name}_executions_s"] = time.perf_counter() - t0
        timings.update({f"{name}_{part}": v for part, v in parts.items()})
        rates = {p["name"]: float(arrays["success"][arrays["primitive"] == b].mean())
                 for b, p in enumerate(executed)}  # fmt: skip
        log(f"stage 2: {name}: {len(obj)} executions in {timings[f'{name}_executions_s']:.1f} s; "
            f"success {', '.join(f'{k} {v:.2f}' for k, v in rates.items())}")  # fmt: skip
    orders = curve_splits(cfg, len(objects))
    t0 = time.perf_counter()
    aff_curves = affordance_curves(data["affordance"], executed, cfg, orders=orders)
    eff_curves = effect_curves(data["effect"], executed, cfg, orders=orders)
    timings["curves_s"] = time.perf_counter() - t0
    log(f"stage 2: learning curves, {len(orders)} splits, in {timings['curves_s']:.1f} s")
    t0 = time.perf_counter()
    predictors, fits = fit_predictors(data["affordance"], data["effect"], executed, cfg)
    timings["models_s"] = time.perf_counter() - t0
    log(f"stage 2: models on all training objects in {timings['models_s']:.1f} s")
    t0 = time.perf_counter()
    fig13 = study(cfg, executed, predictors, jax.random.fold_in(key, _STREAM_STUDY))
    timings["study_s"] = time.perf_counter() - t0
    log(f"stage 2: Fig. 13 study in {timings['study_s']:.1f} s")
    comparison = None
    if cfg.ml.compare:
        t0 = time.perf_counter()
        comparison = compare_backends(data, executed, cfg, orders)
        timings["compare_s"] = time.perf_counter() - t0
        jx, sk = comparison["jax"]["seconds"], comparison["sklearn"]["seconds"]
        log(f"stage 2: backends compared in {timings['compare_s']:.1f} s: jax {jx:.1f} s, "
            f"sklearn {sk:.1f} s")  # fmt: skip
    accuracy = {b: c["points"][-1]["mean"] for b, c in aff_curves.items() if c["points"]}
    error = {b: c["points"][-1]["mean"] for b, c in eff_curves.items() if c["points"]}
    for b, v in accuracy.items():
        log(f"stage 2: {b:8s} affordance accuracy {100 * v:.1f} %"
            + (f", effect error {error[b]:.2f} cm" if b in error else ""))  # fmt: skip
    return {
        "data": data,
        "executed": executed,
        "affordance_curves": aff_curves,
        "effect_curves": eff_curves,
        "predictors": predictors,
        "fits": fits,
        "study": fig13,
        "comparison": comparison,
        "objects": object_table(data["affordance"], data["effect"], executed, objects, cfg.world),
        "summary": {
            "affordance_accuracy": accuracy,
            "effect_error_cm": error,
            "train_objects": int(max(s2.sizes)),
            "test_objects": s2.test_objects,
            "splits": s2.splits,
            "ml_backend": cfg.ml.backend,
            "primitives": [p["name"] for p in executed],
            "executions": {k: int(len(v["object"])) for k, v in data.items()},
            "seconds": timings,
        },
    }


def compare_backends(data: dict, executed: list[dict], cfg: RunConfig, orders) -> dict:
    """Both backends at the largest curve point on the first ``ml.compare_splits`` splits:
    accuracy, error and time of each (the same splits, folds and grid)."""
    sub = orders[: cfg.ml.compare_splits]
    m = max(cfg.stage2.sizes)
    out = {}
    for backend in ("jax", "sklearn"):
        aff = affordance_curves(data["affordance"], executed, cfg, backend, sub, (m,))
        eff = effect_curves(data["effect"], executed, cfg, backend, sub, (m,))
        out[backend] = {
            "affordance_accuracy": {b: c["points"][0]["mean"] for b, c in aff.items()},
            "affordance_per_split": {b: c["points"][0]["per_split"] for b, c in aff.items()},
            "effect_error_cm": {b: c["points"][0]["mean"] for b, c in eff.items() if c["points"]},
            "effect_per_split": {
                b: c["points"][0]["per_split"] for b, c in eff.items() if c["points"]
            },  # fmt: skip
            "seconds": sum(c["seconds"] for c in aff.values())
            + sum(c["seconds"] for c in eff.values()),
        }
    out["splits"] = len(sub)
    out["train_objects"] = int(m)
    return out


def camera_of(cfg: RunConfig) -> CameraConfig:
    """The camera Stage II perceives with."""
    if cfg.stage2.self_padding is None:
        return cfg.camera
    return dataclasses.replace(cfg.camera, self_padding=cfg.stage2.self_padding)
