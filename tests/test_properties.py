"""Property-based tests (hypothesis): the kernels under permuted, duplicated, scaled and
degenerate inputs, NaN or inf refused with a clear error by every public kernel, configs
under random mutations of a valid one (every failure names the key path), swipe
parameters out of range.

Shapes are fixed per property, so each compiles once; hypothesis draws the data's seeds,
permutations, scales and where a bad value goes. Example counts are small for CI (the
``ci`` profile); ``HYPOTHESIS_PROFILE=thorough`` draws ten times as many."""

import os

import jax
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from devjax.run import config
from devjax.run.config import ConfigError
from devjax.stages.config import RunConfig
from kernels import dtw_distance, dtw_matrix, kmeans, rbf_kernel, smo_svc, xmeans

settings.register_profile("ci", max_examples=8, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])  # fmt: skip
settings.register_profile("thorough", max_examples=80, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])  # fmt: skip
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

N, D, K = 30, 3, 3
N_XMEANS = 120
INERTIA_RTOL = 1e-4  # float32 sums in another order
DECISION_ATOL = 2e-3  # SMO decisions, samples reordered: two solutions within tol = 1e-3 each
seeds = st.integers(0, 2**31 - 1)


def _blobs(seed: int, n: int = N, d: int = D, k: int = K) -> np.ndarray:
    """k well-separated blobs (centres 20 apart, unit spread): every method's answer is
    unambiguous, so a property failing is the kernel's fault, not the data's."""
    rng = np.random.default_rng(seed)
    centres = np.eye(k, d) * 20.0
    return (centres[np.arange(n) % k] + rng.normal(0, 1, (n, d))).astype(np.float32)


def _same_partition(a: np.ndarray, b: np.ndarray) -> bool:
    """Two labelings of the same points group them alike (up to renaming the labels)."""
    pairs = set(zip(a.tolist(), b.tolist(), strict=True))
    return len(pairs) == len(set(a.tolist())) == len(set(b.tolist()))


@given(seed=seeds, perm_seed=seeds, scale=st.floats(0.01, 100.0))
def test_kmeans_is_blind_to_the_order_and_the_scale_of_the_points(seed, perm_seed, scale):
    X = _blobs(seed)
    perm = np.random.default_rng(perm_seed).permutation(N)
    key = jax.random.key(0)
    a = kmeans(X, K, key)
    b = kmeans(X[perm], K, key)
    c = kmeans(X * np.float32(scale), K, key)
    assert _same_partition(np.asarray(a.labels)[perm], np.asarray(b.labels))
    assert _same_partition(np.asarray(a.labels), np.asarray(c.labels))
    np.testing.assert_allclose(float(b.inertia), float(a.inertia), rtol=INERTIA_RTOL)
    np.testing.assert_allclose(float(c.inertia), float(a.inertia) * scale**2, rtol=INERTIA_RTOL)


@given(seed=seeds, scale=st.floats(0.01, 100.0))
def test_xmeans_is_blind_to_scale_and_to_points_split_in_halves(seed, scale):
    """The same clusters for the data scaled, and for every point given twice at half its
    weight (the same weighted data); for any data, whatever k it finds."""
    X = _blobs(seed, n=N_XMEANS)
    key = jax.random.key(0)
    a = xmeans(X, key, kmax=6)
    half = np.full(2 * N_XMEANS, 0.5, np.float32)
    for other, labels_a in ((xmeans(X * np.float32(scale), key, kmax=6), np.asarray(a.labels)),
                            (xmeans(np.repeat(X, 2, axis=0), key, kmax=6, weights=half),
                             np.repeat(np.asarray(a.labels), 2))):  # fmt: skip
        assert int(other.n_clusters) == int(a.n_clusters)
        assert _same_partition(labels_a, np.asarray(other.labels))


@given(seed=seeds, perm_seed=seeds)
def test_xmeans_finds_the_same_clusters_in_any_order_where_they_are_clear(seed, perm_seed):
    """Permuted points change which points the seeding draws, so the property holds where
    the answer is clear: three blobs that X-means finds as three. (It does not always: on
    3 blobs of 40 points 20 sigma apart it found 4 or 5 in some draws, docs/reliability.md.)"""
    from hypothesis import assume

    X = _blobs(seed, n=N_XMEANS)
    key = jax.random.key(0)
    a = xmeans(X, key, kmax=6)
    assume(int(a.n_clusters) == K)
    perm = np.random.default_rng(perm_seed).permutation(N_XMEANS)
    b = xmeans(X[perm], key, kmax=6)
    assert int(b.n_clusters) == K
    assert _same_partition(np.asarray(a.labels)[perm], np.asarray(b.labels))


@given(n=st.sampled_from([1, 2, 5]), value=st.floats(-1e3, 1e3))
def test_xmeans_of_one_point_or_equal_points_is_one_cluster(n, value):
    X = np.full((n, D), value, np.float32)
    r = xmeans(X, jax.random.key(0), kmax=4)
    assert int(r.n_clusters) == 1
    assert (np.asarray(r.labels) == np.asarray(r.labels)[0]).all()
    for field, leaf in r._asdict().items():  # (the BIC of equal points is -inf: undefined)
        if field != "score":
            assert np.isfinite(np.asarray(leaf, np.float64)).all()


