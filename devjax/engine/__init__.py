"""The engine layer: batched rollouts of swipes on MuJoCo C (``cpu``) or MJX (``mjx``).

The contract every layer above reads is ``Swipes`` in, ``Batch`` out (batch.py); both
engines are an ``Engine`` (chunks.py) and share the controller (controller.py) and the
chunking (chunks.py).
"""

from devjax.engine.backend import BACKENDS, accelerator, make_engine, resolve_backend
from devjax.engine.batch import Batch, Rollouts, Swipes, start_poses
from devjax.engine.chunks import Engine
from devjax.engine.controller import (
    Command,
    ControllerConfig,
    ControllerState,
    controller_config,
    controller_step,
    initial_state,
)
from devjax.engine.cpu import CpuEngine
from devjax.engine.mjx import CPU_MAX_BATCH, MjxEngine

__all__ = [
    "BACKENDS",
    "Batch",
    "CPU_MAX_BATCH",
    "Command",
    "ControllerConfig",
    "ControllerState",
    "CpuEngine",
    "Engine",
    "MjxEngine",
    "Rollouts",
    "Swipes",
    "accelerator",
    "controller_config",
    "controller_step",
    "initial_state",
    "make_engine",
    "resolve_backend",
    "start_poses",
]
