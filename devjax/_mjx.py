"""MJX (``mujoco.mjx``), imported without its missing-Warp lines.

mujoco-mjx 3.17 tries its optional Warp implementation at import and, where the ``warp``
package is absent (devjax uses MJX's JAX implementation; Warp is an extra), prints
"Failed to import warp: No module named 'warp'" and the same for ``mujoco_warp`` on
stdout, once in every process that imports it. A user reads that as an error (issue 50).
Every devjax module imports MJX from here: those two lines, exactly, are dropped; anything
else MJX prints at import (Warp present but broken, say) is passed on.
"""

from __future__ import annotations

import contextlib
import io
import sys

# What MJX prints when Warp is simply not installed (mujoco/mjx/warp/__init__.py).
MISSING_WARP = (
    "Failed to import warp: No module named 'warp'",
    "Failed to import mujoco_warp: No module named 'warp'",
)


def _import_quietly():
    if "mujoco.mjx" in sys.modules:
        return sys.modules["mujoco.mjx"]
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        import mujoco.mjx as module
    for line in printed.getvalue().splitlines():
        if line not in MISSING_WARP:
            print(line)
    return module


mjx = _import_quietly()
