"""The ceiling of an imitation: the robot's subgoals, each step's end chosen by simulating
every candidate from the true state (issue 49).

``oracle_imitate`` runs the transitions of ``imitate.imitate`` (the same subgoals, the same
step limits and gain rule), but instead of the learned predictors it tries every
primitive at every end of a grid (the planner's ``ends``, ``ends_held`` for the object in
the hand) on the object the tutor moved, all from the world's true state in one engine
batch, and keeps the step whose true outcome is nearest the subgoal. What it reaches is
what the physics and the primitives allow with those subgoals and that grid: the gap to
``imitate`` is what the predictors and the perception cost.

The error of a world against a subgoal is the summed distance of the objects' true
centres from their targets: the subgoal's perceived centre for the objects the
demonstration moved, the start for the others (which are to stay).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from devjax.perception.features import POSITION
from devjax.stages.sequences import SceneRunner, SceneState
from devjax.stages.stage3.imitate import ImitationSettings
from devjax.stages.stage3.planner import Planner
from devjax.world.swipe import SwipeParams


def oracle_imitate(
    runner: SceneRunner,
    planner: Planner,
    names: Sequence[str],
    kinds: Sequence[str],
    swipes: SwipeParams,
    state: SceneState,
    goals: Sequence[np.ndarray],
    movers: Sequence[Sequence[int]],
    settings: ImitationSettings = ImitationSettings(),  # noqa: B008 (frozen)
) -> tuple[SceneState, list[list[dict]]]:
    """Imitate S demonstrations from ``state`` with steps chosen by simulation.

    Args:
      runner, names, kinds, swipes, state, goals, movers, settings: as ``imitate``.
      planner: its grids of ends (``ends`` on the table, ``ends_held`` in the hand) are
        the candidates; its models are not used.

    Returns:
      the final state and per sequence the steps taken (transition, primitive, object,
      end, the true error before and after, the object held after, how far each object
      moved, where they are after: ``truth_after``).
    """
    s = len(state.scene_index)
    if len(goals) != s or len(movers) != s:
        raise ValueError(f"{len(goals)} goal lists and {len(movers)} mover lists for {s} sequences")
    centre = runner.index.objects_qpos[:, None] + np.arange(3)
    start = state.qpos[:, centre]  # (S, K, 3) the truth at the start
    ends, ends_held = np.asarray(planner.ends), np.asarray(planner.ends_held)  # (B, E, 3)
    b_count, e_count = ends.shape[:2]
    prim = np.repeat(np.arange(b_count), e_count)  # (B*E,)
    transition = np.zeros(s, np.int64)
    used = np.zeros(s, np.int64)
    logs: list[list[dict]] = [[] for _ in range(s)]
    cfg = settings

    def target(i: int) -> np.ndarray:
        """(K, 3) where the objects of sequence i should be at its current subgoal."""
        t = start[i].copy()
        g = np.asarray(goals[i][transition[i]], np.float64)
        t[list(movers[i])] = g[list(movers[i])][:, POSITION]
        return t

    while True:
        act, aims = [], []
        for i in range(s):
            if transition[i] >= len(goals[i]) or not len(movers[i]):
                continue
            err = np.linalg.norm(state.qpos[i][centre] - target(i), axis=1).sum()
            last = transition[i] == len(goals[i]) - 1
            if err <= cfg.tolerance or used[i] >= (cfg.max_steps if last else cfg.subgoal_steps):
                transition[i] += 1
                used[i] = 0
                continue
            act.append(i)
            aims.append((target(i), err))
        if not act:  # every sequence advanced or done this round
            if all(transition[i] >= len(goals[i]) or not len(movers[i]) for i in range(s)):
                break
            continue
        act = np.array(act)
        obj = np.array([movers[i][0] for i in act], np.int64)
        grid = np.where((state.held[act] == obj)[:, None, None, None], ends_held, ends)
        rep = np.repeat(act, b_count * e_count)
        p = np.tile(prim, len(act))
        params = SwipeParams(*(np.asarray(f)[p] for f in swipes))
        params = params._replace(end=grid.reshape(-1, 3).astype(np.float32))
        sub, res = runner.step(state.take(rep), np.repeat(obj, b_count * e_count),
                               [kinds[b] for b in p], params)  # fmt: skip
        truth = sub.qpos[:, centre].reshape(len(act), b_count * e_count, -1, 3)
        for j, i in enumerate(act):
            aim, err0 = aims[j]
            errs = np.linalg.norm(truth[j] - aim[None], axis=2).sum(axis=1)  # (B*E,)
            errs[~res.ran[j * b_count * e_count : (j + 1) * b_count * e_count]] = np.inf
            best = int(np.argmin(errs))
            if not errs[best] < err0 - cfg.min_gain:  # nothing helps: the transition ends
                transition[i] += 1
                used[i] = 0
                continue
            row = j * b_count * e_count + best
            before = state.qpos[i][centre]
            state = state.put(np.array([i]), sub.take(np.array([row])))
            logs[i].append({
                "transition": int(transition[i]),
                "primitive": names[int(p[row])],
                "object": int(obj[j]),
                "end": params.end[row].round(4).tolist(),
                "error_before": float(err0),
                "error_after": float(errs[best]),
                "ran": True,
                "held_after": int(sub.held[row]),
                "moved": np.linalg.norm(sub.qpos[row][centre] - before, axis=1).round(4).tolist(),
                "truth_after": sub.qpos[row][centre].round(4).tolist(),
            })  # fmt: skip
            used[i] += 1
    return state, logs
