"""Swipe sequences in scenes of several objects: each step acts on one object and starts
from the state the previous step left, as the paper's robot chains its primitives
(Section IV-A, the Table I discussion; Stage III plans such chains).

A ``SceneRunner`` holds S worlds (sequences) of one scene structure and steps all of them
at once: one engine batch per step, the S worlds in parallel.

- **Where a step starts.** With the hand empty, offsets are measured from the acted-on
  object's centre as perceived in the image before the step (tracked across steps:
  ``tracking.track``), and the robot places its hand at ``centre + init`` first (the
  paper's start position, reached in free space: here the hand is set there, open, at
  rest). With the object in the hand, the start is where the hand is ("no need to
  re-position the hand"), and the hand stays closed: a ``grasp`` carries the object to
  the end; a ``release`` carries it and opens at ``open``; a ``push`` wide-opens the hand
  at the start (its ``open`` becomes 0: the object falls where it is held).
- **Offsets of a held object's step** (``in_hand_offsets``). ``hand`` (the default):
  measured from the hand's reference point, which the robot knows without its camera;
  ``target`` is the start (the contact the target makes is made), so the path is a
  straight carry to ``hand + end`` in the swipe's second half. ``object``: measured from
  the held object's perceived centre, by way of ``centre + target``, as for an object on
  the table (before issue 49: the carry dips to the target, 2 cm below the object's
  centre, and shoves what lies beside the path; the camera's bias on a held object, a few
  cm where the fingers hide it, moves every end; docs/stage3.md).
- **What is in the hand.** After a step, the object in the hand is the one the closed hand
  touches (the world's touch sense, ``Rollouts.touching``), the acted-on object first,
  unless the camera sees it resting on the table (its perceived bottom within
  ``HOLD_LIFT`` of the table top: a large object the reflex closed against is touched, not
  held). A hand moved to another object lets go of the one it held.
- **Where a held object the camera does not see is** (``held_position``). ``hand`` (the
  default): the robot's hand-eye coordination (a built-in skill in the paper) moves its
  remembered centre with the hand, by the hand's displacement in the step, while the same
  object stays in the hand and out of view (hidden behind the fingers, or carried out of
  the frame); ``camera``: it keeps its last seen place, as an object on the table does
  (before issue 49: the robot planned from where it last saw the object, and carried it
  on and on).
- **Where the hand is when the robot looks** (``withdraw_hand``). After a step, the image
  the robot perceives the scene by is taken once the step settles. With ``withdraw_hand``
  (Stage III's default) a hand the step left empty goes to ``hand_away`` first, open (a
  robot takes its hand back between behaviours; the paper does not say where its hand
  waited); with an object in it, the hand stays where it is. Without it (Stage II's
  executions, and Stage III before issue 49) the hand stays where the step ended: a push
  or release that ends above the object hides it from the camera, and the robot, which
  does not act on what it cannot see, stopped (docs/stage3.md).
- **What carries over.** The whole pose: objects where they came to rest (or hang in the
  hand), the hand and its fingers. Velocities start at zero: every step ends with the
  engine's settling time.
- **Steps not run.** A step on an object that the camera does not see before it (fallen
  off the table, or hidden) and that is not in the hand is skipped: the world is left as
  it was and the step is flagged (``StepResult.skipped``). The robot does not act on what
  it cannot see.

Identity: the robot knows its objects by tracked slot; a caller names them by their index
in the scene. ``reset`` ties the two once, matching the first image's objects to the given
centres; an object the camera does not see at the start is an error.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from scipy.optimize import linear_sum_assignment

from devjax.engine.backend import make_engine, resolve_backend
from devjax.engine.batch import Batch, Swipes
from devjax.perception.camera import CameraConfig
from devjax.perception.features import POSITION, SIZE, VISIBILITY, PerceptionConfig
from devjax.perception.observe_cpu import CpuObserver
from devjax.perception.tracking import order_by_position, remember, track
from devjax.world.placement import check_overlaps, scene_qpos
from devjax.world.scene import Scene, WorldConfig, scene_objects
from devjax.world.swipe import SwipeParams, check_swipe_params

KINDS = ("push", "grasp", "release")
# A perceived object within this distance (m) of a scene object's given centre at the start
# is that object (the features' centre is of the visible surface, a few mm off).
MATCH_RADIUS = 0.05
# An object is in the hand when the closed hand touches it and the camera does not see it
# resting on the table: its perceived bottom at least this far (m) above the table top.
HOLD_LIFT = 0.01
# Where a step on the object in the hand measures its offsets from (module docstring).
IN_HAND_OFFSETS = ("hand", "object")
# Where a held object the camera does not see is (module docstring).
HELD_POSITIONS = ("hand", "camera")


@jax.jit
def _track_batch(features, memory):
    """(S, K, 43) tracked features and the new memory, per sequence (tracking.py)."""

    def one(f, m):
        t = track(f, m)
        return t, remember(t, m)

    return jax.vmap(one)(features, memory)


def match_objects(truth: np.ndarray, seen: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """Which image slot is which scene object: truth (K, 3) the objects' centres, seen
    (M, 43) one image's features. Returns slot_of (K,) and the objects matched to no visible
    slot within ``MATCH_RADIUS`` (each given a free slot, in order). Nearest first, one to
    one (scipy's linear assignment)."""
    k = len(truth)
    vis = np.flatnonzero(seen[:, VISIBILITY] > 0)
    cost = np.linalg.norm(truth[:, None] - seen[vis][None, :, POSITION], axis=2)
    rows, cols = linear_sum_assignment(cost) if len(vis) else (np.zeros(0, int),) * 2
    near = cost[rows, cols] <= MATCH_RADIUS
    rows, cols = rows[near], cols[near]
    slot_of = np.zeros(k, np.int64)
    missing = sorted(set(range(k)) - set(rows.tolist()))
    slot_of[rows] = vis[cols]
    taken = set(vis[cols].tolist())
    free = [j for j in range(len(seen)) if j not in taken]
    slot_of[missing] = free[: len(missing)]
    return slot_of, missing


@dataclasses.dataclass(frozen=True)
class SceneState:
    """Where S sequences stand between steps (numpy arrays).

    Attributes:
      scene_index: (S,) int64 row of each world's scene in the runner's table.
      qpos: (S, nq) float64 the whole pose.
      held: (S,) int64 the object in the hand, or -1.
      memory: (S, M, 43) float32 the tracker's memory (M = perception.max_objects slots:
        the last seen features of each slot).
      seen: (S, M, 43) float32 the tracked features of the last image (visibility 0 where
        a slot's object is not in view).
      slot_of: (S, K) int64 each scene object's tracker slot.
      steps: steps taken so far.
    """

    scene_index: np.ndarray
    qpos: np.ndarray
    held: np.ndarray
    memory: np.ndarray
    seen: np.ndarray
    slot_of: np.ndarray
    steps: int = 0

    def perceived(self) -> np.ndarray:
        """(S, K, 43) the last image's features of each scene object, in scene order."""
        return np.take_along_axis(self.seen, self.slot_of[:, :, None], axis=1)

    def remembered(self) -> np.ndarray:
        """(S, K, 43) each scene object's last seen features, in scene order."""
        return np.take_along_axis(self.memory, self.slot_of[:, :, None], axis=1)

    def take(self, rows) -> SceneState:
        """The state of the sequences ``rows`` alone (a runner steps any subset)."""
        return dataclasses.replace(self, **{f: getattr(self, f)[rows] for f in _PER_SEQUENCE})

    def put(self, rows, part: SceneState) -> SceneState:
        """This state with sequences ``rows`` replaced by ``part`` (a ``take`` stepped on);
        ``steps`` counts this state's steps."""
        new = {f: getattr(self, f).copy() for f in _PER_SEQUENCE}
        for f in _PER_SEQUENCE:
            new[f][rows] = getattr(part, f)
        return dataclasses.replace(self, **new, steps=max(self.steps, part.steps))


_PER_SEQUENCE = ("scene_index", "qpos", "held", "memory", "seen", "slot_of")


@dataclasses.dataclass(frozen=True)
class StepResult:
    """One step of S sequences.

    Attributes:
      batch: the executed swipes of the sequences that ran (rows of ``ran``), as the
        engine ran them (executed parameters, start poses, rollouts).
      ran: (S,) bool the step ran (False: skipped).
      skipped: (S,) str why a step did not run ("" if it ran).
      origin: (S, 3) float32 the point the offsets were measured from: the acted-on
        object's perceived centre, or the hand's reference point for a held object's step
        (``in_hand_offsets: hand``).
      held_before, held_after: (S,) int64 the object in the hand before / after, or -1.
      feat_before, feat_after: (S, K, 43) float32 each scene object's perceived features
        before and after the step (scene order; visibility 0 where not in view).
      diverged: (S,) bool the world diverged in this step (its pose is kept from before).
    """

    batch: Batch | None
    ran: np.ndarray
    skipped: np.ndarray
    origin: np.ndarray
    held_before: np.ndarray
    held_after: np.ndarray
    feat_before: np.ndarray
    feat_after: np.ndarray
    diverged: np.ndarray


class SceneRunner:
    """Runs swipe sequences in worlds of K objects, all sequences one step at a time.

    Args:
      world: the world.
      scenes: the scene table (each a tuple of K objects; every scene the same K).
      camera, perception: what the robot perceives the scenes with (the CPU pass,
        perception/observe_cpu.py, on either engine: a step images each world once).
      backend: ``auto``, ``cpu``, ``mjx`` or ``mjx-warp``; batch, nthread, devices: as ``simulate``.
      settle_steps: control intervals the scene settles after each step.
      key: PRNG key of the depth noise (each step's images draw from ``fold_in``).
      in_hand_offsets: ``hand`` or ``object``, where a held object's step measures its
        offsets from (module docstring).
      held_position: ``hand`` or ``camera``, where a held object out of view is
        remembered (module docstring).
      withdraw_hand: whether the empty hand leaves the camera's way before the robot looks
        after a step (module docstring).

    Use as a context manager (the engine is closed on exit).
    """

    def __init__(
        self,
        world: WorldConfig,
        scenes: Sequence[Scene],
        camera: CameraConfig | None = None,
        perception: PerceptionConfig | None = None,
        *,
        backend: str = "cpu",
        batch: int | None = None,
        nthread: int | None = None,
        devices: int | None = 1,
        settle_steps: int = 25,
        key: jax.Array | None = None,
        in_hand_offsets: str = "hand",
        held_position: str = "hand",
        withdraw_hand: bool = False,
    ):
        if in_hand_offsets not in IN_HAND_OFFSETS:
            raise ValueError(
                f"in_hand_offsets must be one of {list(IN_HAND_OFFSETS)}, got {in_hand_offsets!r}"
            )
        if held_position not in HELD_POSITIONS:
            raise ValueError(
                f"held_position must be one of {list(HELD_POSITIONS)}, got {held_position!r}"
            )
        self.in_hand_offsets = in_hand_offsets
        self.held_position = held_position
        self.withdraw_hand = bool(withdraw_hand)
        self.world = world
        self.scenes = tuple(tuple(scene_objects(s)) for s in scenes)
        self.backend, self.backend_reason = resolve_backend(backend)
        self.engine = make_engine(self.backend, world, self.scenes, batch=batch, nthread=nthread,
                                  devices=devices)  # fmt: skip
        self.index = self.engine.index
        self.k = self.index.n_objects
        self.perception = perception or PerceptionConfig()
        if self.perception.max_objects < self.k:
            raise ValueError(
                f"perception.max_objects = {self.perception.max_objects} keeps fewer objects "
                f"than the scenes hold ({self.k})"
            )
        self.observer = CpuObserver(world, self.scenes, camera, self.perception,
                                    workers=nthread, visibility=False)  # fmt: skip
        self.settle_steps = int(settle_steps)
        self.key = jax.random.PRNGKey(0) if key is None else key
        self._images = 0

    def close(self) -> None:
        self.engine.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def look(self, scene_index: np.ndarray, qpos: np.ndarray) -> np.ndarray:
        """(S, M, 43) image features (largest object first, not by identity) of S whole
        poses of worlds ``scene_index`` (S,), each image with its own noise draws (every call
        draws afresh: the n-th call of a runner reads ``fold_in(key, n)``)."""
        key = jax.random.fold_in(self.key, self._images)
        self._images += 1
        return self.observer.perceive_poses(scene_index, qpos, key)

    def poses(
        self, scene_index: np.ndarray, centres: np.ndarray, hand: np.ndarray | None = None
    ) -> np.ndarray:
        """(S, nq) whole poses at rest: scene ``scene_index`` (S,) with its objects at
        ``centres`` (S, K, 3; NaN z: on the table), the hand open at ``hand`` (S, 3; None:
        ``hand_away``). ValueError if objects overlap."""
        scene_index = np.asarray(scene_index, np.int64)
        if scene_index.ndim != 1 or not len(scene_index):
            raise ValueError("scene_index must be a non-empty 1-D array")
        if scene_index.min() < 0 or scene_index.max() >= len(self.scenes):
            raise ValueError(
                f"scene_index out of range of the scene table ({len(self.scenes)} scenes)"
            )
        s = len(scene_index)
        if hand is None:
            hand = np.tile(self.hand_away, (s, 1))
        q = np.zeros((s, self.engine.models[0].nq))
        for si in np.unique(scene_index):
            rows = np.flatnonzero(scene_index == si)
            model = self.engine.models[si]
            q[rows] = scene_qpos(self.world, model.qpos0, self.index, self.scenes[si],
                                 np.asarray(centres)[rows], np.asarray(hand)[rows])  # fmt: skip
            check_overlaps(model, self.index, q[rows])
        return q

    @property
    def hand_away(self) -> np.ndarray:
        """(3,) where the hand waits when no step runs: to the right of the table and above
        it, out of the camera's way."""
        return np.array([0.0, -self.world.table_half[1] - 0.15, 0.30])

    def reset(
        self,
        scene_index: np.ndarray,
        centres: np.ndarray,
        hand: np.ndarray | None = None,
        *,
        require_seen: bool = True,
    ) -> SceneState:
        """S worlds at rest: scene ``scene_index`` (S,) with its objects at ``centres``
        (S, K, 3; NaN z: on the table) and the hand open at ``hand`` (S, 3; None:
        ``hand_away``). ValueError if objects
        overlap, or if the camera does not see them all and ``require_seen`` (else an
        object not seen takes an empty slot: steps on it are skipped until it is seen)."""
        scene_index = np.asarray(scene_index, np.int64)
        q = self.poses(scene_index, centres, hand)
        seen = np.asarray(jax.vmap(order_by_position)(jnp.asarray(self.look(scene_index, q))))
        truth = q[:, self.index.objects_qpos[:, None] + np.arange(3)]  # (S, K, 3)
        slot_of = np.zeros((len(q), self.k), np.int64)
        for i in range(len(q)):
            slot_of[i], missing = match_objects(truth[i], seen[i])
            if missing and require_seen:
                raise ValueError(
                    f"world {i}: the camera does not see object(s) {missing} of the scene at "
                    "the start (hidden, or off the table)"
                )
        return SceneState(scene_index, q, np.full(len(q), -1, np.int64), seen, seen, slot_of)

    def step(
        self, state: SceneState, actor: np.ndarray, kind: Sequence[str], params: SwipeParams
    ) -> tuple[SceneState, StepResult]:
        """One step of every sequence.

        Args:
          state: where the sequences stand.
          actor: (S,) the scene object each acts on.
          kind: (S,) ``push``, ``grasp`` or ``release`` each (the hand-state rule).
          params: the swipes (S), offsets from the acted-on object's perceived centre,
            or from the hand for the object in it (``in_hand_offsets``; ``init``, and with
            ``hand`` ``target``, are used only when the hand is empty).

        Returns:
          the new state and what happened.
        """
        s = len(state.scene_index)
        actor = np.asarray(actor)
        if actor.shape != (s,) or not np.issubdtype(actor.dtype, np.integer):
            raise ValueError(f"actor must be ({s},) integers, got {actor.dtype} {actor.shape}")
        if (actor < 0).any() or (actor >= self.k).any():
            i = int(np.argmax((actor < 0) | (actor >= self.k)))
            raise ValueError(
                f"actor[{i}] = {int(actor[i])} is out of range: the scene holds {self.k} objects"
            )
        kind = np.asarray(kind, str)
        if kind.shape != (s,) or not np.isin(kind, KINDS).all():
            raise ValueError(f"kind must be ({s},) of {KINDS}, got {kind.tolist()}")
        params = SwipeParams(*(np.array(f, np.float32) for f in params))
        check_swipe_params(params)
        if len(params.init) != s:
            raise ValueError(f"params hold {len(params.init)} swipes for {s} sequences")

        idx = self.index
        rows = np.arange(s)
        slot = state.slot_of[rows, actor]
        visible = state.seen[rows, slot, VISIBILITY] > 0
        held = state.held == actor
        origin = state.memory[rows, slot][:, POSITION].astype(np.float32)
        ran = visible | held
        skipped = np.where(ran, "", "not in view (off the table or hidden)")

        q = state.qpos.copy()
        hand_now = q[:, idx.mount_qpos]
        # A held object's step starts where the hand is (skipped rows keep theirs: they do
        # not run).
        carried = (held & ran)[:, None]
        if self.in_hand_offsets == "hand":
            origin = np.where(carried, hand_now, origin).astype(np.float32)
            init = np.where(carried, 0.0, params.init).astype(np.float32)
            target = np.where(carried, 0.0, params.target).astype(np.float32)
        else:
            init = np.where(carried, hand_now - origin, params.init).astype(np.float32)
            target = params.target
        opened = np.where(held & (kind == "push"), 0.0, params.open).astype(np.float32)
        run_params = params._replace(init=init, target=target, open=opened)
        empty = ~held  # the hand is placed at the start position, open
        q[np.ix_(empty, idx.mount_qpos)] = (origin + params.init)[empty]
        q[np.ix_(empty, idx.flex_qpos)] = idx.flex_open

        feat_before = state.perceived()
        go = np.flatnonzero(ran)
        batch = None
        new_q = state.qpos.copy()
        held_after = np.where(ran, -1, state.held)
        diverged = np.zeros(s, bool)
        if len(go):
            swipes = Swipes(
                state.scene_index[go],
                SwipeParams(*(f[go] for f in run_params)),
                origin[go].astype(np.float64),
                actor=actor[go],
                start=q[go],
                hand_closed=held[go],
            )
            batch = self.engine.run(swipes, settle_steps=self.settle_steps)
            r = batch.rollouts
            diverged[go] = r.diverged
            ok = go[~r.diverged]
            new_q[ok] = r.qpos_final[~r.diverged].astype(np.float64)
            touching = r.touching & r.hand_closed[:, None]
            own = touching[np.arange(len(go)), actor[go]]
            other = np.where(touching.any(axis=1), np.argmax(touching, axis=1), -1)
            held_after[go] = np.where(own, actor[go], other)
            held_after[go[r.diverged]] = -1
        if self.withdraw_hand:
            # The hand, empty, goes out of the camera's way before the robot looks (module
            # docstring); the next step places it at its start anyway.
            free = np.flatnonzero(ran & (held_after < 0))
            new_q[np.ix_(free, idx.mount_qpos)] = self.hand_away
            new_q[np.ix_(free, idx.flex_qpos)] = idx.flex_open
        image = self.look(state.scene_index, new_q)
        tracked = _track_batch(jnp.asarray(image), jnp.asarray(state.memory))
        seen, memory = (np.array(a) for a in tracked)  # writable: held_position
        # A closed hand that touches an object the camera sees resting on the table has not
        # picked it up (a large object the reflex closed against, a grasp that slipped).
        holding = np.flatnonzero(held_after >= 0)
        if len(holding):
            f = seen[holding, state.slot_of[holding, held_after[holding]]]  # (h, 43)
            bottom = f[:, POSITION][:, 2] - 0.5 * f[:, SIZE][:, 2]
            resting = (f[:, VISIBILITY] > 0) & (bottom < self.world.table_top + HOLD_LIFT)
            held_after[holding[resting]] = -1
        if self.held_position == "hand":
            # The same object in the hand before and after, out of view: it moved with the
            # hand (hand-eye coordination; the camera's last sight of it is stale).
            kept = np.flatnonzero(ran & (state.held >= 0) & (held_after == state.held))
            slot_k = state.slot_of[kept, held_after[kept]]
            hidden = seen[kept, slot_k, VISIBILITY] <= 0
            rows_h, slots_h = kept[hidden], slot_k[hidden]
            moved = new_q[rows_h][:, idx.mount_qpos] - hand_now[rows_h]
            memory[rows_h, slots_h, POSITION] = state.memory[rows_h, slots_h, POSITION] + moved
        new = dataclasses.replace(
            state, qpos=new_q, held=held_after, memory=memory, seen=seen, steps=state.steps + 1
        )
        return new, StepResult(
            batch=batch,
            ran=ran,
            skipped=skipped,
            origin=origin,
            held_before=state.held.copy(),
            held_after=held_after,
            feat_before=feat_before,
            feat_after=new.perceived(),
            diverged=diverged,
        )
