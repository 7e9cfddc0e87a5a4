"""The report's figures (matplotlib, PNG): the analogues of the paper's Figs. 7 and 8.

matplotlib is imported inside each function with the non-interactive Agg backend, so that
importing devjax never opens a display or costs matplotlib's start-up.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

# Fig. 7's colours: no touch, palm only, finger only, palm and finger.
CONTACT_COLOURS = ("0.6", "#ff3030", "#20a020", "#8b0000")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def object_trajectories(arrays: dict[str, np.ndarray], path: Path, n: int = 20) -> Path:
    """Fig. 7 analogue: top views (x, y) of the object's path in ``n`` sample executions,
    each step coloured by the contact then (gray none, red palm, green finger, dark red
    both), relative to the object's start. Positions are the simulator's, not perceived."""
    plt = _pyplot()
    ok = np.flatnonzero(~arrays["diverged"])
    pick = ok[np.linspace(0, len(ok) - 1, min(n, len(ok))).astype(int)] if len(ok) else ok
    cols = 5
    rows = max(1, -(-len(pick) // cols))
    fig, axes = plt.subplots(rows, cols, figsize=(2.4 * cols, 2.4 * rows), squeeze=False)
    for ax in axes.ravel():
        ax.set_axis_off()
    for ax, i in zip(axes.ravel(), pick, strict=False):
        xy = arrays["obj_traj"][i, :, :2] - arrays["origin"][i, :2]
        t = arrays["tactile"][i]
        code = t[:, 0].astype(int) + 2 * t[:, 1].astype(int)  # 0 none, 1 palm, 2 finger, 3 both
        ax.set_axis_on()
        ax.plot(xy[:, 0], xy[:, 1], color="0.85", lw=0.8, zorder=1)
        ax.scatter(xy[:, 0], xy[:, 1], c=[CONTACT_COLOURS[c] for c in code], s=5, zorder=2)
        grasp = arrays["close"][i] >= 0
        ax.set_title(f"{'GRASP' if grasp else 'NO-GRASP'} trial {i}", fontsize=8)
        ax.set_xlim(-0.25, 0.25)
        ax.set_ylim(-0.25, 0.25)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=6)
    fig.suptitle("Object paths, top view (m, from the start); gray none, red palm, "
                 "green finger, dark red both", fontsize=9)  # fmt: skip
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def hand_trajectories(
    arrays: dict[str, np.ndarray],
    rows: np.ndarray,
    labels: np.ndarray,
    primitives: list[dict],
    path: Path,
    per_panel: int = 40,
) -> Path:
    """Fig. 8 analogue: one panel per primitive (largest first) with the hand's paths (x, z
    relative to the object's start) of its members, palm contacts in red and finger
    contacts in blue."""
    plt = _pyplot()
    sizes = np.bincount(labels)
    order = np.argsort(-sizes, kind="stable")
    k = len(order)
    cols = min(4, k)
    nrow = -(-k // cols)
    fig, axes = plt.subplots(nrow, cols, figsize=(3.2 * cols, 2.8 * nrow), squeeze=False)
    for ax in axes.ravel():
        ax.set_axis_off()
    for ax, c, prim in zip(axes.ravel(), order, primitives, strict=False):
        ax.set_axis_on()
        for i in rows[labels == c][:per_panel]:
            h = arrays["hand_traj"][i] - arrays["origin"][i]
            t = arrays["tactile"][i]
            ax.plot(h[:, 0], h[:, 2], color="0.7", lw=0.6)
            ax.scatter(h[t[:, 0], 0], h[t[:, 0], 2], color="red", s=3, zorder=3)
            ax.scatter(h[t[:, 1], 0], h[t[:, 1], 2], color="blue", s=3, zorder=2)
        ax.set_title(f"{prim['name']} ({prim['size']})", fontsize=9)
        ax.set_xlabel("x (m)", fontsize=7)
        ax.set_ylabel("z (m)", fontsize=7)
        ax.tick_params(labelsize=6)
    fig.suptitle("Hand paths by primitive (side view, from the object); red palm, blue finger "
                 "contact", fontsize=9)  # fmt: skip
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
