"""Stage I: behaviour primitives discovered from exploration (paper Sections III-B, IV-A).

1. **Explore**: ``stage1.n`` swipes of the Stage I sampler on one object, every grasp re-run
   opening the hand, with the camera (exploration.py).
2. **Cluster** each channel the paper compares with X-means (kernels.xmeans:
   ``stage1.criterion``; the paper configuration runs Weka's XMeans at Weka's defaults, the
   paper's tool), and DTW on the raw tactile trajectories (kernels.dtw_cluster):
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
   perception/tactile.contact_pattern). With ``stage1.compare`` every X-means channel is
   also clustered by the uncapped criteria (``COMPARED``: Weka with 10 rounds and at most
   20 clusters, the BIC to 20, EM with k by cross-validation), scored the same way, for
   the report only.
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

import dataclasses
import re
from collections.abc import Callable

import jax
import numpy as np
from sklearn.metrics import adjusted_rand_score

from devjax.perception.tactile import Pattern, compact_batch
from devjax.stages.config import RunConfig
from devjax.stages.exploration import explore, summary

TAIL = 5  # control steps at the end over which a contact "lasts to the end"
PAPER_KINDS = ("grasp", "no-touch", "push", "release")  # the paper's four, sorted
_STREAM_XMEANS, _STREAM_DTW, _STREAM_COMPARE = 11, 12, 13

# The uncapped criteria Stage I reports beside its own (``stage1.compare``): name ->
# xmeans options, or "em" (kernels.em, k by Weka's cross-validation).
COMPARED = {
    "weka_i10_h20": {"criterion": "weka", "kmin": 2, "kmax": 20, "max_rounds": 10},
    "bic_k20": {"criterion": "bic", "kmax": 20},
    "em": "em",
}


def kind_of(name: str) -> str:
    """A primitive's kind: its name without the ``-N`` that ``form_primitives`` gives a
    second (third, ...) cluster of one kind (``grasp-2`` is a ``grasp``)."""
    return re.sub(r"-\d+$", "", name)


@dataclasses.dataclass(frozen=True)
class ChannelScore:
    """How one channel's clusters match the physics' contact patterns.

    Attributes:
      n_clusters: clusters found; ari: adjusted Rand index against the patterns; purity:
        the share of executions whose cluster's most common pattern is their own; n: the
        executions clustered.
    """

    n_clusters: int
    ari: float
    purity: float
    n: int

    def to_json(self) -> dict:
        return {"n_clusters": self.n_clusters, "ari": self.ari, "purity": self.purity, "n": self.n}

    @classmethod
    def from_json(cls, d: dict) -> ChannelScore:
        # (purity and n came later than the first summaries; NaN and 0 for those)
        purity = float(d.get("purity", float("nan")))
        return cls(int(d["n_clusters"]), float(d["ari"]), purity, int(d.get("n", 0)))


@dataclasses.dataclass(frozen=True)
class Clusters:
    """One channel's clusters: ``rows`` (M,) indices into the dataset, ``labels`` (M,) int32
    cluster of each (0..k-1 by first appearance), and their ``score``."""

    rows: np.ndarray
    labels: np.ndarray
    score: ChannelScore


@dataclasses.dataclass(frozen=True)
class Stage1Summary:
    """What Stage I found, as the pipeline, the sweep and the report read it
    (``stage1/summary.json``).

    Attributes:
      channels: the score of every channel clustered.
      primitive_names: the primitives' names, largest first.
      exploration: the explore job's counts (``explore.summary``: executions, diverged,
        patterns, visibility).
      backend: the engine that ran the exploration.
      touch: how the hand sensed touch (``world.touch`` and its distance or threshold).
    """

    channels: dict[str, ChannelScore]
    primitive_names: tuple[str, ...]
    exploration: dict
    backend: str
    touch: str = ""

    @property
    def n_primitives(self) -> int:
        return len(self.primitive_names)

    @property
    def kinds(self) -> tuple[str, ...]:
        """The distinct kinds the primitives' names give, sorted."""
        return tuple(sorted({kind_of(n) for n in self.primitive_names}))

    def to_json(self) -> dict:
        return {
            "channels": {k: v.to_json() for k, v in self.channels.items()},
            "n_primitives": self.n_primitives,
            "primitive_names": list(self.primitive_names),
            "exploration": self.exploration,
            "backend": self.backend,
            "touch": self.touch,
        }

    @classmethod
    def from_json(cls, d: dict) -> Stage1Summary:
        return cls(
            {k: ChannelScore.from_json(v) for k, v in d["channels"].items()},
            tuple(d["primitive_names"]),
            d["exploration"],
            d["backend"],
            d.get("touch", ""),
        )


