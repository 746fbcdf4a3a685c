"""What is measured, once (docs/semantics.md#metrics): mergeable per-scheme statistics,
:class:`SchemeStats`.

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

from vnsim.metrics.accumulators import PathAccumulators
from vnsim.metrics.booking import RATE_BIN
from vnsim.metrics.exact import exact_moments, exact_sum, from_fixed
from vnsim.metrics.stability import StabilitySetup, stability_counts
from vnsim.stats import variance_half_width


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