@given(seed=seeds, perm_seed=seeds)
def test_smo_decisions_follow_the_samples_and_flip_with_the_labels(seed, perm_seed):
    rng = np.random.default_rng(seed)
    X = rng.normal(0, 1, (N, D)).astype(np.float32)
    y = np.where(X[:, 0] + 0.3 * rng.normal(size=N) > 0, 1.0, -1.0).astype(np.float32)
    perm = np.random.default_rng(perm_seed).permutation(N)
    Km = np.asarray(rbf_kernel(X, X, 0.5))

    def decision(Kmat, labels):
        sol = smo_svc(Kmat, labels, 1.0)
        return Kmat @ (np.asarray(sol.alpha) * labels) - float(sol.rho)

    f = decision(Km, y)
    np.testing.assert_allclose(decision(Km[np.ix_(perm, perm)], y[perm]), f[perm],
                               atol=DECISION_ATOL)  # fmt: skip
    np.testing.assert_allclose(decision(Km, -y), -f, atol=DECISION_ATOL)


@given(seed=seeds, stretch=st.integers(1, 3))
def test_dtw_is_a_symmetric_distance_blind_to_stretching_in_time(seed, stretch):
    rng = np.random.default_rng(seed)
    a, b = rng.normal(0, 1, (2, 12, 2)).astype(np.float32)
    ab, ba = float(dtw_distance(a, b)), float(dtw_distance(b, a))
    assert ab >= 0 and ab == pytest.approx(ba, rel=1e-6)
    assert float(dtw_distance(a, a)) == 0.0
    assert float(dtw_distance(a, np.repeat(a, stretch, axis=0))) == pytest.approx(0.0, abs=1e-5)


BAD = st.sampled_from([np.nan, np.inf, -np.inf])


@given(bad=BAD, i=st.integers(0, N - 1), j=st.integers(0, D - 1))
def test_every_kernel_refuses_nan_or_inf_by_name(bad, i, j):
    X = _blobs(0)
    X[i, j] = bad
    y = np.where(np.arange(N) % 2, 1.0, -1.0).astype(np.float32)
    Km = np.array(rbf_kernel(_blobs(0), _blobs(0), 0.5))
    Km[i, (i + 1) % N] = bad
    seq = _blobs(0)[:12]
    seq[i % 12, j % D] = bad
    for call in (lambda: kmeans(X, K, jax.random.key(0)),
                 lambda: xmeans(X, jax.random.key(0), kmax=4),
                 lambda: smo_svc(Km, y, 1.0),
                 lambda: dtw_distance(seq, _blobs(1)[:12]),
                 lambda: dtw_matrix(seq[None], _blobs(1)[None, :12])):  # fmt: skip
        with pytest.raises(ValueError, match="NaN or inf"):
            call()


def _leaves(d: dict, path=()):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _leaves(v, (*path, k))
        else:
            yield (*path, k)


PAPER = config.to_dict(config.load(RunConfig, "configs/paper.yaml", []))
LEAVES = sorted(_leaves(PAPER))
WRONG = st.one_of(st.text(max_size=5), st.integers(-10**6, 10**6), st.floats(allow_nan=True),
                  st.booleans(), st.none(), st.lists(st.integers(), max_size=3),
                  st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))  # fmt: skip


@settings(max_examples=60)
@given(leaf=st.sampled_from(LEAVES), value=WRONG)
def test_a_mutated_config_loads_or_names_the_key_path(leaf, value):
    """Any leaf of the paper configuration set to any value: the config loads, or its error
    names the section path and the key (never an error that says neither)."""
    import copy

    data = copy.deepcopy(PAPER)
    node = data
    for k in leaf[:-1]:
        node = node[k]
    node[leaf[-1]] = value
    try:
        config.from_dict(RunConfig, data)
    except ConfigError as e:
        section, key = ".".join(leaf[:-1]), leaf[-1]
        assert key in str(e) and section in str(e), (leaf, value, str(e))


SECTIONS = ["", *sorted(k for k, v in PAPER.items() if isinstance(v, dict))]


@given(key=st.text(st.characters(categories=["Ll"]), min_size=1, max_size=8),
       section=st.sampled_from(SECTIONS))  # fmt: skip
def test_an_unknown_key_is_named_with_its_path(key, section):
    data = {**PAPER}
    target = data if not section else {**data[section]}
    if key in target:
        return
    target[key] = 1
    if section:
        data[section] = target
    with pytest.raises(ConfigError, match=f"unknown key {section + '.' if section else ''}{key}"):
        config.from_dict(RunConfig, data)


@given(field=st.sampled_from(["init", "target", "end", "close", "open"]), row=st.integers(0, 3),
       bad=st.one_of(BAD, st.floats(1.01, 1e6), st.floats(-1e6, -1.01),
                     st.floats(-0.99, -1e-3)))  # fmt: skip
def test_swipe_parameters_out_of_range_are_refused_by_field_and_row(field, row, bad):
    from devjax.world import as_swipe_params
    from devjax.world.swipe import MAX_OFFSET

    arrays = {f: np.zeros((4, 3), np.float32) for f in ("init", "target", "end")}
    arrays |= {"close": np.full(4, 0.5, np.float32), "open": np.full(4, 0.8, np.float32)}
    if field in ("close", "open"):
        arrays[field][row] = bad
    else:
        if np.isfinite(bad) and abs(bad) <= MAX_OFFSET:
            return  # an offset within range is a valid swipe
        arrays[field][row, 1] = bad
    with pytest.raises(ValueError, match=rf"swipe\.{field}(\[{row}\])?"):
        as_swipe_params(**arrays)
