"""From simulated :class:`~vnsim.metrics.SchemeStats` to the numbers the figures and claims use.

The engine's statistics are pooled over runs; several claims need the spread
between runs (C1, C2, C5, C6's clustered CI, C7). The reproduction therefore
keeps every run's trajectory (``sample_paths = runs``) for one scenario at a
time, reduces it here to a few numbers per run (:class:`RunMetrics`), and then
drops the trajectories (:func:`slim`) so memory stays bounded.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from vnsim.experiments.reproduce import claims as C
from vnsim.metrics import SchemeStats, interval_bin
from vnsim.records import SamplePaths, Transmissions


#: Receptions before this time (s) belong to the initial acquisition from U0 = π/2 (not diagnosed).
ACQUIRED_S = 1.0


@dataclass
class RunMetrics:
    """Per surviving run of one scheme (lists, one entry per run); the ``all_*`` lists have one per run."""

    interval_mean: list = field(default_factory=list)
    n_intervals: list = field(default_factory=list)
    below_10ms: list = field(default_factory=list)
    interval_ratio: list = field(default_factory=list)
    final_dev_L: list = field(default_factory=list)
    final_dev_alpha_deg: list = field(default_factory=list)
    excursion_deg: list = field(default_factory=list)
    cell_halfwidth_max_deg: list = field(default_factory=list)
    #: over every run, failed ones included (:data:`vnsim.experiments.reproduce.claims.ALL_RUNS`): one entry per run
    all_err_L: list = field(default_factory=list)
    all_err_alpha_deg: list = field(default_factory=list)
    all_n_intervals: list = field(default_factory=list)
    all_below_10ms: list = field(default_factory=list)
    all_interval_sum: list = field(default_factory=list)


def held_error(t, v, target, horizon) -> float:
    """``(1/T)∫₀ᵀ |v − target| dt`` (trapezoid on the grid, as the engines) with ``v`` held at its last finite value.

    A failed path's rows after its failure hold the state it failed in (or NaN); either way the
    error from then on is the one it had when it failed (:data:`vnsim.experiments.reproduce.claims.ALL_RUNS`).
    """
    v = np.asarray(v, float)
    ok = np.isfinite(v)
    if not ok[0]:
        return float("nan")
    last = np.maximum.accumulate(np.where(ok, np.arange(v.size), 0))
    e = np.abs(v[last] - target)
    return float(np.sum(0.5 * (e[1:] + e[:-1]) * np.diff(t)) / horizon)


def run_metrics(stats: SchemeStats, setpoint, fade_window=C.C7_WINDOW) -> RunMetrics:
    """Per-run numbers from the sample paths of ``stats`` (failed runs only in the ``all_*`` lists).

    ``setpoint`` is ``(L_d, α_d)`` in (m, rad); the sample paths are read by name (``L``, ``alpha``).
    """
    Ld, ad = float(setpoint[0]), float(setpoint[1])
    m = RunMetrics()
    paths, txs = SamplePaths.from_stats(stats), Transmissions.from_stats(stats)
    t = paths.t
    last = t >= stats.horizon - C.C1_WINDOW_S - 1e-9
    w = (t >= fade_window[0] - 1e-9) & (t <= fade_window[1] + 1e-9)
    for j, path in enumerate(paths.path):
        tx = txs.of(path)
        T = tx.intervals
        m.all_err_L.append(held_error(t, paths["L"][j], Ld, stats.horizon))
        m.all_err_alpha_deg.append(float(np.degrees(held_error(t, paths["alpha"][j], ad, stats.horizon))))
        m.all_n_intervals.append(int(T.size))
        m.all_below_10ms.append(int(np.sum(interval_bin(T) == 0)) if T.size else 0)
        m.all_interval_sum.append(float(T.sum()))
        if paths.failed[j]:
            continue
        # half-width U·2^-R of the cell the decoder jumps to, at receptions after the initial acquisition
        # (t >= ACQUIRED_S; U starts at 90°): how far a reception can move α̂ (the box is centred at the
        # prediction and split into an even number of cells, so the new centre is off the prediction)
        rec = (tx.R >= 1) & (tx.t >= ACQUIRED_S)
        m.cell_halfwidth_max_deg.append(
            float(np.degrees(np.max(tx.U_before[rec] * np.exp2(-tx.R[rec])))) if rec.any() else 0.0)
        T = tx.intervals
        start = tx.t[:-1]
        m.interval_mean.append(float(T.mean()) if T.size else float("nan"))
        m.n_intervals.append(int(T.size))
        m.below_10ms.append(int(np.sum(interval_bin(T) == 0)) if T.size else 0)
        early, late = T[start < C.C2_EARLY_S], T[start >= C.C2_LATE_S]
        m.interval_ratio.append(float(late.mean() / early.mean()) if early.size and late.size else float("nan"))
        L, alpha = paths["L"][j], paths["alpha"][j]
        m.final_dev_L.append(float(np.nanmax(np.abs(L[last] - Ld))))
        m.final_dev_alpha_deg.append(float(np.degrees(np.nanmax(np.abs(alpha[last] - ad)))))
        if w.any():
            dev = np.abs(alpha[w] - ad)
            m.excursion_deg.append(float(np.degrees(max(0.0, np.nanmax(dev) - dev[0]))))
    return m


def slim(stats: SchemeStats, keep: int | None = 1, stride: int = 1) -> SchemeStats:
    """A copy of ``stats`` with only the first ``keep`` sample paths (all if None), every ``stride``-th row.

    :class:`~vnsim.records.SamplePaths` gives the thinned rows their grid times ``i·stride·dt``.
    """
    samples = stats.samples if keep is None else stats.samples[:keep]
    if stride > 1:
        samples = [{**s, "state": s["state"][::stride]} for s in samples]
    return replace(stats, samples=list(samples))


def scheme_inputs(stats: SchemeStats, rm: RunMetrics | None) -> dict:
    """The per-scheme entry of the claims' ``alphad`` inputs (see :mod:`vnsim.experiments.reproduce.claims`)."""
    err, ci = stats.tracking_error()
    d = {
        "runs": stats.runs, "failed": stats.failed_runs,
        "interval_min": float(stats.interval_min), "interval_mean": float(stats.interval_mean),
        "n_intervals": int(stats.n_intervals), "below_10ms": int(stats.interval_hist[0]),
        "err_L": float(err[0]), "err_L_ci": float(ci[0]),
        "err_alpha_deg": float(np.degrees(err[1])), "err_alpha_deg_ci": float(np.degrees(ci[1])),
        "run_interval_mean": [], "run_n_intervals": [], "run_below_10ms": [],
    }
    if rm is not None:
        d["run_interval_mean"] = list(rm.interval_mean)
        d["run_n_intervals"] = list(rm.n_intervals)
        d["run_below_10ms"] = list(rm.below_10ms)
    d.update(all_runs_inputs(stats, rm))
    return d


