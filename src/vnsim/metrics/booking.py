"""The per-path booking both engines compile: transmissions, links, the stability norm.

The only part of :mod:`vnsim.metrics` whose code the kernels run, so the only part in the
kernels' cache stamp (:data:`vnsim.kernel.cache.KERNEL_SOURCES`): editing the statistics
does not recompile the kernels. Functions on one path (floats) or, where said, on arrays.
"""

from __future__ import annotations

import numpy as np

from vnsim.kernel.lanes import inline_in_kernel

#: Transmission-rate bins (s) for the rate-over-time curve.
RATE_BIN = 0.1
#: nudge (s) that keeps intervals that are exact multiples of ``dt`` in their bin despite round-off
BIN_EPS = 1e-9


def interval_bin(T):
    """Histogram bin of intervals ``T`` (a float or an array; the bin as a float): 0..9 for
    ``[i·0.01, (i+1)·0.01)``, 10 for ``>= 0.1``.

    A nudge of 1e-9 s keeps intervals that are exact multiples of ``dt``
    (event-triggered) in the bin they belong to despite round-off.
    """
    return np.minimum(np.floor(T / 0.01 + BIN_EPS), 10.0)


def weighted_norm(xbar, weights):
    """``|x̄|_w = max_c weights[c] * |x̄[c]|`` of a component-major ``xbar`` (NaN propagates).

    ``xbar[c]`` is component ``c``: a float in compiled code, an array over paths
    in NumPy. Written so that numba compiles it as is (no ``axis=``, no Python max).
    """
    r = weights[0] * np.abs(xbar[0])
    for c in range(1, len(weights)):
        r = np.maximum(r, weights[c] * np.abs(xbar[c]))
    return r


def book_norm(stab_at, stab_sup, j, i, v, m):
    """Book the norm ``v`` of row(s) ``j`` at fine grid point ``i`` (``t = i * dt``).

    ``stab_at[j, b]`` is the value at ``t = b * step`` (``i = b * m``);
    ``stab_sup[j, b]`` the supremum over the fine points in ``(b * step, (b + 1) * step]``.
    Together they give ``sup_{t >= τ}`` on the fine grid for any τ on the stability grid.
    """
    book_norm_at(stab_at, stab_sup, j, i // m if i % m == 0 else -1, (i - 1) // m if i > 0 else -1, v)


def book_norm_at(stab_at, stab_sup, j, at, sup, v):
    """:func:`book_norm` with its columns given: ``at`` of ``stab_at`` (``-1``: not a point of the
    stability grid), ``sup`` of ``stab_sup`` (``-1``: none). The compiled engine computes them once a
    grid step for all its lanes (two integer divisions per lane and step were a tenth of its time)."""
    if at >= 0:
        stab_at[j, at] = v
    if sup >= 0:
        stab_sup[j, sup] = np.fmax(stab_sup[j, sup], v)


@inline_in_kernel
def book_transmission(acc, j, t, R, interval, has_interval, saturated, outside_T):
    """Book a transmission of path row ``j`` at ``t`` with ``R`` packets usable (docs/semantics.md#metrics).

    ``acc`` is a :class:`PathAccumulators` (reference engine) or the tuple of the same
    arrays with the same names (compiled engine); ``interval`` is ``t_k − t_{k−1}``,
    counted when ``has_interval`` (not for the first transmission); ``outside_T`` is the
    time until the next transmission spent outside ``Ω_x`` (0 inside).
    """
    acc.transmissions[j] += 1
    acc.R_counts[j, R] += 1
    if saturated:
        acc.saturations[j] += 1
    acc.time_outside_omega[j] += outside_T
    rb = min(int(t / RATE_BIN + BIN_EPS), acc.rate_counts.shape[1] - 1)
    acc.rate_counts[j, rb] += 1
    if has_interval:
        acc.n_intervals[j] += 1
        acc.interval_sum[j] += interval
        acc.interval_min[j] = min(acc.interval_min[j], interval)
        acc.interval_hist[j, int(interval_bin(interval))] += 1


@inline_in_kernel
def book_link(acc, j, l, R, interval, has_interval, saturated):
    """Book the same transmission on link ``l`` of path row ``j`` (the ``link_*`` arrays, docs/semantics.md#metrics per link)."""
    acc.link_transmissions[j, l] += 1
    acc.link_R_counts[j, l, R] += 1
    if saturated:
        acc.link_saturations[j, l] += 1
    if has_interval:
        acc.link_n_intervals[j, l] += 1
        acc.link_interval_sum[j, l] += interval
        acc.link_interval_min[j, l] = min(acc.link_interval_min[j, l], interval)
        acc.link_interval_hist[j, l, int(interval_bin(interval))] += 1
