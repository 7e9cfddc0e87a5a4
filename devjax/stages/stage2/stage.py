"""Stage II: affordances and effects of the primitives on many objects (paper Sections
III-C and IV-B, Figs. 11-13), from Stage I's primitives to the predictors.

1. **Stage II.a** (trials.py): every executed primitive on every object,
   ``affordance_trials`` times at random placements, success by the nearest signature.
2. **Stage II.b**: every executed primitive on every object, ``effect_trials`` times with a
   random three-dimensional ``end`` (or as many executions chosen in rounds by an active
   learner, ``stage2.explore: active``: active.py), and ``in_hand_trials`` times starting
   with the object in the hand (trials.py's ``execute_in_hand``; the rows flagged
   ``in_hand``).
3. **Learning curves** (curves.py, Figs. 11, 12) on unseen objects, and the comparison of
   the jitted kernels with scikit-learn on the same splits; with ``in_hand_effect`` ``own``
   or ``follow``, the curves of the in-hand effect predictors too.
4. **Models** (models.py): aff_b and eff_b (and the in-hand ones) refitted on every
   object.
5. **The Fig. 13 study** (study.py).
"""

from __future__ import annotations

import dataclasses
import time

import jax
import numpy as np

from devjax.stages.config import RunConfig
from devjax.stages.predictors import Predictors
from devjax.stages.stage2.active import explore_stage2
from devjax.stages.stage2.curves import (
    affordance_curves,
    compare_backends,
    curve_splits,
    effect_curves,
    own_in_hand,
)
from devjax.stages.stage2.models import fit_predictors
from devjax.stages.stage2.study import study
from devjax.stages.stage2.trials import (
    STREAM_AFF,
    STREAM_EFF,
    STREAM_IN_HAND,
    STREAM_PERCEPTION,
    STREAM_STUDY,
    Log,
    execute,
    execute_in_hand,
    executed_primitives,
    label_success,
    plan_trials,
)
from devjax.world.objects import ObjectSpec

FELL_BELOW = 0.05  # m under the table top: the object fell off the table


@dataclasses.dataclass(frozen=True)
class Stage2Summary:
    """What Stage II found, as the pipeline, the sweep and the report read it
    (``stage2/summary.json``): a function of the config and seed alone (the wall times are
    in ``Stage2Result.seconds``, ``stage2/timings.json``).

    Attributes:
      affordance_accuracy: per primitive, the mean accuracy on unseen objects with the
        most training objects.
      effect_error_cm: per primitive, the mean error of the predicted final position.
      effect_axis_error_cm: per primitive, the mean absolute error along x, y and z.
      in_hand_effect_error_cm: per primitive, the mean error on the executions that
        started with the object in the hand (where there were any): of its own in-hand
        predictor (``in_hand_effect`` ``own``, ``follow``), else of the shared eff_b.
      train_objects, test_objects, splits: that curve point's objects and splits.
      ml_backend: the learners' backend; primitives: the executed primitives.
      executions: how many executions each part ran (affordance, effect).
    """

    affordance_accuracy: dict[str, float]
    effect_error_cm: dict[str, float]
    train_objects: int
    test_objects: int
    splits: int
    ml_backend: str
    primitives: tuple[str, ...]
    executions: dict[str, int]
    effect_axis_error_cm: dict[str, list[float]] = dataclasses.field(default_factory=dict)
    in_hand_effect_error_cm: dict[str, float] = dataclasses.field(default_factory=dict)

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d["primitives"] = list(self.primitives)
        return d

    @classmethod
    def from_json(cls, d: dict) -> Stage2Summary:
        fields = {f.name for f in dataclasses.fields(cls)}
        kw = {k: v for k, v in d.items() if k in fields}
        return cls(**{**kw, "primitives": tuple(kw["primitives"])})


