"""Where a run's time went (``devjax run --profile``): profile.json and profile.pstats in
the run directory.

Two views, both of the one process (the perception pool's workers are seen as the time
the run waits on them):

- JAX's own compile events (``jax.monitoring``): per stage, the seconds spent tracing,
  lowering and compiling with XLA, the persistent cache's hits and what they cost to read,
  the functions compiled more than once (once per shape), and the devjax or kernels lines
  that asked for the compiles (the innermost on the stack), with their XLA seconds.
- cProfile's self time of every function, summed by where the function lives: MuJoCo C
  (physics), XLA (running compiled programs: JAX dispatch and execution), XLA's compiler,
  scikit-learn/libsvm, NumPy, matplotlib, waiting on worker processes or threads, and the
  Python of devjax and kernels itself. Self times are disjoint, so the categories add up
  to the profiled time.

profile.pstats opens with ``python -m pstats`` or snakeviz. The profiler itself slows the
Python-heavy parts (by roughly a tenth here); the stage times of an unprofiled run are in
each stage's timings.json and done.json.
"""

from __future__ import annotations

import cProfile
import pstats
import time
import traceback
from collections import Counter, defaultdict
from contextlib import contextmanager
from pathlib import Path

from devjax.run.rundir import write_json

_TRACE = "/jax/core/compile/jaxpr_trace_duration"
_LOWER = "/jax/core/compile/jaxpr_to_mlir_module_duration"
_COMPILE = "/jax/core/compile/backend_compile_duration"
_CACHE_READ = "/jax/compilation_cache/cache_retrieval_time_sec"
_EVENTS = {_TRACE: "trace_s", _LOWER: "lower_s", _COMPILE: "xla_compile_s",
           _CACHE_READ: "cache_read_s"}  # fmt: skip

# Where a function's self time goes, by the first rule its (file, name) matches. Builtins
# have file "~" and carry their module in the name ("<method 'rollout' of
# 'mujoco._rollout.Rollout' objects>").
_CATEGORIES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("physics (MuJoCo C)", ("mujoco._", "mujoco/", "mj_")),
    ("XLA compile", ("compile_and_load", "backend_compile", "_xla.Client", "serialize")),
    (
        "XLA run (dispatch, execution)",
        (
            "jaxlib",
            "_src/array.py:_value",  # a result read back: the wait for its execution
            "PjitFunction",
            "ArrayImpl",
            "xla_extension",
            "_single_device_array_to_np_array",
            "block_until_ready",
        ),
    ),
    ("JAX Python (tracing, dispatch)", ("/jax/",)),
    ("scikit-learn / libsvm", ("sklearn",)),
    (
        "waiting on workers",
        (
            "acquire",
            "'wait'",
            "select",
            "poll",
            "_recv",
            "recv_bytes",
            "'read' of 'posix",
            "posix.read",
        ),
    ),
    ("NumPy / SciPy", ("numpy", "scipy")),
    ("matplotlib / images", ("matplotlib", "PIL", "png")),
    ("devjax, kernels (Python)", ("/devjax/", "/kernels/")),
)


def _caller() -> str:
    """The innermost devjax or kernels line on the stack: what asked for a compile."""
    for frame in reversed(traceback.extract_stack()):
        f = frame.filename.replace("\\", "/")
        for root in ("/devjax/", "/kernels/"):
            if root in f and "/run/profile.py" not in f:
                return f"{root.strip('/')}/{f.split(root, 1)[1]}:{frame.lineno} ({frame.name})"
    return "elsewhere"


def _category(file: str, name: str) -> str:
    where = f"{file}:{name}"
    for cat, keys in _CATEGORIES:
        if any(k in where for k in keys):
            return cat
    return "other Python"


