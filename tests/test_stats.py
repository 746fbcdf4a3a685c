"""vnsim.stats: the one copy of the normal / Student intervals and Wilson's interval (issue 29)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vnsim import stats


def test_variance_half_width_is_z_sqrt_var_over_n():
    assert stats.variance_half_width(4.0, 16) == pytest.approx(1.96 * 0.5, abs=0)
    np.testing.assert_array_equal(stats.variance_half_width(np.array([1.0, 9.0]), 4), [0.98, 1.96 * 1.5])
    assert stats.variance_half_width(4.0, 16, q=3.0) == 1.5


def test_sample_ci_normal_and_student():
    v = [1.0, 2.0, 3.0, 4.0]
    m, h = stats.sample_ci(v)
    assert m == 2.5 and h == 1.96 * float(np.std(v, ddof=1)) / 2.0
    m, h = stats.sample_ci(v, student=True)
    assert h == pytest.approx(3.182446305284263 * math.sqrt(5 / 3) / 2, rel=1e-12)  # t_3(0.975)
    assert stats.t95(10) == pytest.approx(2.262157162798205, rel=1e-12) and math.isnan(stats.t95(1))
    m, h = stats.sample_ci([5.0])
    assert m == 5.0 and math.isnan(h)
    assert all(math.isnan(x) for x in stats.sample_ci([]))


def test_wilson_interval():
    lo, hi = stats.wilson_interval(5, 10)
    assert (lo, hi) == pytest.approx((0.2365896, 0.7634104), abs=1e-7)
    assert stats.wilson_interval(0, 20)[0] == 0.0 and all(math.isnan(x) for x in stats.wilson_interval(0, 0))


def test_the_sites_use_the_helper():
    """The intervals reported elsewhere are these (same numbers as before the move: the same expressions)."""
    from vnsim import metrics
    from vnsim.experiments.reproduce import claims

    assert metrics.wilson_interval is stats.wilson_interval
    v = [0.5, 1.5, 2.0]
    m, h = stats.sample_ci(v)
    assert claims.mean_ci([*v, None, float("nan")]) == (m, (m - h, m + h))
