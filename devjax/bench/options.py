"""The options of each benchmark (``devjax bench NAME --help``), apart from the benchmarks
so that building the command line imports nothing but the standard library. The defaults
are the quick ones (``devjax bench all``: about a minute and a half on two cores); a card's
runs name their sizes (benchmarks/run_gpu.sh)."""

from __future__ import annotations

import os


def rollout(p) -> None:
    p.add_argument("--worlds", "--batches", dest="worlds", type=int, nargs="+", default=[128],
                   help="worlds stepped at once, one measurement each (default 128; on a "
                   "card 4096 16384 65536)")  # fmt: skip
    p.add_argument("--threads", type=int, default=os.cpu_count())
    p.add_argument("--settle-steps", type=int, default=25)
    p.add_argument("--object", default="box5")
    p.add_argument(
        "--objects",
        type=int,
        default=1,
        choices=[1, 2, 3, 4],
        help="objects in each world (the swiped one and K - 1 boxes beside it)",
    )
    p.add_argument("--set", action="append", default=[], help="WorldConfig override key=value")
    p.add_argument("--tag", default="", help="suffix for the results file name")
    p.add_argument("--no-warmup", action="store_true", help="time the first run after the build")
    p.add_argument("--warmup-max", type=int, default=None,
                   help="warm up only at batch sizes up to this (the larger ones time the "
                   "first run after the build); for MJX-Warp, whose kernels build at the "
                   "first run, the smallest size's warm-up builds them for every size")  # fmt: skip
    p.add_argument("--no-peer", action="store_true", help="skip the MuJoCo C peer")


def perception(p) -> None:
    p.add_argument("--batch", type=int, default=16, help="frames rendered at once")
    p.add_argument("--worlds", "--swipes", dest="swipes", type=int, default=16,
                   help="swipes for the perception pass and its physics peer")  # fmt: skip
    p.add_argument("--threads", type=int, default=os.cpu_count(),
                   help="the CPU perception pass's worker processes")  # fmt: skip
    p.add_argument("--observe-batch", type=int, default=None, help="worlds per JAX observe call")
    p.add_argument("--jax-pass", action="store_true",
                   help="on the CPU engine, also time the JAX pass (the MJX engine's; ten "
                   "times the CPU pass's time on a CPU)")  # fmt: skip


def xmeans(p) -> None:
    p.add_argument("--sizes", type=int, nargs="+", default=[10000])
    p.add_argument("--dims", type=int, nargs="+", default=[16])
    p.add_argument("--kmax", type=int, default=20)
    p.add_argument("--true-k", type=int, default=8)
    p.add_argument("--skip-sklearn-above", type=int, default=20000)
    p.add_argument("--skip-pyclustering-above", type=int, default=10**9)
    p.add_argument("--phases", action="store_true", help="also time one round's parts")


def svm(p) -> None:
    p.add_argument("--grid-sizes", type=int, nargs="*", default=[300])
    p.add_argument("--fit-sizes", type=int, nargs="*", default=[1000])
    p.add_argument("--skip-sklearn-above", type=int, default=2000, help="(a) only")
    p.add_argument("--skip-sklearn-fit-above", type=int, default=50000, help="(b) only")
    p.add_argument("--dtype", default="float32", choices=["float32", "float64"], help="(b)")
    p.add_argument("--loop", action="append", default=[], help="(a): STEPS,GAMMAS[,CS]")
    p.add_argument("--solver", action="append", default=[], choices=["xla", "pallas"],
                   help="(a): the SMO loop (repeat to compare)")  # fmt: skip


def planning(ap) -> None:
    ap.add_argument("--run", help="a run directory whose Stage II models to plan with")
    ap.add_argument("--goals", type=int, nargs="+", default=[64])
    ap.add_argument("--objects", type=int, default=2)
    ap.add_argument("--depth", type=int, default=3)
    ap.add_argument("--beam", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument(
        "--beam-goals",
        type=int,
        default=16,
        help="goals the beam search plans, at most (a few goals/s on two cores)",
    )
    ap.add_argument(
        "--chunk",
        type=int,
        default=32,
        help="goals the grid search and the refinement vmap at once",
    )
    ap.add_argument(
        "--beam-chunk",
        type=int,
        default=4,
        help="goals the beam search vmaps at once (it holds about 300 MB a goal at the peak)",
    )
    ap.add_argument("--peer-goals", type=int, default=32, help="goals the NumPy peer plans")


def acquisition(ap) -> None:
    ap.add_argument("--candidates", type=int, default=100_000, help="candidates scored")
    ap.add_argument("--rows", type=int, default=1000, help="the committee's training rows")
    ap.add_argument("--members", type=int, default=5, help="the committee's SVCs")
    ap.add_argument("--batch", type=int, default=64, help="the executions picked")
    ap.add_argument("--weight", type=float, default=0.5, help="the batch's diversity bonus")
    ap.add_argument("--radius", type=float, default=1.0, help="where the bonus saturates")
    ap.add_argument("--repeats", type=int, default=3)


def add_arguments(name: str, p) -> None:
    """Benchmark ``name``'s options onto the parser ``p``."""
    globals()[name](p)
