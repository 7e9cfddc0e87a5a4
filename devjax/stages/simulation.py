"""``simulate``: run a batch of swipes on an engine and perceive them, the way every stage
does it (Stage I's exploration, Stage II's executions, the Fig. 13 study).

It builds the engine the run's backend names, runs the swipes (and, when asked, a second
pass the first one decides: Stage I re-runs every grasp opening the hand), reports progress
to a bar and a log, closes the engine, then renders what the range camera saw of every
execution: on the CPU engine with MuJoCo C and NumPy (perception/observe_cpu.py), on the MJX
engine with JAX on its device (perception/observe.py). The result is one ``Batch`` of every
pass in order, its ``Observation`` and the seconds each part took.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import NamedTuple

import jax

from devjax.engine.backend import make_engine, resolve_backend
from devjax.engine.batch import Batch, Swipes
from devjax.perception.camera import CameraConfig
from devjax.perception.features import PerceptionConfig
from devjax.perception.observe import Observation, Observer
from devjax.perception.observe_cpu import CpuObserver
from devjax.world.scene import Scene, WorldConfig

Log = Callable[[str], None]


class Simulated(NamedTuple):
    """What ``simulate`` returns.

    Fields:
      batch: every pass's swipes and rollouts, in order (the first pass's N rows first).
      seen: what the camera saw of them (None when not perceived; ``visible`` None when
        only the features before and after were asked for).
      backend, backend_reason: the engine that ran, and why (``auto`` resolved).
      physics_s: wall time from building the engine to the end of the last pass
        (compilation included); first_pass_s: the same to the end of the first pass;
        perception_s: wall time of the perception pass.
    """

    batch: Batch
    seen: Observation | None
    backend: str
    backend_reason: str
    physics_s: float
    first_pass_s: float
    perception_s: float


class ChunkLog:
    """Reports finished engine chunks: to the progress bar each time, and as a log line (swipes
    done, seconds since the first chunk started, compiles included) at most every ``every_s``
    seconds and whenever all swipes expected so far are done (the end of each pass), so that
    a run cut off by a time limit still says how fast it went."""

    def __init__(self, bar, log: Log | None, label: str = "explore", every_s: float = 10.0):
        self.bar, self.log, self.label, self.every_s = bar, log, label, every_s
        self.t0 = self.last = time.perf_counter()
        self.done, self.total = 0, 0

    def expect(self, n: int) -> None:
        self.total += n
        if self.bar is not None:
            self.bar.total = self.total
            self.bar.refresh()

    def __call__(self, n: int) -> None:
        self.done += n
        if self.bar is not None:
            self.bar.update(n)
        now = time.perf_counter()
        if self.log is not None and (now - self.last >= self.every_s or self.done == self.total):
            self.last = now
            self.log(f"{self.label}: {self.done}/{self.total} swipes in {now - self.t0:.1f} s")


def simulate(
    world: WorldConfig,
    objects: Sequence[Scene],
    swipes: Swipes,
    *,
    backend: str = "auto",
    batch: int | None = None,
    nthread: int | None = None,
    devices: int | None = 1,
    settle_steps: int = 25,
    then: Callable[[Batch], Swipes | None] | None = None,
    camera: CameraConfig | None = None,
    perception: PerceptionConfig | None = None,
    visibility: bool = True,
    key: jax.Array | None = None,
    progress: bool = False,
    log: Log | None = None,
    label: str = "explore",
) -> Simulated:
    """Run ``swipes`` (and the second pass ``then`` makes of the first, if it makes one) and
    perceive them.

    Args:
      world, objects: the world and the object table the swipes' indices refer to.
      swipes: the first pass (N).
      backend: ``auto``, ``cpu``, ``mjx`` or ``mjx-warp``; batch: worlds per engine call
        and device (None: the engine's default); nthread: the CPU engine's threads (None:
        every core); devices: how many of JAX's devices the MJX engines and the JAX
        perception split a call's worlds over (1 by default, None: all;
        kernels/sharding.py).
      settle_steps: control intervals the scene settles after each swipe.
      then: ``f(first pass) -> Swipes or None``, a second pass run on the same engine.
      camera: the camera to perceive with (None: no perception, ``seen`` None);
        perception: the image pipeline; visibility: also render the T visibility frames
        of every execution (else only the features before and after); key: the PRNG key
        of the depth noise.
      progress: show a progress bar labelled ``label`` on a terminal (none where the output
        is a file: its redrawn lines would fill a log); log: gets a line every 10 s or so
        and after each pass.
    """
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(swipes), unit="swipe", desc=label, leave=False, disable=None)
    name, why = resolve_backend(backend)
    t0 = time.perf_counter()
    with make_engine(name, world, objects, batch=batch, nthread=nthread,
                     devices=devices) as engine:  # fmt: skip
        if name == "mjx-warp" and log is not None:  # what MJWarp does not apply, said once
            from devjax.engine.warp import fallbacks

            for line in fallbacks(world):
                log(f"{label}: mjx-warp: {line}")
        chunk_log = ChunkLog(bar, log, label)
        chunk_log.expect(len(swipes))
        passes = [engine.run(swipes, settle_steps=settle_steps, progress=chunk_log)]
        first_pass_s = time.perf_counter() - t0
        second = then(passes[0]) if then is not None else None
        if second is not None:
            chunk_log.expect(len(second))
            passes.append(engine.run(second, settle_steps=settle_steps, progress=chunk_log))
    physics_s = time.perf_counter() - t0
    if bar is not None:
        bar.close()
    done = passes[0] if len(passes) == 1 else Batch.concatenate(passes)
    seen, perception_s = None, 0.0
    if camera is not None:
        if key is None:
            raise ValueError("simulate: perceiving needs a PRNG key for the depth noise")
        t1 = time.perf_counter()
        if name == "cpu":
            observer = CpuObserver(world, objects, camera, perception, workers=nthread,
                                   visibility=visibility)  # fmt: skip
        else:
            observer = Observer(world, objects, camera, perception, visibility=visibility,
                                devices=devices)  # fmt: skip
        seen = observer.observe(done, key)
        perception_s = time.perf_counter() - t1
    return Simulated(done, seen, name, why, physics_s, first_pass_s, perception_s)
