"""Test settings: CPU JAX (four devices) with a persistent compilation cache, shared
engines per module.

JAX runs on the CPU unless DEVJAX_TEST_PLATFORMS names others: the GPU-marked tests need
an accelerator, so on a GPU machine run them with
``DEVJAX_TEST_PLATFORMS=cuda,cpu python -m pytest -m gpu tests/test_parity_gpu.py
tests/test_svm_pallas.py`` (benchmarks/run_gpu.sh step gpu-tests).
"""

import os
import shutil
from pathlib import Path

import jax
import pytest

jax.config.update("jax_platforms", os.environ.get("DEVJAX_TEST_PLATFORMS", "cpu"))

# CI draws the property tests' examples the same way every run (derandomized, no example
# database), so a green or red CI is the code's and not the draw's; locally hypothesis
# explores fresh examples each run (tests/test_properties.py).
if os.environ.get("CI"):
    from hypothesis import settings

    settings.register_profile("ci", derandomize=True, database=None)
    settings.load_profile("ci")
# Four CPU devices, so that the sharded paths (tests/test_sharding.py) run in this process;
# everything else asks for one device (the default of every ``devices`` argument).
jax.config.update("jax_num_cpu_devices", 4)
jax.config.update(
    "jax_compilation_cache_dir",
    os.environ.get("DEVJAX_JAX_CACHE", str(Path(__file__).resolve().parents[1] / ".jax_cache")),
)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_functions():
    """Drop each module's compiled executables when it ends. One process compiles several
    hundred over the suite; with all of them kept, jaxlib 0.10.2 segfaulted (twice, at the
    same test) while writing the next one to the persistent cache. Later modules reload
    what they share from that cache."""
    yield
    jax.clear_caches()


@pytest.fixture(scope="session")
def world_cfg():
    from devjax.world import WorldConfig

    return WorldConfig()


@pytest.fixture(scope="session")
def box_engine(world_cfg):
    """One CPU engine on the graspable box, shared by every test of the session."""
    from devjax.engine import CpuEngine
    from devjax.world import get_object

    with CpuEngine(world_cfg, [get_object("box5")], nthread=os.cpu_count()) as engine:
        yield engine


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """The tiny run's Stage I (canonical.TINY_RUN: 8 swipes of 1 s on the CPU engine):
    (its directory, its log lines). Tests read it or copy it; none writes into it."""
    from canonical import TINY_RUN
    from devjax.run import config, pipeline
    from devjax.stages import RunConfig

    out = tmp_path_factory.mktemp("run1")
    logs = []
    pipeline.run(config.load(RunConfig, None, TINY_RUN), out, stages=[1], log=logs.append)
    return out, logs


@pytest.fixture(scope="session")
def stage2_dir(tmp_path_factory):
    """Stages I and II of the tiny three-stage run (canonical.TINY_STAGE3)."""
    from canonical import tiny_stage3
    from devjax.run import pipeline

    out = tmp_path_factory.mktemp("run3")
    pipeline.run(tiny_stage3(), out, stages=[1, 2], log=lambda s: None)
    return out


@pytest.fixture(scope="session")
def run_dir(stage2_dir, tmp_path_factory):
    """The tiny three-stage run, complete (Stage III resumed onto ``stage2_dir``'s copy),
    and its log lines. Shared by the Stage III and recording tests: copy it to change it."""
    from canonical import tiny_stage3
    from devjax.run import pipeline

    out = tmp_path_factory.mktemp("run3full")
    shutil.copytree(stage2_dir, out, dirs_exist_ok=True)
    logs = []
    pipeline.run(tiny_stage3(), out, stages=[1, 2, 3], resume=True, log=logs.append)
    return out, logs
