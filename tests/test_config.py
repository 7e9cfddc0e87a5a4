"""Typed configs: YAML onto frozen dataclasses, errors that name the key path, overrides."""

import dataclasses

import pytest

from devjax.run import ConfigError, config
from devjax.stages import RunConfig, Stage1Config


def test_paper_yaml_is_the_defaults():
    cfg = config.load(RunConfig, "configs/paper.yaml")
    assert cfg == RunConfig()  # paper.yaml states only what the defaults already are


def test_overrides_reach_nested_fields_with_their_types():
    cfg = config.load(
        RunConfig,
        None,
        ["stage1.n=128", "world.hand.tilt_deg=45", "camera.depth_noise=1e-2", "seed=3"],
    )
    assert cfg.stage1.n == 128 and cfg.seed == 3
    assert cfg.world.hand.tilt_deg == 45.0 and isinstance(cfg.world.hand.tilt_deg, float)
    assert cfg.camera.depth_noise == 0.01
    assert dataclasses.replace(cfg, seed=0, stage1=Stage1Config(), world=RunConfig().world,
                               camera=RunConfig().camera) == RunConfig()  # fmt: skip


def test_round_trip_through_a_plain_mapping():
    cfg = config.load(RunConfig, None, ["stage1.dtw_band=10", "camera.position=[-0.5, 0.1, 0.6]"])
    assert config.from_dict(RunConfig, config.to_dict(cfg)) == cfg


@pytest.mark.parametrize(
    "override, match",
    [
        ("stage1.foo=1", r"unknown key stage1\.foo \(allowed in stage1: .*kmax"),
        ("nonsense=1", r"unknown key nonsense \(allowed: backend, camera"),
        ("stage1.n=abc", r"stage1\.n: expected an integer, got 'abc'"),
        ("stage1.n=2.5", r"stage1\.n: expected an integer"),
        ("seed=true", r"seed: expected an integer, got True"),
        ("world.hand_table_contact=1", r"world\.hand_table_contact: expected true or false"),
        ("camera.position=[1, 2]", r"camera\.position: expected a list of 3 values, got 2"),
        ("camera.position=[1, 2, x]", r"camera\.position\[2\]: expected a number"),
        ("world=3", r"world: expected a mapping"),
        ("world.hand.tilt_deg=100", r"world\.hand: .*tilt_deg must be in \[-90, 90\]"),
        ("stage1.channel=smell", r"stage1: channel must be one of"),
        ("stage1.object=teapot", r"stage1: unknown object 'teapot'"),
        ("backend=gpu", r"RunConfig: backend must be one of"),
        ("ml.solver=cuda", r"ml: solver must be one of \['xla', 'pallas'\]"),
        ("stage1.criterion=aic", r"stage1: criterion must be one of \['bic', 'mndl', 'bic_py"),
        ("stage1.full_search=sometimes", r"stage1\.full_search: expected true or false"),
        ("stage1.perceive=false", None),
        ("stage1.kmax=null", r"stage1\.kmax: expected an integer, got None"),
        ("stage1", r"not of the form key.path=value"),
        ("seed.x=1", r"seed: expected an integer, got \{'x': 1\}"),
    ],
)
def test_bad_values_name_the_key_path(override, match):
    if match is None:  # fine on its own; with a channel that needs the camera, an error
        config.load(RunConfig, None, [override])
        with pytest.raises(ConfigError, match="channel 'visibility' needs perceive: true"):
            config.load(RunConfig, None, [override, "stage1.channel=visibility"])
        return
    with pytest.raises(ConfigError, match=match):
        config.load(RunConfig, None, [override])


def test_override_into_a_value_set_by_the_file(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("seed: 4\n")
    with pytest.raises(ConfigError, match="seed is not a section"):
        config.load(RunConfig, f, ["seed.x=1"])
    assert config.load(RunConfig, f, ["seed=5"]).seed == 5


def test_bad_files(tmp_path):
    with pytest.raises(ConfigError, match="cannot read config"):
        config.load(RunConfig, tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("stage1: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        config.load(RunConfig, bad)
    listy = tmp_path / "list.yaml"
    listy.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="top level must be a mapping"):
        config.load(RunConfig, listy)
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    assert config.load(RunConfig, empty) == RunConfig()
