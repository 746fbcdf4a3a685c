"""What is measured, once (SPEC section 6): mergeable per-scheme statistics.

An engine fills :class:`PathAccumulators` (arrays over the paths of one chunk)
and reduces them with :meth:`SchemeStats.from_paths`; chunks merge with
:meth:`SchemeStats.merge`. Memory grows with bins, grid length and sample
paths, never with paths × steps, so a chunk is the unit a cluster can farm out.

Statistics over runs (intervals, tracking error, R distribution, rates,
final ranges, time outside Ω_x) use surviving paths only; saturations and
failures are counted over all paths. Envelopes are over the paths alive at
each grid time (a path that fails later still contributes before it fails).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Interval histogram of SPEC 6: 0.01 s bins over [0, 0.1] plus one overflow bin.
INTERVAL_EDGES = np.round(np.linspace(0.0, 0.1, 11), 10)
#: Transmission-rate bins (s) for the rate-over-time curve.
RATE_BIN = 0.1
_EPS = 1e-9
#: Sums over paths are kept exactly, as integers in units of 2**-FIXED_BITS, so that the
#: result does not depend on how paths were chunked or merged (SPEC 4); per-path values
#: are rounded to that grid (2**-60 ≈ 9e-19), far below any reported digit.
FIXED_BITS = 60


#: Above this magnitude ``v * 2**FIXED_BITS`` overflows a float; such floats are whole numbers.
_FIXED_BIG = 2.0 ** (1023 - FIXED_BITS)


def _to_fixed(v: float) -> int:
    if abs(v) < _FIXED_BIG:
        return int(round(v * 2.0**FIXED_BITS))  # exact scaling by a power of two, then round
    if not np.isfinite(v):
        raise ValueError(f"exact_sum: non-finite value {v}")
    return int(v) << FIXED_BITS  # a float this large is an integer: exact


def exact_sum(values) -> int:
    """Order-independent sum of finite floats as a fixed-point integer (see ``FIXED_BITS``).

    Exact for every finite float, however large; a non-finite value raises
    ``ValueError`` (:meth:`SchemeStats.from_paths` fails such paths first).
    """
    return sum(_to_fixed(float(v)) for v in np.ravel(values))


def from_fixed(total) -> float:
    """Float value of a fixed-point sum (or a tuple of them, returned as an array); ±inf beyond the float range."""
    if isinstance(total, tuple):
        return np.array([from_fixed(t) for t in total])
    try:
        return total / 2**FIXED_BITS  # int / int: correctly rounded
    except OverflowError:
        return float("inf") if total > 0 else float("-inf")


def interval_bin(T):
    """Histogram bin of intervals ``T``: 0..9 for ``[i·0.01, (i+1)·0.01)``, 10 for ``>= 0.1``.

    A nudge of 1e-9 s keeps intervals that are exact multiples of ``dt``
    (event-triggered) in the bin they belong to despite round-off.
    """
    return np.minimum(np.floor(np.asarray(T) / 0.01 + _EPS), 10).astype(np.int64)


@dataclass
class PathAccumulators:
    """Per-path running sums of one chunk (arrays with leading axis = paths)."""

    n_paths: int
    n_out: int
    packets: int
    n_grid: int
    n_rate_bins: int
    transmissions: np.ndarray = field(init=False)
    n_intervals: np.ndarray = field(init=False)
    interval_sum: np.ndarray = field(init=False)
    interval_min: np.ndarray = field(init=False)
    interval_hist: np.ndarray = field(init=False)
    R_counts: np.ndarray = field(init=False)
    saturations: np.ndarray = field(init=False)
    time_outside_omega: np.ndarray = field(init=False)
    abs_error_integral: np.ndarray = field(init=False)
    rate_counts: np.ndarray = field(init=False)
    env_min: np.ndarray = field(init=False)
    env_max: np.ndarray = field(init=False)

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
        self.rate_counts = np.zeros((P, self.n_rate_bins), np.int64)
        self.env_min = np.full((self.n_grid, self.n_out), np.inf)
        self.env_max = np.full((self.n_grid, self.n_out), -np.inf)

    def record_transmissions(self, idx, t, R, interval, has_interval, saturated, outside_T):
        """Book transmissions of paths ``idx`` at times ``t`` with ``R`` packets usable."""
        self.transmissions[idx] += 1
        self.R_counts[idx, R] += 1
        self.saturations[idx] += saturated
        self.time_outside_omega[idx] += outside_T
        rb = np.minimum((np.asarray(t) / RATE_BIN + _EPS).astype(np.int64), self.n_rate_bins - 1)
        self.rate_counts[idx, rb] += 1
        j = idx[has_interval]
        T = interval[has_interval]
        self.n_intervals[j] += 1
        self.interval_sum[j] += T
        self.interval_min[j] = np.minimum(self.interval_min[j], T)
        self.interval_hist[j, interval_bin(T)] += 1

    def record_grid(self, i, out, alive):
        """Envelope of the outputs at grid point ``i`` over paths alive there."""
        if alive.any():
            o = out[alive]
            self.env_min[i] = np.minimum(self.env_min[i], o.min(axis=0))
            self.env_max[i] = np.maximum(self.env_max[i], o.max(axis=0))


@dataclass
class SchemeStats:
    """Mergeable statistics of one scheme (trigger) over any number of paths."""

    name: str
    kind: str
    horizon: float
    dt: float
    packets: int
    output_names: tuple
    output_units: tuple
    runs: int = 0
    failed_runs: int = 0
    failure_times: list = field(default_factory=list)
    failure_reasons: dict = field(default_factory=dict)
    saturations: int = 0
    transmissions: int = 0
    n_intervals: int = 0
    interval_sum_fx: int = 0
    interval_min: float = float("inf")
    interval_hist: np.ndarray = field(default_factory=lambda: np.zeros(11, np.int64))
    R_counts: np.ndarray | None = None
    time_outside_omega_fx: int = 0
    err_sum_fx: tuple | None = None
    err_sumsq_fx: tuple | None = None
    final_min: np.ndarray | None = None
    final_max: np.ndarray | None = None
    rate_counts: np.ndarray | None = None
    env_min: np.ndarray | None = None
    env_max: np.ndarray | None = None
    samples: list = field(default_factory=list)
    partial: bool = False

    @property
    def survivors(self) -> int:
        return self.runs - self.failed_runs

    @classmethod
    def from_paths(cls, meta: dict, acc: PathAccumulators, failed, fail_time, fail_reason,
                   final_out, samples) -> "SchemeStats":
        """Reduce one chunk's per-path accumulators (survivors only, see module docstring).

        A path that the engine let finish but whose accumulated values are not
        finite (e.g. a tracking error of 1e200 whose square overflows) fails
        here, at the horizon, with reason ``"non-finite"``: its numbers cannot
        enter a mean, and the run must not crash.
        """
        horizon = meta["horizon"]
        with np.errstate(over="ignore", invalid="ignore"):
            err_all = acc.abs_error_integral / horizon
            finite = (np.isfinite(acc.interval_sum) & np.isfinite(acc.time_outside_omega)
                      & np.all(np.isfinite(err_all**2), axis=1) & np.all(np.isfinite(final_out), axis=1))
        bad = ~np.asarray(failed, bool) & ~finite
        if bad.any():
            failed = np.asarray(failed, bool) | bad
            fail_time = np.where(bad, horizon, fail_time)
            fail_reason = np.where(bad, "non-finite", fail_reason).astype(object)
        ok = ~failed
        err = err_all[ok]
        reasons: dict = {}
        for r in fail_reason[failed]:
            reasons[str(r)] = reasons.get(str(r), 0) + 1
        fo = final_out[ok]
        return cls(
            **meta,
            runs=acc.n_paths,
            failed_runs=int(failed.sum()),
            failure_times=[float(t) for t in fail_time[failed]],
            failure_reasons=reasons,
            saturations=int(acc.saturations.sum()),
            transmissions=int(acc.transmissions[ok].sum()),
            n_intervals=int(acc.n_intervals[ok].sum()),
            interval_sum_fx=exact_sum(acc.interval_sum[ok]),
            interval_min=float(acc.interval_min[ok].min()) if ok.any() else float("inf"),
            interval_hist=acc.interval_hist[ok].sum(axis=0),
            R_counts=acc.R_counts[ok].sum(axis=0),
            time_outside_omega_fx=exact_sum(acc.time_outside_omega[ok]),
            err_sum_fx=tuple(exact_sum(err[:, j]) for j in range(acc.n_out)),
            err_sumsq_fx=tuple(exact_sum(err[:, j] ** 2) for j in range(acc.n_out)),
            final_min=fo.min(axis=0) if ok.any() else np.full(acc.n_out, np.nan),
            final_max=fo.max(axis=0) if ok.any() else np.full(acc.n_out, np.nan),
            rate_counts=acc.rate_counts[ok].sum(axis=0),
            env_min=acc.env_min,
            env_max=acc.env_max,
            samples=samples,
        )

    def merge(self, other: "SchemeStats") -> "SchemeStats":
        """Combine two disjoint sets of paths of the same scheme."""
        def fmin(a, b):
            return np.fmin(a, b) if a is not None else b

        def fmax(a, b):
            return np.fmax(a, b) if a is not None else b

        def add(a, b):
            return a + b if a is not None else b

        reasons = dict(self.failure_reasons)
        for k, v in other.failure_reasons.items():
            reasons[k] = reasons.get(k, 0) + v
        return SchemeStats(
            name=self.name, kind=self.kind, horizon=self.horizon, dt=self.dt, packets=self.packets,
            output_names=self.output_names, output_units=self.output_units,
            runs=self.runs + other.runs,
            failed_runs=self.failed_runs + other.failed_runs,
            failure_times=self.failure_times + other.failure_times,
            failure_reasons=reasons,
            saturations=self.saturations + other.saturations,
            transmissions=self.transmissions + other.transmissions,
            n_intervals=self.n_intervals + other.n_intervals,
            interval_sum_fx=self.interval_sum_fx + other.interval_sum_fx,
            interval_min=min(self.interval_min, other.interval_min),
            interval_hist=self.interval_hist + other.interval_hist,
            R_counts=add(self.R_counts, other.R_counts),
            time_outside_omega_fx=self.time_outside_omega_fx + other.time_outside_omega_fx,
            err_sum_fx=tuple(a + b for a, b in zip(self.err_sum_fx, other.err_sum_fx)),
            err_sumsq_fx=tuple(a + b for a, b in zip(self.err_sumsq_fx, other.err_sumsq_fx)),
            final_min=fmin(self.final_min, other.final_min),
            final_max=fmax(self.final_max, other.final_max),
            rate_counts=add(self.rate_counts, other.rate_counts),
            env_min=fmin(self.env_min, other.env_min),
            env_max=fmax(self.env_max, other.env_max),
            samples=sorted(self.samples + other.samples, key=lambda s: s["path"]),
            partial=self.partial or other.partial,
        )

    # --- derived quantities -------------------------------------------------
    @property
    def interval_sum(self) -> float:
        """Sum of the pooled intervals (s)."""
        return from_fixed(self.interval_sum_fx)

    @property
    def time_outside_omega(self) -> float:
        """Total time outside Ω_x over surviving runs (s)."""
        return from_fixed(self.time_outside_omega_fx)

    @property
    def err_sum(self):
        """Per output, the sum over surviving runs of the time-averaged absolute tracking error."""
        return None if self.err_sum_fx is None else from_fixed(self.err_sum_fx)

    @property
    def err_sumsq(self):
        """Per output, the sum of squares of the same."""
        return None if self.err_sumsq_fx is None else from_fixed(self.err_sumsq_fx)

    def tracking_error(self):
        """Mean of ``(1/T)∫|x_i − x_i^d| dt`` over survivors and its 95% CI half-width, per output."""
        n = self.survivors
        nan = np.full(len(self.output_names), np.nan)
        if n == 0 or self.err_sum is None:
            return nan, nan
        mean = self.err_sum / n
        if n < 2:  # one run has no spread to estimate: the half-width is undefined, not 0
            return mean, nan
        with np.errstate(over="ignore", invalid="ignore"):
            var = np.maximum(self.err_sumsq / n - mean**2, 0.0) * (n / (n - 1))
        return mean, 1.96 * np.sqrt(var / n)

    @property
    def interval_mean(self) -> float:
        return self.interval_sum / self.n_intervals if self.n_intervals else float("nan")

    @property
    def frac_below_10ms(self) -> float:
        return float(self.interval_hist[0] / self.n_intervals) if self.n_intervals else float("nan")

    @property
    def received_mean(self) -> float:
        if self.R_counts is None or self.R_counts.sum() == 0:
            return float("nan")
        return float(self.R_counts @ np.arange(len(self.R_counts)) / self.R_counts.sum())

    def rate_over_time(self):
        """Transmissions per second per surviving run in bins of ``RATE_BIN`` seconds: ``(t_left, rate)``."""
        n = max(self.survivors, 1)
        rc = self.rate_counts if self.rate_counts is not None else np.zeros(0)
        return np.arange(len(rc)) * RATE_BIN, rc / (n * RATE_BIN)


def wilson_interval(k, n, z=1.96):
    """Wilson score interval for a binomial proportion ``k / n`` (SPEC 5)."""
    if n == 0:
        return (float("nan"), float("nan"))
    p = k / n
    den = 1 + z**2 / n
    centre = (p + z**2 / (2 * n)) / den
    half = z * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / den
    return (float(max(0.0, centre - half)), float(min(1.0, centre + half)))
