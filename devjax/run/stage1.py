"""Stage I in a run directory: what it writes, and its section of report.md.

stage1/explore/      the exploration dataset (explore.npz + explore.json)
stage1/primitives.json, table1.json, channels.json, clusters.npz (each channel's rows and
labels), criteria.json (with ``stage1.compare``: each channel by the uncapped criteria),
fig7.png, fig8.png, summary.json (``Stage1Summary``)
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from devjax.run import figures
from devjax.run.rundir import RunDir, read_json, write_json
from devjax.stages import dataset
from devjax.stages.config import CHANNELS, RunConfig
from devjax.stages.stage1 import Stage1Summary, kind_of, run_stage1, xmeans_options
from devjax.stages.stage1_active import active_swipes

NAME = "stage1"


def execute(cfg: RunConfig, run: RunDir, out: Path, log, progress: bool) -> Stage1Summary:
    """Run Stage I and write its artifacts into ``out`` (the stage's partial folder)."""
    del run  # Stage I reads nothing of earlier stages
    swipes = None
    if cfg.stage1.explore == "active":  # the swipes chosen in rounds first
        swipes, _ = active_swipes(cfg, log=log)
    res = run_stage1(cfg, log, progress, swipes)
    t0 = time.perf_counter()
    dataset.save(out / "explore", res.arrays, res.meta)
    log(f"stage 1: dataset written in {time.perf_counter() - t0:.1f} s")
    write_json(out / "primitives.json", res.primitives)
    write_json(out / "table1.json", res.table1)
    channels = {k: v.to_json() for k, v in res.channels.items()}
    clustering = {"primitive_channel": res.primitive_channel, "xmeans": xmeans_options(cfg.stage1)}
    write_json(out / "channels.json", {**clustering, **channels})
    if res.criteria:
        criteria = {ch: {c: v.to_json() for c, v in cs.items()} for ch, cs in res.criteria.items()}
        write_json(out / "criteria.json", criteria)
    np.savez_compressed(
        out / "clusters.npz",
        **{f"{k}_rows": np.asarray(c.rows, np.int32) for k, c in res.clusters.items()},
        **{f"{k}_labels": np.asarray(c.labels, np.int32) for k, c in res.clusters.items()},
    )
    t0 = time.perf_counter()
    figures.object_trajectories(res.arrays, out / "fig7.png")
    chosen = res.clusters[res.primitive_channel]
    figures.hand_trajectories(
        res.arrays, chosen.rows, chosen.labels, res.primitives, out / "fig8.png"
    )
    log(f"stage 1: figures 7 and 8 drawn in {time.perf_counter() - t0:.1f} s")
    summary = res.summary
    write_json(out / "summary.json", summary.to_json())
    return summary


def load_summary(d: Path) -> Stage1Summary:
    """The summary of a complete Stage I folder."""
    return Stage1Summary.from_json(read_json(d / "summary.json"))


def _grasp_lines(ex: dict) -> list[str]:
    """What became of the grasps (stages/grasp_outcomes.py), when the summary has it."""
    if "grasp_outcomes" not in ex:
        return []
    counts = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in ex["grasp_outcomes"].items() if v)
    rate = ex["held_rate"]
    held = "no reflex grasp" if rate is None else f"{100 * rate:.0f} % held to the end"
    return [
        "What became of the grasps, by the object's motion relative to the hand: "
        f"{counts}. Of the reflex's own grasps (no opening commanded): {held}.",
        "",
    ]


def _motion_lines(ex: dict) -> list[str]:
    """The patterns by the object's motion and their agreement with the touch bits'."""
    if "motion_patterns" not in ex:
        return []
    pats = ", ".join(f"{k} {v}" for k, v in ex["motion_patterns"].items())
    agree = ex["pattern_agreement"]
    off = ", ".join(
        f"{k.replace('->', ' read as ')} by motion {v}"
        for k, v in agree["pairs"].items()
        if k.split("->")[0] != k.split("->")[1]
    )
    return [
        f"The same patterns by the object's motion relative to the hand: {pats}; "
        f"{100 * agree['share']:.1f} % of executions agree"
        + (f" (touch pattern read as motion pattern: {off})." if off else "."),
        "",
    ]


def fmt_param(v) -> str:
    """A swipe parameter for the report: offsets (m) as [+x.xx, ...], -1 (never) as -1."""
    if isinstance(v, list):
        return "[" + ", ".join(f"{x:+.2f}" for x in v) + "]"
    return f"{v:+.2f}" if v != -1 else "-1"


# What the paper reports (Section IV-A, Table I): clusters per channel, and the primitives'
# parameters (offsets from the object centre in m; open and close as the paper prints them).
PAPER_CLUSTERS = {"visibility": 4, "position": 3, "compact": 4}
PAPER_TABLE1 = [
    ("push", "[-0.01, +0.01, -0.10]", "[+0.30, +0.07, +0.23]", "-1", "-1"),
    ("no-touch", "[-0.05, +0.08, -0.02]", "[-0.25, +0.19, -0.15]", "-1", "-1"),
    ("release", "[-0.03, +0.03, -0.02]", "[+0.04, +0.07, +0.05]", "[+0.03, +0.07, -0.01]",
     "[+0.07, +0.07, +0.01]"),
    ("grasp", "[-0.02, +0.02, -0.01]", "[-0.05, +0.06, +0.01]", "-1", "[+0.05, +0.07, -0.00]"),
]  # fmt: skip
COMPARED_NAMES = {
    "weka_i10_h20": "Weka, 10 rounds, at most 20",
    "bic_k20": "BIC, at most 20",
    "em": "EM, k by 10-fold CV",
}


