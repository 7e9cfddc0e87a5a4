"""The swipe controller: one pure array function, shared by every engine.

At 50 Hz it turns (time, sensed contacts, swipe parameters, controller state) into the
commands for the next control interval: the mount's position set-point and the hand's one
flexion command in [0, 1] (0 open, 1 closed), which every finger and thumb joint tracks
through its own weak position actuator. Engines call it for one world; the CPU engine vmaps
it over its batch and the MJX engine runs it inside its scan.

Behaviour:
- the grasp reflex: the first palm contact closes the hand (paper III-A.4); the moment is
  recorded as the swipe's ``close`` (a fraction of the trajectory);
- ``close >= 0`` closes the hand at that fraction even without contact;
- ``open >= 0`` opens the hand at that fraction; after opening, the reflex is off (an opened
  hand lets the object go rather than grasping it again);
- the flexion command moves at a bounded rate (full travel in ``flex_time`` seconds);
- the set-point's height is kept ``z_min`` above the table (the robot knows its table);
- a swipe may start with the hand closed (``initial_state(True)``: an object in the hand
  stays there until ``open``).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from devjax.world.scene import WorldConfig
from devjax.world.swipe import SwipeParams, swipe_point


class ControllerConfig(NamedTuple):
    """Static controller settings (Python floats; never traced)."""

    n_control: int  # T: control steps per swipe
    control_dt: float  # seconds
    flex_time: float  # seconds for a full open <-> closed travel
    z_min: float  # lowest commanded reference-point height, world z


def controller_config(cfg: WorldConfig) -> ControllerConfig:
    """The controller settings a world implies (shared by every engine)."""
    return ControllerConfig(
        n_control=cfg.n_control,
        control_dt=cfg.control_dt,
        flex_time=cfg.hand.flex_time,
        z_min=cfg.table_top + cfg.min_reference_height,
    )


class ControllerState(NamedTuple):
    """Per-world controller state.

    Fields:
      step: () int32 index of the next control step.
      closed: () bool the hand has been told to close.
      opened: () bool the hand has been told to open (after which it stays open).
      close_frac: () float32 trajectory fraction at which it closed, or -1.
      flex: () float32 current flexion command in [0, 1].
    """

    step: Array
    closed: Array
    opened: Array
    close_frac: Array
    flex: Array


class Command(NamedTuple):
    """Commands for one control interval: mount set-point (3,) float32 and flex () float32."""

    mount: Array
    flex: Array


def initial_state(hand_closed: Array | bool = False) -> ControllerState:
    """The state before the first control step: hand open, nothing sensed; or, with
    ``hand_closed`` () bool, the hand closed from the start (a sequence's step with an
    object in the hand: closed at fraction 0, the reflex already spent)."""
    closed = jnp.asarray(hand_closed, bool)
    return ControllerState(
        step=jnp.zeros((), jnp.int32),
        closed=closed,
        opened=jnp.zeros((), bool),
        close_frac=jnp.where(closed, 0.0, -1.0).astype(jnp.float32),
        flex=closed.astype(jnp.float32),
    )


def controller_step(
    cfg: ControllerConfig,
    state: ControllerState,
    palm: Array,
    finger: Array,
    params: SwipeParams,
    origin: Array,
) -> tuple[Command, ControllerState]:
    """Commands for control step ``state.step`` and the new state.

    Args:
      cfg: static settings.
      state: this world's controller state.
      palm, finger: () bool contacts sensed during the previous control interval.
      params: this world's swipe (unbatched).
      origin: (3,) object centre at the start of the swipe.

    Returns:
      (command for the interval [t_k, t_k+1), state for step k + 1).
    """
    del finger  # the reflex reacts to the palm only; fingers are sensed, not acted on
    k = state.step
    u_now = k.astype(jnp.float32) / cfg.n_control
    u_next = (k + 1).astype(jnp.float32) / cfg.n_control

    open_now = (params.open >= 0.0) & (u_now >= params.open)
    opened = state.opened | open_now
    close_now = (palm | ((params.close >= 0.0) & (u_now >= params.close))) & ~state.closed & ~opened
    closed = state.closed | close_now
    close_frac = jnp.where(close_now, u_now, state.close_frac)

    want = jnp.where(closed & ~opened, 1.0, 0.0)
    rate = cfg.control_dt / cfg.flex_time
    flex = state.flex + jnp.clip(want - state.flex, -rate, rate)

    target = swipe_point(params, origin, u_next)
    target = target.at[2].set(jnp.maximum(target[2], cfg.z_min))
    new_state = ControllerState(
        k + 1, closed, opened, close_frac.astype(jnp.float32), flex.astype(jnp.float32)
    )
    return Command(target.astype(jnp.float32), flex.astype(jnp.float32)), new_state
