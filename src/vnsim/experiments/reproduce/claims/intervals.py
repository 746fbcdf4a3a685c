"""The confidence intervals and their printing that the claims' rules read (pure functions of numbers)."""

from __future__ import annotations

import math

import numpy as np

from vnsim.stats import Z95, sample_ci, wilson_interval


def mean_ci(values):
    """Mean of the finite ``values`` (None and NaN left out) and its normal 95% CI ``(lo, hi)``; NaN where undefined."""
    m, h = sample_ci([x for x in values if x is not None and np.isfinite(x)])
    return m, (m - h, m + h)


def cluster_fraction_ci(k_runs, n_runs, z: float = Z95):
    """Pooled fraction ``Σk/Σn`` with a 95% CI clustered by run (ratio estimator), clipped to [0, 1].

    Intervals of one run are not independent, so the run is the sampling unit.
    Falls back to the Wilson interval on pooled counts when there are fewer
    than two runs or no event at all (the clustered variance would be 0).
    """
    k = np.asarray(k_runs, float)
    n = np.asarray(n_runs, float)
    K, N = float(k.sum()), float(n.sum())
    if N == 0:
        return float("nan"), (float("nan"), float("nan"))
    p = K / N
    m = len(n)
    if m < 2 or K == 0:
        return p, wilson_interval(int(K), int(N), z)
    nbar = N / m
    var = float(((k - p * n) ** 2).sum()) / (m * (m - 1) * nbar**2)
    h = z * math.sqrt(var)
    return p, (max(0.0, p - h), min(1.0, p + h))


def _disjoint(a, b) -> bool:
    return bool(a[1] < b[0] or b[1] < a[0])


def _overlap(a, b) -> bool:
    return not _disjoint(a, b)


def _ci_str(ci, fmt="{:.3g}"):
    if ci is None or any(v is None or not np.isfinite(v) for v in ci):
        return "—"
    return "[" + fmt.format(ci[0]) + ", " + fmt.format(ci[1]) + "]"


def _ratio_ci(a, ha, b, hb):
    """``a/b`` and a delta-method 95% CI from the two half-widths."""
    if b <= 0 or a < 0:
        return float("nan"), (float("nan"), float("nan"))
    r = a / b
    rel = math.sqrt((ha / a) ** 2 + (hb / b) ** 2) if a > 0 else float("inf")
    return r, (r * (1 - rel), r * (1 + rel))


def _log_ratio_se(a, ha, b, hb) -> float:
    """Standard error of ``log(a/b)`` from the two 95% half-widths (delta method, independent samples)."""
    if a <= 0 or b <= 0:
        return float("inf")
    return math.sqrt((ha / Z95 / a) ** 2 + (hb / Z95 / b) ** 2)



def _log_mean_ci(values):
    """Geometric mean of positive ``values`` and its 95% Student CI (from the mean and spread of the logs)."""
    m, h = sample_ci(np.log(np.asarray(values, float)), student=True)
    return float(np.exp(m)), (float(np.exp(m - h)), float(np.exp(m + h)))

