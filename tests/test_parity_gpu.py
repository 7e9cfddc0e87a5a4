"""MJX on an accelerator against the CPU engine on 256 Stage I swipes (marked gpu: too slow
for MJX on a CPU; benchmarks/bench_parity.py is the full measurement)."""

import jax
import numpy as np
import pytest

from devjax.perception import contact_pattern

pytestmark = pytest.mark.gpu

N = 256


@pytest.mark.skipif(jax.default_backend() == "cpu", reason="needs an accelerator")
def test_patterns_agree_on_256_swipes_and_calm_final_positions_match():
    from devjax.engine import CpuEngine, MjxEngine, Swipes
    from devjax.world import WorldConfig, get_object, sample_stage1

    cfg = WorldConfig()
    box = get_object("box5")
    params, placement = sample_stage1(jax.random.key(3), N)
    origin = np.c_[placement, np.full(N, box.half_height)]
    swipes = Swipes(np.zeros(N, int), params, origin)
    with CpuEngine(cfg, [box]) as cpu_engine:
        cpu = cpu_engine.run(swipes).rollouts
        oq = cpu_engine.index.object_qpos

        def nudge(q):
            q = q.copy()
            q[:, oq] += 1e-4
            return q

        nudged = cpu_engine.run(swipes, initial_qpos_hook=nudge).rollouts
    mjx = MjxEngine(cfg, [box], batch=N).run(swipes).rollouts
    pc, pm = contact_pattern(cpu.tactile), contact_pattern(mjx.tactile)
    assert (pc == pm).mean() >= 0.90
    calm = (np.linalg.norm(nudged.obj_final[:, :3] - cpu.obj_final[:, :3], axis=1) < 0.01) & (
        contact_pattern(nudged.tactile) == pc
    )
    dist = np.linalg.norm(mjx.obj_final[calm, :3] - cpu.obj_final[calm, :3], axis=1)
    assert np.median(dist) < 0.01
    assert not mjx.diverged.any()
