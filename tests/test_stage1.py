"""Stage I's pieces: names read from signatures, eq. (3)'s time parameters, primitives from
clusters, the channels' shapes."""

import numpy as np
import pytest

from devjax.perception import Pattern, compact_batch
from devjax.stages.stage1 import (
    TAIL,
    ChannelScore,
    Clusters,
    _time_param,
    channels,
    form_primitives,
    name_from_signature,
    zone_tactile,
)

T = 50


def _clusters(rows, labels) -> Clusters:
    """Clusters as cluster_channels gives them (the score is not read here)."""
    return Clusters(np.asarray(rows), np.asarray(labels), ChannelScore(0, 0.0, 0.0, 0))


def _sig(palm=(), finger=()):
    """(T, 2) signature with the given (start, stop) spans on."""
    s = np.zeros((T, 2))
    for a, b in palm:
        s[a:b, 0] = 1.0
    for a, b in finger:
        s[a:b, 1] = 1.0
    return s


@pytest.mark.parametrize(
    "sig, name",
    [
        (_sig(), "no-touch"),
        (_sig(finger=[(20, 26)]), "push"),
        (_sig(palm=[(20, T)], finger=[(22, T)]), "grasp"),
        (_sig(palm=[(20, 35)], finger=[(22, 36)]), "release"),
        (0.3 * _sig(finger=[(20, 22)]), "no-touch"),  # 0.6 steps of contact on average
        (0.4 * _sig(palm=[(20, T)], finger=[(22, T)]), "release"),  # most let go by the end
        (_sig(palm=[(20, T)], finger=[(22, T)])[:, :1], "hold"),
        (_sig(palm=[(20, 30)])[:, :1], "touch"),
        (np.zeros((T, 1)), "no-touch"),
    ],
)
def test_names_come_from_the_signature(sig, name):
    assert name_from_signature(sig) == name


def test_purity_ignores_splits_but_not_mixing():
    from devjax.stages.stage1 import purity

    truth = np.array([0, 0, 0, 1, 1, 1])
    assert purity(truth, np.array([0, 1, 2, 3, 3, 3])) == 1.0  # split, still pure
    assert purity(truth, np.array([0, 0, 1, 1, 1, 1])) == pytest.approx(5 / 6)


def test_time_parameter_is_the_mean_of_those_that_did_it_if_most_did():
    assert _time_param(np.array([0.2, 0.4, -1.0])) == pytest.approx(0.3)
    assert _time_param(np.array([0.2, -1.0, -1.0])) == -1.0
    assert _time_param(np.array([-1.0, -1.0])) == -1.0


def _arrays():
    """Six executions: three pushes and three grasps (of T steps)."""
    tac = np.zeros((6, T, 2), bool)
    tac[:3, 20:25, 1] = True
    tac[3:, 15:, :] = True
    n = len(tac)
    return {
        "tactile": tac,
        "tactile_compact": np.asarray(compact_batch(tac, 4), np.int32),
        "visible": np.ones((n, T), bool),
        "feat_before": np.zeros((n, 43), np.float32),
        "feat_after": np.ones((n, 43), np.float32),
        "target": np.arange(n * 3, dtype=np.float32).reshape(n, 3),
        "end": np.zeros((n, 3), np.float32),
        "open": -np.ones(n, np.float32),
        "close": np.array([-1, -1, -1, 0.3, 0.35, 0.4], np.float32),
        "pattern": np.array([Pattern.PUSH] * 3 + [Pattern.GRASP] * 3, np.int32),
        "diverged": np.zeros(n, bool),
    }


def test_primitives_from_clusters():
    a = _arrays()
    clusters = _clusters(np.arange(6), np.array([1, 1, 1, 0, 0, 0]))
    prims = form_primitives(a, clusters, "separate")
    assert [p["name"] for p in prims] == ["grasp", "push"]  # equal sizes: stable order
    g = prims[0]
    assert g["size"] == 3 and np.asarray(g["signature"]).shape == (T, 2)
    assert g["params"]["close"] == pytest.approx(0.35) and g["params"]["open"] == -1.0
    np.testing.assert_allclose(g["params"]["target"], a["target"][3:].mean(0), atol=1e-4)
    assert g["physics_patterns"]["grasp"] == 3 and g["physics_patterns"]["push"] == 0
    assert sum(g["signature_compact"][:8]) == pytest.approx(T)  # palm run-lengths sum to T


def test_same_name_twice_is_numbered():
    a = _arrays()
    clusters = _clusters(np.arange(6), np.array([0, 0, 1, 2, 2, 2]))
    assert [p["name"] for p in form_primitives(a, clusters, "separate")] == [
        "grasp",
        "push",
        "push-2",
    ]


def test_channels_shapes_and_merged_zones():
    a = _arrays()
    ch = channels(a, "separate")
    assert ch["visibility"].shape == (6, T) and ch["position"].shape == (6, 3)
    assert ch["raw"].shape == (6, 2 * T) and ch["compact"].shape == (6, 16)
    merged = channels(a, "merged")
    assert merged["raw"].shape == (6, T) and merged["compact"].shape == (6, 8)
    assert merged["compact"].sum(1).tolist() == [T] * 6
    np.testing.assert_array_equal(zone_tactile(a["tactile"], "merged")[:, :, 0],
                                  a["tactile"].any(-1))  # fmt: skip
    assert TAIL < T


# 41 s of compiles: slow for CI's 20 min. stage1.compare is opt-in; each criterion has its
# kernel's own tests in CI.
@pytest.mark.slow
def test_uncapped_criteria_beside_the_run_and_in_the_report(tiny_run, tmp_path):
    import shutil

    from canonical import TINY_RUN
    from devjax.run import config
    from devjax.run import stage1 as run_stage1
    from devjax.run.rundir import write_json
    from devjax.stages import RunConfig, dataset
    from devjax.stages.stage1 import COMPARED, compare_criteria

    out, _ = tiny_run
    arrays, _ = dataset.load(out / "stage1" / "explore")
    cfg = config.load(RunConfig, None, [*TINY_RUN, "stage1.compare=true"])
    scores = compare_criteria(arrays, cfg)
    assert set(scores) == {"raw", "compact"} | ({"visibility", "position"} & set(scores))
    for per in scores.values():
        assert set(per) == set(COMPARED)
        for s in per.values():
            assert 1 <= s.n_clusters <= 20 and -1.0 <= s.ari <= 1.0
    d = tmp_path / "stage1"
    shutil.copytree(out / "stage1", d)
    write_json(d / "criteria.json", {c: {k: v.to_json() for k, v in p.items()}
                                     for c, p in scores.items()})  # fmt: skip
    text = "\n".join(run_stage1.report(d))
    assert "EM, k by 10-fold CV" in text and "The paper's Table I" in text


def test_weka_options_reach_xmeans():
    from devjax.stages.config import Stage1Config
    from devjax.stages.stage1 import xmeans_options

    s = Stage1Config(criterion="weka", kmin=2, kmax=4, weka_seed=10, n_init=3)
    assert xmeans_options(s) == {"criterion": "weka", "kmax": 4, "n_init": 3, "kmin": 2,
                                 "max_rounds": 1, "weka_seed": 10}  # fmt: skip
    assert "full_search" in xmeans_options(Stage1Config(criterion="bic", kmax=20))
    with pytest.raises(ValueError, match="kmin"):
        Stage1Config(kmin=5, kmax=4)
