"""Stage III in a run directory: what it writes, and its section of report.md.

stage3/imitations.json   one record per demonstration: its segmentation, the plan's steps
                         as executed, success and why it failed
stage3/examples.json     the first demonstration of each task and kind, for the figures
stage3/emulation.json    the goal-emulation study, one row per goal
stage3/sweep.json        the pause detector's sweep
stage3/oracle.json       the oracle's imitations (stage3.oracle_seeds > 0), as imitations.json
stage3/fig14-16.png, fig_sweep.png, fig_tolerance.png (success against the goal
                         tolerance, beside the task's outcome)
stage3/summary.json      ``Stage3Summary``: a function of config and seed
stage3/timings.json      the wall time of each part (s)
"""

from __future__ import annotations

from pathlib import Path

from devjax.run import figures
from devjax.run.rundir import RunDir, read_json, write_json
from devjax.run.stage2 import NAME as STAGE2
from devjax.stages.config import RunConfig
from devjax.stages.predictors import load_predictors
from devjax.stages.stage3.stage import Stage3Summary, run_stage3
from devjax.world.objects import get_object

NAME = "stage3"


def execute(cfg: RunConfig, run: RunDir, out: Path, log, progress: bool) -> Stage3Summary:
    """Run Stage III on the run's Stage II predictors and write its artifacts into ``out``."""
    if not run.is_complete(STAGE2):
        raise ValueError(
            f"stage 3 needs stage 2's predictors in {run.path}; run stages 1, 2 and 3 "
            "together (--stages 1,2,3) or stage 2 first"
        )
    d2 = run.stage_dir(STAGE2)
    executed = read_json(d2 / "executed.json")
    res = run_stage3(cfg, executed, load_predictors(d2), log)
    write_json(out / "imitations.json", res.records)
    write_json(out / "examples.json", res.examples)
    write_json(out / "emulation.json", res.emulation)
    write_json(out / "sweep.json", res.sweep)
    if res.oracle:
        write_json(out / "oracle.json", res.oracle)
    scenes = []
    for task in cfg.stage3.tasks:
        ex = [e for e in res.examples if e["task"] == task.name]
        sizes = [max(get_object(n).size[:2]) for n in task.objects]
        paths = {e["kind"]: e["true_path"] for e in ex}
        scenes.append({"name": task.name, "start": ex[0]["start"], "goal": ex[0]["goal"],
                       "sizes": sizes, "paths": paths})  # fmt: skip
    figures.task_scenes(scenes, out / "fig14.png")
    figures.speed_profiles(res.examples, out / "fig15.png", cfg.stage3.speed_threshold)
    figures.imitation_steps(res.examples, out / "fig16.png")
    if res.sweep:
        figures.pause_sweep(res.sweep, out / "fig_sweep.png")
    figures.tolerance_curves(res.summary.tasks, out / "fig_tolerance.png")
    write_json(out / "timings.json", res.seconds)
    write_json(out / "summary.json", res.summary.to_json())
    return res.summary


def load_summary(d: Path) -> Stage3Summary:
    """The summary of a complete Stage III folder."""
    return Stage3Summary.from_json(read_json(d / "summary.json"))


def _plan(steps: list[dict]) -> str:
    return (
        "; ".join(
            f"{s['primitive']} o{s['object']} end ({', '.join(f'{v:+.2f}' for v in s['end'])})"
            for s in steps
        )
        or "no step"
    )


