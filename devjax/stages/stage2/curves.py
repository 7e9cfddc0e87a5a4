"""Stage II's learning curves (Figs. 11, 12) and the backend comparison.

For each number of training objects, ``splits`` random splits, each holding out
``test_objects`` objects: accuracy of the affordance detector aff_b, and the error (cm)
between predicted and measured final position of the effect predictor eff_b, on the
held-out objects (learners.py: standardised inputs, hyper-parameters by object-grouped
CV). The effect predictors learn the change of visibility and position (paper footnote 5)
from the afforded (successful) executions; the position targets only from those where the
object is seen afterwards (an unseen object has no measured position). With the object in
the hand at the start (``stage2.in_hand_effect``, ``effect_rows``), a primitive's own
in-hand predictor learns from all its in-hand executions: in the hand, every primitive acts
on the held object (no affordance is asked, stage3/planner.py), so every outcome is an
effect to predict.
"""

from __future__ import annotations

import numpy as np

from devjax.stages.config import RunConfig
from devjax.stages.learners import fit_curve_point, grouped_folds
from devjax.stages.stage2.trials import STREAM_SPLITS
from kernels import sharding


def curve_splits(cfg: RunConfig, n_objects: int) -> np.ndarray:
    """(splits, n_objects) int: each row a random order of the objects; the first
    ``test_objects`` are that split's test objects, the next m its m training objects."""
    rng = np.random.default_rng([cfg.seed, STREAM_SPLITS])
    return np.stack([rng.permutation(n_objects) for _ in range(cfg.stage2.splits)])


def _split_masks(groups, orders, n_test, m, n_folds):
    """Training masks (S, N), test masks (S, N) and folds (S, N) for m training objects."""
    train = np.stack([np.isin(groups, o[n_test : n_test + m]) for o in orders])
    test = np.stack([np.isin(groups, o[:n_test]) for o in orders])
    folds = np.stack([grouped_folds(groups, o[n_test : n_test + m], n_folds) for o in orders])
    return train, test, folds


