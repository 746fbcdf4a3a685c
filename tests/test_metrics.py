"""What is measured (vnsim.metrics): exact sums, merging chunks, the tracking-error CI."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from helpers import chunk, make_scenario, differences
from hypothesis import given
from hypothesis import strategies as st

from vnsim.channel import GilbertElliott
from vnsim.metrics import FIXED_BITS, exact_sum, from_fixed

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)


def _fixed(v: float) -> int:
    """The fixed-point value of one float, computed with exact rationals (independent of the code)."""
    return round(Fraction(v) * 2**FIXED_BITS)


@given(st.lists(finite, min_size=1, max_size=40), st.randoms(use_true_random=False))
def test_exact_sum_is_the_sum_of_rounded_values_in_any_order(values, rnd):
    expect = sum(_fixed(v) for v in values)
    assert exact_sum(values) == expect
    shuffled = list(values)
    rnd.shuffle(shuffled)
    assert exact_sum(shuffled) == expect
    k = rnd.randrange(len(values) + 1)  # any split into two chunks adds up to the same integer
    assert exact_sum(shuffled[:k]) + exact_sum(shuffled[k:]) == expect


def test_exact_sum_where_floats_lose_digits():
    # float addition is not associative here: (1e16 + 1) - 1e16 == 0, but the exact sum keeps the 1
    v = [1e16, 1.0, -1e16]
    assert (v[0] + v[1]) + v[2] == 0.0
    assert from_fixed(exact_sum(v)) == 1.0
    assert math.fsum([0.1] * 10) == 1.0 and from_fixed(exact_sum([0.1] * 10)) == 1.0
    assert exact_sum([]) == 0
    assert from_fixed((exact_sum([0.5]), exact_sum([-2.0]))).tolist() == [0.5, -2.0]


@pytest.fixture(scope="module")
def per_path():
    """Six paths of a short bursty-channel scenario, each simulated as its own chunk."""
    scn = make_scenario(channel=GilbertElliott(power=3.0), runs=6, horizon=0.3, sample_paths=0)
    return scn, [chunk(scn, [p]) for p in range(6)]


#: fields that depend on the order in which paths were merged (lists in merge order)
ORDERED = ("failure_times",)


def test_merge_is_associative(per_path):
    _, s = per_path
    a, b, c = s[0].merge(s[1]), s[2].merge(s[3]), s[4].merge(s[5])
    left, right = a.merge(b).merge(c), a.merge(b.merge(c))
    assert differences(left, right) == []
    # and equal to one chunk of all six paths, bit for bit
    scn, _ = per_path
    whole = chunk(scn, range(6))
    assert differences(left, whole) == []


def test_merge_commutes_on_counts_and_exact_sums(per_path):
    _, s = per_path
    a, b = s[0].merge(s[1]).merge(s[2]), s[3].merge(s[4]).merge(s[5])
    ab, ba = a.merge(b), b.merge(a)
    assert differences(ab, ba, skip=ORDERED) == []
    assert sorted(ab.failure_times) == sorted(ba.failure_times)
    # the exact sums are integers: commutative and associative by construction, and they add
    assert ab.interval_sum_fx == a.interval_sum_fx + b.interval_sum_fx
    assert ab.err_sum_fx == tuple(x + y for x, y in zip(a.err_sum_fx, b.err_sum_fx))
    assert ab.runs == 6 and ab.transmissions == sum(x.transmissions for x in s)


def test_tracking_error_ci_against_numpy(per_path):
    _, s = per_path
    assert all(x.failed_runs == 0 for x in s)
    # one path's statistics carry its own time-averaged error: err_sum over one survivor
    e = np.array([x.err_sum for x in s])  # (paths, outputs)
    assert np.all(e > 0) and np.ptp(e[:, 1]) > 0  # the paths differ (bursty channel)
    merged = s[0]
    for x in s[1:]:
        merged = merged.merge(x)
    mean, ci = merged.tracking_error()
    np.testing.assert_allclose(mean, e.mean(axis=0), rtol=1e-13)
    np.testing.assert_allclose(ci, 1.96 * e.std(axis=0, ddof=1) / np.sqrt(len(e)), rtol=1e-9)
    # one run: a mean but no spread, so the half-width is undefined
    m1, c1 = s[0].tracking_error()
    np.testing.assert_array_equal(m1, e[0])
    assert np.all(np.isnan(c1))
