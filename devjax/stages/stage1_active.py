"""Stage I's active counterpart (issue 51): swipes chosen in rounds where the tactile
clusters are least certain, to ask whether the primitives appear from fewer swipes.

Rounds of ``stage1.active.batch`` swipes, ``stage1.n`` in all. The first round is the
sampler's first swipes (world/sampler.py); every later one:

1. clusters every execution so far (first passes and the re-runs of grasps,
   exploration.py) on ``stage1.channel`` with the run's X-means (``stage1.criterion``, as
   Stage I clusters);
2. draws ``candidates`` swipes uniformly (target in the sampler's box, end side either,
   random placement) and scores each by how the clusters of the executed first passes
   nearest to it in the parameters disagree: the entropy of the ``neighbours`` nearest
   ones' cluster labels, over log2 of that count (a candidate among swipes of one cluster
   scores 0; one on a boundary between clusters up to 1);
3. picks the batch (kernels/acquisition.py ``select_diverse``: score plus a bonus for
   distance from the batch's earlier picks, in the parameters scaled to [-1, 1]).

``random`` rounds take the sampler's next swipes: at every round the random run's swipes
are Stage I's first ones at that count. After each round ``kinds_found`` records which
primitive kinds the clusters' signatures name (stage1.py ``form_primitives``), so that a
study reads when the four kinds appeared.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from devjax.engine.batch import Swipes
from devjax.stages.config import RunConfig
from devjax.stages.exploration import explore, stage1_swipes
from devjax.stages.stage1 import (
    _STREAM_XMEANS,
    PAPER_KINDS,
    _dense,
    _scored,
    channels,
    form_primitives,
    kind_of,
    xmeans_options,
)
from devjax.world.objects import get_object
from devjax.world.swipe import SwipeParams, as_swipe_params, mirror_x
from kernels import xmeans
from kernels.acquisition import select_diverse

RULES = ("random", "active")
STREAM_ACTIVE = 14  # the candidates' stream of the seed (stage1.py's are 11-13)


def _box(cfg: RunConfig) -> float:
    """Half the width of the sampler's target box (m)."""
    s = cfg.stage1.sampler
    return 0.5 * s.cell * s.cells_per_axis


def parameter_space(params: SwipeParams, cfg: RunConfig) -> np.ndarray:
    """(N, 4) the swipes' free parameters scaled to [-1, 1]: the target over the box's
    half-width, and the end's side (+1 at ``init``, -1 mirrored)."""
    init = np.asarray(cfg.stage1.sampler.init, np.float32)
    side = np.where(np.abs(np.asarray(params.end)[:, 0] - init[0]) < 1e-6, 1.0, -1.0)
    return np.c_[np.asarray(params.target) / _box(cfg), side].astype(np.float32)


def candidate_swipes(cfg: RunConfig, key, m: int) -> Swipes:
    """m uniform swipes: the target anywhere in the sampler's box, the end either side,
    the object at a uniform placement (the sampler's, without its strata)."""
    s1 = cfg.stage1
    k_t, k_e, k_p = jax.random.split(key, 3)
    half = _box(cfg)
    target = np.asarray(jax.random.uniform(k_t, (m, 3), minval=-half, maxval=half))
    init = np.broadcast_to(np.asarray(s1.sampler.init, np.float32), (m, 3))
    mirrored = np.asarray(jax.random.bernoulli(k_e, 0.5, (m,)))
    end = np.where(mirrored[:, None], np.asarray(mirror_x(init)), init)
    none = -np.ones(m, np.float32)
    params = as_swipe_params(init, target, end, none, none)
    area = 0.5 * np.asarray(cfg.world.placement_area, np.float32)
    xy = np.asarray(jax.random.uniform(k_p, (m, 2), minval=-area, maxval=area))
    z = cfg.world.table_top + get_object(s1.object).half_height
    origin = np.c_[xy, np.full(m, z)].astype(np.float32)
    return Swipes(np.zeros(m, np.int32), params, origin)


def label_entropy(candidates: np.ndarray, done: np.ndarray, labels: np.ndarray, k: int
                  ) -> np.ndarray:  # fmt: skip
    """(M,) in [0, 1]: the entropy (bits) of the cluster labels of the k executed swipes
    ``done`` (N, D) nearest each candidate (M, D), over log2(k)."""
    k = min(k, len(done))
    if k < 2:
        return np.ones(len(candidates))
    return np.asarray(_label_entropy(jnp.asarray(candidates), jnp.asarray(done),
                                     jnp.asarray(labels), k, int(labels.max()) + 1))  # fmt: skip


@partial(jax.jit, static_argnames=("k", "n_labels"))
def _label_entropy(candidates, done, labels, k: int, n_labels: int):
    d2 = jnp.sum((candidates[:, None] - done[None]) ** 2, axis=-1)  # (M, N)
    _, nearest = jax.lax.top_k(-d2, k)
    p = jax.nn.one_hot(labels[nearest], n_labels).mean(1)  # (M, L)
    h = -jnp.sum(jnp.where(p > 0, p * jnp.log2(jnp.where(p > 0, p, 1.0)), 0.0), axis=1)
    return h / jnp.log2(k)


