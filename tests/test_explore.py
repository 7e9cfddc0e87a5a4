"""The explore job: pattern coverage, determinism, the dataset contract, the CLI."""

import json

import numpy as np
import pytest

import devjax
from devjax.cli import main
from devjax.perception import Pattern
from devjax.run import ConfigError
from devjax.stages import dataset
from devjax.stages.exploration import RELEASE_OPEN, explore, summary
from devjax.stages.simulation import ChunkLog


def explore_cfg(n=64, seed=0, **stage1):
    """A RunConfig for an exploration: the same typed config ``devjax explore`` and Stage I
    of ``devjax run`` read."""
    over = [f"stage1.n={n}", f"seed={seed}"]
    over += [
        f"stage1.{k}={str(v).lower() if isinstance(v, bool) else v}" for k, v in stage1.items()
    ]
    return devjax.load_config(None, over)


@pytest.fixture(scope="module")
def stage1_512():
    # Pattern statistics need many swipes and no camera (perception costs ~10x the physics
    # on a CPU); the perceived layout is checked on a small run below.
    return explore(explore_cfg(512, 0, object="box5", perceive=False))


@pytest.fixture(scope="module")
def perceived_24():
    return explore(explore_cfg(24, 7))


def test_stage1_exploration_has_every_pattern(stage1_512):
    arrays, meta = stage1_512
    s = summary(arrays)
    total = s["executions"]
    assert total >= 512
    for name, count in s["patterns"].items():
        assert count / total >= 0.05, (name, s)
    # What became of the grasps (stages/grasp_outcomes.py): every execution has an outcome,
    # most reflex grasps hold, and every re-run that opens the hand lets go or drops.
    outcomes = s["grasp_outcomes"]
    assert sum(outcomes.values()) == total + s["diverged"]
    assert 0.8 <= s["held_rate"] <= 1.0, s
    reruns = len(arrays["diverged"]) - 512
    assert outcomes["released_on_command"] + outcomes["dropped"] >= 0.9 * reruns


def test_every_closing_swipe_is_rerun_opening_midway(stage1_512):
    arrays, _ = stage1_512
    n = 512
    first = slice(0, n)
    closed = np.flatnonzero((arrays["close"][first] >= 0) & ~arrays["diverged"][first])
    reruns = arrays["rerun_of"][n:]
    np.testing.assert_array_equal(reruns, closed)
    assert (arrays["open"][n:] == RELEASE_OPEN).all() and (arrays["open"][first] == -1).all()
    np.testing.assert_array_equal(arrays["target"][n:], arrays["target"][closed])
    # A re-run opens the hand midway, so it can no longer hold to the end: it reads release.
    # Rarely an object tumbling out of the open hand still touches palm and fingers in the
    # last samples and reads grasp (1 of 146 re-runs here with 6 and 8 solver iterations,
    # none with 50 and 50); an opening that did not work would make most of them grasps.
    grasped = (arrays["pattern"][n:] == Pattern.GRASP).mean()
    assert grasped <= 0.02, grasped


def test_chunk_log_reports_the_end_of_each_pass():
    # Between the ends of the passes lines come at most every every_s seconds (never, here).
    lines = []
    chunk_log = ChunkLog(None, lines.append, every_s=float("inf"))
    chunk_log.expect(100)
    for n in (40, 40, 20):
        chunk_log(n)
    chunk_log.expect(30)
    chunk_log(30)
    assert [line.split(" in ")[0] for line in lines] == [
        "explore: 100/100 swipes",
        "explore: 130/130 swipes",
    ]


