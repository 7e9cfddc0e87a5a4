"""Input checks for the public kernels: clear ValueErrors for data that would otherwise give
NaN silently inside jit. They run only on concrete arrays (under ``jit``/``vmap`` tracing
the caller is responsible), so they cost nothing in a traced pipeline."""

from __future__ import annotations

import functools

import jax
import numpy as np


def _concrete(x) -> bool:
    return x is not None and not isinstance(x, jax.core.Tracer)


def check_data(X, weights=None, *, name: str = "X") -> None:
    """X must be 2-D (N >= 1, D >= 1) and finite; weights (N,) finite, >= 0, not all 0."""
    if _concrete(X):
        a = np.asarray(X)
        if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 1:
            raise ValueError(f"{name} must have shape (N >= 1, D >= 1), got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"{name} contains NaN or inf")
    if _concrete(weights):
        w = np.asarray(weights)
        n = np.shape(X)[0]
        if w.shape != (n,):
            raise ValueError(f"weights must have shape ({n},), got {w.shape}")
        if not np.isfinite(w).all() or (w < 0).any() or not w.sum() > 0:
            raise ValueError("weights must be finite, >= 0 and not all zero")


def check_finite(**arrays) -> None:
    """Every concrete array given (by name) is finite; ValueError naming the first that is
    not (``check_finite(K=K, y=y)``)."""
    for name, a in arrays.items():
        if _concrete(a) and not np.isfinite(np.asarray(a, np.float64)).all():
            raise ValueError(f"{name} contains NaN or inf")


def finite(*names):
    """A decorator: ``fn``'s arguments ``names`` (by position or keyword) must be finite
    (``check_finite``) before it runs; the wrapped function stays reachable as
    ``__wrapped__``, and a jitted one's cache with it."""
    import inspect

    def wrap(fn):
        sig = inspect.signature(fn)

        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            bound = sig.bind_partial(*args, **kwargs).arguments
            check_finite(**{n: bound[n] for n in names if bound.get(n) is not None})
            return fn(*args, **kwargs)

        for attr in ("_cache_size", "lower", "trace"):  # a jitted function's, kept
            if hasattr(fn, attr):
                setattr(wrapper, attr, getattr(fn, attr))
        return wrapper

    return wrap


def checked(fn):
    """``fn(X, ..., weights=None, ...)`` preceded by ``check_data`` (same signature and
    docstring; the jitted function stays reachable as ``__wrapped__``)."""

    @functools.wraps(fn)
    def wrapper(X, *args, **kwargs):
        check_data(X, kwargs.get("weights"))
        return fn(X, *args, **kwargs)

    return wrapper
