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

from collections.abc import Callable, Sequence

from devjax.run.sweep_point import Point, run_point

EXECUTORS = ("local", "ray")
# Ray retries a task whose worker died this many times (a lost machine, a kill).
MAX_RETRIES = 3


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

        bar = tqdm(total=len(points), unit="run", desc="sweep", disable=None)
    rows = []
    for p in points:
        log(f"sweep: point {p.index + 1}/{len(points)}: {p.name}")
        rows.append(run_point(p, log))
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return rows


def import_ray():
    """Ray, or a ValueError saying how to install it (the ``ray`` extra). A sweep calls it
    before it writes anything."""
    try:
        import ray
    except ImportError:
        raise ValueError(
            "--executor ray needs Ray: pip install 'devjax[ray]' (or ray==2.60.0)"
        ) from None
    return ray


def run_ray(points: Sequence[Point], log: Callable[[str], None], progress: bool,
            address: str | None = None, workers: int | None = None) -> list[dict]:  # fmt: skip
    """Every point as a Ray task, on a local instance of ``workers`` CPUs (None: every
    core) or on the cluster at ``address``; the rows in the points' order."""
    ray = import_ray()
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

            bar = tqdm(total=len(points), unit="run", desc="sweep", disable=None)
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
