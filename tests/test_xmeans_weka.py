"""Weka's XMeans (criterion "weka") against Weka itself, on stored Stage I data.

tests/data/weka/ holds, for the compact tactile vectors of ten Stage I runs (the paper
configuration, seeds 0-9), the labels Debian's Weka 3.6.14 gave at five of its seeds
(benchmarks/weka_reference.py wrote them; CI needs no Java). Two claims:

- **Replayed, the same run.** With Weka's own ``java.util.Random`` draws
  (kernels/java_random.py) the kernel gives Weka's labels, at its defaults and with 10
  rounds and at most 20 clusters: ARI >= EXACT_ARI on every data set and seed.
- **Drawn by JAX, the same distribution.** From JAX keys, the k over many starts is
  distributed as Weka's k over its seeds (total variation <= K_TV, pooled over the data
  sets), and a start that finds Weka's k finds Weka's clustering (median ARI >=
  SAME_K_ARI against the Weka run of that data set and k that it matches best).
"""

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from sklearn.metrics import adjusted_rand_score

from kernels import xmeans
from kernels.java_random import JavaRandom, weka_xmeans_draws
from kernels.xmeans_weka import weka_xmeans

DATA = Path(__file__).parent / "data" / "weka"
EXACT_ARI = 0.999  # the same partition (float32 against Java's double: no tie fell apart)
K_TV = 0.2  # total variation between the k distributions (50 Weka runs: its noise ~0.1)
SAME_K_ARI = 0.9
PAD = 96  # every data set padded to one size (weight 0): one compilation serves all
SETTINGS = {"xmeans_default": (4, 1), "xmeans_i10_h20": (20, 10)}  # kmax, max_rounds


@pytest.fixture(scope="module")
def weka():
    meta = json.loads((DATA / "weka.json").read_text())
    sets = {name: dict(np.load(DATA / f"{name}.npz")) for name in meta["datasets"]}
    return meta["weka_seeds"], sets


def _padded(X):
    n = len(X)
    Xp = np.zeros((PAD, X.shape[1]), np.float32)
    Xp[:n] = X
    return Xp, (np.arange(PAD) < n).astype(np.float32)


def _k(labels):
    return len(np.unique(labels))


def test_java_random_matches_java():
    # java.util.Random(42): nextInt() -1170105035, nextDouble() after it 0.05466526274716077
    # (the values Java 17 prints).
    r = JavaRandom(42)
    assert r.next_int() == -1170105035
    assert r.next_double() == pytest.approx(0.05466526274716077, abs=1e-16)


@pytest.mark.parametrize("setting", list(SETTINGS))
def test_replayed_draws_give_wekas_labels(weka, setting):
    seeds, sets = weka
    kmax, rounds = SETTINGS[setting]
    rows, cases = [], []
    for name, d in sets.items():
        Xp, w = _padded(d["X"])
        for seed in seeds:
            start, stream = weka_xmeans_draws(seed, len(d["X"]), 2, rounds * kmax, 16)
            rows.append((Xp, w, start, stream.astype(np.float32)))
            cases.append((name, seed))
    X, w, start, stream = (jnp.asarray(np.stack(a)) for a in zip(*rows, strict=True))
    run = jax.vmap(lambda *a: weka_xmeans(*a, kmax=kmax, max_rounds=rounds))
    labels = np.asarray(run(X, w, start, stream)[2])
    for (name, seed), got in zip(cases, labels, strict=True):
        want = sets[name][f"{setting}_s{seed}"]
        got = got[: len(want)]
        assert _k(got) == _k(want), (name, seed)
        assert adjusted_rand_score(want, got) >= EXACT_ARI, (name, seed)


def test_public_entry_point_is_the_replay(weka):
    _, sets = weka
    d = sets["000_seed0"]
    r = xmeans(d["X"], jax.random.key(0), criterion="weka", weka_seed=10)
    assert adjusted_rand_score(d["xmeans_default_s10"], np.asarray(r.labels)) >= EXACT_ARI
    assert int(r.n_clusters) == _k(d["xmeans_default_s10"])


def test_jax_draws_give_wekas_distribution_of_k(weka):
    seeds, sets = weka
    starts = 20
    rows = []
    for i, d in enumerate(sets.values()):
        Xp, w = _padded(d["X"])
        for key in jax.random.split(jax.random.key(i), starts):
            start = jax.random.randint(key, (2,), 0, len(d["X"]))
            stream = jax.random.uniform(jax.random.fold_in(key, 1), (4, 16))
            rows.append((Xp, w, start, stream))
    X, w, start, stream = (jnp.stack([jnp.asarray(r[j]) for r in rows]) for j in range(4))
    labels = np.asarray(jax.vmap(weka_xmeans)(X, w, start, stream)[2])
    ours, theirs, best = [], [], []
    for i, d in enumerate(sets.values()):
        weka_runs = [d[f"xmeans_default_s{s}"] for s in seeds]
        theirs += [_k(lab) for lab in weka_runs]
        for lab in labels[i * starts : (i + 1) * starts, : len(d["X"])]:
            ours.append(_k(lab))
            same = [adjusted_rand_score(wl, lab) for wl in weka_runs if _k(wl) == _k(lab)]
            if same:
                best.append(max(same))
    ks = np.arange(1, 5)
    p = np.array([np.mean(np.array(ours) == k) for k in ks])
    q = np.array([np.mean(np.array(theirs) == k) for k in ks])
    assert 0.5 * np.abs(p - q).sum() <= K_TV, (p, q)
    assert np.median(best) >= SAME_K_ARI, np.median(best)


def test_restarts_are_one_batch_and_keep_the_best_bic(weka):
    _, sets = weka
    X = sets["003_seed3"]["X"]
    key = jax.random.key(3)
    five = xmeans(X, key, criterion="weka", n_init=5, weka_seed=1)  # Weka's seeds 1..5
    singles = [xmeans(X, key, criterion="weka", weka_seed=s) for s in range(1, 6)]
    scores = [float(s.score) for s in singles]
    assert float(five.score) == max(scores)
    best = singles[scores.index(max(scores))]
    np.testing.assert_array_equal(np.asarray(five.labels), np.asarray(best.labels))


def test_constant_data_and_bad_arguments():
    X = np.ones((12, 3), np.float32)
    r = xmeans(X, jax.random.key(0), criterion="weka")
    assert int(r.n_clusters) == 1  # Weka keeps its second centre, which takes no point
    with pytest.raises(TypeError, match="unexpected arguments"):
        xmeans(X, jax.random.key(0), criterion="weka", bogus=1)
    with pytest.raises(ValueError, match="kmin"):
        xmeans(X, jax.random.key(0), criterion="weka", kmin=5, kmax=4)
    with pytest.raises(ValueError, match="NaN"):
        xmeans(np.full((4, 2), np.nan), jax.random.key(0), criterion="weka")
    with pytest.raises(ValueError, match="n_init"):
        xmeans(X, jax.random.key(0), n_init=0)