def report(d: Path) -> list[str]:
    """Stage III's section of report.md, from its complete folder ``d``."""
    summary = load_summary(d)
    records = read_json(d / "imitations.json")
    examples = read_json(d / "examples.json")
    timings = read_json(d / "timings.json")
    done = read_json(d / "done.json")
    lines = [
        "## Stage III: imitation with motionese",
        "",
        f"{len(records)} demonstrations watched through the range camera and imitated in "
        f"the scene world, planned with the Stage II predictors of "
        f"{', '.join(summary.primitives)}; stage time {done['seconds']:.1f} s.",
        "",
        "Where the time went (s): "
        + ", ".join(f"{k.removesuffix('_s').replace('_', ' ')} {v:.1f}" for k, v in timings.items())
        + ".",
        "",
        "Success is the task's outcome as the paper judges it (the task config's "
        "`success`: within one object width of the demonstrated goal, and moved left, next "
        "to the other object or past it, the others kept; 95 % Wilson interval). The "
        "precise rate asks for the goal within `stage3.goal_tolerance` instead; the "
        "figure gives it at 1-10 cm.",
        "",
        "| task | demonstration | success | precise | median goal error | n | pause F1 | "
        "steps | why the failures failed |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for task, kinds in summary.tasks.items():
        for kind, r in kinds.items():
            why = ", ".join(f"{k} ({v})" for k, v in sorted(r["failures"].items())) or "-"
            lo, hi = r.get("success_ci95", (0.0, 1.0))
            med = r.get("goal_error_cm", {}).get("median", float("nan"))
            lines.append(f"| {task} | {kind} | {100 * r['success_rate']:.0f} % "
                         f"({100 * lo:.0f}-{100 * hi:.0f}) | "
                         f"{100 * r.get('precise_rate', r['success_rate']):.0f} % | "
                         f"{med:.1f} cm | {r['n']} | {r['f1']:.2f} | {r['steps']:.1f} | "
                         f"{why} |")  # fmt: skip
    if summary.oracle:
        lines += ["", "The oracle (the same subgoals, each step chosen by simulating every end "
                  "of the exhaustive grid from the true state: what the physics and the "
                  "primitives allow; stage3/oracle.json):", "",
                  "| task | demonstration | oracle success | precise | median goal error | n |",
                  "| --- | --- | --- | --- | --- | --- |"]  # fmt: skip
        for task, kinds in summary.oracle.items():
            for kind, r in kinds.items():
                lines.append(f"| {task} | {kind} | {100 * r['success_rate']:.0f} % | "
                             f"{100 * r['precise_rate']:.0f} % | "
                             f"{r['goal_error_cm']['median']:.1f} cm | {r['n']} |")  # fmt: skip
    pooled = summary.budget.get("all", {})
    if pooled:
        lines += ["", "The error budget per step type, every task's imitations together "
                  "(stage3/budget.py; medians, cm): the perceived outcome against the true one "
                  "(perception), the predicted against the perceived (prediction), the "
                  "predicted against the true (outcome), and that error's bias and spread:", "",
                  "| step | n | perception | prediction | outcome | bias | spread |",
                  "| --- | --- | --- | --- | --- | --- | --- |"]  # fmt: skip
        for t, b in pooled.items():
            lines.append(f"| {t} | {b['n']} | {b['perception_cm']:.1f} | "
                         f"{b['prediction_cm']:.1f} | {b['outcome_cm']:.1f} | "
                         f"{b['bias_cm']:.1f} | {b['spread_cm']:.1f} |")  # fmt: skip
    if (d / "fig_tolerance.png").exists():
        lines += ["", "![success against the goal tolerance](stage3/fig_tolerance.png)"]
    lines += ["", "![Fig. 14 analogue: the tasks](stage3/fig14.png)", "",
              "The plans of the first demonstration of each task and kind (primitive, object, "
              "end offset in m), as executed:", ""]  # fmt: skip
    for ex in examples:
        ok = "imitated" if ex["success"] else "failed"
        lines.append(f"- {ex['task']}, {ex['kind']} ({'/'.join(ex['subgoal_kinds'])}; {ok}): "
                     f"{_plan(ex['steps'])}")  # fmt: skip
    lines += ["", "![Fig. 15/16a analogue: speed, pauses, subgoals](stage3/fig15.png)", "",
              "![Fig. 16 analogue: the imitations step by step](stage3/fig16.png)", ""]  # fmt: skip
    emu = summary.emulation
    if emu:
        lines += [
            f"Goal emulation alone (eq. 7) on {emu['n']} held-out single-step goals, medians: "
            f"the grid's choice executes to {emu['grid_executed_cm']:.2f} cm of the goal "
            f"(predicted {emu['grid_predicted_cm']:.2f}), refined {emu['refined_executed_cm']:.2f}"
            f" (predicted {emu['refined_predicted_cm']:.2f}); the best end of the exhaustive "
            f"simulation {emu['exhaustive_executed_cm']:.2f} cm (stage3/emulation.json).",
            "",
        ]
    if (d / "sweep.json").exists() and read_json(d / "sweep.json"):
        sweep = read_json(d / "sweep.json")
        lines += ["The pause detector against depth noise, tremor and speed threshold "
                  "(motionese demonstrations with known pauses; mean boundary F1):", "",
                  "| depth noise (cm) | tremor (mm) | threshold (m/s) | F1 | pauses found |",
                  "| --- | --- | --- | --- | --- |"]  # fmt: skip
        for r in sweep:
            lines.append(f"| {100 * r['depth_noise']:.0f} | {1000 * r['tremor']:.0f} | "
                         f"{r['threshold']:.2f} | {r['f1']:.2f} | "
                         f"{r['pauses_found']:.1f} of {r['true_pauses']} |")  # fmt: skip
        lines += ["", "![pause sweep](stage3/fig_sweep.png)", ""]
    return lines
