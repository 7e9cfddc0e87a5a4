"""The report's figures (matplotlib, PNG): the analogues of the paper's Figs. 7, 8 and 11-13.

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


def _save(plt, fig, path: Path) -> Path:
    """Lay the figure out, write it as a PNG and free it."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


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
    return _save(plt, fig, path)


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
    return _save(plt, fig, path)


def learning_curves(curves: dict, path: Path, ylabel: str, title: str, percent: bool) -> Path:
    """Figs. 11 and 12 analogues: per primitive, the mean (bars) and standard deviation
    (error bars) over the splits against the number of training objects."""
    plt = _pyplot()
    names = [b for b, c in curves.items() if c["points"]]
    fig, axes = plt.subplots(1, max(1, len(names)), figsize=(3.6 * max(1, len(names)), 3.0),
                             squeeze=False)  # fmt: skip
    scale = 100.0 if percent else 1.0
    for ax, b in zip(axes[0], names, strict=False):
        pts = curves[b]["points"]
        x = np.arange(len(pts))
        ax.bar(x, [scale * p["mean"] for p in pts], yerr=[scale * p["std"] for p in pts],
               color="#4a78b0", capsize=3)  # fmt: skip
        ax.set_xticks(x, [str(p["train_objects"]) for p in pts])
        ax.set_xlabel("training objects")
        ax.set_ylabel(ylabel)
        ax.set_title(b, fontsize=10)
        if percent:
            ax.set_ylim(0, 100)
    fig.suptitle(title, fontsize=10)
    return _save(plt, fig, path)


def effect_study(study: dict, path: Path) -> Path:
    """Fig. 13 analogue: for each studied primitive, top view (first row): the object's
    start (red o), the predicted final positions (x) with the end offset drawn to each
    (arrows, scaled by 1/2), and what the physics did (gray dots), in metres from the start;
    side view (second row): the vertical displacement, predicted and simulated, against the
    end's height above the object's centre."""
    plt = _pyplot()
    names = list(study)
    cols = max(1, len(names))
    fig, axes = plt.subplots(2, cols, figsize=(4.2 * cols, 7.6), squeeze=False)
    for ax, side, b in zip(axes[0], axes[1], names, strict=False):
        s = study[b]
        pred = np.asarray(s["predicted"])
        meas = np.asarray(s["measured"], float)
        end = np.asarray(s["end_offset"])
        ax.plot(0, 0, "o", color="red", ms=9, mfc="none", mew=2)
        ax.plot(meas[:, 0], meas[:, 1], ".", color="0.6", ms=6, label="physics")
        ax.plot(pred[:, 0], pred[:, 1], "x", color="#1f4e8c", ms=6, label="predicted")
        tail = pred[:, :2] - 0.5 * end
        ax.quiver(tail[:, 0], tail[:, 1], 0.5 * end[:, 0], 0.5 * end[:, 1], angles="xy",
                  scale_units="xy", scale=1, color="#d07020", width=0.004)  # fmt: skip
        ax.set_aspect("equal")
        xy = np.r_[pred[:, :2].ravel(), meas[:, :2].ravel(), 0.0]
        lim = max(0.1, float(np.nanmax(np.abs(xy))) + 0.03)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_title(f"{b}: predicted displacement by end direction", fontsize=9)
        ax.set_xlabel("dx (m)")
        ax.set_ylabel("dy (m)")
        ax.legend(fontsize=7, loc="lower right")
        height = np.asarray(s.get("end_height", np.full(len(pred), np.nan)), float)
        side.plot(height, meas[:, 2], ".", color="0.6", ms=6, label="physics")
        side.plot(height, pred[:, 2], "x", color="#1f4e8c", ms=6, label="predicted")
        side.axhline(0.0, color="0.8", lw=0.8)
        side.set_title(f"{b}: vertical displacement by end height", fontsize=9)
        side.set_xlabel("end height above the object's centre (m)")
        side.set_ylabel("dz (m)")
        side.legend(fontsize=7)
    return _save(plt, fig, path)


