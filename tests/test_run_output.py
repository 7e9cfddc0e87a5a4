"""A normal run's output reads as it should: no line of it looks like an error (issue 50).

mujoco-mjx prints "Failed to import warp" on import where the optional Warp package is
absent (devjax/_mjx.py drops exactly those lines); a traceback anywhere in a run that
succeeded is a bug of its own.
"""

import os
import subprocess
import sys

from canonical import TINY_RUN
from devjax import _mjx

ALARMS = ("Failed to import", "Traceback")


def test_a_normal_run_prints_no_false_alarm(tmp_path):
    import jax

    cmd = [sys.executable, "-m", "devjax.cli", "run", "--out", str(tmp_path / "run"),
           "--stages", "1", *TINY_RUN]  # fmt: skip
    # The tests' compilation cache: the run compiles nothing the suite has not.
    env = {**os.environ, "DEVJAX_JAX_CACHE": str(jax.config.jax_compilation_cache_dir)}
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    text = done.stdout + done.stderr
    assert done.returncode == 0, text
    assert "stage 1: done" in text and "report:" in text
    # What it found, before the report's path (headline.py).
    assert "Stage I    " in text and " primitives (swipes each): " in text
    assert text.index("Stage I    ") < text.index("report:")
    for alarm in ALARMS:
        assert alarm not in text, text


def test_only_the_missing_warp_lines_are_dropped(monkeypatch, capsys):
    """Anything else MJX prints at import is passed on (Warp present but broken, say)."""
    import builtins

    real_import = builtins.__import__

    def noisy(name, *args, **kwargs):
        if name == "mujoco.mjx":
            for line in (*_mjx.MISSING_WARP, "Failed to import warp: CUDA driver too old"):
                print(line)
        return real_import(name, *args, **kwargs)

    import mujoco

    monkeypatch.setattr(mujoco, "mjx", mujoco.mjx)  # restored after, as sys.modules is
    monkeypatch.delitem(sys.modules, "mujoco.mjx")
    monkeypatch.setattr(builtins, "__import__", noisy)
    module = _mjx._import_quietly()
    assert module is not None and hasattr(module, "put_model")
    assert capsys.readouterr().out == "Failed to import warp: CUDA driver too old\n"


def test_the_headline_gives_each_stage_its_figure(run_dir):
    """The tiny three-stage run's headline: its primitives with their sizes, Stage II's
    accuracy and error per primitive, Stage III's success per task and kind."""
    from devjax.run import pipeline
    from devjax.run.headline import headline
    from devjax.run.rundir import read_json

    out, _ = run_dir
    summaries = {s: pipeline.STAGES[s].load_summary(out / pipeline.STAGES[s].name)
                 for s in (1, 2, 3)}  # fmt: skip
    lines = headline(out, summaries)
    prims = read_json(out / "stage1" / "primitives.json")
    assert lines[0].startswith(f"Stage I    {len(prims)} primitives")
    for p in prims:
        assert f"{p['name']} {p['size']}" in lines[0]
    (second,) = [line for line in lines if line.startswith("Stage II ")]
    for b, acc in summaries[2].affordance_accuracy.items():
        assert f"{b} {100 * acc:.0f} % / {summaries[2].effect_error_cm[b]:.1f} cm" in second
    for task, kinds in summaries[3].tasks.items():
        (row,) = [line for line in lines if line.strip().startswith(f"{task}:")]
        for kind, r in kinds.items():
            assert f"{kind} {100 * r['success_rate']:.0f} % of {r['n']}" in row
