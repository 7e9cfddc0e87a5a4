"""``devjax bench``: each figure beside its peer, the JSON that benchmarks/ writes, a clear
error for a bad option; and the rollout's peer (bare MuJoCo C, open loop) steps the same
physics as the engine it is compared with."""

import json

import jax
import mujoco
import numpy as np
import pytest

from devjax import cli
from devjax.bench.rollout import open_loop_c
from devjax.engine import CpuEngine, Swipes
from devjax.world import WorldConfig, get_object, sample_stage1


def test_the_open_loop_peer_replays_the_engines_physics():
    """The commands the controller gave, replayed open loop on bare MuJoCo C one control
    interval a call (as the engine calls it), end exactly where the closed loop ended: the
    peer times the same physics, less the loop around it. In larger calls (the benchmark's)
    the steps are the same in number and kind."""
    box = get_object("box5")
    n = 6
    params, placement = sample_stage1(jax.random.key(3), n)
    swipes = Swipes(np.zeros(n, int), params, np.c_[placement, np.full(n, box.half_height)])
    with CpuEngine(WorldConfig(), [box], nthread=2) as engine:
        engine.record_controls = True
        out = engine.run(swipes).rollouts
        assert engine.recorded["ctrl"].shape[:2] == (n, engine.cfg.n_control + 25)
        m = engine.recorded["models"][0]
        q = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_TIME)
        exact = open_loop_c(engine, 2, engine.cfg.substeps, chunk=1)
        np.testing.assert_allclose(exact["final_state"][:, q : q + m.nq], out.qpos_final,
                                   atol=1e-5)  # fmt: skip
        bulk = open_loop_c(engine, 2, engine.cfg.substeps)
    assert np.isfinite(bulk["final_state"]).all() and bulk["swipes_per_s"] > 0
    assert bulk["steps_per_s"] == pytest.approx(bulk["swipes_per_s"] * exact["steps_per_s"]
                                                / exact["swipes_per_s"])  # fmt: skip
    assert len({tuple(t) for t in out.tactile.any(1).tolist()}) > 1  # the swipes differ


def test_bench_prints_its_figures_beside_their_peers_and_writes_json(tmp_path, capsys):
    results = tmp_path / "results"
    rc = cli.main(["bench", "xmeans", "--sizes", "300", "--kmax", "6", "--true-k", "3",
                   "--results", str(results)])  # fmt: skip
    text = capsys.readouterr().out
    assert rc == 0, text
    lines = text.splitlines()
    head = next(i for i, line in enumerate(lines) if line.startswith("figure"))
    for col in ("value", "peer (same run)", "ratio", "device", "compile s"):
        assert col in lines[head]
    rows = [line for line in lines[head + 2 :] if line.startswith("X-means")]
    assert any("pyclustering (C++)" in r for r in rows) and any("scikit-learn" in r for r in rows)
    assert all(r.split()[-2] != "-" for r in rows)  # a device named on every row
    (path,) = results.glob("bench_xmeans-*.json")
    payload = json.loads(path.read_text())
    for key in ("machine", "card", "date", "command", "runs", "rows"):
        assert key in payload
    run = payload["runs"][0]
    assert run["n"] == 300 and run["jax"]["wall_s"] > 0 and run["pyclustering"]["wall_s"] > 0
    assert payload["command"].startswith("devjax bench xmeans")
    # Outside a clone's benchmarks/ folder, nothing but the JSON is written.
    assert sorted(p.name for p in tmp_path.rglob("*")) == sorted(["results", path.name])


@pytest.mark.parametrize(
    "argv, message",
    [
        (["rollout", "--set", "no_such_field=1"], "WorldConfig field"),
        (["rollout", "--backend", "warp"], "backend must be one of"),
        (["svm", "--loop", "1,x"], "STEPS,GAMMAS"),
    ],
)
def test_a_bad_bench_option_is_a_clear_error(argv, message, tmp_path, capsys):
    rc = cli.main(["bench", *argv, "--results", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 2 and message in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_the_acquisition_round_matches_its_numpy_peer(tmp_path, capsys):
    """The round's scores and batch (kernels/acquisition.py) beside the same arithmetic in
    NumPy: the same picks, scores within float32 rounding, and the JSON written."""
    rc = cli.main(["bench", "acquisition", "--candidates", "3000", "--rows", "200",
                   "--members", "3", "--batch", "8", "--repeats", "1",
                   "--results", str(tmp_path)])  # fmt: skip
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "acquisition: the round" in text and "NumPy" in text
    (path,) = tmp_path.glob("bench_acquisition-*.json")
    payload = json.loads(path.read_text())
    assert payload["picks_agree"] == 1.0
    assert payload["max_score_difference"] < 1e-5
    assert payload["round_s"] > 0 and payload["numpy_round_s"] > 0
