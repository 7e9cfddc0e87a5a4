"""Stage II's models: aff_b and eff_b of every executed primitive refitted on every
object (and, with ``stage2.in_hand_effect: own``, each one's in-hand effect predictor),
stored for ``load_predictors`` (predictors.py)."""

from __future__ import annotations

import numpy as np

from devjax.stages.learners import fit_models, grouped_folds
from devjax.stages.predictors import Predictors
from devjax.stages.stage2.curves import effect_rows, effect_targets, own_in_hand, usable
from devjax.stages.stage2.trials import STREAM_FOLDS
from kernels import sharding


def fit_predictors(aff_arrays, eff_arrays, executed, cfg, backend=None) -> tuple[Predictors, dict]:
    """aff_b and eff_b of every executed primitive on every object (hyper-parameters by
    object-grouped CV), and its in-hand effect predictor where ``stage2.in_hand_effect`` is
    ``own`` or ``follow`` and there were in-hand executions; (predictors, the grid points
    chosen and fit times)."""
    ml = cfg.ml
    mesh = sharding.mesh(cfg.devices)
    order = np.random.default_rng([cfg.seed, STREAM_FOLDS]).permutation(cfg.stage2.n_objects)
    rule = cfg.stage2.in_hand_effect
    own = own_in_hand(cfg, eff_arrays)
    aff, eff, held, info = {}, {}, {}, {}
    for b, p in enumerate(executed):
        rows = np.flatnonzero(usable(aff_arrays) & (aff_arrays["primitive"] == b))
        folds = grouped_folds(aff_arrays["object"][rows], order, ml.folds)
        y = aff_arrays["success"][rows].astype(int)[None]
        model, best, secs = fit_models(
            "svc",
            aff_arrays["feat_before"][rows],
            y,
            np.ones_like(y, bool),
            folds,
            ml,
            backend,
            mesh=mesh,
        )
        aff[p["name"]] = model
        info[p["name"]] = {"affordance_grid_index": best[0].tolist(), "affordance_s": secs}
        for part, table, tag in ((("table", eff, "effect"), ("in_hand", held, "effect_held"))
                                 if own else (("shared", eff, "effect"),)):  # fmt: skip
            rows = effect_rows(eff_arrays, b, part)
            if len(rows) < ml.folds or not (eff_arrays["feat_after"][rows, 0] > 0.5).any():
                continue
            follow = rule == "follow" and part == "in_hand"
            X, Y, measured = effect_targets(eff_arrays, rows, follow)
            folds = grouped_folds(eff_arrays["object"][rows], order, ml.folds)
            model, best, secs = fit_models("svr", X, Y, measured, folds, ml, backend, mesh=mesh)
            table[p["name"]] = model
            info[p["name"]].update({f"{tag}_grid_index": best.tolist(), f"{tag}_s": secs})
    return Predictors(aff, eff, {"fits": info}, held, rule == "follow" and bool(held)), info
