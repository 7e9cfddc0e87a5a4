"""Where a sweep's points run: ``local`` (this process, one point after another: the
default) or ``ray`` (one Ray task a point, on a local Ray instance or an existing cluster).

A point is plain data (``Point``: its overrides, resolved config, run directory and the
sweep's flags) and ``run_point`` runs it anywhere: the same function is the local loop's
body and the Ray task. Nothing here schedules, queues or retries by itself; Ray does:

- ``ray.init(num_cpus=workers)`` starts a local instance (as many points at once as
  workers, one CPU each); ``address`` joins a running cluster (``ray start --head`` on
  one machine, ``ray start --address HEAD:6379`` on the others), whose workers must have
  devjax installed and see the sweep directory at the same path (shared storage).
- A worker that dies mid-point (killed, its machine lost) is Ray's to retry
  (``max_retries``, for system failures; a point that raises is not retried: its error is
  the sweep's). The retried point resumes: every point writes a marker into its run
  directory naming the sweep invocation that started it, and a point that finds its own
  invocation's marker there continues from the last complete stage instead of starting
  over. So a killed worker loses at most the stage it was in, and never a point.
- A point whose run directory is complete is not run again when the sweep resumes
  (``--resume``: its stages are read back, as a local resume does).

docs/scale.md has the launch recipe for a cluster.
"""

from __future__ import annotations

import dataclasses
import json
import os
import socket
import uuid
from collections.abc import Callable, Sequence
from pathlib import Path

EXECUTORS = ("local", "ray")
# Ray retries a task whose worker died this many times (a lost machine, a kill).
MAX_RETRIES = 3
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
      reuse: a run directory to copy complete stages from (``sweep.reuse_stages``).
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
    from devjax.run import config, pipeline
    from devjax.run.sweep import metrics, reuse_stages, text_of
    from devjax.stages.config import RunConfig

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


def _worker_env() -> dict[str, str]:
    """What a worker process needs of the driver's settings: its JAX compilation cache
    (the directory, created where missing; shared storage shares the compiled programs)."""
    import jax

    path = jax.config.jax_compilation_cache_dir
    if not path:
        return {}
    return {"JAX_COMPILATION_CACHE_DIR": str(path),
            "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS":
                str(jax.config.jax_persistent_cache_min_compile_time_secs)}  # fmt: skip


def run_local(points: Sequence[Point], log: Callable[[str], None], progress: bool) -> list[dict]:
    """Every point in this process, in order."""
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(points), unit="run", desc="sweep")
    rows = []
    for p in points:
        log(f"sweep: point {p.index + 1}/{len(points)}: {p.name}")
        rows.append(run_point(p, log))
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return rows


def run_ray(points: Sequence[Point], log: Callable[[str], None], progress: bool,
            address: str | None = None, workers: int | None = None) -> list[dict]:  # fmt: skip
    """Every point as a Ray task, on a local instance of ``workers`` CPUs (None: every
    core) or on the cluster at ``address``; the rows in the points' order."""
    try:
        import ray
    except ImportError:
        raise ValueError(
            "--executor ray needs Ray: pip install 'devjax[ray]' (or ray==2.60.0)"
        ) from None
    started = not ray.is_initialized()
    if started:
        env = {"env_vars": _worker_env()}
        if address is not None:
            ray.init(address=address, log_to_driver=True, runtime_env=env)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=True,
                     runtime_env=env)  # fmt: skip
    try:
        task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(run_point)
        refs = {task.remote(p): p for p in points}
        cpus = ray.cluster_resources().get("CPU", 0)
        log(f"sweep: {len(points)} points sent to Ray ({address or 'a local instance'}, "
            f"{cpus:g} CPUs)")  # fmt: skip
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(points), unit="run", desc="sweep")
        rows: dict[int, dict] = {}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            p = refs[done[0]]
            try:
                rows[p.index] = ray.get(done[0])
            except ray.exceptions.RayTaskError as e:  # the point raised: the sweep fails
                for ref in pending:
                    ray.cancel(ref)
                log(f"sweep: point {p.index + 1}/{len(points)} failed: {p.name}")
                raise e.cause from None
            log(f"sweep: point {p.index + 1}/{len(points)} done: {p.name}")
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.close()
        return [rows[p.index] for p in points]
    finally:
        if started:
            ray.shutdown()
