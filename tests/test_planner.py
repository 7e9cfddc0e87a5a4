"""Goal emulation (stages/stage3/planner.py) on hand-built kernel machines: the grid search
against a NumPy brute force over the same ends, the rules of what may act on what, the
refinement, forward chaining, and a known answer."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from devjax.perception.features import N_FEATURES
from devjax.stages.predictors import Predictors, SVMModel
from devjax.stages.stage3 import beam_search, best_step, end_grid, make_planner, refine
from devjax.stages.stage3.planner import state_error

NAMES = ("push", "grasp")
TARGETS = {"push": np.array([0.01, -0.02, 0.0]), "grasp": np.array([0.02, 0.02, 0.0])}
REACH, HEIGHTS, HELD = (0.03, 0.15), (0.0, 0.12), (-0.12, 0.06)
D = N_FEATURES + 3


def random_model(rng, outputs, s=12):
    """A kernel machine with random support vectors over the end's three inputs (the
    features are constant and standardised away)."""
    support = np.zeros((s, D), np.float32)
    support[:, N_FEATURES:] = rng.normal(size=(s, 3))
    scale = np.r_[np.ones(N_FEATURES), np.full(3, 0.08)].astype(np.float32)
    return SVMModel(jnp.zeros(D), jnp.asarray(scale), jnp.asarray(support),
                    jnp.asarray(rng.normal(size=(outputs, s)) * 0.03, jnp.float32),
                    jnp.zeros(outputs), jnp.full(outputs, 0.3), jnp.zeros(outputs),
                    jnp.ones(outputs))  # fmt: skip


def classifier(yes: bool):
    """An affordance detector that says ``yes`` (or no) to everything."""
    z = jnp.zeros((1, N_FEATURES))
    return SVMModel(jnp.zeros(N_FEATURES), jnp.ones(N_FEATURES), z, jnp.zeros((1, 1)),
                    jnp.array([1.0 if yes else -1.0]), jnp.ones(1), jnp.zeros(1),
                    jnp.ones(1))  # fmt: skip


def planner_of(effects, affords=(True, True), held=None, follows=False):
    """The planner (and predictors) of ``effects`` on the table and ``held`` in the hand
    (None: the table's models for both, as one eff_b learned from both; ``follows``: the
    held models predict the displacement less the end)."""
    pred = Predictors(dict(zip(NAMES, map(classifier, affords), strict=True)),
                      dict(zip(NAMES, effects, strict=True)), {},
                      dict(zip(NAMES, held, strict=True)) if held else {}, follows)  # fmt: skip
    return make_planner(pred, TARGETS, REACH, HEIGHTS, rings=4, directions=8, levels=3,
                        held_heights=HELD), pred  # fmt: skip


def scene(rng, k=2):
    s = np.zeros((k, N_FEATURES), np.float32)
    s[:, 0] = 1.0
    s[:, 1:4] = rng.uniform(-0.1, 0.1, (k, 3))
    s[:, 3] = 0.025
    return s


@pytest.fixture(scope="module")
def random_planner():
    rng = np.random.default_rng(0)
    table = [random_model(rng, 4), random_model(rng, 4)]
    return planner_of(table, held=[random_model(rng, 4), random_model(rng, 4)])


def brute_force(planner, pred, state, goal, held):
    """(b, k, end, error) of the best single step, one prediction at a time."""
    best = (None, None, None, np.inf)
    for b, name in enumerate(NAMES):
        for k in range(len(state)):
            if held >= 0 and k != held:
                continue
            if held < 0 and not bool(pred.aff(name, state[k])):
                continue
            ends = np.asarray(planner.ends_held[b] if k == held else planner.ends[b])
            for end in ends:
                nxt = state.copy()
                eff = pred.eff_held if k == held else pred.eff
                nxt[k, :4] += np.asarray(eff(name, state[k], end))
                err = float(state_error(planner, jnp.asarray(nxt), jnp.asarray(goal)))
                if err < best[3]:
                    best = (b, k, end, err)
    return best


def test_end_grid_covers_the_disc_and_the_heights():
    g = end_grid((0.01, 0.02, 0.0), REACH, HEIGHTS, rings=4, directions=8, levels=3)
    assert g.shape == ((1 + 3 * 8) * 3, 3)
    r = np.linalg.norm(g[:, :2] - [0.01, 0.02], axis=1)
    assert r.max() == pytest.approx(0.15, abs=1e-6) and r.min() < 1e-6
    assert sorted(set(np.round(g[:, 2], 4))) == [0.0, 0.06, 0.12]


@pytest.mark.parametrize("held", [-1, 1])
def test_grid_search_is_the_brute_force_argmin(random_planner, held):
    planner, pred = random_planner
    rng = np.random.default_rng(1)
    for _ in range(3):
        state, goal = scene(rng), scene(rng)
        step = best_step(planner, jnp.asarray(state), jnp.asarray(goal), jnp.int32(held),
                         jnp.asarray(state[:, 3]))  # fmt: skip
        b, k, end, err = brute_force(planner, pred, state, goal, held)
        assert (int(step.primitive), int(step.obj)) == (b, k)
        np.testing.assert_allclose(np.asarray(step.end), end, atol=1e-6)
        assert float(step.error) == pytest.approx(err, abs=1e-5)
        if held >= 0:
            assert int(step.obj) == held  # the hand's object and no other


def test_nothing_afforded_or_seen_plans_no_step():
    rng = np.random.default_rng(2)
    planner, _ = planner_of([random_model(rng, 4), random_model(rng, 4)], (False, False))
    state = scene(rng)
    step = best_step(planner, jnp.asarray(state), jnp.asarray(scene(rng)), jnp.int32(-1),
                     jnp.asarray(state[:, 3]))  # fmt: skip
    assert int(step.primitive) == -1
    planner, _ = planner_of([random_model(rng, 4), random_model(rng, 4)], (True, True))
    state[:, 0] = 0.0  # nothing in view
    step = best_step(planner, jnp.asarray(state), jnp.asarray(scene(rng)), jnp.int32(-1),
                     jnp.asarray(state[:, 3]))  # fmt: skip
    assert int(step.primitive) == -1


def test_refinement_lowers_the_predicted_error_inside_the_bounds(random_planner):
    planner, _ = random_planner
    rng = np.random.default_rng(3)
    gains = []
    for held in (-1, 0):
        for _ in range(3):
            state, goal = jnp.asarray(scene(rng)), jnp.asarray(scene(rng))
            z = state[:, 3]
            step = best_step(planner, state, goal, jnp.int32(held), z)
            fine = refine(planner, step, state, goal, z, jnp.int32(held))
            assert float(fine.error) <= float(step.error) + 1e-7
            b = int(fine.primitive)
            lo = planner.lo_held if held == int(fine.obj) else planner.lo
            hi = planner.hi_held if held == int(fine.obj) else planner.hi
            end = np.asarray(fine.end)
            assert lo[b, 2] - 1e-6 <= end[2] <= hi[b, 2] + 1e-6
            assert np.linalg.norm(end[:2] - planner.target[b, :2]) <= REACH[1] + 1e-6
            gains.append(float(step.error) - float(fine.error))
    assert max(gains) > 0  # it moves the end where the gradient says


def test_forward_chaining_chains_predictions_and_beats_one_step(random_planner):
    planner, _ = random_planner
    rng = np.random.default_rng(4)
    state = scene(rng)
    goal = state.copy()
    goal[0, 1:3] += [0.4, -0.3]  # far beyond one step's reach
    s, g, z = jnp.asarray(state), jnp.asarray(goal), jnp.asarray(state[:, 3])
    one = best_step(planner, s, g, jnp.int32(-1), z)
    plan, length = beam_search(planner, s, g, jnp.int32(-1), z, depth=3, beam=4)
    n = int(length)
    assert 1 <= n <= 3
    assert all(int(p) >= 0 for p in plan.primitive[:n]) and all(
        int(p) == -1 for p in plan.primitive[n:]
    )
    last = float(plan.error[n - 1])
    assert last <= float(one.error) + 1e-6
    prev = state
    for d in range(n):  # each step adds its predicted effect to the state before it
        nxt = prev.copy()
        nxt[int(plan.obj[d]), :4] += np.asarray(plan.effect[d])
        np.testing.assert_allclose(np.asarray(plan.state[d]), nxt, atol=1e-6)
        prev = nxt


def interpolant(rng, f, s=150, gamma=0.5, heights=HEIGHTS):
    """A kernel machine fitted (exact RBF interpolation) to ``f(end) -> (4,)`` on random
    ends of the grid's region (its ``heights``)."""
    ends = np.c_[rng.uniform(-0.17, 0.17, (s, 2)), rng.uniform(*heights, s)]
    scale = 0.1
    z = ends / scale
    k = np.exp(-gamma * ((z[:, None] - z[None]) ** 2).sum(-1))
    y = np.stack([f(e) for e in ends])
    coef = np.linalg.solve(k + 1e-4 * np.eye(s), y).T  # (4, S), well conditioned in float32
    support = np.zeros((s, D), np.float32)
    support[:, N_FEATURES:] = z
    x_scale = np.r_[np.full(N_FEATURES, 1e6), np.full(3, scale)]  # the features do not count
    return SVMModel(jnp.zeros(D), jnp.asarray(x_scale, jnp.float32),
                    jnp.asarray(support), jnp.asarray(coef, jnp.float32), jnp.zeros(4),
                    jnp.full(4, gamma), jnp.zeros(4), jnp.ones(4))  # fmt: skip