def effect_targets(arrays: dict, rows: np.ndarray, follow: bool = False
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """Inputs (N, 46) = (f, end), targets (4, N) = (d visibility, dx, dy, dz), and which
    targets were measured (4, N): position only where the object is seen after. With
    ``follow`` the position targets are the displacement less the end (the hand's motion,
    which a held object follows: ``stage2.in_hand_effect: follow``)."""
    fb, fa = arrays["feat_before"][rows], arrays["feat_after"][rows]
    X = np.c_[fb, arrays["end"][rows]]
    Y = (fa[:, :4] - fb[:, :4]).T
    if follow:
        Y[1:4] -= arrays["end"][rows].T
    seen_after = fa[:, 0] > 0.5
    measured = np.stack([np.ones(len(rows), bool)] + [seen_after] * 3)
    return X, Y, measured


EFFECT_PARTS = ("shared", "table", "in_hand")


def effect_rows(arrays: dict, b: int, part: str = "shared") -> np.ndarray:
    """The rows primitive b's effect predictor learns from: ``shared``, its successful
    executions (on the table and in the hand alike); ``table``, its successful ones that
    began on the table; ``in_hand``, all that began with the object in the hand."""
    if part not in EFFECT_PARTS:
        raise ValueError(f"part must be one of {list(EFFECT_PARTS)}, got {part!r}")
    mine = usable(arrays) & (arrays["primitive"] == b)
    held = arrays.get("in_hand", np.zeros(len(mine), bool))
    if part == "in_hand":
        return np.flatnonzero(mine & held)
    ok = mine & arrays["success"]
    return np.flatnonzero(ok & ~held if part == "table" else ok)


def own_in_hand(cfg: RunConfig, arrays: dict) -> bool:
    """Whether the primitives learn their own in-hand effect predictors from ``arrays``
    (Stage II.b's): ``stage2.in_hand_effect`` is not ``shared`` and some execution began
    with the object in the hand."""
    return cfg.stage2.in_hand_effect != "shared" and bool(arrays.get("in_hand", [False]).any())


def usable(arrays: dict) -> np.ndarray:
    """Executions that did not diverge and began with the object in view."""
    fb = arrays["feat_before"]
    return ~arrays["diverged"] & np.isfinite(fb).all(1) & (fb[:, 0] > 0.5)


def affordance_curves(arrays, executed, cfg, backend=None, orders=None, sizes=None) -> dict:
    """Per primitive: accuracy on held-out objects for each number of training objects."""
    s2, ml = cfg.stage2, cfg.ml
    mesh = sharding.mesh(cfg.devices)
    orders = curve_splits(cfg, s2.n_objects) if orders is None else orders
    out = {}
    for b, p in enumerate(executed):
        rows = np.flatnonzero(usable(arrays) & (arrays["primitive"] == b))
        X, y, groups = arrays["feat_before"][rows], arrays["success"][rows], arrays["object"][rows]
        points, secs = [], 0.0
        for m in sizes or s2.sizes:
            train, test, folds = _split_masks(groups, orders, s2.test_objects, m, ml.folds)
            ok = train.sum(1) > 0  # a split whose training objects left no usable row
            if not ok.any():
                continue
            train, test, folds = train[ok], test[ok], folds[ok]
            fit = fit_curve_point("svc", X, y[None].astype(int), train[:, None], folds, ml, backend,
                                  mesh=mesh)  # fmt: skip
            hit = (fit.pred[:, 0] == y[None]) & test
            acc = hit.sum(1) / np.maximum(test.sum(1), 1)
            base = np.array([max(y[t].mean(), 1 - y[t].mean()) for t in test])
            points.append(_point(m, acc, base=base))
            secs += fit.seconds
        out[p["name"]] = {"points": points, "seconds": secs, "success_rate": float(y.mean())}
    return out


def effect_curves(arrays, executed, cfg, backend=None, orders=None, sizes=None,
                  part: str = "shared", follow: bool = False) -> dict:  # fmt: skip
    """Per primitive: error (cm) between predicted and measured final position on held-out
    objects, and the visibility prediction accuracy, for each number of training objects,
    of the predictor learned from ``part``'s rows (``effect_rows``; ``follow``: of the
    displacement less the end, ``effect_targets``: the error is the same)."""
    s2, ml = cfg.stage2, cfg.ml
    mesh = sharding.mesh(cfg.devices)
    orders = curve_splits(cfg, s2.n_objects) if orders is None else orders
    out = {}
    for b, p in enumerate(executed):
        rows = effect_rows(arrays, b, part)
        n_obj = len(np.unique(arrays["object"][rows]))
        if n_obj < s2.test_objects + 1:  # no split could hold out test objects and train
            out[p["name"]] = {"points": [], "seconds": 0.0, "n": int(len(rows)), "objects": n_obj}
            continue
        X, Y, measured = effect_targets(arrays, rows, follow)
        groups = arrays["object"][rows]
        points, secs = [], 0.0
        for m in sizes or s2.sizes:
            train, test, folds = _split_masks(groups, orders, s2.test_objects, m, ml.folds)
            masks = train[:, None] & measured[None]
            ok = masks.sum(-1).min(1) > 0
            if not ok.any():
                continue
            fit = fit_curve_point("svr", X, Y, masks[ok], folds[ok], ml, backend, mesh=mesh)
            err, vis, still, axes = _effect_errors(fit.pred, Y, measured, test[ok])
            extra = {}
            if part == "shared" and "in_hand" in arrays:  # the error over the held starts
                held = test[ok] & arrays["in_hand"][rows][None]
                some = (held & measured[1][None]).any(1)
                if some.any():
                    extra["in_hand_error_cm"] = _effect_errors(fit.pred, Y, measured, held)[0][some]
            # (splits left out above: their training objects gave no measured row)
            # The baseline: no motion, or with ``follow`` the object following the hand.
            base = {"follow_cm" if follow else "no_motion_cm": still}
            point = _point(m, err, visibility_accuracy=vis, **base, **extra)
            point["axis_error_cm"] = np.round(axes.mean(0), 4).tolist()
            points.append(point)
            secs += fit.seconds
        out[p["name"]] = {"points": points, "seconds": secs, "n": int(len(rows))}
    return out


def _effect_errors(pred, Y, measured, test):
    """Per split: mean |predicted - measured| final position (cm) over held-out rows seen
    after; visibility accuracy over held-out rows; the error of predicting no motion; the
    mean absolute error along x, y, z (S, 3) (cm)."""
    pos = test & measured[1][None]
    diff = np.abs(pred[:, 1:4] - Y[None, 1:4]) * 100  # (S, 3, N)
    d = np.linalg.norm(pred[:, 1:4] - Y[None, 1:4], axis=1) * 100  # (S, N)
    still = np.linalg.norm(Y[1:4], axis=0) * 100  # (N,)
    n = np.maximum(pos.sum(1), 1)
    err = np.where(pos, d, 0).sum(1) / n
    still_err = np.where(pos, still[None], 0).sum(1) / n
    vis_hit = ((pred[:, 0] > -0.5) == (Y[None, 0] > -0.5)) & test
    vis = vis_hit.sum(1) / np.maximum(test.sum(1), 1)
    axes = np.where(pos[:, None], diff, 0).sum(2) / n[:, None]
    return err, vis, still_err, axes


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


def compare_backends(data: dict, executed: list[dict], cfg: RunConfig, orders,
                     part: str = "shared") -> dict:  # fmt: skip
    """Both backends at the largest curve point on the first ``ml.compare_splits`` splits:
    accuracy, error and time of each (the same splits, folds and grid; the effect
    predictors of ``part``'s rows)."""
    sub = orders[: cfg.ml.compare_splits]
    m = max(cfg.stage2.sizes)
    out = {}
    for backend in ("jax", "sklearn"):
        aff = affordance_curves(data["affordance"], executed, cfg, backend, sub, (m,))
        eff = effect_curves(data["effect"], executed, cfg, backend, sub, (m,), part)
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