class RunProfile:
    """Collects a run's profile; ``stage(name)`` marks which stage the compile events
    belong to. Use as a context manager around the whole run."""

    def __init__(self) -> None:
        self._stage = "outside the stages"
        self._compile: dict[str, Counter] = defaultdict(Counter)
        self._compiled: dict[str, Counter] = defaultdict(Counter)  # per stage: fun -> count
        self._hits: Counter = Counter()
        self._callers: dict[str, Counter] = defaultdict(Counter)  # per stage: line -> s
        self._wall: dict[str, float] = {}
        self._prof = cProfile.Profile()
        self._t0 = 0.0

    def _on_duration(self, event: str, duration: float, **kw) -> None:
        key = _EVENTS.get(event)
        if key is None:
            return
        self._compile[self._stage][key] += duration
        if event == _COMPILE:
            self._compiled[self._stage][kw.get("fun_name", "?")] += 1
            self._callers[self._stage][_caller()] += duration
        if event == _CACHE_READ:
            self._hits[self._stage] += 1

    def __enter__(self) -> RunProfile:
        import jax.monitoring

        jax.monitoring.register_event_duration_secs_listener(self._on_duration)
        self._t0 = time.perf_counter()
        self._prof.enable()
        return self

    def __exit__(self, *exc) -> None:
        import jax.monitoring

        self._prof.disable()
        self._wall["total"] = time.perf_counter() - self._t0
        jax.monitoring.unregister_event_duration_listener(self._on_duration)

    @contextmanager
    def stage(self, name: str):
        before, self._stage = self._stage, name
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self._wall[name] = time.perf_counter() - t0
            self._stage = before

    def summary(self) -> dict:
        """The profile as JSON: wall seconds per stage, compile events per stage, self time
        per category, and the functions with the most self time."""
        stats = pstats.Stats(self._prof)
        by_cat: Counter = Counter()
        rows = []
        for (file, _line, name), (_cc, calls, tt, ct, _callers) in stats.stats.items():
            by_cat[_category(file, name)] += tt
            rows.append((tt, ct, calls, f"{Path(file).name}:{name}" if file != "~" else name))
        rows.sort(reverse=True)
        compile_ = {}
        for s, c in self._compile.items():
            again = {f: n for f, n in self._compiled[s].most_common() if n > 1}
            compile_[s] = {
                **{k: round(v, 2) for k, v in c.items()},
                "xla_compiles": sum(self._compiled[s].values()),
                "cache_hits": self._hits[s],
                "compiled_more_than_once": dict(list(again.items())[:15]),
                "compile_s_by_caller": {
                    k: round(v, 2) for k, v in self._callers[s].most_common(15)
                },  # fmt: skip
            }
        return {
            "wall_s": {k: round(v, 2) for k, v in self._wall.items()},
            "compile": compile_,
            "self_time_s": {k: round(v, 2) for k, v in by_cat.most_common()},
            "top_self_time": [
                {
                    "function": f,
                    "self_s": round(tt, 2),
                    "cumulative_s": round(ct, 2),
                    "calls": n,
                }  # fmt: skip
                for tt, ct, n, f in rows[:30]
            ],
        }

    def write(self, out: str | Path) -> dict:
        """profile.json and profile.pstats into the folder ``out``; returns the summary."""
        out = Path(out)
        s = self.summary()
        write_json(out / "profile.json", s)
        self._prof.dump_stats(str(out / "profile.pstats"))
        return s


def lines(s: dict) -> list[str]:
    """The profile's summary for the terminal."""
    tot = s["wall_s"].get("total", 0.0)
    out = [f"profile: {tot:.0f} s in all; by stage " + ", ".join(
        f"{k} {v:.0f} s" for k, v in s["wall_s"].items() if k != "total")]  # fmt: skip
    comp = {k: sum(c.get(x, 0.0) for x in ("trace_s", "lower_s", "xla_compile_s"))
            for k, c in s["compile"].items()}  # fmt: skip
    out.append("  compiling (trace + lower + XLA): " + ", ".join(
        f"{k} {v:.0f} s ({s['compile'][k]['xla_compiles']} programs, "
        f"{s['compile'][k]['cache_hits']} from the cache)" for k, v in comp.items()))  # fmt: skip
    out.append("  self time: " + ", ".join(f"{k} {v:.0f} s" for k, v in s["self_time_s"].items()
                                          if v >= 0.5))  # fmt: skip
    return out