def task_scenes(tasks: list[dict], path: Path) -> Path:
    """Fig. 14 analogue: each task's scene from above, the objects at the start (squares of
    their footprint), the moved object's goal (dashed) and the way the tutor took it (the
    first demonstration of each kind)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(tasks), figsize=(3.6 * len(tasks), 3.6), squeeze=False)
    for ax, t in zip(axes[0], tasks, strict=True):
        for k, (c, size) in enumerate(zip(t["start"], t["sizes"], strict=True)):
            ax.add_patch(plt.Rectangle((c[1] - size / 2, c[0] - size / 2), size, size,
                                       fc="#1f4e8c" if k == 0 else "0.6", alpha=0.6))  # fmt: skip
        g, size = t["goal"], t["sizes"][0]
        ax.add_patch(plt.Rectangle((g[1] - size / 2, g[0] - size / 2), size, size, fill=False,
                                   ls="--", ec="#1f4e8c"))  # fmt: skip
        for kind, p in t["paths"].items():
            p = np.asarray(p)
            ax.plot(p[:, 1], p[:, 0], lw=1, label=kind)
        ax.set_aspect("equal")
        ax.set_xlim(0.25, -0.25)  # the robot's left (+y) on the left, as it sees the table
        ax.set_ylim(-0.15, 0.2)
        ax.set_xlabel("y (m), robot's left <-")
        ax.set_ylabel("x (m), away from the robot")
        ax.set_title(t["name"], fontsize=9)
        ax.legend(fontsize=7)
    return _save(plt, fig, path)


def speed_profiles(examples: list[dict], path: Path, threshold: float) -> Path:
    """Fig. 16a/20 analogue: per example demonstration, the moving objects' smoothed speed,
    the detected pauses (shaded), the tutor's pauses (black bars) and the frames each
    subgoal state is taken from (markers)."""
    plt = _pyplot()
    n = len(examples)
    fig, axes = plt.subplots(n, 1, figsize=(7.5, 1.7 * n), squeeze=False, sharex=True)
    for ax, ex in zip(axes[:, 0], examples, strict=True):
        sp = np.asarray(ex["speed"])
        t = np.arange(len(sp)) * ex["dt"]
        ax.plot(t, sp, color="#1f4e8c", lw=1)
        ax.axhline(threshold, color="0.5", lw=0.8, ls=":")
        for a, b in ex["pauses"]:
            ax.axvspan(a, b, color="#20a020", alpha=0.25)
        for a, b in ex["true_pauses"]:
            ax.plot([a, b], [-0.01, -0.01], color="k", lw=3)
        for (a, b), kind in zip(ex["subgoal_frames"], ex["subgoal_kinds"], strict=True):
            mid = 0.5 * (a + b - 1) * ex["dt"]
            ax.plot(mid, 0.0, "v", color="#d07020" if kind in ("pause", "random") else "0.3")
        ok = "imitated" if ex["success"] else "failed"
        ax.set_title(f"{ex['task']}, {ex['kind']}: {ok}", fontsize=8)
        ax.set_ylabel("speed (m/s)", fontsize=7)
    axes[-1, 0].set_xlabel("time (s)")
    return _save(plt, fig, path)


def imitation_steps(examples: list[dict], path: Path) -> Path:
    """Fig. 16b-f analogue: per example, the moved object's demonstrated path and where the
    robot's steps left each object (numbered), from the side (y, z) and from above (y, x)."""
    plt = _pyplot()
    n = len(examples)
    fig, axes = plt.subplots(n, 2, figsize=(8.0, 2.6 * n), squeeze=False)
    for (side, top), ex in zip(axes, examples, strict=True):
        demo = np.asarray(ex["true_path"])
        start = np.asarray(ex["start"])
        for ax, (i, j) in ((side, (1, 2)), (top, (1, 0))):
            ax.plot(demo[:, i], demo[:, j], color="0.7", lw=1, label="demonstrated")
            ax.plot(start[:, i], start[:, j], "s", color="0.4", mfc="none")
            for s, st in enumerate(ex["steps"], 1):
                p = np.asarray(st["truth_after"])
                ax.plot(p[0, i], p[0, j], "o", color="#1f4e8c", ms=4)
                ax.annotate(f"{s} {st['primitive']}", (p[0, i], p[0, j]), fontsize=6)
                if len(p) > 1:
                    ax.plot(p[1:, i], p[1:, j], "x", color="#d07020", ms=4)
            ax.invert_xaxis()
        side.set_ylabel("z (m)")
        top.set_ylabel("x (m)")
        ok = "imitated" if ex["success"] else "failed"
        side.set_title(f"{ex['task']}, {ex['kind']}: {ok} (side)", fontsize=8)
        top.set_title("from above (o moved object, x the others)", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("y (m)")
    return _save(plt, fig, path)


def pause_sweep(rows: list[dict], path: Path) -> Path:
    """The pause detector's boundary F1 against the speed threshold, per depth noise
    (panels) and tremor (lines)."""
    plt = _pyplot()
    noises = sorted({r["depth_noise"] for r in rows})
    fig, axes = plt.subplots(1, len(noises), figsize=(3.4 * len(noises), 3.0), squeeze=False)
    for ax, noise in zip(axes[0], noises, strict=True):
        for tremor in sorted({r["tremor"] for r in rows}):
            pts = sorted((r["threshold"], r["f1"]) for r in rows
                         if r["depth_noise"] == noise and r["tremor"] == tremor)  # fmt: skip
            ax.plot(*zip(*pts, strict=True), "o-", label=f"tremor {1000 * tremor:.0f} mm")
        ax.set_ylim(-0.05, 1.05)
        ax.set_xscale("log")
        ax.set_title(f"depth noise {100 * noise:.0f} cm", fontsize=9)
        ax.set_xlabel("speed threshold (m/s)")
        ax.set_ylabel("boundary F1")
        ax.legend(fontsize=7)
    return _save(plt, fig, path)


def tolerance_curves(tasks: dict, path: Path) -> Path:
    """Per task (panels) and kind (lines): the rate at which the moved object ends within a
    tolerance of 1-10 cm of the demonstrated goal, the other objects kept (the precise
    view), with the task's outcome rate (the paper's judgement) as a dashed line."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(tasks), figsize=(3.4 * len(tasks), 3.0), squeeze=False)
    for ax, (task, kinds) in zip(axes[0], tasks.items(), strict=True):
        for kind, r in kinds.items():
            (line,) = ax.plot(r["tolerances_cm"], r["rate_by_tolerance"], "o-", ms=3,
                              label=f"{kind} (n {r['n']})")  # fmt: skip
            ax.axhline(r["success_rate"], ls="--", lw=1, color=line.get_color())
        ax.set_ylim(-0.05, 1.05)
        ax.set_title(f"{task} (dashed: the task's outcome)", fontsize=9)
        ax.set_xlabel("goal tolerance (cm)")
        ax.set_ylabel("success rate")
        ax.legend(fontsize=7)
    return _save(plt, fig, path)


def teaching_trends(summary: dict, path: Path) -> Path:
    """Figs. 17-20 analogues: per attempt, the median duration, median curvature, mean
    number of detected pauses and their median length, one line per tutor rule."""
    plt = _pyplot()
    panels = [("duration_s", "duration (s)", "Fig. 17: duration"),
              ("curvature", "median curvature (1/m)", "Fig. 19: curvature"),
              ("pauses", "detected pauses", "Fig. 20: pauses"),
              ("pause_s", "pause length (s)", "Fig. 20: pause length")]  # fmt: skip
    fig, axes = plt.subplots(1, 4, figsize=(14, 3.2))
    for ax, (key, ylabel, title) in zip(axes, panels, strict=True):
        for name, r in summary["rules"].items():
            pts = [(int(k), v[key]) for k, v in r["per_attempt"].items() if v[key] is not None]
            if pts:
                ax.plot(*zip(*pts, strict=True), "o-", ms=3, label=name)
        ax.set_xlabel("attempt")
        ax.set_ylabel(ylabel)
        ax.set_title(title, fontsize=9)
        if ax.lines:
            ax.legend(fontsize=7)
    return _save(plt, fig, path)


def attempts_to_success(summary: dict, path: Path) -> Path:
    """Per tutor rule, the attempts each tutor needed (those that never succeeded at the
    budget's right), beside the paper's three tutors."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 3.2))
    budget = summary["budget"]
    bins = np.arange(0.5, budget + 2.5)
    data = []
    for r in summary["rules"].values():
        failed = r["tutors"] - r["succeeded"]
        data.append(np.r_[np.asarray(r["attempts_to_success"], float), np.full(failed, budget + 1)])
    ax.hist(data, bins=bins, label=list(summary["rules"]))
    for a in summary["paper_attempts"]:
        ax.axvline(a, color="k", ls="--", lw=0.8)
    ax.set_xlabel(f"attempts to success ({budget + 1}: not within the budget; dashed: paper)")
    ax.set_ylabel("tutors")
    ax.legend(fontsize=7)
    return _save(plt, fig, path)


def exploration_curves(summary: dict, path: Path) -> Path:
    """The exploration study's learning curves in executions: per primitive (columns) the
    affordance accuracy and the effect error on held-out objects (rows), one line per rule
    (the mean over seeds) with its 95 % interval shaded."""
    plt = _pyplot()
    names, x = summary["primitives"], summary["executions"]
    fig, axes = plt.subplots(2, len(names), figsize=(4.2 * len(names), 6.4), squeeze=False)
    for row, (metric, label) in enumerate((("affordance_accuracy", "accuracy (%)"),
                                           ("effect_error_cm", "effect error (cm)"))):  # fmt: skip
        for col, name in enumerate(names):
            ax = axes[row, col]
            scale = 100.0 if metric == "affordance_accuracy" else 1.0
            for rule in summary["rules"]:
                c = summary["curves"][rule][metric][name]
                mean = np.asarray(c["mean"], float) * scale
                ax.plot(x, mean, label=rule, lw=1.6 if rule == "random" else 1.1,
                        color="k" if rule == "random" else None)  # fmt: skip
                ax.fill_between(x, np.asarray(c["low"], float) * scale,
                                np.asarray(c["high"], float) * scale, alpha=0.12)  # fmt: skip
            ax.set_title(f"{name}")
            ax.set_xlabel("executions")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"Exploration on held-out objects ({summary['seeds']} seeds, mean and 95 % "
                 f"interval)")  # fmt: skip
    return _save(plt, fig, path)


def exploration_stage1(stage1: dict, path: Path) -> Path:
    """Stage I's exploration study: per rule, the share of seeds whose clusters name the
    paper's four kinds after each round, against the swipes so far."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.2, 3.4))
    for rule, r in stage1["rules"].items():
        ax.plot(r["swipes"], 100 * np.asarray(r["share_with_four"]), marker="o", label=rule,
                color="k" if rule == "random" else None)  # fmt: skip
    ax.set_xlabel("swipes")
    ax.set_ylabel("seeds with the four kinds (%)")
    ax.set_ylim(-5, 105)
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title("Stage I: when the primitives appear")
    return _save(plt, fig, path)
