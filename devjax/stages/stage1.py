"""Stage I: behaviour primitives discovered from exploration (paper Sections III-B, IV-A).

1. **Explore**: ``stage1.n`` swipes of the Stage I sampler on one object, every grasp re-run
   opening the hand (explore.py), with the camera (observe.py).
2. **Cluster** each channel the paper compares with X-means (kernels.xmeans, BIC by
   default), and DTW on the raw tactile trajectories (kernels.dtw_cluster):
   - ``visibility``: the object's visibility at each of the T control steps (0/1), which
     is what the paper describes its visibility clusters by (how long the object was out
     of view);
   - ``position``: the position effect, ``feat_after - feat_before`` of features 1-3 (an
     object not seen after the swipe has position features 0, as the paper's encoding
     gives);
   - ``raw``: the raw tactile trajectory (T x zones bits);
   - ``compact``: the run-length encoding (tactile.py);
   - ``dtw``: k-medoids on DTW distances of the raw trajectories, k by silhouette (on the
     first ``dtw_max_samples`` executions).
   Each channel's clusters are scored by the adjusted Rand index (and the purity) against
   the contact pattern the physics produced (no touch, push, grasp, release:
   tactile.contact_pattern).
   Diverged executions are left out of everything.
3. **Primitives** from the clusters of ``stage1.channel`` (compact by default), largest
   first: the signature of eq. (2), the mean raw tactile trajectory of the members (and
   the mean compact encoding, the cluster's centre in that space); the parameters of eq.
   (3), the mean target and end, and for close and open the mean over the members that
   closed (opened) if most did, else -1 (averaging -1 "never" with fractions would mean
   neither); a name read from the signature alone (``name_from_signature``), never from
   the physics' patterns, which are reported beside it.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import numpy as np
from sklearn.metrics import adjusted_rand_score

from devjax.explore import ExploreConfig, explore, summary
from devjax.run_config import RunConfig
from devjax.tactile import Pattern, compact_batch

TAIL = 5  # control steps at the end over which a contact "lasts to the end"
_STREAM_XMEANS, _STREAM_DTW = 11, 12


def explore_config(cfg: RunConfig) -> ExploreConfig:
    """The exploration Stage I runs."""
    s = cfg.stage1
    return ExploreConfig(
        n=s.n,
        seed=cfg.seed,
        object=s.object,
        backend=cfg.backend,
        batch=s.batch,
        settle_steps=s.settle_steps,
        perceive=s.perceive,
        world=cfg.world,
        sampler=s.sampler,
        camera=cfg.camera,
        perception=cfg.perception,
    )


def zone_tactile(tactile: np.ndarray, zones: str) -> np.ndarray:
    """(N, T, Z) the tactile bits Stage I sees: palm and finger (Z = 2), or their OR (Z = 1)."""
    t = np.asarray(tactile, bool)
    return t if zones == "separate" else t.any(-1, keepdims=True)


def compact_tactile(arrays: dict[str, np.ndarray], zones: str) -> np.ndarray:
    """(N, 8 Z) float32 run-length encoding of the zones Stage I sees."""
    if zones == "separate":
        return np.asarray(arrays["tactile_compact"], np.float32)
    merged = zone_tactile(arrays["tactile"], zones)
    return np.asarray(compact_batch(np.repeat(merged, 2, -1), 4), np.float32)[:, :8]


def channels(arrays: dict[str, np.ndarray], zones: str) -> dict[str, np.ndarray]:
    """The X-means inputs (N rows each, float32): visibility (T) and position (3) when the
    dataset was perceived, raw (T * Z) and compact (8 Z) tactile."""
    tac = zone_tactile(arrays["tactile"], zones)
    out = {}
    if "visible" in arrays:
        out["visibility"] = arrays["visible"].astype(np.float32)
        effect = arrays["feat_after"][:, 1:4] - arrays["feat_before"][:, 1:4]
        out["position"] = effect.astype(np.float32)
    out["raw"] = tac.reshape(len(tac), -1).astype(np.float32)
    out["compact"] = compact_tactile(arrays, zones)
    return out


def _dense(labels: np.ndarray) -> np.ndarray:
    """Labels renumbered 0..k-1 by first appearance."""
    _, first, inv = np.unique(labels, return_index=True, return_inverse=True)
    order = np.argsort(np.argsort(first))
    return order[inv].astype(np.int32)


def purity(truth: np.ndarray, labels: np.ndarray) -> float:
    """The fraction of executions whose cluster's most common physics pattern is their own:
    1 when every cluster is of one pattern, however many clusters a pattern is split into
    (the ARI falls with such splits; purity does not)."""
    hit = 0
    for c in np.unique(labels):
        hit += np.bincount(truth[labels == c]).max()
    return float(hit / max(len(labels), 1))


def cluster_channels(
    arrays: dict[str, np.ndarray], cfg: RunConfig, log: Callable[[str], None] = lambda s: None
) -> dict[str, dict]:
    """Per channel: ``rows`` (indices into the dataset), ``labels``, ``n_clusters`` and
    ``ari`` and ``purity`` against the physics' contact pattern."""
    from kernels import dtw_cluster, dtw_matrix, xmeans

    s = cfg.stage1
    ok = np.flatnonzero(~arrays["diverged"])
    truth = arrays["pattern"]
    key = jax.random.key(cfg.seed)
    out = {}
    for name, X in channels(arrays, s.zones).items():
        res = xmeans(
            X[ok], jax.random.fold_in(key, _STREAM_XMEANS), kmax=s.kmax, criterion=s.criterion
        )
        labels = _dense(np.asarray(res.labels))
        out[name] = {
            "rows": ok,
            "labels": labels,
            "n_clusters": int(labels.max()) + 1,
            "ari": float(adjusted_rand_score(truth[ok], labels)),
            "purity": purity(truth[ok], labels),
        }
        log(
            f"stage 1: {name:10s} {out[name]['n_clusters']:2d} clusters, ARI {out[name]['ari']:.3f}"
        )
    sub = ok[: s.dtw_max_samples]
    raw = zone_tactile(arrays["tactile"], s.zones)[sub].astype(np.float32)
    D = dtw_matrix(raw, band=s.dtw_band)
    res = dtw_cluster(D, jax.random.fold_in(key, _STREAM_DTW), kmax=min(s.dtw_kmax, len(sub) - 1))
    labels = _dense(np.asarray(res.labels))
    out["dtw"] = {
        "rows": sub,
        "labels": labels,
        "n_clusters": int(labels.max()) + 1,
        "ari": float(adjusted_rand_score(truth[sub], labels)),
        "purity": purity(truth[sub], labels),
    }
    log(f"stage 1: {'dtw':10s} {out['dtw']['n_clusters']:2d} clusters, ARI {out['dtw']['ari']:.3f}")
    return out


