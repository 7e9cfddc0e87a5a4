"""Swipe parameters: validation names the field and row."""

import numpy as np
import pytest

from devjax.world import as_swipe_params

OK = dict(
    init=[(-0.1, -0.1, 0.05)] * 2,
    target=[(0, 0, 0)] * 2,
    end=[(0.1, -0.1, 0.05)] * 2,
    close=[-1, -1],
    open=[-1, 0.75],
)


def _with(field, value):
    kw = {k: np.array(v, np.float32) for k, v in OK.items()}
    kw[field] = np.array(value, np.float32)
    return kw


def test_valid_params_pass():
    p = as_swipe_params(**OK)
    assert p.init.shape == (2, 3) and p.open.dtype == np.float32


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("target", [(0, 0, 0), (np.nan, 0, 0)], r"swipe.target\[1\] is not finite"),
        ("init", [(0.9, 0, 0), (0, 0, 0)], r"swipe.init\[0\].*out of range"),
        ("end", [(0, 0, 0), (0, 0, np.inf)], r"swipe.end\[1\] is not finite"),
        ("close", [1.5, -1], r"swipe.close\[0\] = 1.5 is out of range"),
        ("open", [-1, -0.5], r"swipe.open\[1\] = -0.5 is out of range"),
        ("open", [-1, np.nan], r"swipe.open\[1\] = nan is out of range"),
        ("target", [(0, 0)], r"swipe.target must have shape \(N, 3\)"),
        ("close", [-1], r"swipe.close must have shape"),
    ],
)
def test_bad_params_name_the_field(field, value, match):
    with pytest.raises(ValueError, match=match):
        as_swipe_params(**_with(field, value))
