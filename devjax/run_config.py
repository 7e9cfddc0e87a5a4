"""What a ``devjax run`` is made of: the typed config of every stage, with every default.

``configs/paper.yaml`` is the paper's setting; a YAML file states only what differs from
these defaults (config.py maps it onto them and checks it).
"""

from __future__ import annotations

import dataclasses

from devjax.camera import CameraConfig
from devjax.engine import BACKENDS
from devjax.objects import get_object
from devjax.perception import PerceptionConfig
from devjax.sampler import Stage1Sampler
from devjax.world import WorldConfig

CHANNELS = ("visibility", "position", "raw", "compact", "dtw")
ZONES = ("separate", "merged")


@dataclasses.dataclass(frozen=True)
class Stage1Config:
    """Stage I: exploration of the swipe on one object, clustering, behaviour primitives.

    Attributes:
      n: swipes (the paper: 64); every one that closes the hand is re-run opening it.
      object: the object explored (library name).
      channel: the channel whose clusters become the primitives (the paper: compact).
      zones: ``separate`` palm and finger contact bits (the paper), or ``merged`` into one
        bit (the Discussion's test: one tactile zone).
      kmax: X-means' largest number of clusters; criterion: ``bic`` or ``mndl``.
      dtw_kmax: DTW clustering tries k = 2..dtw_kmax (silhouette).
      dtw_band: Sakoe-Chiba half-width in control steps (None: unconstrained).
      dtw_max_samples: DTW clusters at most this many executions (the first ones): its
        distance matrix grows as N^2 T^2.
      settle_steps: control intervals the scene settles after a swipe.
      batch: worlds per engine call (None: the engine's default).
      perceive: run the camera (False leaves out the visibility and position channels: on
        a CPU the camera costs ~10x the physics, so large-N tactile studies turn it off).
    """

    n: int = 64
    object: str = "box5"
    channel: str = "compact"
    zones: str = "separate"
    kmax: int = 20
    criterion: str = "bic"
    dtw_kmax: int = 10
    dtw_band: int | None = None
    dtw_max_samples: int = 512
    settle_steps: int = 25
    batch: int | None = None
    perceive: bool = True
    sampler: Stage1Sampler = dataclasses.field(default_factory=Stage1Sampler)

    def __post_init__(self) -> None:
        if isinstance(self.n, bool) or self.n < 1:
            raise ValueError(f"n must be >= 1, got {self.n}")
        get_object(self.object)
        if self.channel not in CHANNELS:
            raise ValueError(f"channel must be one of {list(CHANNELS)}, got {self.channel!r}")
        if not self.perceive and self.channel in ("visibility", "position"):
            raise ValueError(f"channel {self.channel!r} needs perceive: true")
        if self.zones not in ZONES:
            raise ValueError(f"zones must be one of {list(ZONES)}, got {self.zones!r}")
        if self.kmax < 2 or self.dtw_kmax < 2:
            raise ValueError("kmax and dtw_kmax must be >= 2")
        if self.criterion not in ("bic", "mndl"):
            raise ValueError(f"criterion must be 'bic' or 'mndl', got {self.criterion!r}")
        if self.dtw_band is not None and self.dtw_band < 0:
            raise ValueError("dtw_band must be null or >= 0")
        if self.dtw_max_samples < 2:
            raise ValueError("dtw_max_samples must be >= 2")
        if self.settle_steps < 0 or (self.batch is not None and self.batch < 1):
            raise ValueError("settle_steps must be >= 0 and batch null or >= 1")


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """One run of the stages. ``seed`` is the only source of randomness."""

    seed: int = 0
    backend: str = "auto"
    world: WorldConfig = dataclasses.field(default_factory=WorldConfig)
    camera: CameraConfig = dataclasses.field(default_factory=CameraConfig)
    perception: PerceptionConfig = dataclasses.field(default_factory=PerceptionConfig)
    stage1: Stage1Config = dataclasses.field(default_factory=Stage1Config)

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ValueError(f"backend must be one of {list(BACKENDS)}, got {self.backend!r}")
