"""What a run found, in a few lines for the terminal (``devjax run``'s last lines, before
the report's path; ``--quiet`` leaves them out): per stage the figure a reader checks
first. The stages' own reports (report.md) hold the rest.

- Stage I: the primitives and how many swipes each holds.
- Stage II: per primitive, the affordance accuracy and the effect error on unseen objects
  (in the hand too, where the run executed in-hand steps).
- Stage III: per task, the success rate (the task's outcome) of each kind of
  demonstration, and how many it imitated.
- Teaching: per tutor rule, how many tutors succeeded and the median attempts to success,
  beside the paper's.
"""

from __future__ import annotations

from pathlib import Path

from devjax.run.rundir import read_json


def _stage1(d: Path, s) -> list[str]:
    prims = read_json(d / "primitives.json")
    sizes = ", ".join(f"{p['name']} {p['size']}" for p in prims)
    return [f"Stage I    {s.n_primitives} primitives (swipes each): {sizes}"]


def _stage2(d: Path, s) -> list[str]:
    held = s.in_hand_effect_error_cm or {}
    cells = []
    for b, acc in s.affordance_accuracy.items():
        cell = f"{b} {100 * acc:.0f} % / {s.effect_error_cm[b]:.1f} cm"
        if b in held:
            cell += f" (in the hand {held[b]:.1f} cm)"
        cells.append(cell)
    return [
        f"Stage II   affordance accuracy / effect error on {s.test_objects} unseen objects: "
        + ", ".join(cells)
    ]


def _stage3(d: Path, s) -> list[str]:
    lines = ["Stage III  success (the task's outcome):"]
    for task, kinds in s.tasks.items():
        cells = [f"{kind} {100 * r['success_rate']:.0f} % of {r['n']}" for kind, r in kinds.items()]
        lines.append(f"             {task}: " + ", ".join(cells))
    return lines


def _teaching(d: Path, s: dict) -> list[str]:
    cells = []
    for name, r in s["rules"].items():
        median = r["median_attempts"]
        at = "beyond the budget" if median is None else f"median {median} attempts"
        cells.append(f"{name} {r['succeeded']} of {r['tutors']} ({at})")
    paper = "/".join(str(a) for a in s["paper_attempts"])
    return [f"Teaching   tutors who succeeded: {', '.join(cells)}; the paper's: {paper} attempts"]


PARTS = {1: ("stage1", _stage1), 2: ("stage2", _stage2), 3: ("stage3", _stage3),
         4: ("teaching", _teaching)}  # fmt: skip


def headline(out: str | Path, summaries: dict[int, object]) -> list[str]:
    """The lines for the stages of ``summaries`` (``pipeline.run``'s), in stage order."""
    lines = []
    for s in sorted(summaries):
        if s in PARTS:
            folder, part = PARTS[s]
            lines += part(Path(out) / folder, summaries[s])
    return lines
