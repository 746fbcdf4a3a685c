"""The ``"platoon"`` block of a scheme's summary, read from a platoon's statistics: spacing errors per
follower, the links, collisions and string stability over runs. ``model`` is a
:class:`~vnsim.dynamics.platoon.Platoon` throughout. No kernel runs this code (it was part of
:mod:`vnsim.dynamics.platoon`, which still re-exports its public names)."""

from __future__ import annotations

import numpy as np

# not Platoon: vnsim.dynamics.platoon re-exports this module's functions, so it cannot be imported here
from vnsim.dynamics.base import VehicleModel
from vnsim.stats import sample_ci


def _string_block(model: VehicleModel, s) -> dict | None:
    """:func:`string_stability` over the runs kept as sample paths (all of them with ``sample_paths >= runs``)."""
    if not s.samples:
        return None
    out = string_stability(per_run_max_spacing(model, s.samples))
    out["source"] = (f"the {len(s.samples)} sample paths (paths {s.samples[0]['path']}..{s.samples[-1]['path']}) "
                     f"of {s.runs} runs, failed ones left out" if len(s.samples) < s.runs else
                     "every run (all are sample paths), failed ones left out")
    return out


def per_run_max_spacing(model: VehicleModel, samples) -> np.ndarray:
    """``max_t |e_i|`` per surviving sample path and follower, shape ``(runs, N−1)``.

    The sample paths hold the full grid, so this is the value the engine books per run
    (``PathAccumulators.abs_error_max``) for the runs that are sample paths.
    """
    n = model.vehicles - 1
    rows = []
    for sp in samples:
        if sp.get("failed"):
            continue
        x = np.asarray(sp["state"], float)[:, :model.n_state]
        rows.append(np.max(np.abs(model.outputs(x)[:, :n]), axis=0))
    return np.array(rows, float).reshape(-1, n)


def _mean_ci(v) -> tuple[float, list]:
    """Mean of ``v`` and its 95% Student interval over the runs (NaN with fewer than 2)."""
    m, h = sample_ci(v, student=True)
    return m, [m - h, m + h]


def string_stability(emax) -> dict:
    """String stability from per-run ``max_t |e_i|`` (``emax``: runs × followers).

    * ``pair_ratio[i]`` (``i = 2..N−1``): the mean over runs of ``max|e_i| / max|e_{i−1}|``, each run's
      own ratio, with its 95% Student interval over runs;
    * ``growth_rate``: per run, the least-squares slope of ``log max|e_i|`` against ``i``
      (``e^slope`` is the per-vehicle growth factor of a geometric fit), then the mean over runs
      with its 95% Student interval. A run with a zero maximum has no logarithm and is left out
      (counted in ``runs_left_out``);
    * ``verdict``: ``"string stable"`` when the growth rate's upper bound is ≤ 0, ``"string
      unstable"`` when its lower bound is > 0, ``"not resolved"`` otherwise (or with < 2 runs).

    The slope reads every vehicle at once, so it is not fooled by one noisy pair as
    ``max_i e_i/e_{i−1}`` on means was (which picked the largest of six noisy ratios).
    """
    e = np.asarray(emax, float)
    n = e.shape[1] if e.ndim == 2 else 0
    ok = np.all(e > 0, axis=1) & np.all(np.isfinite(e), axis=1) if e.size else np.zeros(0, bool)
    good = e[ok]
    i = np.arange(1, n + 1, dtype=float)
    slopes = (np.log(good) @ (i - i.mean())) / float(((i - i.mean()) ** 2).sum()) if n >= 2 else np.zeros(0)
    g, gci = _mean_ci(slopes)
    if np.isfinite(gci[0]) and gci[1] <= 0:
        verdict = "string stable"
    elif np.isfinite(gci[0]) and gci[0] > 0:
        verdict = "string unstable"
    else:
        verdict = "not resolved"
    pairs = {}
    for k in range(1, n):
        m, ci = _mean_ci(good[:, k] / good[:, k - 1])
        pairs[str(k + 1)] = {"mean": m, "ci95": ci}
    return {"runs": int(good.shape[0]), "runs_left_out": int((~ok).sum()),
            "growth_rate": g, "growth_rate_ci95": gci, "growth_factor": float(np.exp(g)) if np.isfinite(g) else g,
            "verdict": verdict, "pair_ratio": pairs}


