"""Backend ``mjx-warp``: the MJX engine on MJX's MuJoCo Warp implementation (engine/warp.py).

Where NVIDIA Warp is missing (CI), asking for it fails at once with an error that names the
``[warp]`` extra, and a run touches nothing. Where Warp is installed, the rest runs, marked
gpu: Warp also runs on the CPU (its own device), about a minute a run of the four canonical
swipes on 2 cores, too slow for CI; on a card run them with ``-m gpu`` after installing Warp
(benchmarks/run_gpu.sh brings it)."""

import numpy as np
import pytest

from canonical import ORIGIN, TINY_RUN, canonical_params
from devjax.engine import Swipes
from devjax.engine.warp import Capacity, WarpMissing, warp_available
from devjax.perception import contact_pattern

needs_warp = pytest.mark.skipif(not warp_available(), reason="needs NVIDIA Warp ('.[warp]')")
no_warp = pytest.mark.skipif(warp_available(), reason="Warp is installed here")


@no_warp
def test_missing_warp_names_the_extra(world_cfg):
    from devjax.engine import MjxEngine, make_engine, resolve_backend
    from devjax.world import get_object

    for ask in (
        lambda: resolve_backend("mjx-warp"),
        lambda: make_engine("mjx-warp", world_cfg, [get_object("box5")]),
        lambda: MjxEngine(world_cfg, [get_object("box5")], impl="warp"),
    ):
        with pytest.raises(WarpMissing, match=r"pip install '\.\[warp\]'"):
            ask()


@no_warp
def test_a_run_asking_for_missing_warp_stops_before_its_directory(tmp_path, capsys):
    from devjax.cli import main

    out = tmp_path / "run"
    code = main(["run", "--out", str(out), "--stages", "1", "--quiet", *TINY_RUN,
                 "backend=mjx-warp"])  # fmt: skip
    assert code == 2
    assert "[warp]" in capsys.readouterr().err
    assert not out.exists()


def test_bad_engine_settings_are_named(world_cfg):
    from devjax.engine import MjxEngine
    from devjax.world import get_object

    box = [get_object("box5")]
    with pytest.raises(ValueError, match="impl must be"):
        MjxEngine(world_cfg, box, impl="cuda")
    with pytest.raises(ValueError, match="needs impl='warp'"):
        MjxEngine(world_cfg, box, capacity=Capacity())
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="positive integer"):
            Capacity(contacts=bad)
    assert Capacity(3, 5).doubled() == Capacity(6, 10)


@pytest.fixture(scope="module")
def canonical():
    pats, params = canonical_params()
    n = len(pats)
    return pats, Swipes(np.zeros(n, int), params, np.tile(ORIGIN, (n, 1)))


@pytest.mark.gpu
@needs_warp
def test_warp_gives_the_four_canonical_patterns_of_the_cpu_engine(world_cfg, box_engine,
                                                                  canonical):  # fmt: skip
    from devjax.engine import MjxEngine
    from devjax.world import get_object

    pats, swipes = canonical
    engine = MjxEngine(world_cfg, [get_object("box5")], batch=8, impl="warp")
    assert engine.name == "mjx-warp"
    warp = engine.run(swipes).rollouts
    cpu = box_engine.run(swipes).rollouts
    np.testing.assert_array_equal(contact_pattern(warp.tactile), [int(p) for p in pats])
    np.testing.assert_array_equal(contact_pattern(warp.tactile), contact_pattern(cpu.tactile))
    np.testing.assert_array_equal(warp.close, cpu.close)  # the reflex fires at the same step
    assert not warp.diverged.any()
    contacts, rows = engine.buffer_peak
    assert 0 < contacts <= engine.capacity.contacts and 0 < rows <= engine.capacity.constraints


@pytest.mark.gpu
@needs_warp
def test_warp_buffers_too_small_grow_and_the_chunk_runs_again(world_cfg, canonical):
    """Buffers far too small for a grasp: the engine doubles them until the chunk runs
    without overflow, and gives what the default buffers give."""
    from devjax.engine import MjxEngine
    from devjax.world import get_object

    _, swipes = canonical
    box = [get_object("box5")]
    small = MjxEngine(world_cfg, box, batch=8, impl="warp", capacity=Capacity(2, 8))
    grown = small.run(swipes).rollouts
    assert small.capacity.contacts > 2 and small.capacity.constraints > 8
    ref = MjxEngine(world_cfg, box, batch=8, impl="warp").run(swipes).rollouts
    np.testing.assert_array_equal(contact_pattern(grown.tactile), contact_pattern(ref.tactile))


@pytest.mark.gpu
@needs_warp
def test_warp_models_of_one_shape_share_a_compile(world_cfg):
    """All boxes in one group under MJWarp too (its size-dependent static field set aside)."""
    from devjax.world import get_object
    from devjax.world.mjx_models import ModelTable
    from devjax.world.scene import build_model

    models = [build_model(world_cfg, get_object(n)) for n in ("box4", "box5", "box6", "box8")]
    assert len(ModelTable(models, impl="warp")) == len(ModelTable(models, impl="jax")) == 1