@dataclasses.dataclass(frozen=True)
class Stage1Result:
    """Everything Stage I computed.

    Attributes:
      arrays, meta: the exploration dataset and its sidecar (stages/dataset.py; the sidecar
        with the explore job's ``summary``).
      clusters: every channel's clusters.
      primitive_channel: the channel the primitives were formed from.
      primitives: the primitives, largest first, as JSON-ready records (``form_primitives``).
      criteria: per channel, the scores of the uncapped criteria (``COMPARED``; empty
        without ``stage1.compare``).
    """

    arrays: dict[str, np.ndarray]
    meta: dict
    clusters: dict[str, Clusters]
    primitive_channel: str
    primitives: list[dict]
    criteria: dict[str, dict[str, ChannelScore]] = dataclasses.field(default_factory=dict)

    @property
    def table1(self) -> list[dict]:
        """The Table I analogue: name, size and parameters of each primitive."""
        return [{"name": p["name"], "size": p["size"], **p["params"]} for p in self.primitives]

    @property
    def channels(self) -> dict[str, ChannelScore]:
        return {k: v.score for k, v in self.clusters.items()}

    @property
    def summary(self) -> Stage1Summary:
        return Stage1Summary(
            self.channels,
            tuple(p["name"] for p in self.primitives),
            self.meta["summary"],
            self.meta["backend"],
            touch_description(self.meta["config"]["world"]),
        )


def touch_description(world: dict) -> str:
    """How the hand sensed touch, from a resolved world config (a dict): the report's words."""
    if world.get("touch", "force") == "force":
        return f"force (contact normal force over {world['tactile_threshold']:g} N)"
    return f"proximity (object within {1000 * world['touch_distance']:g} mm of a zone)"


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


def xmeans_options(s) -> dict:
    """The ``kernels.xmeans`` arguments of a Stage I config (``Stage1Config``)."""
    opts = {"criterion": s.criterion, "kmax": s.kmax, "n_init": s.n_init}
    if s.kmin is not None:
        opts["kmin"] = s.kmin
    if s.criterion == "weka":
        return {**opts, "max_rounds": s.max_rounds, "weka_seed": s.weka_seed}
    return {**opts, "full_search": s.full_search}


def cluster_channels(
    arrays: dict[str, np.ndarray], cfg: RunConfig, log: Callable[[str], None] = lambda s: None
) -> dict[str, Clusters]:
    """Every channel's clusters, scored against the physics' contact pattern."""
    from kernels import dtw_cluster, dtw_matrix, sharding, xmeans

    s = cfg.stage1
    ok = np.flatnonzero(~arrays["diverged"])
    truth = arrays["pattern"]
    key = jax.random.key(cfg.seed)
    mesh = sharding.mesh(cfg.devices)  # X-means' points split over the devices
    out = {}
    for name, X in channels(arrays, s.zones).items():
        key_x = jax.random.fold_in(key, _STREAM_XMEANS)
        res = xmeans(X[ok], key_x, mesh=mesh, **xmeans_options(s))
        out[name] = _scored(ok, _dense(np.asarray(res.labels)), truth)
        log(_score_line(name, out[name].score))
    sub = ok[: s.dtw_max_samples]
    raw = zone_tactile(arrays["tactile"], s.zones)[sub].astype(np.float32)
    D = dtw_matrix(raw, band=s.dtw_band)
    res = dtw_cluster(D, jax.random.fold_in(key, _STREAM_DTW), kmax=min(s.dtw_kmax, len(sub) - 1))
    out["dtw"] = _scored(sub, _dense(np.asarray(res.labels)), truth)
    log(_score_line("dtw", out["dtw"].score))
    return out


