"""What an engine books per path of one chunk: :class:`PathAccumulators`, and the interval histogram's
edges (docs/semantics.md#metrics)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Interval histogram of docs/semantics.md#metrics: 0.01 s bins over [0, 0.1] plus one overflow bin.
INTERVAL_EDGES = np.round(np.linspace(0.0, 0.1, 11), 10)


@dataclass
class PathAccumulators:
    """Per-path running sums of one chunk (arrays with leading axis = paths).

    ``n_stab`` is the number of stability points (:attr:`StabilitySetup.n_pts`; 0:
    none are booked): ``stab_at`` (P, n_stab) and ``stab_sup`` (P, n_stab − 1),
    NaN until :func:`book_norm` writes them.
    """

    n_paths: int
    n_out: int
    packets: int
    n_grid: int
    n_rate_bins: int
    n_stab: int = 0
    #: links per path (the model's ``n_links``); the ``link_*`` arrays have a link axis after the path axis
    n_links: int = 1
    transmissions: np.ndarray = field(init=False)
    n_intervals: np.ndarray = field(init=False)
    interval_sum: np.ndarray = field(init=False)
    interval_min: np.ndarray = field(init=False)
    interval_hist: np.ndarray = field(init=False)
    R_counts: np.ndarray = field(init=False)
    saturations: np.ndarray = field(init=False)
    time_outside_omega: np.ndarray = field(init=False)
    abs_error_integral: np.ndarray = field(init=False)
    #: per output, ``∫ x̄² dt`` (trapezoid, as ``abs_error_integral``) and ``max_t |x̄|`` on the grid
    sq_error_integral: np.ndarray = field(init=False)
    abs_error_max: np.ndarray = field(init=False)
    rate_counts: np.ndarray = field(init=False)
    env_min: np.ndarray = field(init=False)
    env_max: np.ndarray = field(init=False)
    stab_at: np.ndarray = field(init=False)
    stab_sup: np.ndarray = field(init=False)
    link_transmissions: np.ndarray = field(init=False)
    link_n_intervals: np.ndarray = field(init=False)
    link_interval_sum: np.ndarray = field(init=False)
    link_interval_min: np.ndarray = field(init=False)
    link_interval_hist: np.ndarray = field(init=False)
    link_R_counts: np.ndarray = field(init=False)
    link_saturations: np.ndarray = field(init=False)

    def __post_init__(self):
        P = self.n_paths
        self.transmissions = np.zeros(P, np.int64)
        self.n_intervals = np.zeros(P, np.int64)
        self.interval_sum = np.zeros(P)
        self.interval_min = np.full(P, np.inf)
        self.interval_hist = np.zeros((P, 11), np.int64)
        self.R_counts = np.zeros((P, self.packets + 1), np.int64)
        self.saturations = np.zeros(P, np.int64)
        self.time_outside_omega = np.zeros(P)
        self.abs_error_integral = np.zeros((P, self.n_out))
        self.sq_error_integral = np.zeros((P, self.n_out))
        self.abs_error_max = np.zeros((P, self.n_out))
        self.rate_counts = np.zeros((P, self.n_rate_bins), np.int64)
        self.env_min = np.full((self.n_grid, self.n_out), np.inf)
        self.env_max = np.full((self.n_grid, self.n_out), -np.inf)
        self.stab_at = np.full((P, self.n_stab), np.nan)
        self.stab_sup = np.full((P, max(self.n_stab - 1, 0)), np.nan)
        K = self.n_links
        self.link_transmissions = np.zeros((P, K), np.int64)
        self.link_n_intervals = np.zeros((P, K), np.int64)
        self.link_interval_sum = np.zeros((P, K))
        self.link_interval_min = np.full((P, K), np.inf)
        self.link_interval_hist = np.zeros((P, K, 11), np.int64)
        self.link_R_counts = np.zeros((P, K, self.packets + 1), np.int64)
        self.link_saturations = np.zeros((P, K), np.int64)

    def record_grid(self, i, out, alive):
        """Envelope of the outputs at grid point ``i`` over paths alive there."""
        if alive.any():
            o = out[alive]
            self.env_min[i] = np.minimum(self.env_min[i], o.min(axis=0))
            self.env_max[i] = np.maximum(self.env_max[i], o.max(axis=0))