def _ratio(num, den):
    return float(num / den) if den > 0 else float("nan")


def platoon_summary(model: VehicleModel, s) -> dict:
    """The ``"platoon"`` block of a scheme in ``summary.json`` (what a platoon study reads), from its statistics.

    Per follower ``i = 1..N−1``: mean over surviving runs of ``max_t |e_i|`` and of the RMS
    ``sqrt((1/T) ∫ e_i² dt)``, each with its 95% CI half-width; the string-stability ratios
    ``max_i ‖e_i‖∞ / ‖e_{i−1}‖∞`` and ``max_i ‖e_i‖₂ / ‖e_{i−1}‖₂`` on those means (``i >= 2``;
    ≤ 1: the errors do not grow along the platoon); the minimum gap over every run and grid
    time (runs that collided included up to their failure); collisions (failed runs whose
    reason is a collision) by vehicle; with a fallback, the mean time per run each follower
    spent in it (s). Per link ``i`` (``i−1 → i``): transmissions per second and run, the
    shortest interval ``T_min``, the fraction of intervals below 10 ms, the law of ``R`` and
    the saturations. ``"leader"``: :meth:`Platoon.leader_check` (is the leader's profile clipped?).
    ``"string_stability"``: :func:`string_stability` over the runs kept as sample paths (set
    ``[scenario] sample_paths`` to ``runs`` for every run; ``None`` without sample paths): per-pair
    ratios and the growth rate with CIs over runs, and the verdict. The ratios ``string_stability_inf``
    and ``_l2`` on the means are kept for comparison; the verdict is the growth rate's.
    """
    n = model.vehicles - 1
    emax, emax_ci = s.error_max()
    erms, erms_ci = s.error_rms()
    emax, emax_ci, erms, erms_ci = (np.asarray(v, float)[:n] for v in (emax, emax_ci, erms, erms_ci))
    gap_min = float(np.min(s.env_min[:, 2 * n:3 * n])) if s.env_min is not None else float("nan")
    collisions = {str(i): 0 for i in range(1, model.vehicles)}
    for reason, count in s.failure_reasons.items():
        if reason.startswith("collision (vehicle "):
            collisions[reason[len("collision (vehicle "):-1]] += count
    surv = max(s.survivors, 1)
    links = {}
    if s.link_transmissions is not None:
        for l in range(n):
            R = np.asarray(s.link_R_counts[l], float)
            ni = int(s.link_n_intervals[l])
            links[str(l + 1)] = {
                "transmissions_per_s": float(s.link_transmissions[l] / (surv * s.horizon)) if s.survivors else
                float("nan"),
                "T_min": float(s.link_interval_min[l]),
                "frac_below_10ms": float(s.link_interval_hist[l, 0] / ni) if ni else float("nan"),
                "R_distribution": (R / R.sum()).tolist() if R.sum() else [],
                "saturations": int(s.link_saturations[l]),
            }
    return {
        "vehicles": list(range(1, model.vehicles)),
        "max_spacing_error": emax.tolist(), "max_spacing_error_ci95": emax_ci.tolist(),
        "rms_spacing_error": erms.tolist(), "rms_spacing_error_ci95": erms_ci.tolist(),
        "string_stability_inf": max((_ratio(emax[i], emax[i - 1]) for i in range(1, n)), default=float("nan")),
        "string_stability_l2": max((_ratio(erms[i], erms[i - 1]) for i in range(1, n)), default=float("nan")),
        "min_gap": gap_min,
        "collisions": sum(collisions.values()),
        "collisions_by_vehicle": collisions,
        "links": links,
        "leader": model.leader_check(s.horizon, s.dt),
        "string_stability": _string_block(model, s),
        "fallback_time": (
            (np.asarray(s.tracking_error()[0], float)[3 * n:4 * n] * s.horizon).tolist()
            if model.fallback is not None else None),
    }