def test_dataset_layout(perceived_24):
    arrays, meta = perceived_24
    N = len(arrays["diverged"])
    shapes = {
        "init": (N, 3),
        "target": (N, 3),
        "end": (N, 3),
        "close": (N,),
        "open": (N,),
        "tactile": (N, 200, 2),
        "tactile_compact": (N, 16),
        "obj_traj": (N, 200, 7),
        "hand_traj": (N, 200, 3),
        "object": (N,),
        "diverged": (N,),
        "visible": (N, 200),
        "feat_before": (N, 43),
        "feat_after": (N, 43),
    }
    dtypes = {
        "init": np.float32,
        "close": np.float32,
        "tactile": np.bool_,
        "obj_traj": np.float32,
        "hand_traj": np.float32,
        "object": np.int32,
        "diverged": np.bool_,
        "visible": np.bool_,
        "feat_before": np.float32,
    }
    for k, shape in shapes.items():
        assert arrays[k].shape == shape, k
    for k, dt in dtypes.items():
        assert arrays[k].dtype == dt, k
    assert (arrays["tactile_compact"].reshape(N, 2, 8).sum(-1) == 200).all()
    assert meta["backend"] == "cpu" and meta["seed"] == 7 and "mujoco" in meta["versions"]
    assert meta["perceived"] and meta["config"]["camera"]["width"] == 176
    ok = ~arrays["diverged"]
    assert (arrays["feat_before"][ok, 0] == 1).all()  # the box in plain view at the start


def test_perception_off_leaves_the_camera_fields_out(stage1_512, tmp_path):
    arrays, meta = stage1_512
    assert not meta["perceived"] and "visible" not in arrays
    dataset.save(tmp_path, arrays, meta)  # still a valid dataset
    with pytest.raises(ValueError, match="missing arrays.*visible"):
        dataset.save(tmp_path, arrays, {**meta, "perceived": True})


def test_same_seed_same_dataset_other_seed_different(perceived_24):
    a, _ = perceived_24
    b, _ = explore(explore_cfg(24, 7))
    c, _ = explore(explore_cfg(24, 8, perceive=False))
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    assert not np.array_equal(a["target"][:24], c["target"][:24])
    assert not np.array_equal(a["obj_traj"][:24], c["obj_traj"][:24])


@pytest.mark.parametrize(
    "override, match",
    [
        ("stage1.n=0", r"stage1: n must be >= 1"),
        ("stage1.n=-5", r"stage1: n must be >= 1"),
        ("stage1.n=2.5", r"stage1\.n: expected an integer"),
        ("stage1.object=teapot", "unknown object 'teapot'"),
        ("backend=gpu", "backend must be one of"),
        ("stage1.perceive=maybe", r"stage1\.perceive: expected true or false"),
        ("camera.look_at=[0, 0, 1]", "sees no part of the table"),
    ],
)
def test_bad_explore_config(override, match):
    with pytest.raises(ConfigError, match=match):
        devjax.load_config(None, [override])


def test_a_blind_camera_is_fine_without_perception():
    cfg = devjax.load_config(None, ["camera.look_at=[0, 0, 1]", "stage1.perceive=false"])
    assert not cfg.stage1.perceive


def test_cli_writes_dataset_and_prints_summary(tmp_path, capsys):
    out = tmp_path / "run"
    assert (
        main(
            [
                "explore",
                "--n",
                "8",
                "--seed",
                "1",
                "--backend",
                "cpu",
                "--object",
                "box5",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out
    for name in ("no_touch", "push", "grasp", "release", "swipes/s", "diverged", "visible"):
        assert name in printed
    arrays, meta = dataset.load(out)
    assert len(arrays["diverged"]) >= 8
    assert json.loads((out / "explore.json").read_text())["summary"] == meta["summary"]


@pytest.mark.parametrize(
    "args, match",
    [
        (["--n", "0"], "stage1: n must be >= 1"),
        (["--object", "teapot"], "unknown object"),
        (["--backend", "gpu"], "backend must be one of"),
        (["stage1.kmax=oops"], "stage1.kmax: expected an integer"),
    ],
)
def test_cli_bad_input_is_a_clear_error(tmp_path, capsys, args, match):
    assert main(["explore", "--out", str(tmp_path / "x"), "--quiet", *args]) == 2
    assert match in capsys.readouterr().err


def test_cli_unwritable_output_folder(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    assert main(["explore", "--n", "4", "--out", str(blocker / "sub"), "--quiet"]) == 2
    assert "not writable" in capsys.readouterr().err
