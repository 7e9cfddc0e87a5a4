"""Stage II in a recording: per object, the executed primitives and their outcomes; the
effects the predictors expect beside the measured ones; the learning curves.

From the complete Stage II folder alone (no replay: affordance.npz and effect.npz keep each
execution's swipe, touch bits, final pose and the features before and after).

Entities, for each data set D (``affordance``: Stage II.a; ``effect``: Stage II.b):
  D/object/...            the execution's object where it started (its own shape) and, as
                          D/object_after/..., where it came to rest
  D/tactile/palm, finger  the touch bits over the swipe
  D/effect/measured       an arrow from the object's perceived position before to after
  D/effect/predicted      (effect) the arrow eff_b predicts from the features before
  D/outcome               a text log: object, primitive, success
  curves/affordance/<b>, curves/effect/<b>   mean and std over the splits, on the
                          ``train_objects`` timeline
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr

from devjax.engine.batch import Swipes, start_poses
from devjax.record.shapes import WorldShapes
from devjax.record.stream import at, execution_period, log_touch, read_json
from devjax.stages.config import RecordConfig, RunConfig
from devjax.stages.predictors import EFFECT_FEATURES, load_predictors
from devjax.world.objects import ObjectSpec
from devjax.world.scene import WorldIndex, build_model
from devjax.world.swipe import as_swipe_params

TRAIN_OBJECTS = "train_objects"
_XYZ = np.array(EFFECT_FEATURES[1:])


def _rows(n: int, most: int, seed: int) -> np.ndarray:
    if n <= most:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).choice(n, most, replace=False))


class _Objects:
    """The world of each Stage II object, built once, with its object's geoms (their index
    among the world's moving geoms, and the geom)."""

    def __init__(self, cfg: RunConfig, specs: list[dict]):
        self.cfg, self.specs, self._built = cfg, specs, {}

    def __getitem__(self, k: int):
        if k not in self._built:
            spec = ObjectSpec(**{**self.specs[k], "size": tuple(self.specs[k]["size"])})
            model = build_model(self.cfg.world, spec)
            shapes = WorldShapes(model)
            obj = [(k, g) for k, g in enumerate(shapes.moving) if "/objects/" in g.entity]
            self._built[k] = (model, WorldIndex.of(model, self.cfg.world), shapes, obj)
        return self._built[k]


def _log_data_set(rec, name: str, z: dict, objects: _Objects, names: list[str],
                  prim_names: list[str], predictors, cfg: RunConfig, rows: np.ndarray,
                  t_start: float) -> float:  # fmt: skip
    """Log the executions ``rows`` of one data set; returns the sim_time after them."""
    dt = cfg.world.control_dt
    period = execution_period(cfg.world, cfg.stage1.settle_steps)
    in_hand = z.get("in_hand", np.zeros(len(z["object"]), bool))
    predicted = np.full((len(z["object"]), 3), np.nan)
    if predictors is not None:
        for b, bname in enumerate(prim_names):
            m = np.flatnonzero(z["primitive"] == b)
            if len(m) and bname in predictors.effect:
                eff = np.asarray(predictors.eff(bname, z["feat_before"][m], z["end"][m]))
                predicted[m] = z["feat_before"][m][:, _XYZ] + eff[:, 1:]
    for j, i in enumerate(rows):
        t0 = t_start + j * period
        model, index, shapes, geoms = objects[int(z["object"][i])]
        at(rec, t0, int(i))
        rec.log(f"{name}/object", rr.Clear(recursive=True))
        rec.log(f"{name}/object_after", rr.Clear(recursive=True))
        params = as_swipe_params(*(z[k][i : i + 1] for k in ("init", "target", "end",
                                                              "close", "open")))  # fmt: skip
        one = Swipes(np.zeros(1, np.int64), params, z["origin"][i : i + 1].astype(float))
        q = start_poses(model.qpos0, index, one)
        q_after = q.copy()
        q_after[0, index.object_qpos : index.object_qpos + 7] = z["obj_final"][i]
        for tag, pose in (("object", q), ("object_after", q_after)):
            if tag == "object" and in_hand[i]:
                continue  # it started in the hand, from a pick-up the data does not keep
            if not np.isfinite(pose).all():
                continue
            pos, quat = shapes.poses(pose)
            for k, g in geoms:
                path = f"{name}/{tag}/{g.entity.rsplit('/', 1)[1]}"
                rec.log(path, g.shape)
                rec.log(path, rr.Transform3D(translation=pos[0, k], quaternion=quat[0, k]))
        before, after = z["feat_before"][i][_XYZ], z["feat_after"][i][_XYZ]
        rec.log(f"{name}/effect/measured", rr.Arrows3D(origins=[before], vectors=[after - before],
                                                       colors=[(40, 160, 40)]))  # fmt: skip
        if np.isfinite(predicted[i]).all():
            rec.log(
                f"{name}/effect/predicted",
                rr.Arrows3D(
                    origins=[before], vectors=[predicted[i] - before], colors=[(200, 60, 200)]
                ),
            )
        ok = "succeeded" if z["success"][i] else "failed"
        hand = " (object in the hand)" if in_hand[i] else ""
        rec.log(
            f"{name}/outcome",
            rr.TextLog(
                f"{name} execution {int(i)}: {prim_names[int(z['primitive'][i])]} on "
                f"{names[int(z['object'][i])]}{hand}: {ok}"
            ),
        )
        log_touch(rec, f"{name}/tactile", z["tactile"][i], t0, dt, int(i))
    return t_start + len(rows) * period