@dataclasses.dataclass(frozen=True)
class Stage2Result:
    """Everything Stage II computed.

    Attributes:
      data: the executions, ``affordance`` and ``effect`` (arrays of ``trials.execute``
        with ``success``).
      executed: the executed primitives (``trials.executed_primitives``).
      affordance_curves, effect_curves: the learning curves (curves.py); in_hand_curves:
        those of the in-hand effect predictors (empty with ``in_hand_effect: shared``).
      predictors: the models refitted on every object; fits: their chosen grid points.
      study: the Fig. 13 study (empty when neither grasp nor push has a model).
      comparison: the backends compared (None unless ``ml.compare``).
      objects: per object, success, displacement and falls (``object_table``).
      summary: the headline numbers; seconds: wall time of each part.
      explore_history: with ``stage2.explore: active``, each round's executions per
        primitive (active.py); empty for random exploration.
    """

    data: dict[str, dict[str, np.ndarray]]
    executed: list[dict]
    affordance_curves: dict
    effect_curves: dict
    predictors: Predictors
    fits: dict
    study: dict
    comparison: dict | None
    objects: list[dict]
    summary: Stage2Summary
    seconds: dict[str, float]
    in_hand_curves: dict = dataclasses.field(default_factory=dict)
    explore_history: list[dict] = dataclasses.field(default_factory=list)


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
) -> Stage2Result:
    """Everything of Stage II from Stage I's primitives (``stage1/primitives.json``)."""
    s2 = cfg.stage2
    objects = list(s2.object_specs())
    executed = executed_primitives(primitives)
    if not executed:
        raise ValueError("Stage I found no primitive but no-touch: nothing to run in Stage II")
    key = jax.random.key(cfg.seed)
    timings = {}
    data = {}
    history: list[dict] = []  # active exploration's rounds (stage2.explore: active)
    for name, trials, stream, random_end in (
        ("affordance", s2.affordance_trials, STREAM_AFF, False),
        ("effect", s2.effect_trials, STREAM_EFF, True),
    ):
        t0 = time.perf_counter()
        k = jax.random.fold_in(key, stream)
        parts = {}
        if name == "effect" and s2.explore == "active":
            arrays, history = explore_stage2(cfg, objects, executed, primitives, k, parts, log)
        else:
            obj, prim, params, origin = plan_trials(cfg, executed, objects, trials, k, random_end)
            key_seen = jax.random.fold_in(k, STREAM_PERCEPTION)
            arrays = execute(cfg, objects, obj, prim, params, origin, key_seen, progress, parts,
                             log)  # fmt: skip
        if name == "effect":
            arrays["in_hand"] = np.zeros(len(arrays["object"]), bool)
            held = execute_in_hand(cfg, objects, executed, s2.in_hand_trials,
                                   jax.random.fold_in(key, STREAM_IN_HAND), parts, log)  # fmt: skip
            if held is not None:
                arrays = {k: np.concatenate([arrays[k], held[k]]) for k in arrays}
        label_success(arrays, executed, primitives, cfg)
        data[name] = arrays
        timings[f"{name}_executions_s"] = time.perf_counter() - t0
        timings.update({f"{name}_{part}": v for part, v in parts.items()})
        rates = {p["name"]: float(arrays["success"][arrays["primitive"] == b].mean())
                 for b, p in enumerate(executed)}  # fmt: skip
        log(f"stage 2: {name}: {len(arrays['object'])} executions in "
            f"{timings[f'{name}_executions_s']:.1f} s; "
            f"success {', '.join(f'{k} {v:.2f}' for k, v in rates.items())}")  # fmt: skip
    orders = curve_splits(cfg, len(objects))
    t0 = time.perf_counter()
    aff_curves = affordance_curves(data["affordance"], executed, cfg, orders=orders)
    own = own_in_hand(cfg, data["effect"])
    part = "table" if own else "shared"
    eff_curves = effect_curves(data["effect"], executed, cfg, orders=orders, part=part)
    held_curves = (effect_curves(data["effect"], executed, cfg, orders=orders, part="in_hand",
                                 follow=s2.in_hand_effect == "follow")
                   if own else {})  # fmt: skip
    timings["curves_s"] = time.perf_counter() - t0
    log(f"stage 2: learning curves, {len(orders)} splits, in {timings['curves_s']:.1f} s")
    t0 = time.perf_counter()
    predictors, fits = fit_predictors(data["affordance"], data["effect"], executed, cfg)
    timings["models_s"] = time.perf_counter() - t0
    log(f"stage 2: models on all training objects in {timings['models_s']:.1f} s")
    t0 = time.perf_counter()
    fig13 = study(cfg, executed, predictors, jax.random.fold_in(key, STREAM_STUDY))
    timings["study_s"] = time.perf_counter() - t0
    log(f"stage 2: Fig. 13 study in {timings['study_s']:.1f} s")
    comparison = None
    if cfg.ml.compare:
        t0 = time.perf_counter()
        comparison = compare_backends(data, executed, cfg, orders, part)
        timings["compare_s"] = time.perf_counter() - t0
        jx, sk = comparison["jax"]["seconds"], comparison["sklearn"]["seconds"]
        log(f"stage 2: backends compared in {timings['compare_s']:.1f} s: jax {jx:.1f} s, "
            f"sklearn {sk:.1f} s")  # fmt: skip
    accuracy = {b: c["points"][-1]["mean"] for b, c in aff_curves.items() if c["points"]}
    error = {b: c["points"][-1]["mean"] for b, c in eff_curves.items() if c["points"]}
    last = {b: c["points"][-1] for b, c in eff_curves.items() if c["points"]}
    axis_error = {b: p["axis_error_cm"] for b, p in last.items()}
    if own:
        in_hand_error = {b: c["points"][-1]["mean"] for b, c in held_curves.items()
                         if c["points"]}  # fmt: skip
    else:
        in_hand_error = {b: p["in_hand_error_cm"] for b, p in last.items()
                         if "in_hand_error_cm" in p}  # fmt: skip
    for b, v in accuracy.items():
        axes = ", ".join(f"{e:.2f}" for e in axis_error.get(b, ()))
        effect = f", effect error {error[b]:.2f} cm (x, y, z {axes})" if b in error else ""
        held = f", in the hand {in_hand_error[b]:.2f} cm" if b in in_hand_error else ""
        log(f"stage 2: {b:8s} affordance accuracy {100 * v:.1f} %{effect}{held}")
    return Stage2Result(
        data=data,
        executed=executed,
        affordance_curves=aff_curves,
        effect_curves=eff_curves,
        predictors=predictors,
        fits=fits,
        study=fig13,
        comparison=comparison,
        objects=object_table(data["affordance"], data["effect"], executed, objects, cfg.world),
        summary=Stage2Summary(
            affordance_accuracy=accuracy,
            effect_error_cm=error,
            train_objects=int(max(s2.sizes)),
            test_objects=s2.test_objects,
            splits=s2.splits,
            ml_backend=cfg.ml.backend,
            primitives=tuple(p["name"] for p in executed),
            executions={k: int(len(v["object"])) for k, v in data.items()},
            effect_axis_error_cm=axis_error,
            in_hand_effect_error_cm=in_hand_error,
        ),
        seconds=timings,
        in_hand_curves=held_curves,
        explore_history=history,
    )
