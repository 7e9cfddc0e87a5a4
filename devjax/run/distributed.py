"""One run over several hosts, in JAX's multi-controller model: every host runs the same
``devjax run --distributed`` process; ``jax.distributed.initialize`` joins them, after
which ``jax.devices()`` lists every host's devices and a sharded array (kernels/sharding.py)
spans them all. Each process computes the whole run (the CPU parts alike on every host);
only process 0 writes the run directory, the others write theirs to a scratch directory
that is removed when they end. The launch recipe is in docs/scale.md.

Which processes form the run: ``JAX_COORDINATOR_ADDRESS`` (host:port of process 0),
``JAX_NUM_PROCESSES`` and ``JAX_PROCESS_ID``, or, without them, what JAX detects of a
cluster (SLURM, Open MPI, Kubernetes jobs).
"""

from __future__ import annotations

import os
import tempfile

ENV = ("JAX_COORDINATOR_ADDRESS", "JAX_NUM_PROCESSES", "JAX_PROCESS_ID")


def initialize() -> tuple[int, int]:
    """Join the other processes of the run; returns (this process's index, their count)."""
    import jax

    given = [k for k in ENV if k in os.environ]
    kw = {}
    if given:
        if len(given) != len(ENV):
            missing = [k for k in ENV if k not in os.environ]
            raise ValueError(f"--distributed: {', '.join(given)} set but not {', '.join(missing)}")
        try:
            kw = {"coordinator_address": os.environ["JAX_COORDINATOR_ADDRESS"],
                  "num_processes": int(os.environ["JAX_NUM_PROCESSES"]),
                  "process_id": int(os.environ["JAX_PROCESS_ID"])}  # fmt: skip
        except ValueError:
            raise ValueError("--distributed: JAX_NUM_PROCESSES and JAX_PROCESS_ID must be "
                             "integers") from None  # fmt: skip
    # CPU devices of several processes need a collectives library (GPUs use NCCL).
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(**kw)
    return jax.process_index(), jax.process_count()


def out_dir(out: str, index: int) -> str:
    """Where process ``index`` writes: the run directory for process 0, a scratch
    directory (removed at exit by the caller) for the others."""
    return out if index == 0 else tempfile.mkdtemp(prefix=f"devjax-process{index}-")