def _clustering_sentence(opts: dict) -> str:
    """One sentence: how the X-means channels were clustered (channels.json's ``xmeans``,
    the ``kernels.xmeans`` options; a run from before it was written clustered by the BIC)."""
    crit, kmax = opts.get("criterion", "bic"), opts.get("kmax", 20)
    if crit == "weka":
        kmin = opts.get("kmin") or 2
        rounds = opts.get("max_rounds", 1)
        seed = opts.get("weka_seed")
        start = f"Weka's seed {seed}" if seed is not None else "draws from the run's seed"
        text = (
            f"X-means is Weka's XMeans (the paper's tool; kernels/xmeans_weka.py): {kmin} "
            f"start centres, {rounds} improve-structure round{'s' if rounds != 1 else ''}, "
            f"at most {kmax} clusters, {start}."
        )
        if (kmin, rounds, kmax) == (2, 1, 4):
            text += (
                " These are Weka's defaults, and the four primitives rest on them: four is "
                "Weka's cap, not a criterion's choice (the uncapped criteria below answer "
                "otherwise)."
            )
        return text
    return f"X-means with the `{crit}` criterion, at most {kmax} clusters."


def _criteria_lines(d: Path, channels: dict) -> list[str]:
    """The uncapped criteria beside the run's own clusters, per channel (criteria.json)."""
    if not (d / "criteria.json").exists():
        return []
    criteria = read_json(d / "criteria.json")
    names = [c for c in COMPARED_NAMES if any(c in v for v in criteria.values())]
    head = " | ".join(COMPARED_NAMES[c] for c in names)
    lines = [
        "What the uncapped criteria answer on the same vectors (clusters / ARI; the paper's "
        "counts beside them):",
        "",
        f"| channel | this run | {head} | paper |",
        "| --- | --- | " + "--- | " * len(names) + "--- |",
    ]
    for ch, scores in criteria.items():
        own = channels.get(ch, {})
        cells = [f"{scores[c]['n_clusters']} / {scores[c]['ari']:.2f}" for c in names]
        own_cell = f"{own['n_clusters']} / {own['ari']:.2f}" if own else "-"
        paper = PAPER_CLUSTERS.get(ch, "-")
        lines.append(f"| {ch} | {own_cell} | {' | '.join(cells)} | {paper} |")
    return [*lines, ""]


def report(d: Path) -> list[str]:
    """Stage I's section of report.md, from its complete folder ``d``."""
    summary = load_summary(d)
    table = read_json(d / "table1.json")
    channels = read_json(d / "channels.json")
    prims = read_json(d / "primitives.json")
    done = read_json(d / "done.json")
    ex = summary.exploration
    pats = ", ".join(f"{k} {v}" for k, v in ex["patterns"].items())
    lines = [
        "## Stage I: behaviour primitives",
        "",
        f"{ex['executions']} executions ({ex['diverged']} diverged, left out) on the "
        f"{summary.backend} engine in {done['seconds']:.1f} s. Touch sensed by "
        f"{summary.touch or 'force'}. Contact patterns from the touch bits: {pats}.",
        "",
        *_motion_lines(ex),
        *_grasp_lines(ex),
        _clustering_sentence(channels.get("xmeans", {})),
        "",
        "Clusters per channel (X-means; DTW: k-medoids, k by silhouette) and the "
        "adjusted Rand index and purity (the share of executions in a cluster whose most "
        "common pattern is theirs) against the physics' contact pattern:",
        "",
        "| channel | executions | clusters | ARI | purity |",
        "| --- | --- | --- | --- | --- |",
    ]
    for name in CHANNELS:
        if name not in channels:
            lines.append(f"| {name} | - | - | - | - |")
            continue
        c = channels[name]
        lines.append(
            f"| {name} | {c['n']} | {c['n_clusters']} | {c['ari']:.3f} | {c['purity']:.3f} |"
        )
    lines += ["", *_criteria_lines(d, channels)]
    lines += [
        f"Primitives from the `{channels['primitive_channel']}` clusters (Table I analogue; "
        "offsets in m from the object centre, close/open as trajectory fractions, -1 never; "
        "names read from each signature; the physics' patterns of the members beside them):",
        "",
        "| name | size | target | end | open | close | members' patterns |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row, p in zip(table, prims, strict=True):
        mix = ", ".join(f"{k} {v}" for k, v in p["physics_patterns"].items() if v)
        lines.append(
            f"| {row['name']} | {row['size']} | {fmt_param(row['target'])} | "
            f"{fmt_param(row['end'])} | {fmt_param(row['open'])} | {fmt_param(row['close'])} | "
            f"{mix} |"
        )
    distinct = sorted({kind_of(p["name"]) for p in prims})
    lines += [
        "",
        f"{len(prims)} primitives; the distinct kinds their signatures name: "
        f"{', '.join(distinct)}.",
        "",
        "The paper's Table I, beside it (offsets in m; its open and close as printed):",
        "",
        "| name | target | end | open | close |",
        "| --- | --- | --- | --- | --- |",
        *(f"| {' | '.join(row)} |" for row in PAPER_TABLE1),
        "",
        "![Fig. 7 analogue: object paths](stage1/fig7.png)",
        "",
        "![Fig. 8 analogue: hand paths by primitive](stage1/fig8.png)",
        "",
    ]
    return lines
