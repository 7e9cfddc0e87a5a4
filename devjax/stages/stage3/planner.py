"""Goal emulation with the learned predictors (paper Section III-D, eqs. 6-8).

A state is the scene as perceived, ``S = [f_o0, ..., f_oK-1]`` (K, 43), with the object in
the hand (-1: none). A step is (primitive b, object o, end): its predicted effect
``eff_b(f_o, end)`` changes only object o's features (eq. 6, ``apply_effect``); on the
object in the hand, the effect is primitive b's in-hand predictor's
(``Predictors.held_model``: its own where Stage II learned one). The error of
a state against a goal is the sum over objects of the weighted distance of their effect
features (visibility, x, y, z; visibility weighted by ``vis_weight`` metres a unit).

- **Grid search (eq. 7)**: for every object and every primitive it affords, every end of a
  grid (``end_grid``: the primitive's target plus horizontal offsets out to Stage II.b's
  reach, at Stage II.b's heights: where the predictors were trained) is predicted at once;
  the best (b, o, end) wins.
- **Refinement**: the winner's end by gradient descent through the jitted predictor
  (optax's Adam), kept inside the grid's bounds.
- **Forward chaining (eq. 8's beh-seq)**: when no single step comes within the tolerance, a
  beam search over sequences up to ``depth`` steps: each state of the beam expands into
  every allowed (b, o) with its best end, the ``beam`` lowest-error next states go on. The
  plan is the shallowest sequence within the tolerance, else the lowest-error one.

What may act on what: the affordance detectors (``aff_b``) say which primitives an object on
the table affords (they were learned on such objects, Stage II.a); with an object in the
hand, every primitive acts on that object and only on it (Stage II.b's in-hand executions
trained its effects; the robot's one hand holds one object). An object not seen is not acted
on. A step predicts the object held after it when it leaves it more than ``HOLD_LIFT`` above
where it rested at the start (the runner's rule, sequences.py).

Everything is one jitted function of explicit pytrees (``Planner``) per call shape; batch
over goals with ``jax.vmap`` (``plan_batch``). The state axis is the scene's K objects.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax
from jax import Array

from devjax.perception.features import N_FEATURES, VISIBILITY
from devjax.stages.predictors import EFFECT_FEATURES, Predictors, SVMModel, svm_output
from devjax.stages.sequences import HOLD_LIFT

# NumPy, not a JAX array: a JAX array made at import starts JAX's backend, which an entry
# point must be free to configure first (jax.distributed.initialize: run/distributed.py).
_EFF = np.array(EFFECT_FEATURES)


class Planner(NamedTuple):
    """The learned models and the searched ends of B primitives (a pytree).

    Fields:
      effect: B effect predictors (one ``SVMModel`` each, 4 outputs).
      effect_held: B effect predictors for the object in the hand (``held_model``; the
        same models as ``effect`` where Stage II learned one eff_b from both).
      held_follows: (B,) float32 1 where a primitive's ``effect_held`` learned the
        displacement less the end (its position outputs add the end:
        ``Predictors.held_follows``), else 0.
      affordance: B affordance detectors.
      ends: (B, E, 3) float32 each primitive's grid of ends (offsets from the object).
      ends_held: (B, E, 3) the grid for the object in the hand (Stage II.b's in-hand
        heights: below the held object too, to put it down; about the hand, where a held
        object's offsets are the hand's: sequences.py).
      lo, hi, lo_held, hi_held: (B, 3) the grids' bounds (the refinement stays inside).
      reach, reach_held: (B,) the largest horizontal offset of an end from the centre of
        its grid's disc.
      target, target_held: (B, 3) the centre of each grid's disc (the primitive's target;
        for the held grid, 0 where the offsets are the hand's).
      weights: (4,) the error's weight of visibility, x, y, z.
    """

    effect: tuple[SVMModel, ...]
    affordance: tuple[SVMModel, ...]
    ends: Array
    ends_held: Array
    lo: Array
    hi: Array
    lo_held: Array
    hi_held: Array
    reach: Array
    target: Array
    weights: Array
    reach_held: Array
    target_held: Array
    effect_held: tuple[SVMModel, ...]
    held_follows: Array


def end_grid(
    target, reach: tuple[float, float], heights: tuple[float, float], rings: int = 6,
    directions: int = 16, levels: int = 7,
) -> np.ndarray:  # fmt: skip
    """(E, 3) float32 ends: the target plus horizontal offsets on ``rings`` circles from 0 to
    ``reach[1]`` (``directions`` each; the centre once), at ``levels`` heights from
    ``heights[0]`` to ``heights[1]`` (absolute offsets above the object's centre, as
    Stage II.b drew them). E = (1 + (rings - 1) * directions) * levels."""
    t = np.asarray(target, np.float64)
    radii = np.linspace(0.0, reach[1], rings)
    angles = np.arange(directions) * 2 * np.pi / directions
    xy = [np.zeros(2)] + [r * np.array([np.cos(a), np.sin(a)]) for r in radii[1:] for a in angles]
    zs = np.linspace(heights[0], heights[1], levels)
    return np.array([[t[0] + x, t[1] + y, z] for z in zs for x, y in xy], np.float32)


def make_planner(
    predictors: Predictors,
    targets: dict[str, np.ndarray],
    reach: tuple[float, float],
    heights: tuple[float, float],
    *,
    rings: int = 6,
    directions: int = 16,
    levels: int = 7,
    vis_weight: float = 0.1,
    held_heights: tuple[float, float] | None = None,
    held_reach: tuple[float, float] | None = None,
) -> Planner:
    """The planner of the primitives in ``targets`` (name -> (3,) target; Stage II's
    executed primitives), each with its ``end_grid`` at ``heights`` and, for the object in
    the hand, at ``held_heights`` (None: ``heights``): about the target out to ``reach``,
    or, given ``held_reach`` (the offsets of a held object's step are the hand's), about
    the hand out to ``held_reach``."""
    names = list(targets)
    missing = [b for b in names if b not in predictors.effect or b not in predictors.affordance]
    if missing:
        raise ValueError(f"no Stage II models for primitive(s) {missing}")
    held_heights = heights if held_heights is None else held_heights
    tgt = np.stack([np.asarray(targets[b], np.float32) for b in names])
    tgt_held = tgt if held_reach is None else np.zeros_like(tgt)
    held_reach = reach if held_reach is None else held_reach

    def grid(centres, r, h):
        return np.stack([end_grid(c, r, h, rings, directions, levels) for c in centres])

    def bounds(centres, r, h):
        lo = np.c_[centres[:, :2] - r[1], np.full(len(names), h[0])]
        hi = np.c_[centres[:, :2] + r[1], np.full(len(names), h[1])]
        return jnp.asarray(lo, jnp.float32), jnp.asarray(hi, jnp.float32)

    lo, hi = bounds(tgt, reach, heights)
    lo_h, hi_h = bounds(tgt_held, held_reach, held_heights)
    follows = [predictors.held_follows and b in predictors.effect_held for b in names]
    return Planner(
        tuple(predictors.effect[b] for b in names),
        tuple(predictors.affordance[b] for b in names),
        jnp.asarray(grid(tgt, reach, heights)),
        jnp.asarray(grid(tgt_held, held_reach, held_heights)),
        lo,
        hi,
        lo_h,
        hi_h,
        jnp.full(len(names), reach[1], jnp.float32),
        jnp.asarray(tgt),
        jnp.array([vis_weight, 1.0, 1.0, 1.0], jnp.float32),
        jnp.full(len(names), held_reach[1], jnp.float32),
        jnp.asarray(tgt_held),
        tuple(predictors.held_model(b) for b in names),
        jnp.asarray(follows, jnp.float32),
    )


class Step(NamedTuple):
    """A planned step (arrays: a pytree; one plan's steps stacked on a leading axis).

    Fields:
      primitive: () int32 index into the planner's primitives (-1: no step).
      obj: () int32 the object acted on.
      end: (3,) float32 the end offset.
      effect: (4,) float32 the predicted effect (visibility, x, y, z).
      state: (K, 43) float32 the predicted state after the step (eq. 6).
      held: () int32 the object predicted in the hand after it (-1: none).
      error: () float32 the predicted error of ``state`` against the goal.
    """

    primitive: Array
    obj: Array
    end: Array
    effect: Array
    state: Array
    held: Array
    error: Array


def state_error(planner: Planner, state: Array, goal: Array) -> Array:
    """() the weighted error of state (K, 43) against goal (K, 43)."""
    r = (goal - state)[:, _EFF] * planner.weights
    return jnp.linalg.norm(r, axis=1).sum()


def object_ends(planner: Planner, state: Array, held: Array) -> Array:
    """(B, K, E, 3) the ends searched for each primitive on each object: the in-hand grid
    for the held object, the table grid for the others."""
    k = state.shape[0]
    in_hand = (jnp.arange(k) == held)[None, :, None, None]
    return jnp.where(in_hand, planner.ends_held[:, None], planner.ends[:, None])


def predict_effects(planner: Planner, state: Array, held: Array) -> tuple[Array, Array]:
    """Every primitive's predicted effect on every object at every end of
    ``object_ends``: (B, K, E, 4) (the held object's by the in-hand predictors), and
    whether each object affords each primitive (B, K) bool."""
    k = state.shape[0]
    ends = object_ends(planner, state, held)
    in_hand = (jnp.arange(k) == held)[:, None, None]  # (K, 1, 1)
    f_held = state[jnp.maximum(held, 0)]
    effects, affords = [], []
    models = zip(planner.effect, planner.effect_held, planner.affordance, strict=True)
    for b, (eff, eff_held, aff) in enumerate(models):
        e = ends.shape[2]
        x = jnp.concatenate([jnp.repeat(state, e, axis=0), ends[b].reshape(k * e, 3)], axis=1)
        table = svm_output(eff, x).reshape(k, e, 4)
        # The held object alone through its in-hand predictor (one row of E ends).
        xh = jnp.concatenate([jnp.broadcast_to(f_held, (e, N_FEATURES)), planner.ends_held[b]],
                             axis=1)  # fmt: skip
        held_eff = _follow(planner, b, svm_output(eff_held, xh), planner.ends_held[b])
        effects.append(jnp.where(in_hand, held_eff[None], table))
        affords.append(svm_output(aff, state)[:, 0] > 0)
    return jnp.stack(effects), jnp.stack(affords)


def allowed(affords: Array, state: Array, held: Array) -> Array:
    """(B, K) bool: which primitive may act on which object (the module's rule)."""
    k = state.shape[0]
    visible = state[:, VISIBILITY] > 0
    free = affords & visible[None]
    in_hand = jnp.broadcast_to(jnp.arange(k) == held, affords.shape)
    return jnp.where(held >= 0, in_hand, free)


def _candidates(planner: Planner, state: Array, goal: Array, held: Array):
    """Errors (B, K, E) of every one-step successor (inf where not allowed), with the
    predicted effects (B, K, E, 4)."""
    effects, affords = predict_effects(planner, state, held)
    r = (goal - state)[:, _EFF] * planner.weights  # (K, 4)
    base = jnp.linalg.norm(r, axis=1)  # (K,)
    moved = jnp.linalg.norm(r[None, :, None] - effects * planner.weights, axis=-1)  # (B,K,E)
    err = base.sum() - base[None, :, None] + moved
    ok = allowed(affords, state, held)[:, :, None]
    return jnp.where(ok, err, jnp.inf), effects


def successor(planner: Planner, state, rest_z, b, k, end, effect, goal) -> Step:
    """The Step of primitive b on object k with ``end`` and predicted ``effect``."""
    nxt = state.at[k, _EFF].add(effect)
    held = jnp.where(nxt[k, 3] > rest_z[k] + HOLD_LIFT, k, -1).astype(jnp.int32)
    return Step(jnp.int32(b), jnp.int32(k), end, effect, nxt, held, state_error(planner, nxt, goal))


@jax.jit
def best_step(planner: Planner, state: Array, goal: Array, held: Array, rest_z: Array) -> Step:
    """Eq. 7: the best single step from ``state`` (K, 43) towards ``goal`` (K, 43), the hand
    holding ``held`` (-1: nothing), objects resting at heights ``rest_z`` (K,). Primitive
    -1 when nothing is allowed."""
    err, effects = _candidates(planner, state, goal, held)
    b, k, e = jnp.unravel_index(jnp.argmin(err), err.shape)
    end = object_ends(planner, state, held)[b, k, e]
    step = successor(planner, state, rest_z, b, k, end, effects[b, k, e], goal)
    none = ~jnp.isfinite(err.min())
    return step._replace(primitive=jnp.where(none, -1, step.primitive))


def _effect_at(planner: Planner, b: int, f: Array, end: Array, in_hand: Array) -> Array:
    """(4,) primitive b's predicted effect on an object f (43,) with ``end``, by its
    in-hand predictor where ``in_hand``."""
    x = jnp.concatenate([f, end])[None]
    table = svm_output(planner.effect[b], x)[0]
    held = _follow(planner, b, svm_output(planner.effect_held[b], x), end[None])[0]
    return jnp.where(in_hand, held, table)


def _follow(planner: Planner, b, effect: Array, end: Array) -> Array:
    """(M, 4) primitive b's in-hand effects with the end (M, 3) added to their positions
    where its in-hand model learned the displacement less the end (``held_follows``)."""
    return effect.at[:, 1:4].add(planner.held_follows[b] * end)


def _project(planner: Planner, b, end: Array, in_hand: Array) -> Array:
    """``end`` inside primitive b's grid bounds (the in-hand grid's where ``in_hand``):
    the disc of its reach about its centre, the heights."""
    centre = jnp.where(in_hand, planner.target_held[b, :2], planner.target[b, :2])
    reach = jnp.where(in_hand, planner.reach_held[b], planner.reach[b])
    d = end[:2] - centre
    n = jnp.linalg.norm(d)
    d = jnp.where(n > reach, d * reach / jnp.maximum(n, 1e-9), d)
    lo = jnp.where(in_hand, planner.lo_held[b, 2], planner.lo[b, 2])
    hi = jnp.where(in_hand, planner.hi_held[b, 2], planner.hi[b, 2])
    z = jnp.clip(end[2], lo, hi)
    return jnp.concatenate([centre + d, z[None]])


def refine(
    planner: Planner, step: Step, state: Array, goal: Array, rest_z: Array, held: Array,
    iterations: int = 100, learning_rate: float = 0.004,
) -> Step:  # fmt: skip
    """The step with its end refined by Adam on the predicted error of object ``step.obj``
    against ``goal``, projected into the grid's bounds after every update; the refined end
    is kept only where it predicts a lower error. Primitive -1 steps come back as they
    are."""
    return _refine(planner, step, state, goal, rest_z, held, iterations, learning_rate)


@partial(jax.jit, static_argnames=("iterations",))
def _refine(planner, step, state, goal, rest_z, held, iterations, learning_rate):
    k = jnp.maximum(step.obj, 0)
    in_hand = step.obj == held
    f = state[k]
    target = (goal[k] - f)[_EFF] * planner.weights
    opt = optax.adam(learning_rate)

    def per_primitive(b):
        def loss(end):
            return jnp.linalg.norm(
                target - _effect_at(planner, b, f, end, in_hand) * planner.weights
            )

        def body(carry, _):
            end, s = carry
            g = jax.grad(loss)(end)
            upd, s = opt.update(g, s, end)
            return (_project(planner, b, optax.apply_updates(end, upd), in_hand), s), None

        (end, _), _ = jax.lax.scan(body, (step.end, opt.init(step.end)), None, iterations)
        return end, _effect_at(planner, b, f, end, in_hand)

    ends, effects = zip(*(per_primitive(b) for b in range(len(planner.effect))), strict=True)
    end = jnp.stack(ends)[jnp.maximum(step.primitive, 0)]
    effect = jnp.stack(effects)[jnp.maximum(step.primitive, 0)]
    new = successor(planner, state, rest_z, step.primitive, k, end, effect, goal)
    better = (step.primitive >= 0) & (new.error < step.error)
    return jax.tree.map(lambda a, b: jnp.where(better, a, b), new, step)


@partial(jax.jit, static_argnames=("depth", "beam"))
def beam_search(
    planner: Planner, state: Array, goal: Array, held: Array, rest_z: Array,
    depth: int = 3, beam: int = 8, tolerance: float = 0.03, step_cost: float = 0.005,
    ends_per_pair: int = 4,
) -> tuple[Step, Array]:  # fmt: skip
    """Forward chaining (eq. 8): the best sequence of up to ``depth`` steps from ``state``
    towards ``goal``. Each beam state expands into every allowed (primitive, object) with
    its ``ends_per_pair`` best grid ends (one pair alone would fill the beam with
    neighbouring ends of one step); the ``beam`` successors of lowest predicted error go on
    (the plan's score adds ``step_cost`` per step, so that a longer plan must buy its
    steps).

    Returns the plan's steps stacked (depth, ...), primitive -1 past its end, and its
    length. The plan: the shallowest whose error is within ``tolerance``, else the one of
    least error (a zero-length plan when no step lowers the error)."""
    states = jnp.broadcast_to(state, (beam,) + state.shape)
    helds = jnp.broadcast_to(held, (beam,))
    alive = jnp.arange(beam) == 0  # one root
    start_err = state_error(planner, state, goal)

    m = min(ends_per_pair, planner.ends.shape[1])

    def expand(s, h):
        err, effects = _candidates(planner, s, goal, h)  # (B, K, E)
        neg, e = jax.lax.top_k(-err, m)  # (B, K, m): each pair's best ends
        eff = jnp.take_along_axis(effects, e[..., None], axis=2)  # (B, K, m, 4)
        end = jnp.take_along_axis(object_ends(planner, s, h), e[..., None], axis=2)
        return -neg, end, eff

    history, parents, errors = [], [], []
    for _ in range(depth):
        best, e, eff = jax.vmap(expand)(states, helds)  # (W, B, K, m), (.., 3), (.., 4)
        best = jnp.where(alive[:, None, None, None], best, jnp.inf)
        flat = best.reshape(-1)
        _, pick = jax.lax.top_k(-flat, beam)
        w, b, o, j = jnp.unravel_index(pick, best.shape)
        grow = jax.vmap(partial(successor, planner), in_axes=(0, None, 0, 0, 0, 0, None))
        steps = grow(states[w], rest_z, b, o, e[w, b, o, j], eff[w, b, o, j], goal)
        alive = jnp.isfinite(flat[pick])
        steps = steps._replace(error=jnp.where(alive, steps.error, jnp.inf))
        history.append(steps)
        parents.append(w)
        errors.append(steps.error)
        states, helds = steps.state, steps.held
    errs = jnp.stack(errors)  # (D, W)
    score = errs + step_cost * (jnp.arange(depth) + 1)[:, None]
    within = (errs <= tolerance).any(axis=1)
    first_within = jnp.argmax(within)
    d_best, w_best = jnp.unravel_index(jnp.argmin(score), score.shape)
    d = jnp.where(within.any(), first_within, d_best)
    w = jnp.where(within.any(), jnp.argmin(errs[first_within]), w_best)
    useful = within.any() | (score[d_best, w_best] < start_err)
    # Backtrack from (d, w) to the root.
    picks = []
    for level in range(depth - 1, -1, -1):
        on = level <= d
        picks.append(jnp.where(on, w, -1))
        w = jnp.where(on, parents[level][jnp.maximum(w, 0)], w)
    picks = picks[::-1]
    out = []
    for level in range(depth):
        s = jax.tree.map(partial(_row, jnp.maximum(picks[level], 0)), history[level])
        keep = (picks[level] >= 0) & useful
        out.append(s._replace(primitive=jnp.where(keep, s.primitive, -1)))
    plan = jax.tree.map(lambda *a: jnp.stack(a), *out)
    length = jnp.where(useful, d + 1, 0)
    return plan, length


def _row(i, a):
    return a[i]


def check_state(state, name: str = "state") -> np.ndarray:
    """(K, 43) float32 or a ValueError naming ``name``."""
    s = np.asarray(state, np.float32)
    if s.ndim != 2 or s.shape[1] != N_FEATURES:
        raise ValueError(f"{name} must be (K, {N_FEATURES}), got {s.shape}")
    if not np.isfinite(s).all():
        raise ValueError(f"{name} is not finite")
    return s
