"""Imitation by sequential subgoal emulation (paper Section III-D, eq. 8): the robot brings
the scene from S0 through each subgoal to Sg, planning every step from what it perceives.

For each transition (the next subgoal), up to ``subgoal_steps`` times (``max_steps`` for
the last, the goal):

1. the robot perceives the scene (the runner's last image; an object out of view keeps its
   last seen place and reads visibility 0, and is not acted on);
2. if the perceived state is within ``tolerance`` of the subgoal (planner.state_error), the
   subgoal is reached and the robot moves on;
3. else it plans (planner.beam_search: the shallowest sequence within the tolerance; a
   single step when one will do, which is eq. 7's grid search), refines the first step's
   end towards what that step must bring about (the subgoal for a one-step plan, the
   plan's next state otherwise), and executes that step only: the world answers, and the
   next step is planned from the new image (re-planning, as the issue asks);
4. a plan that predicts no gain of at least ``min_gain`` over where the robot stands ends
   the transition (the robot has no step that helps).

After the last transition the robot stops. S sequences run together: each round plans for
every sequence at once (one vmapped call) and steps those that act (one engine batch,
``SceneState.take``).

The robot's actions are its primitives as Stage II executed them (Table I's init, target,
close and open; eq. 3) with the planned end; the hand-state rules are the runner's
(sequences.py: a held object is carried, a push drops it).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from devjax.perception.features import POSITION, VISIBILITY
from devjax.stages.sequences import SceneRunner, SceneState
from devjax.stages.stage3.planner import Planner, beam_search, refine, state_error
from devjax.world.swipe import SwipeParams


@dataclasses.dataclass(frozen=True)
class ImitationSettings:
    """How the robot imitates (stages/config.Stage3Config holds the run's values).

    Attributes:
      tolerance: a subgoal is reached when the perceived state is within this error (m).
      max_steps: steps at most towards the goal (the last transition).
      subgoal_steps: steps at most towards each intermediate subgoal (the paper's robot
        satisfied each with one behaviour; more steps on a held object chase the camera's
        bias on it, docs/stage3.md).
      depth, beam: forward chaining's depth and width (depth 1: eq. 7 alone).
      refine: refine the first step's end by gradient descent (planner.refine).
      step_cost: a plan's error penalty per step (m).
      min_gain: a step must be predicted to lower the error by this much (m).
      plan_batch: sequences planned at once (memory: ``_plan_all``).
    """

    tolerance: float = 0.03
    max_steps: int = 3
    subgoal_steps: int = 1
    depth: int = 3
    beam: int = 8
    refine: bool = True
    step_cost: float = 0.005
    min_gain: float = 0.005
    plan_batch: int = 4


def planning_state(state: SceneState) -> np.ndarray:
    """(S, K, 43) what the robot plans from: each object's last seen features, visibility
    that of the last image (0: not in view now)."""
    f = state.remembered().copy()
    f[..., VISIBILITY] = state.perceived()[..., VISIBILITY]
    return f


@partial(jax.jit, static_argnames=("depth", "beam", "refine_end", "plan_batch"))
def _plan_all(planner: Planner, states, goals, held, rest_z, tolerance, step_cost, depth,
              beam, refine_end, plan_batch):  # fmt: skip
    """Per sequence: the first step of its plan (refined), the plan's length, the unrefined
    first step, the current error, and the whole plan. ``plan_batch`` sequences at a time
    (vmapped; ``lax.map`` over the chunks): a beam search holds beam x primitives x ends x
    support vectors kernel values per sequence (0.7 GB with a large Stage II's models)."""

    def one(s, g, h, z):
        plan, length = beam_search(planner, s, g, h, z, depth, beam, tolerance, step_cost)
        first = jax.tree.map(lambda a: a[0], plan)
        # What the first step must bring about: the goal, or the plan's next state.
        aim = jnp.where(length > 1, first.state, g)
        aimed = first._replace(error=state_error(planner, first.state, aim))
        out = refine(planner, aimed, s, aim, z, h) if refine_end else aimed
        out = out._replace(error=state_error(planner, out.state, g))
        return out, length, first, state_error(planner, s, g), plan

    return jax.lax.map(lambda a: one(*a), (states, goals, held, rest_z), batch_size=plan_batch)


def _padded(active: np.ndarray, least: int) -> np.ndarray:
    """``active`` row indices padded with its first to a power of two >= ``least``."""
    m = max(least, 1 << int(np.ceil(np.log2(max(len(active), 1)))))
    return np.r_[active, np.full(m - len(active), active[0])]


def _scatter(tree, rows: np.ndarray, s: int):
    """A pytree of per-row arrays (for ``rows``) as arrays of all ``s`` sequences (rows not
    planned read zeros; the first occurrence of a padded row wins)."""
    first = np.unique(rows, return_index=True)[1]

    def one(a):
        full = np.zeros((s,) + a.shape[1:], a.dtype)
        full[rows[first]] = a[first]
        return full

    return jax.tree.map(one, tree)


def imitate(
    runner: SceneRunner,
    planner: Planner,
    names: Sequence[str],
    kinds: Sequence[str],
    swipes: SwipeParams,
    state: SceneState,
    goals: Sequence[np.ndarray],
    settings: ImitationSettings = ImitationSettings(),  # noqa: B008 (frozen)
    movers: Sequence[Sequence[int]] | None = None,
) -> tuple[SceneState, list[list[dict]]]:
    """Imitate S demonstrations from ``state`` (the runner's reset to each one's start).

    Args:
      runner: the scene runner of the imitation worlds.
      planner: the planner of the B primitives below (same order).
      names: (B,) the primitives' names (Stage II's executed primitives).
      kinds: (B,) each one's kind (``push``, ``grasp``, ``release``: the runner's rule).
      swipes: (B) each primitive's swipe (Table I: init, target, close, open; its end is
        the planned one).
      state: S worlds at the start.
      goals: per sequence, (G, K, 43) the states to reach in order (the segmentation's
        subgoals and goal; its S0 left out).
      movers: per sequence, the objects the demonstration moved (the segmentation's); the
        others' goal is to stay as the robot sees them (eq. 7's desired effect is on the
        objects the tutor changed: a static object seen a little differently in the
        demonstration, half hidden behind the tutor's, is no goal). None: every object's
        goal is the demonstrated state.

    Returns:
      the final state, and per sequence the steps taken: dicts of transition, primitive,
      object, end (3,), plan length and the plan's primitives (the first one runs), the
      predicted effect, the predicted error before and after refinement, the error
      before the step, whether it ran, the object held after it, the perceived error after
      it, where the robot saw the acted-on object before it (``seen_before`` (3,)) and every
      object after it (``seen_after`` (K, 3)); and the simulation's truth, for reports and
      the error budget (budget.py; the robot never reads them): where the acted-on object
      was (``truth_before`` (3,)), how far (m) the step moved each object (``moved``),
      where they are after it (``truth_after`` (K, 3)), and how near the moved object's
      path came to each (``path_gap``).
    """
    s = len(state.scene_index)
    if len(goals) != s:
        raise ValueError(f"{len(goals)} goal lists for {s} sequences")
    goals = [np.asarray(g, np.float32) for g in goals]
    rest_z = planning_state(state)[:, :, 3].astype(np.float32)
    k = rest_z.shape[1]
    still = np.zeros((s, k), bool)  # (S, K) objects to leave as they are
    if movers is not None:
        for i, m in enumerate(movers):
            still[i] = ~np.isin(np.arange(k), list(m))
    transition = np.zeros(s, np.int64)
    used = np.zeros(s, np.int64)  # steps in the current transition
    logs: list[list[dict]] = [[] for _ in range(s)]
    cfg = settings
    while True:
        active = np.flatnonzero(transition < np.array([len(g) for g in goals]))
        if not len(active):
            break
        cur = planning_state(state).astype(np.float32)
        goal_now = np.stack([goals[i][min(transition[i], len(goals[i]) - 1)] if len(goals[i])
                             else cur[i] for i in range(s)])  # fmt: skip
        goal_now[still] = cur[still]
        # Plan for the sequences still imitating only, padded (with the first of them) to a
        # power of two of at least plan_batch rows: few shapes to compile, none wasted on
        # finished sequences. Results are read back into rows of all S.
        rows = _padded(active, cfg.plan_batch)
        out = _plan_all(
            planner,
            jnp.asarray(cur[rows]),
            jnp.asarray(goal_now[rows]),
            jnp.asarray(state.held[rows], jnp.int32),
            jnp.asarray(rest_z[rows]),
            cfg.tolerance,
            cfg.step_cost,
            cfg.depth,
            cfg.beam,
            cfg.refine,
            cfg.plan_batch,
        )
        step, length, raw, err0, plans = (_scatter(jax.tree.map(np.asarray, o), rows, s)
                                          for o in out)  # fmt: skip
        act = []
        for i in active:
            reached = err0[i] <= cfg.tolerance
            hopeless = (
                step.primitive[i] < 0
                or length[i] == 0
                or (step.error[i] > err0[i] - cfg.min_gain and length[i] == 1)
            )
            last = transition[i] == len(goals[i]) - 1
            if reached or hopeless or used[i] >= (cfg.max_steps if last else cfg.subgoal_steps):
                transition[i] += 1
                used[i] = 0
            else:
                act.append(i)
        if not act:
            continue
        act = np.array(act)
        prim = step.primitive[act]
        params = SwipeParams(*(np.asarray(f)[prim] for f in swipes))
        params = params._replace(end=step.end[act].astype(np.float32))
        centre = runner.index.objects_qpos[:, None] + np.arange(3)
        before = state.qpos[act][:, centre]  # (A, K, 3) the truth, for the log alone
        sub, res = runner.step(state.take(act), step.obj[act].astype(np.int64),
                               [kinds[b] for b in prim], params)  # fmt: skip
        state = state.put(act, sub)
        after = planning_state(sub)
        # How near the acted-on object's path came to each object's place before the step
        # (horizontal centre distance, m; the truth, for the log): a small one says the
        # moved object was pushed into the other, a large one that something else (the hand,
        # the forearm) moved it.
        gap = np.full((len(act), k), np.inf)
        if res.batch is not None:
            ran_rows = np.flatnonzero(res.ran)
            path = res.batch.rollouts.obj_traj[:, :, :2]  # (R, T, 2)
            d = np.linalg.norm(path[:, :, None] - before[ran_rows][:, None, :, :2], axis=3)
            gap[ran_rows] = d.min(axis=1)
        for j, i in enumerate(act):
            g, g_after = goal_now[i], goal_now[i].copy()
            g_after[still[i]] = after[j][still[i]]
            logs[i].append({
                "transition": int(transition[i]),
                "primitive": names[int(step.primitive[i])],
                "object": int(step.obj[i]),
                "end": step.end[i].round(4).tolist(),
                "plan_length": int(length[i]),
                "predicted_error_grid": float(state_error_np(planner, raw.state[i], g)),
                "predicted_error": float(step.error[i]),
                "predicted_effect": step.effect[i].round(4).tolist(),
                "plan": [names[int(b)] for b in plans.primitive[i][: int(length[i])]],
                "error_before": float(err0[i]),
                "ran": bool(res.ran[j]),
                "held_after": int(res.held_after[j]),
                "error_after": float(state_error_np(planner, after[j], g_after)),
                "seen_before": cur[i, int(step.obj[i]), POSITION].round(4).tolist(),
                "seen_after": after[j][:, POSITION].round(4).tolist(),
                "truth_before": before[j][int(step.obj[i])].round(4).tolist(),
                "moved": np.linalg.norm(sub.qpos[j][centre] - before[j], axis=1).round(4).tolist(),
                "truth_after": sub.qpos[j][centre].round(4).tolist(),
                "path_gap": [round(float(v), 4) for v in gap[j]],
            })  # fmt: skip
            used[i] += 1
    return state, logs


def state_error_np(planner: Planner, state: np.ndarray, goal: np.ndarray) -> float:
    """``state_error`` of NumPy states (K, 43)."""
    return float(state_error(planner, jnp.asarray(state), jnp.asarray(goal)))
