"""Independent jitted calls side by side, in threads: their compiles overlap.

On a cold compilation cache most of Stage I is XLA compiling (docs/run-time.md: 71 s of
its 98 s profiled), one large program per channel and criterion, each compiled on one
core. XLA compiles, and runs, without Python's GIL, so calls that share nothing compile at
once on every core. Each call's result is its own, the same as in a loop (the tests
compare): only the wall time changes. JAX's x64 switch and its other config contexts are
per thread (kernels.em's ``enable_x64`` stays inside its call).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

T = TypeVar("T")


def map_in_threads(calls: Sequence[Callable[[], T]], workers: int | None = None) -> list[T]:
    """The results of the argument-free ``calls``, in their order, run ``workers`` at a
    time (default: the machine's cores); the first exception raised is re-raised."""
    workers = max(1, min(len(calls), workers or os.cpu_count() or 1))
    if workers == 1:
        return [c() for c in calls]
    with ThreadPoolExecutor(workers) as pool:
        return [f.result() for f in [pool.submit(c) for c in calls]]