def test_known_answer_a_carry_of_half_the_end():
    """A primitive that moves the object by half its end offset: the planner asks for twice
    the desired displacement, and refinement brings the predicted error under 2 mm."""
    rng = np.random.default_rng(5)
    half = interpolant(rng, lambda e: np.r_[0.0, 0.5 * e[0], 0.5 * e[1], 0.0])
    still = interpolant(rng, lambda e: np.zeros(4))
    planner, _ = planner_of([still, half])
    state = scene(rng, 1)
    goal = state.copy()
    goal[0, 1:3] += [0.03, 0.04]
    s, g, z = jnp.asarray(state), jnp.asarray(goal), jnp.asarray(state[:, 3])
    step = best_step(planner, s, g, jnp.int32(-1), z)
    assert NAMES[int(step.primitive)] == "grasp"
    fine = refine(planner, step, s, g, z, jnp.int32(-1), iterations=200)
    assert float(fine.error) < 0.002
    np.testing.assert_allclose(np.asarray(fine.end)[:2], [0.06, 0.08], atol=0.01)


def test_known_answer_in_the_hand_the_in_hand_predictor_plans():
    """On the table a grasp does nothing; in the hand it carries the object by its whole
    end: holding the object, the planner finds the carry (the in-hand model's answer) and
    refinement brings it within 2 mm; with the table's models alone there is no step; with
    in-hand models of the displacement less the end, a zero model is the carry."""
    rng = np.random.default_rng(6)
    still = interpolant(rng, lambda e: np.zeros(4), heights=HELD)
    carry = interpolant(rng, lambda e: np.r_[0.0, e[0], e[1], 0.0], heights=HELD)
    state = scene(rng, 1)
    goal = state.copy()
    goal[0, 1:3] += [0.05, -0.06]
    s, g, z = jnp.asarray(state), jnp.asarray(goal), jnp.asarray(state[:, 3])
    planner, _ = planner_of([still, still], held=[still, carry])
    step = best_step(planner, s, g, jnp.int32(0), z)
    assert NAMES[int(step.primitive)] == "grasp" and int(step.obj) == 0
    fine = refine(planner, step, s, g, z, jnp.int32(0), iterations=200)
    assert float(fine.error) < 0.002
    np.testing.assert_allclose(np.asarray(fine.end)[:2], [0.05, -0.06], atol=0.01)
    table_only, _ = planner_of([still, still])
    step = best_step(table_only, s, g, jnp.int32(0), z)
    assert float(step.error) > 0.07  # nothing moves it
    # Learned as the displacement less the end (``follow``): a zero residual is the carry.
    follow, pred = planner_of([still, still], held=[still, still], follows=True)
    np.testing.assert_allclose(pred.eff_held("grasp", state[0], [0.05, -0.06, 0.0])[1:4],
                               [0.05, -0.06, 0.0], atol=1e-4)  # fmt: skip
    step = best_step(follow, s, g, jnp.int32(0), z)
    fine = refine(follow, step, s, g, z, jnp.int32(0), iterations=200)
    assert float(fine.error) < 0.002


def test_batched_over_goals_with_vmap(random_planner):
    planner, _ = random_planner
    rng = np.random.default_rng(6)
    states = np.stack([scene(rng) for _ in range(4)])
    goals = np.stack([scene(rng) for _ in range(4)])
    held = jnp.array([-1, 0, 1, -1], jnp.int32)
    z = jnp.asarray(states[:, :, 3])
    many = jax.vmap(best_step, in_axes=(None, 0, 0, 0, 0))(
        planner, jnp.asarray(states), jnp.asarray(goals), held, z
    )
    for i in range(4):
        one = best_step(planner, jnp.asarray(states[i]), jnp.asarray(goals[i]), held[i], z[i])
        assert int(many.primitive[i]) == int(one.primitive)
        np.testing.assert_allclose(np.asarray(many.end[i]), np.asarray(one.end), atol=1e-6)
