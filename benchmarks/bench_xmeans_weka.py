"""Weka-criterion X-means (kernels.xmeans, criterion "weka") against Weka's XMeans in Java.

  python benchmarks/bench_xmeans_weka.py [--sizes 10000 100000] [--repeats 3]
      [--source tests/data/weka/000_seed0.npz] [--no-write]

Data: Stage I's compact tactile vectors (the stored paper-configuration data set of seed 0,
79 executions) resampled with replacement to N rows: the vectors Stage I clusters, at the
sizes of a large exploration. Both at Weka's defaults (2 start centres, one round, at most
4 clusters). JAX: the first call (compile included) on its own, then the median of
``--repeats`` calls from new keys, each ending in ``block_until_ready``. Weka: 3.6.14
(Debian's ``weka``), ``buildClusterer`` timed inside one JVM by benchmarks/
WekaXMeansTimer.java (compiled here with javac), one warm-up build, then the median of
``--repeats`` builds; loading the ARFF file is outside the clock. Writes
benchmarks/results/bench_xmeans_weka-*.json (and regenerates RESULTS.md's summary).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import jax
import numpy as np
from weka_reference import WEKA_JAR, resampled, write_arff

import _results
from kernels import xmeans

HERE = Path(__file__).parent


def time_jax(X: np.ndarray, repeats: int) -> dict:
    t0 = time.perf_counter()
    r = xmeans(X, jax.random.key(0), criterion="weka")
    jax.block_until_ready(r)
    first = time.perf_counter() - t0
    walls, ks = [], []
    for i in range(repeats):
        t0 = time.perf_counter()
        r = xmeans(X, jax.random.key(i + 1), criterion="weka")
        jax.block_until_ready(r)
        walls.append(time.perf_counter() - t0)
        ks.append(int(r.n_clusters))
    wall = float(np.median(walls))
    return {"wall_s": wall, "first_call_s": first, "compile_s": first - wall, "k": ks}


def time_weka(X: np.ndarray, repeats: int, classes: Path) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        arff = Path(tmp, "x.arff")
        write_arff(X, arff)
        cp = f"{WEKA_JAR}:{classes}"
        cmd = ["java", "-Xmx8g", "-cp", cp, "WekaXMeansTimer", str(arff), str(repeats), "-S", "10"]
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.split("\n")
    builds = [line.split() for line in out if line.strip()]
    secs = [float(b[0]) for b in builds[1:]]  # the first build warms the JIT up
    return {"wall_s": float(np.median(secs)), "warmup_s": float(builds[0][0]),
            "k": [int(b[1]) for b in builds[1:]]}  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--source", type=Path, default=HERE.parent / "tests/data/weka/000_seed0.npz")
    p.add_argument("--no-write", action="store_true")
    a = p.parse_args()
    if shutil.which("javac") is None or not WEKA_JAR.exists():
        raise SystemExit(f"needs javac and {WEKA_JAR}: apt-get install weka default-jdk")
    base = np.load(a.source)["X"].astype(np.float32)
    runs, rows = [], []
    with tempfile.TemporaryDirectory() as classes:
        src = HERE / "WekaXMeansTimer.java"
        subprocess.run(["javac", "-cp", str(WEKA_JAR), "-d", classes, str(src)], check=True)
        for n in a.sizes:
            X = resampled(base, n)
            res = {"n": n, "d": X.shape[1], "jax": time_jax(X, a.repeats),
                   "weka": time_weka(X, a.repeats, Path(classes))}  # fmt: skip
            ratio = res["weka"]["wall_s"] / res["jax"]["wall_s"]
            print(f"N {n:7d}  jax {res['jax']['wall_s']:.4f} s (first call "
                  f"{res['jax']['first_call_s']:.2f} s, k {res['jax']['k']})  weka "
                  f"{res['weka']['wall_s']:.4f} s (k {res['weka']['k']})  x{ratio:.1f}",
                  flush=True)  # fmt: skip
            rows.append((f"Weka X-means speed-up over Weka (N={n})", f"{ratio:.1f}", str(n)))
            runs.append(res)
    if not a.no_write:
        payload = {"device": jax.devices()[0].device_kind, "source": str(a.source), "runs": runs}
        print(_results.write("bench_xmeans_weka", payload, rows))


if __name__ == "__main__":
    main()
