"""A run's rerun recording (``devjax run --record``): each complete stage recorded from its
artifacts into ``DIR/recording/<stage>.rrd``, the parts merged into ``DIR/recording.rrd``.

  DIR/recording/stage1.rrd, stage1.json   a stage's recording and what it holds: the
                                          done.json it was made from, the settings, the
                                          counts, the seconds it took and its size
  DIR/recording.rrd                       every recorded stage, one recording each

A part is made again only when its stage ran again (its done.json changed) or the
settings changed; a resumed run with ``--record`` records what is missing. The recording
is not part of the run's identity (rundir.VIEW_ONLY).
"""

from __future__ import annotations

import dataclasses
import hashlib
import time
from collections.abc import Callable
from pathlib import Path

from devjax.run import stage1, stage2, stage3
from devjax.run.rundir import RunDir, read_json, write_json
from devjax.stages.config import RunConfig

FOLDER = "recording"
FILE = "recording.rrd"
PARTS = {  # stage folder -> the recording's name
    stage1.NAME: "Stage I: behaviour primitives",
    stage2.NAME: "Stage II: affordances and effects",
    stage3.NAME: "Stage III: imitation",
}


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def record(cfg: RunConfig, rd: RunDir, log: Callable[[str], None] = print) -> dict | None:
    """Record every complete stage of ``rd`` that has no current part; merge the parts.
    Returns the recording's info (also ``DIR/recording/recording.json``), None when
    recording is off or no stage is complete."""
    if not cfg.record.enabled:
        return None
    # Imported here: with recording off, nothing of rerun or the recorders is loaded.
    from devjax.record import stage1 as record1
    from devjax.record import stage2 as record2
    from devjax.record import stage3 as record3
    from devjax.record.stream import application_id, merge, recording

    recorders = {stage1.NAME: record1, stage2.NAME: record2, stage3.NAME: record3}
    folder = rd.path / FOLDER
    folder.mkdir(exist_ok=True)
    settings = dataclasses.asdict(cfg.record)
    app = application_id(rd.path)
    parts, stages = [], {}
    for name, title in PARTS.items():
        if not rd.is_complete(name):
            continue
        part, meta = folder / f"{name}.rrd", folder / f"{name}.json"
        done = _digest(rd.stage_dir(name) / "done.json")
        info = read_json(meta) if meta.exists() and part.exists() else None
        if info is None or info.get("done") != done or info.get("settings") != settings:
            recorder = recorders[name]
            t0 = time.perf_counter()
            with recording(part, app, name, title) as rec:
                rec.send_blueprint(recorder.blueprint())
                counts = recorder.record(rec, cfg, rd.stage_dir(name), cfg.record)
            seconds = time.perf_counter() - t0
            info = {"done": done, "settings": settings, "counts": counts, "seconds": seconds,
                    "bytes": part.stat().st_size}  # fmt: skip
            write_json(meta, info)
            log(f"recording: {name} in {seconds:.1f} s ({part.stat().st_size / 1e6:.1f} MB)")
        parts.append(part)
        stages[name] = info
    if not parts:
        return None
    t0 = time.perf_counter()
    out = merge(parts, rd.path / FILE)
    summary = {"application_id": app, "file": FILE, "stages": stages,
               "merge_s": time.perf_counter() - t0, "bytes": out.stat().st_size}  # fmt: skip
    write_json(folder / "recording.json", summary)
    log(f"recording: {out} ({summary['bytes'] / 1e6:.1f} MB); open it with `devjax view {rd.path}`")
    return summary


def report(rd: RunDir) -> list[str]:
    """The recording's lines of report.md (none without a recording)."""
    path = rd.path / FOLDER / "recording.json"
    if not path.exists() or not (rd.path / FILE).exists():
        return []
    info = read_json(path)
    lines = ["## Recording", "",
             f"`{FILE}` ({info['bytes'] / 1e6:.1f} MB, application id `{info['application_id']}`"
             f"): open it with `devjax view {rd.path}` (`--web` for the web viewer).", "",
             "| stage | logged | seconds | MB |", "| --- | --- | --- | --- |"]  # fmt: skip
    for name, s in info["stages"].items():
        counts = ", ".join(f"{k} {v}" for k, v in s["counts"].items())
        lines.append(f"| {name} | {counts} | {s['seconds']:.1f} | {s['bytes'] / 1e6:.1f} |")
    lines += ["", f"Merged in {info['merge_s']:.1f} s. Recording runs after the stages, from "
              "their artifacts: the stages' own times above do not include it.", ""]  # fmt: skip
    return lines
