"""One point of a sweep, as plain data, and what running it yields: its row of the
sweep's CSV (its overrides, then its stages' summary metrics).

``run_point`` is what every executor runs (executors.py): in this process for ``local``, as
a Ray task for ``ray``. Each point writes ``MARKER`` into its run directory (the sweep
invocation that started it, host, pid); a point that finds its own invocation's marker
there is a retry of a lost attempt and resumes from the last complete stage.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import socket
import uuid
from collections.abc import Callable
from pathlib import Path

from devjax.run import config, integrity, pipeline
from devjax.run.rundir import RunDir
from devjax.stages.config import RunConfig
from devjax.stages.stage1 import PAPER_KINDS, Stage1Summary
from devjax.stages.stage2 import Stage2Summary
from devjax.stages.stage3.stage import Stage3Summary


def text_of(v) -> str:
    """A value as the CSV and a run directory's name write it."""
    return "null" if v is None else str(v).lower() if isinstance(v, bool) else str(v)


def metrics(summaries: dict[int, object]) -> dict[str, object]:
    """The flat summary metrics of a run's stage summaries (``pipeline.run``'s)."""
    out: dict[str, object] = {}
    s1: Stage1Summary | None = summaries.get(1)
    if s1 is not None:
        out["stage1.n_primitives"] = s1.n_primitives
        out["stage1.kinds"] = " ".join(s1.kinds)
        out["stage1.paper_kinds"] = s1.kinds == PAPER_KINDS
        out["stage1.executions"] = s1.exploration["executions"]
        out["stage1.held_rate"] = s1.exploration.get("held_rate")
        out["stage1.touch"] = s1.touch
        agree = s1.exploration.get("pattern_agreement")
        out["stage1.pattern_agreement"] = None if agree is None else round(agree["share"], 4)
        for pat, count in s1.exploration["patterns"].items():
            out[f"stage1.pattern.{pat}"] = count
        for ch, c in s1.channels.items():
            out[f"stage1.{ch}.clusters"] = c.n_clusters
            out[f"stage1.{ch}.ari"] = round(c.ari, 4)
            out[f"stage1.{ch}.purity"] = round(c.purity, 4)
    s2: Stage2Summary | None = summaries.get(2)
    if s2 is not None:
        for b, v in s2.affordance_accuracy.items():
            out[f"stage2.{b}.affordance_accuracy"] = round(v, 4)
        for b, v in s2.effect_error_cm.items():
            out[f"stage2.{b}.effect_error_cm"] = round(v, 3)
    s3: Stage3Summary | None = summaries.get(3)
    if s3 is not None:
        for task, kinds in s3.tasks.items():
            for kind, r in kinds.items():
                out[f"stage3.{task}.{kind}.success_rate"] = round(r["success_rate"], 4)
                out[f"stage3.{task}.{kind}.f1"] = round(r["f1"], 4)
    s4: dict | None = summaries.get(4)
    if s4 is not None:
        for name, r in s4["rules"].items():
            out[f"teaching.{name}.succeeded"] = round(r["succeeded"] / max(r["tutors"], 1), 4)
            out[f"teaching.{name}.median_attempts"] = r["median_attempts"]
            out[f"teaching.{name}.median_appropriate"] = r["median_appropriate"]
            rate = r.get("appropriate_success")  # (absent in a study summarized before it)
            out[f"teaching.{name}.appropriate_success"] = None if rate is None else round(rate, 4)
            out[f"teaching.{name}.understood"] = round(len(r["understood_at"]) /
                                                       max(r["tutors"], 1), 4)  # fmt: skip
            out[f"teaching.{name}.median_understood"] = r["median_understood"]
    s5: dict | None = summaries.get(5)
    if s5 is not None:
        for rule in s5["rules"]:
            for name in s5["primitives"]:
                c = s5["curves"][rule]
                out[f"exploration.{rule}.{name}.affordance_accuracy"] = round(
                    c["affordance_accuracy"][name]["mean"][-1], 4)  # fmt: skip
                out[f"exploration.{rule}.{name}.effect_error_cm"] = round(
                    c["effect_error_cm"][name]["mean"][-1], 3)  # fmt: skip
                share = s5["reach"].get(rule, {}).get(name, {}).get("share_of_budget")
                out[f"exploration.{rule}.{name}.reaches_random"] = (
                    None if share is None else round(share, 4))  # fmt: skip
            out[f"exploration.{rule}.overhead"] = round(s5["overhead"][rule]["overhead"], 4)
    return out


