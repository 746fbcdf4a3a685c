"""Stochastic-stability estimates of paper Definition 1 (docs/semantics.md#theory): E1, E2, P1, P2 with confidence intervals.

The engines book ``|x̄(t)|_w`` (:func:`vnsim.metrics.weighted_norm`, the
weighted infinity norm of ``outputs − setpoint`` in metres and radians) on the
fine ``dt`` grid; :class:`~vnsim.metrics.SchemeStats` keeps exact, mergeable
sums per point of the stability grid and exceedance counts. This module turns
them into estimates:

* ``E|x̄(t)|`` over surviving runs at every stability point, with a pointwise
  95% normal interval ``mean ± 1.96 s / √n`` (:func:`vnsim.stats.variance_half_width`) (lower end clipped at 0, the norm
  being >= 0; undefined for fewer than 2 runs); its supremum over the grid and
  its final value. **E1** (``M = 0``: does it go to 0?) and **E2** (``M > 0``:
  is it bounded and does it end below Δ?) are two readings of this one curve.
  The interval given for the supremum is ``[max_t low(t), max_t high(t)]``,
  built from pointwise intervals (not a simultaneous band). Failed runs are
  left out of the curve and reported beside it.
* **P1**: ``Pr{sup_{t >= τ} |x̄(t)| >= ε'}`` for every τ × ε' of the settings,
  the supremum taken over the fine grid from τ to the horizon; **P2**:
  ``Pr{|x̄(T)| >= Δ + ε'}`` at the horizon ``T`` (the finite-horizon stand-in
  for the paper's limit ``t → ∞``). Both are over ALL runs: a failed run
  (lost link, undefined model) counts as an exceedance — its state left the
  region where the norm means anything. Each has a Wilson and a
  Clopper–Pearson 95% interval (the beta quantiles, :func:`proportion`).

Which notions apply: the paper states E1 and P1 for ``w = 0`` and E2 and P2
for ``|w| <= M``, so each block carries ``applies`` (E1/P1: ``M = 0``; E2/P2:
``M > 0``). The numbers are reported either way; ``applies`` says whether the
paper's definition is the one they estimate.
"""

from __future__ import annotations

from dataclasses import dataclass
from statistics import NormalDist

import numpy as np

from vnsim.metrics import FIXED_BITS, SchemeStats, StabilitySetup
from vnsim.stats import variance_half_width, wilson_interval


@dataclass(frozen=True)
class Proportion:
    """A binomial proportion ``count / runs`` with its 95% intervals."""

    count: int
    runs: int
    p: float
    wilson: tuple
    clopper_pearson: tuple

    @property
    def half_width(self) -> float:
        """Half the width of the Wilson interval (what ``--ci-target`` compares)."""
        return 0.5 * (self.wilson[1] - self.wilson[0])

    def to_dict(self) -> dict:
        return {"count": self.count, "runs": self.runs, "p": self.p, "wilson": list(self.wilson),
                "clopper_pearson": list(self.clopper_pearson)}


def proportion(count: int, runs: int, confidence: float = 0.95) -> Proportion:
    """``count`` successes in ``runs`` trials: estimate, Wilson and Clopper–Pearson (exact) intervals.

    Wilson: :func:`vnsim.stats.wilson_interval` at ``z`` the normal quantile of
    ``(1 + confidence) / 2``. Clopper–Pearson: the beta quantiles
    ``B⁻¹(α/2; k, n − k + 1)`` and ``B⁻¹(1 − α/2; k + 1, n − k)`` (0 and 1 at ``k = 0``
    and ``k = n``), what :func:`scipy.stats.binomtest` gives as ``method="exact"``.
    """
    # scipy.special, not scipy.stats: the same beta quantiles for a third of the import time
    from scipy.special import betaincinv

    count, runs = int(count), int(runs)
    if runs == 0:
        nan = (float("nan"), float("nan"))
        return Proportion(count, runs, float("nan"), nan, nan)
    z = NormalDist().inv_cdf(0.5 + 0.5 * confidence)
    a = 1.0 - confidence
    lo = 0.0 if count == 0 else float(betaincinv(count, runs - count + 1, 0.5 * a))
    hi = 1.0 if count == runs else float(betaincinv(count + 1, runs - count, 1.0 - 0.5 * a))
    return Proportion(count, runs, count / runs, wilson_interval(count, runs, z), (lo, hi))


@dataclass(frozen=True)
class MeanPoint:
    """One value read off the curve ``E|x̄(t)|``: at time ``t`` (s), with its 95% interval."""

    value: float
    t: float
    ci95: tuple

    @property
    def half_width(self) -> float:
        return 0.5 * (self.ci95[1] - self.ci95[0])

    def to_dict(self) -> dict:
        return {"value": self.value, "t": self.t, "ci95": list(self.ci95)}


