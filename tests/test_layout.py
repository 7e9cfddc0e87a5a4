"""The shape of the code: layers that import only downwards, no import cycle (imports inside
functions included), ``kernels`` free of devjax and MuJoCo, and a command line whose help
answers without importing JAX or MuJoCo.

The import graph is read from the source (every ``import`` statement, at any depth), not
from what happens to be imported at run time, so an import hidden inside a function counts.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# Lower layers first; a module may import its own layer and the ones before it.
LAYERS = (
    "kernels",
    "devjax.world",
    "devjax.engine",
    "devjax.perception",
    "devjax.stages",
    "devjax.record",
    "devjax.run",
    "devjax",  # devjax/__init__.py and the command line, above everything
)


def _modules() -> dict[str, Path]:
    """Every module of the two packages: dotted name -> file."""
    out = {}
    for pkg in ("devjax", "kernels"):
        for f in sorted((ROOT / pkg).rglob("*.py")):
            parts = f.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = f
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """The project modules that ``name`` imports anywhere in its file. ``from P import x``
    is an import of the module P.x when that is a module, else of P (its __init__)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the package (up level - 1)
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*up, base] if base else up)
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base
                       for a in node.names]  # fmt: skip
        else:
            continue
        out |= {t for t in targets if t in MODULES}
    return out - {name}


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _layer(name: str) -> int:
    return max(i for i, layer in enumerate(LAYERS) if name == layer or name.startswith(layer + "."))


def test_the_graph_was_read():
    # The test would prove nothing on an empty graph.
    assert len(MODULES) > 40 and sum(map(len, GRAPH.values())) > 100
    assert "devjax.engine.batch" in GRAPH["devjax.engine.cpu"]
    assert "kernels.svm_pallas" in GRAPH["kernels.svm"]  # an import inside a function


def test_no_import_cycle():
    done, path = set(), []

    def visit(m):
        if m in path:
            cycle = path[path.index(m) :] + [m]
            pytest.fail("import cycle: " + " -> ".join(cycle))
        if m in done:
            return
        path.append(m)
        for n in sorted(GRAPH[m]):
            visit(n)
        path.pop()
        done.add(m)

    for m in sorted(GRAPH):
        visit(m)


def test_layers_import_only_downwards():
    bad = [
        f"{m} ({LAYERS[_layer(m)]}) imports {n} ({LAYERS[_layer(n)]})"
        for m, deps in GRAPH.items()
        for n in deps
        if _layer(n) > _layer(m)
    ]
    assert not bad, "\n".join(bad)


def test_kernels_import_neither_devjax_nor_mujoco():
    bad = []
    for name, path in MODULES.items():
        if not name.startswith("kernels"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            mods = []
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and not node.level:
                mods = [node.module or ""]
            bad += [f"{name}: {m}" for m in mods if m.split(".")[0] in ("devjax", "mujoco")]
    assert not bad, bad


_PROBE = """
import sys
from devjax.cli import main
try:
    main({argv!r})
except SystemExit:
    pass
heavy = sorted(m for m in ("jax", "mujoco", "numpy") if m in sys.modules)
print("HEAVY=" + ",".join(heavy))
"""


@pytest.mark.parametrize("argv", [["--help"], ["run", "--help"], ["explore", "--help"]])
def test_help_imports_neither_jax_nor_mujoco(argv):
    done = subprocess.run(
        [sys.executable, "-c", _PROBE.format(argv=argv)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    assert "usage: devjax" in done.stdout, done.stdout + done.stderr
    heavy = done.stdout.rsplit("HEAVY=", 1)[1].strip()
    assert "jax" not in heavy.split(",") and "mujoco" not in heavy.split(","), heavy


def test_check_imports_neither_jax_nor_mujoco(tiny_run):
    """``devjax check`` reads JSON and hashes files: it answers without JAX or MuJoCo (the
    packages' public names load on first use, devjax/_lazy.py)."""
    run = str(tiny_run[0])
    done = subprocess.run([sys.executable, "-c", _PROBE.format(argv=["check", run])],
                          capture_output=True, text=True, cwd=ROOT, timeout=60)  # fmt: skip
    assert f"{run}: intact" in done.stdout, done.stdout + done.stderr
    heavy = done.stdout.rsplit("HEAVY=", 1)[1].strip()
    assert "jax" not in heavy.split(",") and "mujoco" not in heavy.split(","), heavy


def test_the_public_surface_loads_on_first_use():
    probe = (
        "import sys, devjax, devjax.run, devjax.stages; assert 'jax' not in sys.modules; "
        "missing = [f'{p.__name__}.{n}' for p in (devjax, devjax.run, devjax.stages) "
        "for n in p.__all__ if getattr(p, n, None) is None]; "
        "print('MISSING=' + ','.join(missing))"
    )
    done = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().endswith("MISSING="), done.stdout


def test_the_readme_calls_work_in_its_order():
    """README: load_config (which imports the devjax.run subpackage), then the stages."""
    import devjax
    from devjax.run.pipeline import run

    cfg = devjax.load_config(None, ["seed=3"])
    assert cfg.seed == 3 and devjax.run_stages is run