def compare_criteria(
    arrays: dict[str, np.ndarray], cfg: RunConfig, log: Callable[[str], None] = lambda s: None
) -> dict[str, dict[str, ChannelScore]]:
    """Every X-means channel clustered by each of ``COMPARED``, scored as the channels are:
    {channel: {criterion: ChannelScore}}."""
    from kernels import em, sharding, xmeans

    s = cfg.stage1
    ok = np.flatnonzero(~arrays["diverged"])
    truth = arrays["pattern"]
    key = jax.random.fold_in(jax.random.key(cfg.seed), _STREAM_COMPARE)
    mesh = sharding.mesh(cfg.devices)
    out = {}
    for name, X in channels(arrays, s.zones).items():
        out[name] = {}
        for crit, opts in COMPARED.items():
            if opts == "em":
                labels = em(X[ok], key).labels
            else:
                seed = {"weka_seed": s.weka_seed} if opts["criterion"] == "weka" else {}
                labels = xmeans(X[ok], key, mesh=mesh, **opts, **seed).labels
            out[name][crit] = _scored(ok, _dense(np.asarray(labels)), truth).score
        log(
            f"stage 1: {name:10s} uncapped: "
            + ", ".join(f"{c} {v.n_clusters}" for c, v in out[name].items())
        )
    return out


def _scored(rows: np.ndarray, labels: np.ndarray, truth: np.ndarray) -> Clusters:
    """The clusters ``labels`` of the dataset's ``rows``, scored against ``truth`` (N,)."""
    score = ChannelScore(
        n_clusters=int(labels.max()) + 1,
        ari=float(adjusted_rand_score(truth[rows], labels)),
        purity=purity(truth[rows], labels),
        n=int(len(rows)),
    )
    return Clusters(rows, labels, score)


def _score_line(name: str, score: ChannelScore) -> str:
    return f"stage 1: {name:10s} {score.n_clusters:2d} clusters, ARI {score.ari:.3f}"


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


def cluster_order(labels: np.ndarray) -> np.ndarray:
    """The cluster labels, largest cluster first (ties: the smaller label): the order of
    ``form_primitives``' primitives."""
    return np.argsort(-np.bincount(labels), kind="stable")


def form_primitives(arrays: dict[str, np.ndarray], clusters: Clusters, zones: str) -> list[dict]:
    """The primitives of one channel's clusters, largest first (see the module docstring)."""
    rows, labels = clusters.rows, clusters.labels
    tac = zone_tactile(arrays["tactile"], zones).astype(np.float32)
    comp = compact_tactile(arrays, zones)
    prims, seen = [], {}
    for c in cluster_order(labels):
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


def run_stage1(
    cfg: RunConfig, log: Callable[[str], None] = print, progress: bool = False,
    swipes=None,
) -> Stage1Result:  # fmt: skip
    """Explore (``swipes``: exploration.py ``explore``'s, None for the sampler's), cluster
    every channel, form the primitives."""
    arrays, meta = explore(cfg, progress=progress, log=log, swipes=swipes)
    meta["summary"] = summary(arrays)
    log(
        f"stage 1: explored {len(arrays['diverged'])} executions on {meta['backend']} "
        f"({meta['backend_reason']}) in {meta['elapsed_s'] + meta['perception_s']:.1f} s"
    )
    clusters = cluster_channels(arrays, cfg, log)
    channel = cfg.stage1.channel
    prims = form_primitives(arrays, clusters[channel], cfg.stage1.zones)
    criteria = compare_criteria(arrays, cfg, log) if cfg.stage1.compare else {}
    return Stage1Result(arrays, meta, clusters, channel, prims, criteria)