def reuse_stages(src: Path, cfg: RunConfig, dest: Path, stages, log) -> None:
    """Copy ``src``'s complete, intact stages that ``dest`` (a run of ``cfg``) lacks and
    would compute the same, in order, stopping at the first that differs (later stages read
    it). ``dest`` is locked meanwhile, as a run that writes it is."""
    rd = RunDir(dest, config.to_dict(cfg), lock=True)
    try:
        for s in sorted(set(stages)):
            step = pipeline.STAGES[s]
            if rd.is_complete(step.name):
                continue
            folder = src / step.name
            try:
                record = json.loads((folder / integrity.DONE).read_text())
            except (OSError, ValueError):
                return
            if record.get("config") != rd.stage_digest(step.name):
                return
            damaged = integrity.damage(folder, record.get("artifacts", {}))
            if damaged:
                log(f"sweep: {step.name} of {src} not reused: {'; '.join(damaged)}")
                return
            shutil.rmtree(rd.stage_dir(step.name), ignore_errors=True)  # a damaged copy
            shutil.copytree(folder, rd.stage_dir(step.name))
            log(f"sweep: {step.name} reused from {src}")
    finally:
        rd.unlock()


# The marker a point leaves in its run directory (which sweep invocation, which worker).
MARKER = ".sweep-point.json"


@dataclasses.dataclass(frozen=True)
class Point:
    """One point of a sweep, as plain data (what a Ray task is sent).

    Fields:
      index, name: its place in the sweep and its run directory's name.
      overrides: its own overrides (key path -> value), the CSV's first columns.
      config: its resolved config (``config.to_dict``).
      run_dir: where it runs (absolute: workers elsewhere see the same path).
      stages, resume, force: as ``pipeline.run``'s.
      reuse: a run directory to copy complete stages from (``reuse_stages``).
      invocation: the sweep invocation's id (the marker's).
    """

    index: int
    name: str
    overrides: dict
    config: dict
    run_dir: str
    stages: tuple[int, ...]
    resume: bool
    force: bool
    reuse: str | None
    invocation: str


def new_invocation() -> str:
    """A fresh id for one call of ``sweep``: retried points know their own by it."""
    return uuid.uuid4().hex


def run_point(point: Point, log: Callable[[str], None] | None = None) -> dict:
    """Run one point (its stages, in its directory); returns its CSV row."""
    log = log or (lambda s: print(f"[{point.name}] {s}", flush=True))
    cfg = config.from_dict(RunConfig, point.config)
    out = Path(point.run_dir)
    retried = _marked_by(out, point.invocation)
    out.mkdir(parents=True, exist_ok=True)
    _mark(out, point.invocation)
    if retried:
        log("sweep: this point's earlier attempt was lost (its worker died): resuming it")
    if point.reuse is not None:
        reuse_stages(Path(point.reuse), cfg, out, point.stages, log)
    # Reused stages, and a lost attempt's complete stages, are resumed, not run again.
    summaries = pipeline.run(cfg, out, stages=point.stages, force=point.force, log=log,
                             resume=point.resume or retried or point.reuse is not None)  # fmt: skip
    return {"run": point.name, **{k: text_of(v) for k, v in point.overrides.items()},
            **metrics(summaries)}  # fmt: skip


def _marked_by(out: Path, invocation: str) -> bool:
    try:
        return json.loads((out / MARKER).read_text()).get("invocation") == invocation
    except (OSError, ValueError):
        return False


def _mark(out: Path, invocation: str) -> None:
    text = json.dumps({"invocation": invocation, "host": socket.gethostname(),
                       "pid": os.getpid()})  # fmt: skip
    tmp = out / f".{MARKER}.tmp-{os.getpid()}"
    tmp.write_text(text + "\n")
    os.replace(tmp, out / MARKER)
