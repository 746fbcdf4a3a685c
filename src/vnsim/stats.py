"""Confidence intervals, written once: the normal and Student-t half-widths and Wilson's interval.

Every 95% interval that vnsim reports comes from here (docs/semantics.md#theory):

* :func:`variance_half_width` — ``q √(var / n)`` from a variance, the form of the statistics kept as
  exact sums (:meth:`vnsim.metrics.SchemeStats.tracking_error`, the stability curve);
* :func:`sample_ci` — mean and half-width ``q s / √n`` of a sample (``s`` with ``ddof = 1``), with
  ``q`` the normal quantile :data:`Z95` or Student's ``t_{n−1}`` quantile (:func:`t95`);
* :func:`wilson_interval` — Wilson's score interval of a proportion.

The two forms of the half-width are kept as they were written where they are used, so that
every reported number keeps its bits (``q √(var/n)`` and ``q s / √n`` round differently).
"""

from __future__ import annotations

import math

import numpy as np

#: Two-sided 95% normal quantile (the CLT interval ``mean ± 1.96 s/√n``).
Z95 = 1.96


def t95(n: int) -> float:
    """Two-sided 95% Student quantile ``t_{n−1}(0.975)`` for a sample of ``n`` (NaN for ``n < 2``)."""
    if n < 2:
        return float("nan")
    from scipy.special import stdtrit  # scipy.special, not scipy.stats: a third of the import time

    return float(stdtrit(n - 1, 0.975))


def variance_half_width(var, n, q: float = Z95):
    """Half-width ``q √(var / n)`` of the interval of a mean whose sample variance is ``var``.

    Parameters
    ----------
    var : sample variance (``ddof = 1``), a number or an array (one per output)
    n : sample size
    q : the quantile (default the normal :data:`Z95`)
    """
    return q * np.sqrt(var / n)


def sample_ci(values, student: bool = False) -> tuple[float, float]:
    """Mean of ``values`` and the half-width ``q s / √n`` of its 95% interval.

    ``q`` is :data:`Z95`, or Student's quantile :func:`t95` with ``student``. NaN mean with no
    values; NaN half-width with fewer than two (one value has no spread to estimate).
    """
    v = np.asarray(values, float)
    if v.size == 0:
        return float("nan"), float("nan")
    m = float(v.mean())
    if v.size < 2:
        return m, float("nan")
    q = t95(v.size) if student else Z95
    return m, q * float(v.std(ddof=1)) / math.sqrt(v.size)


def wilson_interval(k, n, z=Z95):
    """Wilson score interval for a binomial proportion ``k / n`` (docs/semantics.md#theory)."""
    if n == 0:
        return (float("nan"), float("nan"))
    p = k / n
    den = 1 + z**2 / n
    centre = (p + z**2 / (2 * n)) / den
    half = z * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / den
    return (float(max(0.0, centre - half)), float(min(1.0, centre + half)))
