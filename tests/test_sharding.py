"""The batched kernels split over four CPU devices (conftest.py starts JAX with four) give
what one device gives: the SVM grid and a learning-curve point bit for bit, X-means the
same labels and its centres to float32 rounding; a run's ``devices`` is checked and is not
part of its identity (a tiny run's Stage I on four devices: test_pipeline.py's same-config
test). The engine's and the perception's split are tested beside their one-device tests
(test_engine_mjx.py, test_observe.py); that two and four devices give the same rollouts bit
for bit is the slow test at the end."""

import jax
import numpy as np
import pytest

from canonical import ORIGIN, TINY_RUN, canonical_params
from devjax.run import config
from devjax.stages.config import MLConfig, RunConfig
from devjax.stages.learners import fit_curve_point
from kernels import grid_search_cv, sharding, xmeans

CENTRE_TOL = 1e-5  # X-means centres: per-cluster sums all-reduced in another order


@pytest.fixture(scope="module")
def four():
    return sharding.mesh(4)


def _blobs(rng, n=1003, d=16, k=6):
    centres = rng.uniform(-10, 10, (k, d))
    return (centres[rng.integers(0, k, n)] + rng.normal(0, 1, (n, d))).astype(np.float32)


def test_mesh_pads_and_places_rows(four):
    assert sharding.mesh(None).size == len(jax.devices()) == 4
    assert not sharding.split(sharding.mesh(1)) and sharding.split(four)
    assert [sharding.padded(n, four) for n in (1, 4, 5, 8)] == [4, 4, 8, 8]
    x = sharding.rows(sharding.pad_rows(np.arange(6.0), 8, fill=-1), four)
    assert len(x.sharding.device_set) == 4 and x.addressable_shards[0].data.shape == (2,)
    np.testing.assert_array_equal(sharding.gathered(x), [0, 1, 2, 3, 4, 5, -1, -1])
    with pytest.raises(ValueError, match="pad them first"):
        sharding.rows(np.zeros(6), four)
    with pytest.raises(ValueError, match="xla_force_host_platform_device_count"):
        sharding.mesh(5)
    with pytest.raises(ValueError, match="positive integer"):
        sharding.mesh(0)


def test_xmeans_on_four_devices_finds_the_same_clusters(four):
    X = _blobs(np.random.default_rng(0))  # 1003 points: padded to 1004 with weight 0
    one = xmeans(X, jax.random.key(1), kmax=10)
    split = xmeans(X, jax.random.key(1), kmax=10, mesh=four)
    assert int(split.n_clusters) == int(one.n_clusters) == 6
    np.testing.assert_array_equal(np.asarray(split.labels), np.asarray(one.labels))
    np.testing.assert_allclose(np.asarray(split.centers), np.asarray(one.centers),
                               atol=CENTRE_TOL)  # fmt: skip
    weights = np.random.default_rng(1).uniform(0.5, 2.0, len(X)).astype(np.float32)
    a = xmeans(X, jax.random.key(2), kmax=10, weights=weights)
    b = xmeans(X, jax.random.key(2), kmax=10, weights=weights, mesh=four)
    np.testing.assert_array_equal(np.asarray(b.labels), np.asarray(a.labels))
    with pytest.raises(ValueError, match="NaN or inf"):  # checked before the split
        xmeans(np.r_[X[:7], [[np.nan] * 16]], jax.random.key(0), mesh=four)


def test_weka_xmeans_on_four_devices_replays_the_same_run(four):
    from pathlib import Path

    X = np.load(Path(__file__).parent / "data/weka/000_seed0.npz")["X"]  # 79 rows: pad to 80
    one = xmeans(X, jax.random.key(0), criterion="weka", weka_seed=10)
    split = xmeans(X, jax.random.key(0), criterion="weka", weka_seed=10, mesh=four)
    assert int(split.n_clusters) == int(one.n_clusters) == 4
    np.testing.assert_array_equal(np.asarray(split.labels), np.asarray(one.labels))


def test_svm_grid_on_four_devices_is_bit_for_bit_one_devices():
    rng = np.random.default_rng(2)
    X = rng.normal(0, 1, (90, 5)).astype(np.float32)
    y = (X[:, 0] + 0.5 * X[:, 1] ** 2 > 0.3).astype(np.int32)
    grid = {"Cs": [0.3, 3.0], "gammas": [0.01, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0]}
    one = grid_search_cv(X, y, **grid)
    split = grid_search_cv(X, y, mesh=sharding.mesh(4), **grid)  # 7 -> 8 gammas
    for field in one._fields:
        np.testing.assert_array_equal(np.asarray(getattr(split, field)),
                                      np.asarray(getattr(one, field)), field)  # fmt: skip
    # A learning-curve point: 5 splits of two label sets, padded to 8 splits over 4 devices.
    ml = MLConfig(Cs=(0.5, 8.0), gammas=(0.05, 0.5), folds=3)
    Y = np.stack([y, X[:, 3] > 0]).astype(np.int32)
    masks = rng.random((5, 2, 90)) < 0.7
    folds = rng.integers(0, 3, (5, 90)).astype(np.int32)
    a = fit_curve_point("svc", X, Y, masks, folds, ml, "jax")
    b = fit_curve_point("svc", X, Y, masks, folds, ml, "jax", mesh=sharding.mesh(4))
    np.testing.assert_array_equal(b.pred, a.pred)
    np.testing.assert_array_equal(b.best, a.best)