@dataclasses.dataclass
class Stage1Round:
    """The rounds' state: the first-pass swipes so far, the executions' arrays
    (exploration.py's, first passes and re-runs, round by round; ``rerun_of`` into the
    whole), the clustered rows and their labels, and each round's record."""

    swipes: Swipes | None = None
    arrays: dict[str, np.ndarray] | None = None
    rows: np.ndarray | None = None
    labels: np.ndarray | None = None
    history: list[dict] = dataclasses.field(default_factory=list)


def _cluster(arrays: dict, cfg: RunConfig) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(rows, labels, kinds): the channel's X-means clusters of the executions that did
    not diverge (Stage I's key of the run's seed), and the primitive kinds their
    signatures name."""
    s1 = cfg.stage1
    ok = np.flatnonzero(~arrays["diverged"])
    X = channels(arrays, s1.zones)[s1.channel][ok]
    key = jax.random.fold_in(jax.random.key(cfg.seed), _STREAM_XMEANS)
    labels = _dense(np.asarray(xmeans(X, key, **xmeans_options(s1)).labels))
    clusters = _scored(ok, labels, arrays["pattern"])
    prims = form_primitives(arrays, clusters, s1.zones)
    return ok, labels, sorted({kind_of(p["name"]) for p in prims})


def _merged(old: dict | None, new: dict) -> dict:
    """The executions of two explore calls in exploration.py's layout, as one call of all
    their swipes writes it: every first pass in order, then the re-runs of grasps in the
    order of their first passes (``rerun_of`` into the whole). X-means' starts depend on
    the order of the rows: clustered so, the random run's rounds end at Stage I's own
    clusters."""
    if old is None:
        return dict(new)
    parts = []
    for a in (old, new):
        first = a["rerun_of"] < 0
        parts.append(({k: v[first] for k, v in a.items()}, {k: v[~first] for k, v in a.items()}))
    (f0, r0), (f1, r1) = parts
    n0 = len(f0["rerun_of"])
    r1 = {**r1, "rerun_of": r1["rerun_of"] + n0}
    return {k: np.concatenate([f0[k], f1[k], r0[k], r1[k]]) for k in old}


def active_swipes(
    cfg: RunConfig, rule: str = "active", seed: int | None = None,
    log: Callable[[str], None] | None = None,
) -> tuple[Swipes, list[dict]]:  # fmt: skip
    """The ``stage1.n`` first-pass swipes of ``rule`` (``random`` or ``active``) and each
    round's record (swipes so far, clusters, the kinds they named). ``seed``: None, the
    run's (the sampler's swipes are then Stage I's own)."""
    if rule not in RULES:
        raise ValueError(f"rule must be one of {list(RULES)}, got {rule!r}")
    s1, a = cfg.stage1, cfg.stage1.active
    seed = cfg.seed if seed is None else int(seed)
    key = jax.random.fold_in(jax.random.key(seed), STREAM_ACTIVE)
    needs_camera = s1.channel in ("visibility", "position")
    # The rounds run without the camera unless the channel needs it: the tactile channels
    # do not read it, and the run's own exploration perceives the chosen swipes after.
    quiet = dataclasses.replace(cfg, seed=seed, stage1=dataclasses.replace(
        s1, perceive=needs_camera, explore="random"))  # fmt: skip
    sampled = stage1_swipes(quiet)
    state = Stage1Round()
    rounds = -(-s1.n // a.batch)
    for r in range(rounds):
        size = min(a.batch, s1.n - r * a.batch)
        done = 0 if state.swipes is None else len(state.swipes)
        if r == 0 or rule == "random":
            batch = sampled.take(np.arange(done, done + size))
        else:
            cand = candidate_swipes(cfg, jax.random.fold_in(key, r), a.candidates)
            x = parameter_space(cand.params, cfg)
            # the first passes clustered so far, and their clusters
            lab = np.full(len(state.arrays["diverged"]), -1)
            lab[state.rows] = state.labels
            keep = np.flatnonzero((state.arrays["rerun_of"] < 0) & (lab >= 0))
            x_done = parameter_space(_params_of(state.arrays), cfg)[keep]
            score = label_entropy(x, x_done, lab[keep], a.neighbours)
            picks, ok = select_diverse(jnp.asarray(score, jnp.float32), jnp.asarray(x), size,
                                       weight=a.diversity, radius=a.radius)  # fmt: skip
            batch = cand.take(np.asarray(picks)[np.asarray(ok)])
        arrays, _ = explore(quiet, swipes=batch)
        state.swipes = batch if state.swipes is None else Swipes.concatenate([state.swipes, batch])
        state.arrays = _merged(state.arrays, arrays)
        state.rows, state.labels, kinds = _cluster(state.arrays, quiet)
        state.history.append({
            "round": r, "swipes": int(len(state.swipes)),
            "executions": int(len(state.arrays["diverged"])),
            "clusters": int(state.labels.max()) + 1, "kinds": kinds,
            "paper_kinds": set(PAPER_KINDS) <= set(kinds),
        })  # fmt: skip
        if log is not None:
            log(f"stage 1: {rule} round {r + 1}/{rounds}: {len(state.swipes)} swipes, "
                f"kinds {', '.join(kinds)}")  # fmt: skip
    return state.swipes, state.history


def _params_of(arrays: dict) -> SwipeParams:
    """The executed parameters of exploration.py's arrays."""
    return SwipeParams(arrays["init"], arrays["target"], arrays["end"], arrays["close"],
                       arrays["open"])  # fmt: skip
