import numpy as np
import pytest

from devjax.perception import Pattern, compact, compact_batch, contact_pattern, run_lengths


def _runs(bits):
    """Reference run-lengths: alternating off/on starting with off."""
    out, cur, n = [], False, 0
    for b in bits:
        if b == cur:
            n += 1
        else:
            out.append(n)
            cur, n = b, 1
    out.append(n)
    return out


@pytest.mark.parametrize("seed", range(5))
def test_run_lengths_match_reference_and_sum_to_T(seed):
    rng = np.random.default_rng(seed)
    T, pairs = 200, 4
    # a few random on-intervals
    bits = np.zeros(T, bool)
    for _ in range(rng.integers(0, 3)):
        a = rng.integers(0, T)
        bits[a : a + rng.integers(1, 60)] = True
    got = np.asarray(run_lengths(bits, pairs))
    ref = _runs(bits)
    ref = ref + [0] * (2 * pairs - len(ref))
    assert got.sum() == T
    np.testing.assert_array_equal(got, ref[: 2 * pairs])


def test_channel_starting_on_has_zero_first_off_run():
    bits = np.array([1, 1, 0, 0, 0, 1], bool)
    np.testing.assert_array_equal(run_lengths(bits, 2), [0, 2, 3, 1])


def test_surplus_runs_fold_into_last_pair():
    bits = np.array([0, 1, 0, 1, 0, 1, 0, 1, 1], bool)  # runs 1,1,1,1,1,1,1,2
    got = np.asarray(run_lengths(bits, 2))
    np.testing.assert_array_equal(got, [1, 1, 1 + 1 + 1, 1 + 1 + 2])
    assert got.sum() == len(bits)


def test_compact_concatenates_palm_then_fingers():
    t = np.zeros((200, 2), bool)
    t[50:80, 1] = True
    got = np.asarray(compact(t, 4))
    np.testing.assert_array_equal(got[:8], [200, 0, 0, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(got[8:], [50, 30, 120, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(np.asarray(compact_batch(t[None], 4))[0], got)


def test_contact_pattern_cases():
    T = 200
    none = np.zeros((T, 2), bool)
    push = none.copy()
    push[60:90, 1] = True
    grasp = none.copy()
    grasp[70:, :] = True
    release = grasp.copy()
    release[150:, :] = False
    got = contact_pattern(np.stack([none, push, grasp, release]))
    assert got.tolist() == [Pattern.NO_TOUCH, Pattern.PUSH, Pattern.GRASP, Pattern.RELEASE]