def test_devices_is_checked_and_not_part_of_the_runs_identity(tmp_path):
    from devjax.run.rundir import RunDir

    for bad in ("0", "-2", "true", "two"):
        with pytest.raises(ValueError, match="devices"):
            config.load(RunConfig, None, [f"devices={bad}"])
    one = config.to_dict(config.load(RunConfig, None, []))
    every = config.to_dict(config.load(RunConfig, None, ["devices=null"]))
    assert one["devices"] == 1 and every["devices"] is None
    assert RunDir(tmp_path, one).digest == RunDir(tmp_path, every).digest


@pytest.mark.slow
def test_two_and_four_devices_give_the_same_rollouts_and_frames_bit_for_bit(world_cfg):
    """At one per-device batch every split program is the same program on each device: two
    devices and four give the same rollouts and the same perceived features, bit for bit
    (one device, an unsplit program, agrees to float rounding: docs/scale.md)."""
    from devjax.engine import MjxEngine, Swipes
    from devjax.perception import Observer
    from devjax.world import get_object
    from devjax.world.swipe import take_params

    pats, params = canonical_params()
    params = take_params(params, np.tile(np.arange(len(pats)), 2))
    swipes = Swipes(np.zeros(8, int), params, np.tile(ORIGIN, (8, 1)))
    box = [get_object("box5")]
    out = {}
    for g in (2, 4):  # 2 worlds a device: four calls on two devices, one on four
        batch = MjxEngine(world_cfg, box, batch=2, devices=g).run(swipes)
        seen = Observer(world_cfg, box, batch=2, devices=g).observe(batch, jax.random.key(0))
        out[g] = (batch.rollouts, seen)
    for field in ("tactile", "obj_traj", "flex_traj", "qpos_final", "close", "touching"):
        np.testing.assert_array_equal(getattr(out[2][0], field), getattr(out[4][0], field))
    for field in ("visible", "feat_before", "feat_after"):
        np.testing.assert_array_equal(getattr(out[2][1], field), getattr(out[4][1], field))


def test_importing_devjax_starts_no_jax_backend():
    """No JAX array is made at import: an entry point must be free to set JAX up first
    (jax.distributed.initialize refuses once the backend has started)."""
    import os
    import subprocess
    import sys

    code = ("from jax._src import xla_bridge as xb\n"
            "import devjax.cli, devjax.run.pipeline, devjax.run.sweep, devjax.record, kernels\n"
            "import devjax.stages, devjax.run.distributed\n"
            "print(xb.backends_are_initialized())")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "JAX_PLATFORMS": "cpu"}, check=True)  # fmt: skip
    assert out.stdout.strip().splitlines()[-1] == "False", out.stdout + out.stderr


@pytest.mark.slow
def test_a_run_over_two_processes_is_the_run_on_four_devices(tmp_path):
    """``devjax run --distributed``: two processes of two CPU devices each (gloo), the tiny
    Stage I on the MJX engine over the four: process 0 writes the run directory, process 1
    leaves nothing, and the dataset and primitives are those of one process on four devices
    (every device runs the same program)."""
    import os
    import socket
    import subprocess
    import sys

    with socket.socket() as s:  # a free port for the coordinator
        s.bind(("localhost", 0))
        port = s.getsockname()[1]
    over = [*TINY_RUN, "backend=mjx", "stage1.batch=2"]
    devjax = [sys.executable, "-m", "devjax.cli"]
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "DEVJAX_JAX_CACHE": str(tmp_path / "cache")}
    procs = [
        subprocess.Popen([*devjax, "run", "--distributed", "--out", str(tmp_path / "two"),
                          "--stages", "1", "--quiet", *over],
                         env={**env, "XLA_FLAGS": "--xla_force_host_platform_device_count=2",
                              "JAX_COORDINATOR_ADDRESS": f"localhost:{port}",
                              "JAX_NUM_PROCESSES": "2", "JAX_PROCESS_ID": str(i)},
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        for i in (0, 1)
    ]  # fmt: skip
    logs = [p.communicate(timeout=1200)[0] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], logs
    assert "process 1 of 2" in logs[1] and "devjax-process1-" in logs[1]
    one = subprocess.run([*devjax, "run", "--out", str(tmp_path / "one"), "--stages", "1",
                          "--quiet", *over, "devices=4"],
                         env={**env, "XLA_FLAGS": "--xla_force_host_platform_device_count=4"},
                         capture_output=True, text=True, timeout=1200)  # fmt: skip
    assert one.returncode == 0, one.stdout + one.stderr
    a, b = (tmp_path / d / "stage1" for d in ("two", "one"))
    assert (a / "primitives.json").read_text() == (b / "primitives.json").read_text()
    da, db = (np.load(d / "explore" / "explore.npz") for d in (a, b))
    for k in ("tactile", "obj_traj", "feat_before", "feat_after", "visible"):
        np.testing.assert_array_equal(da[k], db[k], k)