def record(rec: rr.RecordingStream, cfg: RunConfig, d: Path, settings: RecordConfig) -> dict:
    """Log Stage II of the complete folder ``d``; returns what was logged (counts)."""
    specs = [o["spec"] for o in read_json(d / "objects.json")]
    names = [s["name"] for s in specs]
    prim_names = [p["name"] for p in read_json(d / "executed.json")]
    predictors = load_predictors(d) if (d / "models.npz").exists() else None
    objects = _Objects(cfg, specs)
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    counts, t = {}, 0.0
    for name in ("affordance", "effect"):
        if not (d / f"{name}.npz").exists():
            continue
        with np.load(d / f"{name}.npz") as f:
            z = {k: f[k] for k in f.files}
        rows = _rows(len(z["object"]), settings.stage2_max, cfg.seed)
        t = _log_data_set(rec, name, z, objects, names, prim_names,
                          predictors if name == "effect" else None, cfg, rows, t)  # fmt: skip
        counts[name] = int(len(rows))
    curves = read_json(d / "curves.json")
    for kind, per_prim in curves.items():
        for b, curve in per_prim.items():
            pts = curve["points"]
            x = np.array([p["train_objects"] for p in pts], np.int64)
            for stat in ("mean", "std"):
                y = np.array([np.nan if p[stat] is None else p[stat] for p in pts], np.float64)
                rec.send_columns(f"curves/{kind}/{b}/{stat}",
                                 indexes=[rr.TimeColumn(TRAIN_OBJECTS, sequence=x)],
                                 columns=rr.Scalars.columns(scalars=y))  # fmt: skip
    counts["curves"] = sum(len(v) for v in curves.values())
    return counts


__all__ = ["TRAIN_OBJECTS", "record"]


def blueprint():
    """The viewer's layout for Stage II: each data set's scene (objects and effect arrows)
    and touch bits, the outcomes, the learning curves."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(name="affordance trials", origin="affordance"),
                rrb.Spatial3DView(name="effect trials", origin="effect"),
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(name="touch bits (effect)", origin="effect/tactile"),
                rrb.TextLogView(
                    name="outcomes", contents=["affordance/outcome", "effect/outcome"]
                ),  # fmt: skip
                rrb.TimeSeriesView(name="affordance accuracy", origin="curves/affordance"),
                rrb.TimeSeriesView(name="effect error (cm)", origin="curves/effect"),
            ),
        ),
        rrb.TimePanel(timeline="execution"),
    )
