"""Public names that load on first use: a package's ``__getattr__`` and ``__dir__`` (PEP
562) from a table of name -> defining module, so that importing the package (or a light
module inside it, such as ``devjax.run.rundir``) imports neither JAX nor MuJoCo; the
command line's ``--help`` and ``devjax check`` need neither (tests/test_layout.py)."""

from __future__ import annotations

import importlib
from collections.abc import Callable


def exports(package: str, table: dict[str, str], names: dict) -> tuple[Callable, Callable]:
    """(``__getattr__``, ``__dir__``) for ``package``, whose globals are ``names``: a name of
    ``table`` ("module" or "module:attribute", where the public name differs) is imported
    from its module when first asked for; any other is an AttributeError (so ``from
    package import submodule`` still imports the submodule)."""

    def __getattr__(name: str):
        if name in table:
            module, _, attr = table[name].partition(":")
            return getattr(importlib.import_module(module), attr or name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__():
        return sorted(set(names) | set(table))

    return __getattr__, __dir__
