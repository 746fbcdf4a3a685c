"""What is measured, once (docs/semantics.md#metrics): mergeable per-scheme statistics.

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

from vnsim.stats import variance_half_width, wilson_interval  # noqa: F401 (wilson_interval: re-exported)

from vnsim.metrics.booking import (RATE_BIN, BIN_EPS, book_link, book_norm, book_norm_at, book_transmission,  # noqa: F401
                                   interval_bin, weighted_norm)

#: Interval histogram of docs/semantics.md#metrics: 0.01 s bins over [0, 0.1] plus one overflow bin.
INTERVAL_EDGES = np.round(np.linspace(0.0, 0.1, 11), 10)
#: Sums over paths are kept exactly, as integers in units of 2**-FIXED_BITS, so that the
#: result does not depend on how paths were chunked or merged (docs/semantics.md#one-path); per-path values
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
    #: column names and units of each sample path's ``state`` array (states, estimates ``*_hat``, ``U``),
    #: so that :mod:`vnsim.records` can read the samples by name
    sample_names: tuple = ()
    sample_units: tuple = ()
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
    #: stability estimates (Definition 1): the resolved settings (from ``meta``; None: not
    #: measured), exact sums over survivors of ``k = |x̄(t_b)|_w`` and ``k²`` in fixed point per
    #: stability point (:func:`exact_moments`), and exceedance counts over ALL runs, a failed
    #: run counted as one: ``p1_counts[q, e]`` for ``(tau[q], eps[e])``, ``p2_counts[e]``
    stability: StabilitySetup | None = None
    stab_sum_fx: tuple | None = None
    stab_sumsq_fx: tuple | None = None
    p1_counts: np.ndarray | None = None
    p2_counts: np.ndarray | None = None
    #: per link (axis 0: link ℓ of the model's ``n_links``; None from engines that book no links): the
    #: same counts as the totals above, which are their sums over links (minimum for ``interval_min``)
    link_transmissions: np.ndarray | None = None
    link_n_intervals: np.ndarray | None = None
    link_interval_sum_fx: tuple | None = None
    link_interval_min: np.ndarray | None = None
    link_interval_hist: np.ndarray | None = None
    link_R_counts: np.ndarray | None = None
    link_saturations: np.ndarray | None = None
    #: per output over survivors, exact sums of each run's ``max_t |x̄|`` and of its RMS
    #: ``sqrt((1/T) ∫ x̄² dt)``, and of their squares (means and CIs: :meth:`error_max`, :meth:`error_rms`)
    errmax_sum_fx: tuple | None = None
    errmax_sumsq_fx: tuple | None = None
    rms_sum_fx: tuple | None = None
    rms_sumsq_fx: tuple | None = None
    #: set by :func:`vnsim.ci_target.run_to_target` on its result (targets, half-widths, runs used);
    #: describes a finished run, so :meth:`merge` does not carry it
    ci_target: dict | None = None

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
                      & np.all(np.isfinite(err_all**2), axis=1) & np.all(np.isfinite(final_out), axis=1)
                      & ~np.any(acc.stab_at >= 2.0**900, axis=1))  # beyond exact_moments' range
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
            **_stability_fields(meta.get("stability"), acc, failed),
            **_link_fields(acc, ok),
            **_peak_fields(acc, ok, horizon),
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
            sample_names=self.sample_names, sample_units=self.sample_units,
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
            **_merge_stability(self, other),
            **_merge_links(self, other),
            **{k: (None if getattr(self, k) is None or getattr(other, k) is None else
                   tuple(a + b for a, b in zip(getattr(self, k), getattr(other, k))))
               for k in ("errmax_sum_fx", "errmax_sumsq_fx", "rms_sum_fx", "rms_sumsq_fx")},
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
        return mean, variance_half_width(var, n)

    def _mean_ci(self, s_fx, sq_fx):
        n = self.survivors
        nan = np.full(len(self.output_names), np.nan)
        if n == 0 or s_fx is None:
            return nan, nan
        mean = from_fixed(s_fx) / n
        if n < 2:
            return mean, nan
        with np.errstate(over="ignore", invalid="ignore"):
            var = np.maximum(from_fixed(sq_fx) / n - mean**2, 0.0) * (n / (n - 1))
        return mean, variance_half_width(var, n)

    def error_max(self):
        """Mean over survivors of ``max_t |x̄_i|`` per output and its 95% CI half-width."""
        return self._mean_ci(self.errmax_sum_fx, self.errmax_sumsq_fx)

    def error_rms(self):
        """Mean over survivors of ``sqrt((1/T) ∫ x̄_i² dt)`` per output and its 95% CI half-width."""
        return self._mean_ci(self.rms_sum_fx, self.rms_sumsq_fx)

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


def _link_fields(acc: PathAccumulators, ok) -> dict:
    """The per-link fields of :meth:`SchemeStats.from_paths`: survivors, but saturations over all paths (as the totals)."""
    K = acc.n_links
    return dict(link_transmissions=acc.link_transmissions[ok].sum(axis=0),
                link_n_intervals=acc.link_n_intervals[ok].sum(axis=0),
                link_interval_sum_fx=tuple(exact_sum(acc.link_interval_sum[ok, l]) for l in range(K)),
                link_interval_min=(acc.link_interval_min[ok].min(axis=0) if ok.any() else np.full(K, np.inf)),
                link_interval_hist=acc.link_interval_hist[ok].sum(axis=0),
                link_R_counts=acc.link_R_counts[ok].sum(axis=0),
                link_saturations=acc.link_saturations.sum(axis=0))


def _peak_fields(acc: PathAccumulators, ok, horizon) -> dict:
    """Per-run peak and RMS errors of :meth:`SchemeStats.from_paths` (survivors)."""
    with np.errstate(over="ignore", invalid="ignore"):
        mx = acc.abs_error_max[ok]
        rms = np.sqrt(acc.sq_error_integral[ok] / horizon)
        fin = np.isfinite(mx * mx) & np.isfinite(rms * rms)
    mx, rms = np.where(fin, mx, 0.0), np.where(fin, rms, 0.0)  # non-finite runs were failed by from_paths
    n = acc.n_out
    return dict(errmax_sum_fx=tuple(exact_sum(mx[:, c]) for c in range(n)),
                errmax_sumsq_fx=tuple(exact_sum(mx[:, c] ** 2) for c in range(n)),
                rms_sum_fx=tuple(exact_sum(rms[:, c]) for c in range(n)),
                rms_sumsq_fx=tuple(exact_sum(rms[:, c] ** 2) for c in range(n)))


def _merge_links(a: "SchemeStats", b: "SchemeStats") -> dict:
    """The per-link fields of :meth:`SchemeStats.merge` (None where one part booked no links)."""
    if a.link_transmissions is None or b.link_transmissions is None:
        return {}
    return dict(link_transmissions=a.link_transmissions + b.link_transmissions,
                link_n_intervals=a.link_n_intervals + b.link_n_intervals,
                link_interval_sum_fx=tuple(x + y for x, y in zip(a.link_interval_sum_fx, b.link_interval_sum_fx)),
                link_interval_min=np.minimum(a.link_interval_min, b.link_interval_min),
                link_interval_hist=a.link_interval_hist + b.link_interval_hist,
                link_R_counts=a.link_R_counts + b.link_R_counts,
                link_saturations=a.link_saturations + b.link_saturations)


def _stability_fields(setup, acc: PathAccumulators, failed) -> dict:
    """The stability sums of :meth:`SchemeStats.from_paths` (none where not measured; ``meta`` holds ``setup``)."""
    if setup is None or acc.n_stab == 0:  # an engine that does not book norms yet
        return {}
    if acc.n_stab != setup.n_pts:
        raise ValueError(f"stability: the engine booked {acc.n_stab} points, the settings have {setup.n_pts}")
    ok = ~np.asarray(failed, bool)
    at = acc.stab_at[ok]
    if np.isnan(at).any():
        raise ValueError("stability: a surviving path has a stability point the engine did not book")
    s1, s2 = exact_moments(at)
    p1, p2 = stability_counts(setup, acc.stab_at, acc.stab_sup, failed)
    return dict(stab_sum_fx=s1, stab_sumsq_fx=s2, p1_counts=p1, p2_counts=p2)


def _merge_stability(a: SchemeStats, b: SchemeStats) -> dict:
    """The stability fields of :meth:`SchemeStats.merge`: exact sums add; not measured in one part = not measured."""
    if a.stab_sum_fx is None or b.stab_sum_fx is None:
        return dict(stability=a.stability if a.stability is not None else b.stability)
    if a.stability != b.stability:
        raise ValueError("stability: cannot merge statistics with different stability settings")
    return dict(stability=a.stability,
                stab_sum_fx=tuple(x + y for x, y in zip(a.stab_sum_fx, b.stab_sum_fx)),
                stab_sumsq_fx=tuple(x + y for x, y in zip(a.stab_sumsq_fx, b.stab_sumsq_fx)),
                p1_counts=a.p1_counts + b.p1_counts, p2_counts=a.p2_counts + b.p2_counts)


# --- stochastic stability (paper Definition 1, docs/semantics.md#theory) ------------------------
#: Default spacing of the stability grid (s): the largest whole number of dt up to this that divides the horizon.
STABILITY_STEP = 0.1
#: Default P1 times τ as fractions of the horizon (2, 5 and 8 s for the paper's 10 s).
STABILITY_TAU_FRACTIONS = (0.2, 0.5, 0.8)


def _floats(key, v):
    try:
        out = tuple(float(x) for x in (v if isinstance(v, (list, tuple, np.ndarray)) else [v]))
    except (TypeError, ValueError):
        raise ValueError(f"{key}: must be a list of numbers (got {v!r})") from None
    if not all(np.isfinite(out)):
        raise ValueError(f"{key}: must be finite (got {list(out)})")
    return out


@dataclass(frozen=True)
class StabilitySpec:
    """What the stochastic-stability estimates measure (paper Definition 1, docs/semantics.md#theory).

    The norm is ``|x̄|_w = max_c w_c |x̄_c|`` over the model's outputs minus their
    set-point (``outputs − setpoint``) in SI units (metres, radians), so ``eps``
    and ``delta`` are in those units; ``weights`` make the components comparable
    (e.g. ``(1, 180/π)`` measures α in degrees). All-ones weights are the
    paper's unweighted infinity norm.

    Parameters
    ----------
    step : spacing (s) of the grid on which ``E|x̄(t)|`` is reported; a whole number
        of ``dt`` that divides the horizon. ``None``: the largest such step up to
        :data:`STABILITY_STEP` (0.1 s for the paper's scenarios).
    tau : the times τ (s) of P1, on that grid and within the horizon. ``None``:
        0.2, 0.5 and 0.8 of the horizon rounded to the grid (2, 5, 8 s for 10 s).
    eps : the thresholds ε' (> 0) of P1 and P2, in the norm's units.
    delta : Δ (>= 0) of P2, in the norm's units.
    weights : one weight (>= 0, not all 0) per output; ``None``: all 1.
    """

    step: float | None = None
    tau: tuple | None = None
    eps: tuple = (0.05, 0.1, 0.5)
    delta: float = 0.0
    weights: tuple | None = None

    def __post_init__(self):
        if self.step is not None and not (np.isfinite(self.step) and self.step > 0):
            raise ValueError(f"stability.step: must be a positive number of seconds (got {self.step!r})")
        if self.tau is not None:
            tau = _floats("stability.tau", self.tau)
            if not tau or min(tau) < 0:
                raise ValueError(f"stability.tau: must be a non-empty list of times >= 0 (got {list(tau)})")
            object.__setattr__(self, "tau", tau)
        eps = _floats("stability.eps", self.eps)
        if not eps or min(eps) <= 0:
            raise ValueError(f"stability.eps: must be a non-empty list of numbers > 0 (got {list(eps)})")
        object.__setattr__(self, "eps", eps)
        if not (np.isfinite(self.delta) and self.delta >= 0):
            raise ValueError(f"stability.delta: must be a number >= 0 (got {self.delta!r})")
        if self.weights is not None:
            w = _floats("stability.weights", self.weights)
            if min(w, default=-1.0) < 0 or max(w) <= 0:
                raise ValueError(f"stability.weights: must be >= 0 and not all 0 (got {list(w)})")
            object.__setattr__(self, "weights", w)

    def resolve(self, horizon: float, dt: float, output_names, M: float = 0.0) -> "StabilitySetup":
        """The concrete grid, times and weights for a run of ``horizon`` seconds on the ``dt`` grid.

        Raises ``ValueError`` naming the key (``stability.step``, ``stability.tau``,
        ``stability.weights``) when the settings do not fit the scenario.
        """
        N = int(round(horizon / dt))
        if self.step is None:
            m = max(d for d in range(1, max(1, int(STABILITY_STEP / dt + 1e-9)) + 1) if N % d == 0)
        else:
            m = int(round(self.step / dt))
            if m < 1 or abs(m * dt - self.step) > 1e-9 * max(1.0, self.step) or N % m:
                raise ValueError(f"stability.step: must be a whole number of dt ({dt}) that divides the "
                                 f"horizon ({horizon}) (got {self.step})")
        step = m * dt
        last = N // m
        if self.tau is None:
            idx = tuple(sorted({int(round(f * last)) for f in STABILITY_TAU_FRACTIONS}))
        else:
            idx = []
            for t in self.tau:
                b = int(round(t / step))
                if abs(b * step - t) > 1e-9 * max(1.0, t) or b > last:
                    raise ValueError(f"stability.tau: every τ must be a multiple of the step ({step:g} s) "
                                     f"within the horizon ({horizon}) (got {t})")
                idx.append(b)
            idx = tuple(idx)
        n_out = len(output_names)
        w = self.weights if self.weights is not None else (1.0,) * n_out
        if len(w) != n_out:
            raise ValueError(f"stability.weights: needs one weight per output {list(output_names)} "
                             f"(got {len(w)})")
        return StabilitySetup(step=step, m=m, n_pts=last + 1, tau=tuple(round(b * step, 12) for b in idx), tau_index=idx,
                              eps=self.eps, delta=float(self.delta), weights=tuple(w),
                              output_names=tuple(output_names), M=float(M))


@dataclass(frozen=True)
class StabilitySetup:
    """A :class:`StabilitySpec` resolved for one scenario (what the engines and estimators use).

    ``m`` fine steps of ``dt`` per stability step; ``n_pts = horizon / step + 1``
    points ``t = b * step``; ``tau_index[q]`` is the point of ``tau[q]``; ``M`` the
    disturbance bound (E1/P1 are the paper's notions for ``M = 0``, E2/P2 for ``M > 0``).
    """

    step: float
    m: int
    n_pts: int
    tau: tuple
    tau_index: tuple
    eps: tuple
    delta: float
    weights: tuple
    output_names: tuple
    M: float = 0.0

    @property
    def times(self) -> np.ndarray:
        """The stability grid ``t_b = b * step`` (s; rounded to 1e-12 s so that 0.3 reads 0.3)."""
        return np.round(np.arange(self.n_pts) * self.step, 12)

    @property
    def weights_array(self) -> np.ndarray:
        return np.array(self.weights, dtype=np.float64)


def stability_setup(scn) -> StabilitySetup:
    """The resolved stability settings of a :class:`~vnsim.scenario.Scenario` (its ``stability`` field)."""
    spec = getattr(scn, "stability", None) or StabilitySpec()
    return spec.resolve(scn.horizon, scn.dt, scn.model.output_names, scn.model.error_bound().M)


#: Limb width (bits) of :func:`exact_moments`: limb products stay below 2**48, so int64
#: sums of up to 2**15 rows cannot overflow (three limbs hold any norm below 4096).
_LIMB = 24
_LIMB_ROWS = 1 << 15


def _limbs(k):
    """Non-negative whole-number floats ``k`` as int64 limbs: ``k = Σ_a d_a 2**(_LIMB a)`` (exact)."""
    out = []
    while True:
        hi = np.floor(k * 2.0**-_LIMB)  # scaling by a power of two is exact
        out.append((k - hi * 2.0**_LIMB).astype(np.int64))  # the low bits: representable, so exact
        if not hi.any():
            return out
        k = hi


def exact_moments(values):
    """Per column of ``values`` (rows = paths), exact ``Σ k`` and ``Σ k²`` with ``k = round(v · 2**FIXED_BITS)``.

    Vectorised fixed point (the same ``k`` as :func:`exact_sum`), so the sums are
    Python ints that merge exactly in any order; ``Σ k²`` is in units of
    ``2**(-2 FIXED_BITS)``. Values must be finite and >= 0 (norms).
    """
    v = np.asarray(values, dtype=np.float64)
    K = v.shape[1]
    if v.size and not (np.all(np.isfinite(v)) and v.min() >= 0 and v.max() < 2.0 ** (1023 - FIXED_BITS)):
        raise ValueError("exact_moments: values must be finite, >= 0 and below 2**963")
    s1, s2 = [0] * K, [0] * K
    for r0 in range(0, v.shape[0], _LIMB_ROWS):
        d = _limbs(np.round(v[r0:r0 + _LIMB_ROWS] * 2.0**FIXED_BITS))
        for a in range(len(d)):
            for c, x in enumerate(d[a].sum(axis=0).tolist()):
                s1[c] += x << (_LIMB * a)
            for b in range(a, len(d)):
                f = 1 if a == b else 2
                for c, x in enumerate((d[a] * d[b]).sum(axis=0).tolist()):
                    s2[c] += (x * f) << (_LIMB * (a + b))
    return tuple(s1), tuple(s2)


def stability_counts(setup: StabilitySetup, stab_at, stab_sup, failed):
    """Exceedance counts of one chunk over ALL its paths, a failed path counting as an exceedance.

    Returns ``(p1, p2)``: ``p1[q, e]`` counts paths with ``failed`` or
    ``sup_{t >= tau[q]} |x̄(t)| >= eps[e]`` (on the fine grid, to the horizon);
    ``p2[e]`` counts paths with ``failed`` or ``|x̄(T)| >= delta + eps[e]``.
    """
    failed = np.asarray(failed, bool)
    with np.errstate(invalid="ignore"):
        # sup over blocks b..end, then with the point value at the block's left end
        tail = np.fmax.accumulate(stab_sup[:, ::-1], axis=1)[:, ::-1] if stab_sup.shape[1] else stab_sup
        eps = np.array(setup.eps)
        p1 = np.zeros((len(setup.tau_index), len(eps)), np.int64)
        for q, b in enumerate(setup.tau_index):
            sup = stab_at[:, b] if b >= tail.shape[1] else np.fmax(stab_at[:, b], tail[:, b])
            p1[q] = (failed[:, None] | (sup[:, None] >= eps[None, :])).sum(axis=0)
        p2 = (failed[:, None] | (stab_at[:, -1][:, None] >= setup.delta + eps[None, :])).sum(axis=0)
    return p1, p2.astype(np.int64)


