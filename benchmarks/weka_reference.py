"""Weka itself, as the reference for Stage I's clustering: the paper's tool (footnote 4).

Runs Debian's ``weka`` package (Java; ``apt-get install weka``, /usr/share/java/weka.jar)
on Stage I's compact tactile vectors and stores what it answered, so that the tests can
compare ``kernels.xmeans(criterion="weka")`` and ``kernels.em`` with Weka without Java:

    python benchmarks/weka_reference.py fixtures RUN_DIR [RUN_DIR ...] \
        [--weka-seeds 10 1 2 3 4] [--out tests/data/weka]

writes one ``<name>.npz`` per run directory (its ``stage1/explore/explore.npz``): the
clustered rows ``X`` (the non-diverged executions' ``tactile_compact``, float32), the
physics' ``pattern`` of each, and per Weka seed and setting the labels Weka gave
(``xmeans_default_s<seed>``: XMeans at its defaults; ``xmeans_i10_h20_s<seed>``: 10
iterations, at most 20 clusters; ``em_s<seed>``: EM with k by cross-validation), with
``weka.json`` beside them listing every k. Labels are read back through Weka's
``AddCluster`` filter, which clusters each training instance with the built model.

benchmarks/bench_xmeans_weka.py times Weka's XMeans against the kernel with these helpers.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

WEKA_JAR = Path("/usr/share/java/weka.jar")
XMEANS_DEFAULT = "weka.clusterers.XMeans -S {seed}"
XMEANS_I10_H20 = "weka.clusterers.XMeans -I 10 -H 20 -S {seed}"
EM_CV = "weka.clusterers.EM -N -1 -S {seed}"
SETTINGS = {"xmeans_default": XMEANS_DEFAULT, "xmeans_i10_h20": XMEANS_I10_H20, "em": EM_CV}


def java() -> str:
    """The java binary, or a clear error saying how to get Weka."""
    exe = shutil.which("java")
    if exe is None or not WEKA_JAR.exists():
        raise SystemExit(f"needs java and {WEKA_JAR}: apt-get install weka")
    return exe


def write_arff(X: np.ndarray, path: Path) -> None:
    """X (N, D) as an ARFF file of D numeric attributes a0..a{D-1}."""
    lines = ["@relation compact", ""]
    lines += [f"@attribute a{j} numeric" for j in range(X.shape[1])]
    lines += ["", "@data"]
    lines += [",".join(repr(float(v)) for v in row) for row in X]
    path.write_text("\n".join(lines) + "\n")


def weka_labels(X: np.ndarray, clusterer: str) -> np.ndarray:
    """(N,) int labels Weka's ``clusterer`` (class name and options) gives X's rows."""
    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp, "in.arff"), Path(tmp, "out.arff")
        write_arff(X, src)
        cmd = [java(), "-Xmx4g", "-cp", str(WEKA_JAR)]
        cmd += ["weka.filters.unsupervised.attribute.AddCluster", "-W", clusterer]
        cmd += ["-i", str(src), "-o", str(dst)]
        subprocess.run(cmd, check=True, capture_output=True, text=True)
        rows = dst.read_text().split("@data", 1)[1].split()
    return np.array([int(r.rsplit(",", 1)[1].removeprefix("cluster")) - 1 for r in rows])


def compact_rows(run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """A run's Stage I compact vectors (non-diverged, float32) and their physics patterns."""
    z = np.load(run_dir / "stage1" / "explore" / "explore.npz")
    ok = ~z["diverged"]
    return z["tactile_compact"][ok].astype(np.float32), z["pattern"][ok]


def fixtures(run_dirs: list[Path], weka_seeds: list[int], out: Path) -> dict:
    """Weka's labels for each run's compact vectors (module docstring); returns weka.json."""
    out.mkdir(parents=True, exist_ok=True)
    summary = {"weka_seeds": weka_seeds, "settings": SETTINGS, "datasets": {}}
    for run in run_dirs:
        X, pattern = compact_rows(run)
        name = run.name.replace("=", "")
        arrays = {"X": X, "pattern": pattern}
        ks = {}
        for setting, template in SETTINGS.items():
            for seed in weka_seeds:
                labels = weka_labels(X, template.format(seed=seed))
                arrays[f"{setting}_s{seed}"] = labels.astype(np.int8)
                ks[f"{setting}_s{seed}"] = int(len(np.unique(labels)))
        np.savez_compressed(out / f"{name}.npz", **arrays)
        summary["datasets"][name] = {"n": int(len(X)), "k": ks}
        print(name, {s: [ks[f"{s}_s{seed}"] for seed in weka_seeds] for s in SETTINGS})
    (out / "weka.json").write_text(json.dumps(summary, indent=1) + "\n")
    return summary


def resampled(X: np.ndarray, n: int, seed: int = 0) -> np.ndarray:
    """n rows drawn with replacement from X (a larger data set of the same vectors)."""
    return X[np.random.default_rng(seed).integers(0, len(X), n)]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    f = sub.add_parser("fixtures", help="store Weka's labels for runs' compact vectors")
    f.add_argument("runs", nargs="+", type=Path)
    f.add_argument("--weka-seeds", nargs="+", type=int, default=[10, 1, 2, 3, 4])
    f.add_argument("--out", type=Path, default=Path("tests/data/weka"))
    a = ap.parse_args(argv)
    fixtures(a.runs, a.weka_seeds, a.out)


if __name__ == "__main__":
    main()