def name_from_signature(signature: np.ndarray) -> str:
    """A primitive's name from its signature (T, Z) alone.

    A zone touches when its mean contact time is at least one control step; a contact lasts
    when both zones (the one zone, if merged) are on in at least half of the members over
    the final TAIL steps. Two zones: no palm and no finger contact is ``no-touch``; fingers
    only, ``push``; palm contact that lasts, ``grasp``; palm contact that ends, ``release``.
    One zone: ``no-touch``, ``touch`` (ends) or ``hold`` (lasts)."""
    sig = np.asarray(signature, float)
    touches = sig.sum(0) >= 1.0
    lasts = bool((sig[-TAIL:].mean(0) >= 0.5).all())
    if sig.shape[1] == 1:
        return "no-touch" if not touches[0] else ("hold" if lasts else "touch")
    palm, finger = touches
    if not palm:
        return "push" if finger else "no-touch"
    return "grasp" if lasts else "release"


def _time_param(values: np.ndarray) -> float:
    """Eq. (3) for close/open: the mean over members that did it, if most did; else -1."""
    did = values >= 0
    return float(values[did].mean()) if did.mean() > 0.5 else -1.0


def form_primitives(arrays: dict[str, np.ndarray], clusters: dict, zones: str) -> list[dict]:
    """The primitives of one channel's clusters, largest first (see the module docstring)."""
    rows, labels = clusters["rows"], clusters["labels"]
    tac = zone_tactile(arrays["tactile"], zones).astype(np.float32)
    comp = compact_tactile(arrays, zones)
    sizes = np.bincount(labels)
    prims, seen = [], {}
    for c in np.argsort(-sizes, kind="stable"):
        members = rows[labels == c]
        sig = tac[members].mean(0)
        name = name_from_signature(sig)
        seen[name] = seen.get(name, 0) + 1
        if seen[name] > 1:
            name = f"{name}-{seen[name]}"
        pats = np.bincount(arrays["pattern"][members], minlength=len(Pattern))
        prims.append(
            {
                "name": name,
                "size": int(len(members)),
                "signature": np.round(sig, 4).tolist(),
                "signature_compact": np.round(comp[members].mean(0), 3).tolist(),
                "params": {
                    "target": np.round(arrays["target"][members].mean(0), 4).tolist(),
                    "end": np.round(arrays["end"][members].mean(0), 4).tolist(),
                    "open": round(_time_param(arrays["open"][members]), 4),
                    "close": round(_time_param(arrays["close"][members]), 4),
                },
                "physics_patterns": {p.name.lower(): int(pats[p]) for p in Pattern},
            }
        )
    return prims


def run_stage1(cfg: RunConfig, log: Callable[[str], None] = print, progress: bool = False):
    """Explore, cluster every channel, form the primitives.

    Returns (arrays, meta, result): the exploration dataset and a JSON-ready result with
    ``channels`` (n_clusters and ARI per channel), ``primitives`` and ``table1``."""
    arrays, meta = explore(explore_config(cfg), progress=progress, log=log)
    meta["summary"] = summary(arrays)
    log(
        f"stage 1: explored {len(arrays['diverged'])} executions on {meta['backend']} "
        f"({meta['backend_reason']}) in {meta['elapsed_s'] + meta['perception_s']:.1f} s"
    )
    clusters = cluster_channels(arrays, cfg, log)
    prims = form_primitives(arrays, clusters[cfg.stage1.channel], cfg.stage1.zones)
    result = {
        "channels": {
            k: {
                "n_clusters": v["n_clusters"],
                "ari": v["ari"],
                "purity": v["purity"],
                "n": int(len(v["rows"])),
            }
            for k, v in clusters.items()
        },
        "primitive_channel": cfg.stage1.channel,
        "primitives": prims,
        "table1": [{"name": p["name"], "size": p["size"], **p["params"]} for p in prims],
        "exploration": meta["summary"],
        "labels": {k: v["labels"].tolist() for k, v in clusters.items()},
        "rows": {k: v["rows"].tolist() for k, v in clusters.items()},
    }
    return arrays, meta, result