@dataclass(frozen=True)
class StabilityEstimate:
    """E1/E2/P1/P2 of one scheme (see the module docstring for what each number is)."""

    setup: StabilitySetup
    horizon: float
    runs: int
    failed_runs: int
    t: np.ndarray
    mean: np.ndarray
    half: np.ndarray
    """Pointwise 95% half-width ``1.96 s / √n`` (NaN for fewer than 2 survivors)."""
    sup: MeanPoint
    final: MeanPoint
    P1: dict
    """``{(tau, eps): Proportion}``."""
    P2: dict
    """``{eps: Proportion}``."""

    @property
    def survivors(self) -> int:
        return self.runs - self.failed_runs

    @property
    def ci_low(self) -> np.ndarray:
        return np.maximum(self.mean - self.half, 0.0)

    @property
    def ci_high(self) -> np.ndarray:
        return self.mean + self.half

    @property
    def E1_applies(self) -> bool:
        return self.setup.M == 0.0

    def curve(self) -> dict:
        """Columns ``t, mean, ci_low, ci_high, n`` of the curve (``stability.parquet`` adds ``scheme``)."""
        return {"t": self.t, "mean": self.mean, "ci_low": self.ci_low, "ci_high": self.ci_high,
                "n": np.full(len(self.t), self.survivors, np.int64)}

    def to_pandas(self):
        """The curve as a :class:`pandas.DataFrame`."""
        import pandas as pd

        return pd.DataFrame(self.curve())

    def to_dict(self) -> dict:
        """The ``"stability"`` block of ``summary.json``."""
        s = self.setup
        e1, mdist = self.E1_applies, s.M > 0.0
        curve = {"sup": self.sup.to_dict(), "final": self.final.to_dict(),
                 "survivors": self.survivors, "failed_runs": self.failed_runs}
        return {
            "norm": "max_c w_c |x_c - x^d_c| over the outputs, in m and rad (weighted infinity norm)",
            "weights": dict(zip(s.output_names, s.weights)),
            "step": s.step,
            "points": s.n_pts,
            "disturbance_M": s.M,
            "runs": self.runs,
            "failed_runs": self.failed_runs,
            "E1": {"applies": e1, **curve},
            "E2": {"applies": mdist, "delta": s.delta, **curve},
            "P1": {"applies": e1, "tau": list(s.tau), "eps": list(s.eps),
                   "table": [{"tau": tau, "eps": eps, **p.to_dict()} for (tau, eps), p in self.P1.items()]},
            "P2": {"applies": mdist, "delta": s.delta, "t": self.horizon,
                   "table": [{"eps": eps, "threshold": s.delta + eps, **p.to_dict()} for eps, p in self.P2.items()]},
        }


def _mean_and_half(s1: int, s2: int, n: int):
    """Mean and 95% half-width from exact fixed-point sums ``Σk`` and ``Σk²`` (int arithmetic, one rounding)."""
    if n == 0:
        return float("nan"), float("nan")
    mean = s1 / (n << FIXED_BITS)  # int / int is correctly rounded: a constant curve comes back exactly
    if n < 2:
        return mean, float("nan")
    var = (n * s2 - s1 * s1) / ((n * (n - 1)) << (2 * FIXED_BITS))  # exactly 0 for identical runs
    return mean, float(variance_half_width(var, n))


def stability_estimate(stats: SchemeStats) -> StabilityEstimate | None:
    """The stability estimates of ``stats``; ``None`` where the engine did not measure them."""
    s = stats.stability
    if s is None or stats.stab_sum_fx is None:
        return None
    n = stats.survivors
    mh = [_mean_and_half(a, b, n) for a, b in zip(stats.stab_sum_fx, stats.stab_sumsq_fx)]
    mean = np.array([m for m, _ in mh])
    half = np.array([h for _, h in mh])
    t = s.times
    low, high = np.maximum(mean - half, 0.0), mean + half
    if n:
        b = int(np.argmax(mean))
        sup = MeanPoint(float(mean[b]), float(t[b]), (float(np.max(low)), float(np.max(high))))
    else:
        nan = float("nan")
        sup = MeanPoint(nan, nan, (nan, nan))
    final = MeanPoint(float(mean[-1]), float(t[-1]), (float(low[-1]), float(high[-1])))
    P1 = {(tau, eps): proportion(stats.p1_counts[q, e], stats.runs)
          for q, tau in enumerate(s.tau) for e, eps in enumerate(s.eps)}
    P2 = {eps: proportion(stats.p2_counts[e], stats.runs) for e, eps in enumerate(s.eps)}
    return StabilityEstimate(setup=s, horizon=stats.horizon, runs=stats.runs, failed_runs=stats.failed_runs,
                             t=t, mean=mean, half=half, sup=sup, final=final, P1=P1, P2=P2)
