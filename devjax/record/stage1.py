"""Stage I in a recording: which execution became which primitive, what the hand felt, what
the camera saw.

From the complete Stage I folder (explore.npz, clusters.npz, channels.json,
primitives.json) and a replay of the recorded executions on the CPU engine (MuJoCo C: the
finger angles are not in the dataset). A replay of the CPU engine's own executions gives
the same tactile bits (checked per execution and counted in the recording's info); one of
MJX executions is the C engine's reading of the same swipe.

Entities:
  world/...                    the table, hand and object moving (record/shapes.py)
  world/range_points, camera/  range images and their segmentation (record/camera.py)
  tactile/palm, tactile/finger the touch bits (0/1) over time
  primitive, pattern           the execution's primitive (a text log) and physics pattern
  clusters/<channel>           every execution as a point of one 2-D embedding (PCA of
                               the compact tactile vectors), coloured by that channel's
                               cluster; clusters/pattern coloured by physics pattern
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr

from devjax.engine.batch import Swipes, start_poses
from devjax.perception.tactile import Pattern
from devjax.record.camera import RangeView
from devjax.record.shapes import WorldShapes
from devjax.record.stream import at, execution_period, log_touch, read_json, rgb
from devjax.stages import dataset
from devjax.stages.config import CHANNELS, RecordConfig, RunConfig
from devjax.stages.simulation import simulate
from devjax.stages.stage1 import cluster_order
from devjax.world.objects import get_object
from devjax.world.scene import WorldIndex, build_model
from devjax.world.swipe import as_swipe_params

PATTERNS = [p.name.lower() for p in Pattern]


def sample_rows(labels: np.ndarray, rows: np.ndarray, rec: RecordConfig, seed: int) -> np.ndarray:
    """The executions replayed: every one when there are at most ``all_below``; else up
    to ``per_cluster`` of each cluster (a seeded draw), in execution order."""
    if len(rows) <= rec.all_below:
        return np.sort(rows)
    rng = np.random.default_rng(seed)
    out = []
    for c in np.unique(labels):
        members = rows[labels == c]
        out.append(rng.choice(members, min(rec.per_cluster, len(members)), replace=False))
    return np.sort(np.concatenate(out))


def _embedding(arrays: dict) -> np.ndarray:
    """(N, 2) PCA of the compact tactile vectors (scikit-learn), one point per execution."""
    from sklearn.decomposition import PCA

    x = np.asarray(arrays["tactile_compact"], np.float64)
    if len(x) < 2 or np.ptp(x, axis=0).max() == 0:
        return np.zeros((len(x), 2))
    n = min(2, len(x), x.shape[1])
    out = np.zeros((len(x), 2))
    out[:, :n] = PCA(n_components=n).fit_transform(x)
    return out


def record(rec: rr.RecordingStream, cfg: RunConfig, d: Path, settings: RecordConfig,
           nthread: int | None = None) -> dict:  # fmt: skip
    """Log Stage I of the complete folder ``d``; returns what was logged (counts)."""
    arrays, _ = dataset.load(d / "explore")
    clusters = np.load(d / "clusters.npz")
    channels = read_json(d / "channels.json")
    prims = read_json(d / "primitives.json")
    chosen = channels["primitive_channel"]
    rows, labels = clusters[f"{chosen}_rows"], clusters[f"{chosen}_labels"]
    order = cluster_order(labels)  # primitives are the clusters, largest first
    name_of = {int(c): prims[i]["name"] for i, c in enumerate(order)}
    primitive = np.full(len(arrays["pattern"]), "", object)
    primitive[rows] = [name_of[int(c)] for c in labels]

    # The embedding, every channel's clusters on it, and the physics patterns.
    xy = _embedding(arrays)
    n = len(xy)
    tags = [f"execution {i}: {primitive[i] or 'not clustered'}, {PATTERNS[arrays['pattern'][i]]}"
            for i in range(n)]  # fmt: skip
    dot = rr.Radius.ui_points(5.0)
    rec.log("clusters/pattern", rr.Points2D(xy, colors=rgb(arrays["pattern"], 4), labels=tags,
                                            radii=dot), static=True)  # fmt: skip
    for ch in CHANNELS:
        if f"{ch}_rows" not in clusters:
            continue
        r, lab = clusters[f"{ch}_rows"], clusters[f"{ch}_labels"]
        names = [f"{tags[i]}; cluster {c}" for i, c in zip(r, lab, strict=True)]
        rec.log(f"clusters/{ch}", rr.Points2D(xy[r], colors=rgb(lab), radii=dot, labels=names),
                static=True)  # fmt: skip

    # The replay of the sample, in 3-D, with its touch bits and camera frames.
    sample = sample_rows(labels, rows, settings, cfg.seed)
    obj = get_object(cfg.stage1.object)
    params = as_swipe_params(*(arrays[k][sample] for k in ("init", "target", "end", "close",
                                                           "open")))  # fmt: skip
    swipes = Swipes(arrays["object"][sample].astype(np.int64), params,
                    arrays["origin"][sample].astype(np.float64))  # fmt: skip
    replay = simulate(cfg.world, [obj], swipes, backend="cpu", nthread=nthread,
                      settle_steps=cfg.stage1.settle_steps)  # fmt: skip
    rolls = replay.batch.rollouts
    same = (rolls.tactile == arrays["tactile"][sample]).all(axis=(1, 2))
    model = build_model(cfg.world, obj)
    index = WorldIndex.of(model, cfg.world)
    q0 = start_poses(model.qpos0, index, swipes)
    shapes = WorldShapes(model)
    shapes.log_static(rec)
    view = RangeView(cfg.world, cfg.camera, cfg.perception, model, cfg.seed) if (
        settings.frames and cfg.stage1.perceive) else None  # fmt: skip
    if view is not None:
        view.log_static(rec)
    T, dt = cfg.world.n_control, cfg.world.control_dt
    period = execution_period(cfg.world, cfg.stage1.settle_steps)
    for j, i in enumerate(sample):
        t0 = j * period
        q = np.repeat(q0[j][None], T + 2, axis=0)
        q[1:-1, index.mount_qpos] = rolls.hand_traj[j]
        q[1:-1, index.flex_qpos] = rolls.flex_traj[j]
        q[1:-1, index.object_qpos : index.object_qpos + 7] = rolls.obj_traj[j]
        q[-1] = rolls.qpos_final[j]
        times = t0 + np.concatenate([[0.0], (np.arange(T) + 1) * dt, [period]])
        if not np.isfinite(q).all():  # a diverged replay: its start only
            q, times = q[:1], times[:1]
        shapes.log_motion(rec, q, times, int(i))
        log_touch(rec, "tactile", rolls.tactile[j], t0, dt, int(i))
        at(rec, t0, int(i))
        rec.log("primitive", rr.TextLog(
            f"execution {int(i)}: primitive {primitive[i] or '(not clustered)'}, physics "
            f"{PATTERNS[arrays['pattern'][i]]}" + ("" if same[j] else
                                                   " (replay's touch bits differ)")))  # fmt: skip
        rec.log("pattern", rr.Scalars(float(arrays["pattern"][i])))
        if view is not None and len(q) > 1:
            pick = np.unique(np.linspace(0, len(q) - 1, settings.frames).round().astype(int))
            view.log(rec, q[pick], times[pick], int(i))
    return {
        "executions": int(n),
        "replayed": int(len(sample)),
        "replay_same_touch": int(same.sum()),
        "engine": replay.backend,
        "frames": int(len(sample) * settings.frames) if view is not None else 0,
    }


def blueprint():
    """The viewer's layout for Stage I: the 3-D scene and camera, the touch bits, the
    clusters, the execution log; scrubbed along sim_time."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(name="scene", origin="world"),
                rrb.TimeSeriesView(name="touch bits", origin="tactile"),
                row_shares=[3, 1],
            ),
            rrb.Vertical(
                rrb.Horizontal(
                    rrb.Spatial2DView(name="range image", origin="camera/depth"),
                    rrb.Spatial2DView(name="segmentation", origin="camera/segmentation"),
                ),
                rrb.Horizontal(
                    rrb.Spatial2DView(
                        name="clusters (primitives' channel)",
                        origin="clusters",
                        contents="clusters/compact",
                    ),
                    rrb.Spatial2DView(
                        name="physics patterns", origin="clusters", contents="clusters/pattern"
                    ),
                ),  # fmt: skip
                rrb.TextLogView(name="executions", origin="primitive"),
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="sim_time"),
        collapse_panels=False,
    )