def all_runs_inputs(stats: SchemeStats, rm: RunMetrics | None) -> dict:
    """The ``*_all`` statistics over every run (``None`` unless every run's path was kept).

    ``err_L_all``, ``err_alpha_deg_all`` (mean over runs) with ``*_ci`` 95% half-widths,
    ``interval_mean_all`` (pooled), ``run_n_intervals_all``, ``run_below_10ms_all``.
    """
    keys = ("err_L_all", "err_L_all_ci", "err_alpha_deg_all", "err_alpha_deg_all_ci", "interval_mean_all",
            "run_n_intervals_all", "run_below_10ms_all")
    if rm is None or len(rm.all_err_L) != stats.runs or stats.runs == 0:
        return dict.fromkeys(keys)
    out = {}
    for k, v in (("err_L_all", rm.all_err_L), ("err_alpha_deg_all", rm.all_err_alpha_deg)):
        m, ci = C.mean_ci(v)
        out[k], out[k + "_ci"] = m, (ci[1] - ci[0]) / 2 if np.isfinite(ci[0]) else float("nan")
    n = sum(rm.all_n_intervals)
    out["interval_mean_all"] = sum(rm.all_interval_sum) / n if n else float("nan")
    out["run_n_intervals_all"] = list(rm.all_n_intervals)
    out["run_below_10ms_all"] = list(rm.all_below_10ms)
    return out


def states_inputs(stats: SchemeStats, rm: RunMetrics) -> dict:
    return {"runs": stats.runs, "failed": stats.failed_runs, "final_dev_L": list(rm.final_dev_L),
            "final_dev_alpha_deg": list(rm.final_dev_alpha_deg), "interval_ratio": list(rm.interval_ratio)}


def quantizer_summary(stats: SchemeStats, rm: RunMetrics, threshold_deg: float = 10.0) -> dict:
    """How far receptions moved α̂: runs whose largest received-cell half-width exceeds ``threshold_deg``."""
    v = np.asarray(rm.cell_halfwidth_max_deg, float)
    return {"runs": len(v), "failed": stats.failed_runs, "threshold_deg": threshold_deg,
            "runs_over": int(np.sum(v > threshold_deg)), "max_deg": float(v.max()) if v.size else float("nan"),
            "median_deg": float(np.median(v)) if v.size else float("nan")}


def fade_inputs(stats: SchemeStats, rm: RunMetrics) -> dict:
    return {"runs": stats.runs, "failed": stats.failed_runs, "excursion_deg": list(rm.excursion_deg)}
