"""The paper's claims C1–C7 (docs/claims.md#claims): each claim's function, its :class:`Rule` right below it,
and :func:`evaluate_claims` (C8, from the robot runs, is :mod:`.robots`)."""

from __future__ import annotations

import math

import numpy as np

from vnsim.experiments.reproduce.claims.intervals import (
    _ci_str,
    _disjoint,
    _log_ratio_se,
    _overlap,
    _ratio_ci,
    cluster_fraction_ci,
    mean_ci,
)
from vnsim.experiments.reproduce.claims.rules import (
    _AFTER,
    _BEFORE,
    _I19,
    BY_CONSTRUCTION,
    FAILS,
    HOLDS,
    NOT_RUN,
    PARTLY,
    Claim,
    Rule,
    _alphads,
    _each_st,
    _each_st_et,
    _failed_note,
    _mk,
)
from vnsim.stats import Z95, wilson_interval

#: C1: a run has converged if over the last second it stays within these bands of the set-point.
C1_TOL_L, C1_TOL_ALPHA_DEG, C1_WINDOW_S = 0.1, 1.0, 1.0
#: C2: intervals that start in [0, EARLY) s vs those that start in [LATE, horizon) s.
C2_EARLY_S, C2_LATE_S = 1.0, 8.0
#: C2: below this late/early growth (CI lower bound) the intervals do not grow.
C2_MIN_GROWTH = 1.05
#: C3, C6: a measured T_min within this relative distance of the designed T(x(0)) is the calibrated one.
CONSTRUCTION_RTOL = 0.01
#: C6: the paper's "nearly 30%" and the distance (fraction) a value may be from it and still be "nearly".
C6_TARGET, C6_TOL = 0.30, 0.05
#: C4: the equivalence margin of the ST/ET tracking-error ratio (TOST on the log ratio, each one-sided test
#: at 5%, i.e. the 90% CI inside the margin): within [1/C4_MARGIN, C4_MARGIN] the errors are "similar".
C4_MARGIN = 1.25
#: C5: the smallest drop 1 − T̄(50°)/T̄(20°) that counts as a decrease (our margin: 5% of the mean interval).
C5_MARGIN = 0.05
#: C7: the fade window (s) and what counts as a large excursion (deg).
C7_WINDOW = (3.0, 5.0)
C7_LARGE_DEG = 5.0


def _by_construction(d_st, d_et, design, st) -> tuple[bool, bool]:
    """Whether ST's T_min is its designed T(x(0)) and ET's T_min is the check grid dt (docs/decisions.md#calibrated-c).

    ``design`` is ``inputs["design"]`` (``{"dt": s, "T_x0": {scheme: s}}``); absent → ``(False, False)``.
    """
    if not design or st not in design.get("T_x0", {}):
        return False, False
    T0 = float(design["T_x0"][st])
    st_ok = T0 > 0 and math.isfinite(T0) and abs(d_st["interval_min"] - T0) <= CONSTRUCTION_RTOL * T0
    et_ok = d_et is not None and abs(d_et["interval_min"] - float(design["dt"])) <= 1e-9
    return bool(st_ok), bool(et_ok)


def _c6_rows(inputs, st_schemes, et):
    """C6: ET's part first, then one row per self-triggered variant."""
    return [claim_c6_et(inputs, et)] + [claim_c6(inputs, st, et) for st in st_schemes]


def claim_c1(inputs: dict, st: str) -> Claim:
    s = inputs["states"][st]
    dl = np.asarray(s.get("final_dev_L", []), float)
    da = np.asarray(s.get("final_dev_alpha_deg", []), float)
    n, failed = int(s["runs"]), int(s["failed"])
    if len(dl) + failed == 0:
        return _mk(RULE_C1, st, "no per-run data", None, None, NOT_RUN, "no sample paths")
    ok = int(np.sum((dl <= C1_TOL_L) & (da <= C1_TOL_ALPHA_DEG)))
    total = len(dl) + failed
    frac = ok / total
    ci = wilson_interval(ok, total)
    if ok == total and total == n:
        v, why = HOLDS, f"all {total} runs within ±{C1_TOL_L} m, ±{C1_TOL_ALPHA_DEG}° over the last second"
    elif frac >= 0.9:
        v, why = PARTLY, f"{ok}/{total} runs converged ({failed} failed)"
    else:
        v, why = FAILS, f"only {ok}/{total} runs converged ({failed} failed)"
    worst = (f"; worst run: |L−L_d| ≤ {dl.max():.3g} m, |α−α_d| ≤ {da.max():.3g}°" if len(dl) else "")
    return _mk(RULE_C1, st, f"converged {ok}/{total} = {frac:.1%}, CI {_ci_str(ci, '{:.1%}')}{worst}",
               frac, ci, v, why)


RULE_C1 = Rule(
    "C1",
    statement="ST: max and min over 100 runs of L and α converge to (4 m, 20°)",
    rule_text=(f"Per run, converged = max |L − L_d| ≤ {C1_TOL_L} m and max |α − α_d| ≤ {C1_TOL_ALPHA_DEG}° over the "
               f"last {C1_WINDOW_S:g} s (a failed run has not converged). Measured: fraction converged, Wilson 95% CI. "
               "holds: every run converged (the max/min envelopes reach the set-point); partly: ≥ 90%; "
               "does not hold: < 90%."),
    evaluate=_each_st(claim_c1),
    figure="fig:states",
    history=[("31d226c", "2026-12-13", "written", _BEFORE)],
)


def claim_c2(inputs: dict, st: str) -> Claim:
    s = inputs["states"][st]
    ratios = [r for r in s.get("interval_ratio", []) if r is not None and np.isfinite(r)]
    if not ratios:
        return _mk(RULE_C2, st, "no per-run intervals", None, None, NOT_RUN, "no sample paths")
    m, ci = mean_ci(ratios)
    lo = ci[0] if np.isfinite(ci[0]) else m
    if lo >= 1.25:
        v, why = HOLDS, f"late intervals are {m:.3f}× the early ones"
    elif lo >= C2_MIN_GROWTH:
        v, why = PARTLY, f"intervals grow, but only by {m - 1:.1%} on average"
    else:
        v, why = FAILS, (f"late/early interval ratio {m:.4g} (CI lower bound {lo:.4g} < {C2_MIN_GROWTH:g}): "
                         + ("no growth" if lo <= 1 else f"growth under {C2_MIN_GROWTH - 1:.0%}"))
    return _mk(RULE_C2, st, f"T_late/T_early = {m:.4g}, CI {_ci_str(ci, '{:.4g}')} over {len(ratios)} surviving runs"
               + _failed_note(s), m, ci, v, why)


RULE_C2 = Rule(
    "C2",
    statement="ST: T_k starts small (bad channel far away) and grows as the formation converges",
    rule_text=(f"Per run, ratio = mean T_k of intervals starting in [{C2_LATE_S:g} s, end) / mean T_k of intervals "
               f"starting in [0, {C2_EARLY_S:g} s). Measured: mean ratio over surviving runs, normal 95% CI (a run "
               "that failed has no late intervals: it is counted beside the ratio). "
               f"holds: CI lower bound ≥ 1.25 (intervals grow by ≥ 25%); partly: lower bound ≥ {C2_MIN_GROWTH:g} "
               f"(≥ {C2_MIN_GROWTH - 1:.0%} growth); does not hold: otherwise (growth under {C2_MIN_GROWTH - 1:.0%} is "
               "not growth)."),
    evaluate=_each_st(claim_c2),
    figure="fig:states",
    history=[("31d226c", "2026-12-13", "written: partly at a CI lower bound > 1", _BEFORE),
             ("3040db8", "2026-12-14", "partly needs a CI lower bound ≥ 1.05 (was > 1; stricter: ST-sdebb's 1.001, "
              "'partly' in the first table, became 'does not hold'); surviving runs only, failures beside", _AFTER)],
)


def claim_c3(inputs: dict, st: str, et: str = "ET") -> Claim:
    worst = None
    design = inputs.get("design")
    built = []
    for a in _alphads(inputs):
        d = inputs["alphad"][a]
        built.append(_by_construction(d[st], d[et], design, st))
        r = d[st]["interval_min"] / d[et]["interval_min"] if d[et]["interval_min"] > 0 else float("inf")
        if worst is None or r < worst[0]:
            worst = (r, a, d[st]["interval_min"], d[et]["interval_min"], d[st]["n_intervals"], d[et]["n_intervals"])
    if worst is None:
        return _mk(RULE_C3, st, "no α_d sweep", None, None, NOT_RUN, "α_d sweep not run")
    r, a, ts, te, ns, ne = worst
    if all(b[0] and b[1] for b in built):
        v = BY_CONSTRUCTION
        why = (f"ST T_min = T(x(0)) = {design['T_x0'][st]:.4g} s, the interval c was calibrated to give "
               f"(docs/decisions.md#calibrated-c), and ET T_min = dt = {design['dt']:g} s, its check grid: the ratio is fixed before "
               "any run")
    else:
        v = HOLDS if r >= 20 else PARTLY if r >= 5 else FAILS
        why = (f"at α_d = {a}°: ST T_min = {ts:.3g} s, ET T_min = {te:.3g} s"
               + ("" if v == HOLDS else " — the gap is smaller than the paper's"))
    fails = "".join(_failed_note(inputs["alphad"][b][x]).replace("; ", f"; α_d = {b}° {x}: ")
                    for b in _alphads(inputs) for x in (st, et))
    return _mk(RULE_C3, st, f"min ratio {r:.3g}× (α_d = {a}°; {ns} ST / {ne} ET intervals){fails}", r, None, v, why)


RULE_C3 = Rule(
    "C3",
    statement="ST T_min ≈ 0.04 s vs ET T_min = 0.001 s (≈ 40×)",
    rule_text=("Ratio = min over α_d = 0°..50° of (ST T_min / ET T_min) at that α_d (minima have no CI; the number "
               "of pooled intervals is given). by construction: at every α_d ST's T_min is within "
               f"{CONSTRUCTION_RTOL:.0%} of T(x(0)) of the design (the interval c was calibrated to give, docs/decisions.md#calibrated-c) "
               "and ET's T_min is the event-check grid dt — the ratio is then T(x(0))/dt, fixed before any run. "
               "Otherwise holds: ratio ≥ 20; partly: ≥ 5; does not hold: < 5."),
    evaluate=_each_st_et(claim_c3),
    figure="fig:min-ave-tracking-error",
    history=[("31d226c", "2026-12-13", "written", _BEFORE),
             ("3040db8", "2026-12-14", "'by construction' added (ST's T_min is the calibrated T(x(0)), ET's the grid)",
              _AFTER)],
)


def c4_class(es, hs, ee, he) -> str:
    """C4's class of one pair (:data:`RULES`): TOST equivalence on the log ratio with margin ``C4_MARGIN``."""
    if es <= 0 or ee <= 0:
        return "undecided"
    lr, se = math.log(es / ee), _log_ratio_se(es, hs, ee, he)
    d = math.log(C4_MARGIN)
    if lr - 1.6449 * se > -d and lr + 1.6449 * se < d:  # both one-sided tests at 5%
        return "equivalent"
    if lr + Z95 * se < 0:
        return "ST-better"
    if lr - Z95 * se > 0:
        return "ST-worse"
    return "undecided"


def _c4_pairs(inputs, st, et, suffix=""):
    """Classified (α_d, output) pairs of C4 from the errors ``err_*{suffix}`` (``""``: survivors, ``"_all"``)."""
    pairs = []
    for a in _alphads(inputs):
        d = inputs["alphad"][a]
        for key in ("err_L", "err_alpha_deg"):
            k = key + suffix
            if d[st].get(k) is None or d[et].get(k) is None:
                return None
            es, hs = d[st][k], d[st][k + "_ci"]
            ee, he = d[et][k], d[et][k + "_ci"]
            r, rci = _ratio_ci(es, hs, ee, he)
            pairs.append((c4_class(es, hs, ee, he), r, rci, a, key))
    return pairs


def _c4_verdict(pairs):
    counts = {c: sum(p[0] == c for p in pairs) for c in ("equivalent", "ST-better", "ST-worse", "undecided")}
    if counts["equivalent"] == len(pairs):
        return HOLDS, counts
    return (FAILS if counts["ST-worse"] else PARTLY), counts


def _c4_counts(c) -> str:
    return (f"{c['equivalent']} equivalent, {c['ST-better']} ST better, {c['ST-worse']} ST worse, "
            f"{c['undecided']} undecided")


def claim_c4(inputs: dict, st: str, et: str = "ET") -> Claim:
    pairs = _c4_pairs(inputs, st, et)
    if not pairs:
        return _mk(RULE_C4, st, "no α_d sweep", None, None, NOT_RUN, "α_d sweep not run")
    far = max(pairs, key=lambda p: abs(math.log(p[1])) if p[1] > 0 and np.isfinite(p[1]) else float("inf"))
    v, counts = _c4_verdict(pairs)
    what = "L" if far[4] == "err_L" else "α"
    why = f"{_c4_counts(counts)} of {len(pairs)} (α_d, output) pairs (TOST margin ×/÷ {C4_MARGIN:g})"
    failed = {(a, x): inputs["alphad"][a][x].get("failed", 0) for a in _alphads(inputs) for x in (st, et)}
    fails = ", ".join(f"{x} {k} at α_d = {a}°" for (a, x), k in failed.items() if k)
    measured = f"farthest: {what} at α_d = {far[3]}°, ST/ET = {far[1]:.3g}, CI {_ci_str(far[2])}"
    if fails:
        measured += f"; failed runs (not in the errors): {fails}"
        every = _c4_pairs(inputs, st, et, "_all")
        if every:
            v_all, c_all = _c4_verdict(every)
            why += (f"; on all runs (failed runs held at their last value): {_c4_counts(c_all)} → "
                    + ("the same verdict" if v_all == v else v_all))
    return _mk(RULE_C4, st, measured, far[1], far[2], v, why)


RULE_C4 = Rule(
    "C4",
    statement="ST and ET give similar tracking error for α_d = 0°..50°",
    rule_text=(f"For each α_d = 0°..50° and each of L and α, the ST/ET tracking-error ratio r with a delta-method "
               f"CI on log r. equivalent (TOST, margin ±log {C4_MARGIN:g}): the 90% CI of r lies inside "
               f"[{1 / C4_MARGIN:g}, {C4_MARGIN:g}] (both one-sided tests reject at 5%); ST-better: not equivalent and the "
               "95% CI of r lies below 1; ST-worse: not equivalent and it lies above 1; undecided: otherwise (no "
               "difference detected is not equivalence). holds: all 12 pairs equivalent; does not hold: any pair "
               "ST-worse; partly: otherwise. Measured: the ratio (delta-method 95% CI) of the pair farthest from 1. "
               "Errors are over surviving runs (the paper's footnote); where a scheme has failed runs the same rule "
               "is also applied to the all-runs errors and a different outcome is stated."),
    evaluate=_each_st_et(claim_c4),
    figure="fig:min-ave-tracking-error",
    history=[("31d226c", "2026-12-13", "written: similar = ratio in [0.8, 1.25] or overlapping 95% CIs", _BEFORE),
             ("3040db8", "2026-12-14", "the same rule also on the all-runs errors where runs failed", _AFTER),
             (*_I19, "TOST equivalence with the margin [0.8, 1.25]; overlapping CIs no longer count as similar "
              "(no difference detected is not equivalence); an 'undecided' class", _AFTER)],
)


def claim_c5(inputs: dict, st: str) -> Claim:
    need = [a for a in ("20", "30", "40", "50") if a in inputs.get("alphad", {})]
    if len(need) < 4:
        return _mk(RULE_C5, st, "α_d = 20°..50° not all run", None, None, NOT_RUN, "α_d sweep incomplete")
    T, CI = [], []
    for a in need:
        d = inputs["alphad"][a][st]
        runs = d.get("run_interval_mean", [])
        if len(runs) >= 2:
            m, ci = mean_ci(runs)
            m = d["interval_mean"]  # pooled mean as the point estimate, the run-level spread for the CI
            h = (ci[1] - ci[0]) / 2
            ci = (m - h, m + h)
        else:
            m, ci = d["interval_mean"], (d["interval_mean"], d["interval_mean"])
        T.append(m)
        CI.append(ci)
    drop = 1 - T[3] / T[0]
    r, rci = _ratio_ci(T[3], (CI[3][1] - CI[3][0]) / 2, T[0], (CI[0][1] - CI[0][0]) / 2)
    dci = (1 - rci[1], 1 - rci[0])  # the drop's delta-method 95% CI
    lo = dci[0] if np.isfinite(dci[0]) else drop
    monotone = all(T[i] > T[i + 1] for i in range(3))
    if monotone and lo >= C5_MARGIN:
        v, why = HOLDS, f"T̄ falls at every step from 20° to 50° and the drop's CI lower bound {lo:.1%} ≥ {C5_MARGIN:.0%}"
    elif lo > 0:
        v, why = PARTLY, ("a significant drop" + (f", but its CI lower bound {lo:.1%} < the {C5_MARGIN:.0%} margin"
                                                  if lo < C5_MARGIN else "") + ("" if monotone else
                                                                                 ", not monotone in between"))
    else:
        v, why = FAILS, (f"drop {drop:.1%}, CI lower bound {lo:.1%} ≤ 0 (not significant)"
                         + ("" if monotone else ", not monotone"))
    seq = ", ".join(f"{a}°: {t:.4g}" for a, t in zip(need, T))
    fails = "".join(_failed_note(inputs["alphad"][a][st]).replace("; ", f"; α_d = {a}°: ") for a in need)
    return _mk(RULE_C5, st, f"T̄ (s) {seq}; drop 20°→50° = {drop:.1%}, CI {_ci_str(dci, '{:.1%}')} "
                         f"(margin {C5_MARGIN:.0%}){fails}", drop, dci, v, why)


RULE_C5 = Rule(
    "C5",
    statement="ST average interval decreases as α_d moves to worse channel (30°–50°)",
    rule_text=(f"ST mean interval T̄ at α_d = 20°, 30°, 40°, 50° (95% CI over runs). drop = 1 − T̄(50°)/T̄(20°) with a "
               f"delta-method 95% CI; margin: a drop counts as a decrease when its CI lower bound is ≥ {C5_MARGIN:.0%} "
               f"(our margin, 5% of the mean interval). holds: T̄ strictly decreasing over 20°→30°→40°→50° and the "
               f"drop's CI lower bound ≥ {C5_MARGIN:.0%}; partly: the drop's CI lower bound > 0 (a significant drop) "
               "but not both; does not hold: otherwise."),
    evaluate=_each_st(claim_c5),
    figure="fig:min-ave-tracking-error",
    history=[("31d226c", "2026-12-13", "written: a drop ≥ 5% (point value) with disjoint CIs of T̄(20°), T̄(50°)",
              _BEFORE),
             (*_I19, "the margin stated and applied to the drop's CI lower bound (ST-markov had held on a 6.1% "
              "point drop against the 5% threshold)", _AFTER)],
)


def _frac_below(d, suffix=""):
    """Fraction of intervals < 10 ms with its CI; ``suffix="_all"`` uses every run (``None`` if absent)."""
    kr, nr = d.get("run_below_10ms" + suffix), d.get("run_n_intervals" + suffix)
    if suffix and (kr is None or nr is None):
        return None
    kr, nr = kr or [], nr or []
    if len(nr) >= 2 and len(kr) == len(nr):
        return cluster_fraction_ci(kr, nr)
    return cluster_fraction_ci([d["below_10ms"]], [d["n_intervals"]])


def _near_target(ci) -> bool:
    """C6's rule: the CI contains a value within ±C6_TOL of C6_TARGET."""
    return _overlap(ci, (C6_TARGET - C6_TOL, C6_TARGET + C6_TOL))


def claim_c6_et(inputs: dict, et: str = "ET") -> Claim:
    """C6, ET's part: is the fraction of ET intervals < 10 ms consistent with the paper's "nearly 30%"?"""
    alphas = _alphads(inputs)
    if not alphas:
        return _mk(RULE_C6, et, "no α_d sweep", None, None, NOT_RUN, "α_d sweep not run")
    fr = {a: _frac_below(inputs["alphad"][a][et]) for a in alphas}
    near = {a: _near_target(fr[a][1]) for a in alphas}
    band = f"[{C6_TARGET - C6_TOL:.0%}, {C6_TARGET + C6_TOL:.0%}]"
    if all(near.values()):
        v, why = HOLDS, f"ET's CI meets {band} at every α_d"
    elif any(near.values()):
        v, why = PARTLY, (f"ET's CI meets {band} at α_d = {', '.join(a + '°' for a in alphas if near[a])}, "
                          f"not at {', '.join(a + '°' for a in alphas if not near[a])}")
    else:
        v, why = FAILS, f"ET's CI misses {band} at every α_d"
    parts = []
    for a in alphas:
        d = inputs["alphad"][a][et]
        p, ci = fr[a]
        txt = f"{a}°: {p:.1%} {_ci_str(ci, '{:.1%}')}"
        if d.get("failed"):
            allr = _frac_below(d, "_all")
            txt += f" ({d['failed']}/{d['runs']} runs failed" + (
                f"; all runs {allr[0]:.1%} {_ci_str(allr[1], '{:.1%}')}" if allr else "") + ")"
        parts.append(txt)
    a0 = "0" if "0" in alphas else alphas[0]
    return _mk(RULE_C6, et, "ET fraction < 10 ms by α_d: " + ", ".join(parts), fr[a0][0], fr[a0][1], v, why)


def claim_c6(inputs: dict, st: str, et: str = "ET") -> Claim:
    """C6, ST's part: ST has no interval below 10 ms (ET's part is :func:`claim_c6_et`)."""
    alphas = _alphads(inputs)
    if not alphas:
        return _mk(RULE_C6, st, "no α_d sweep", None, None, NOT_RUN, "α_d sweep not run")
    design = inputs.get("design")
    zero = {a: inputs["alphad"][a][st]["below_10ms"] == 0 for a in alphas}
    built = all(zero[a] and _by_construction(inputs["alphad"][a][st], None, design, st)[0] for a in alphas)
    built = built and float(design["T_x0"][st]) >= 0.01
    a0 = "0" if "0" in alphas else alphas[0]
    if built:
        floor = (design.get("T_floor") or {}).get(st)
        v, why = BY_CONSTRUCTION, (f"{st}'s shortest interval is T(x(0)) = {design['T_x0'][st]:.4g} s at every α_d, "
                                   "the interval c was calibrated to give (docs/decisions.md#calibrated-c), so no interval < 10 ms "
                                   "occurred; shorter ones were possible ("
                                   + (f"its floor T_floor = {floor:g} s" if floor is not None else "its floor")
                                   + " is below 10 ms): the 0% is measured, the calibration is why it was expected")
    elif all(zero.values()):
        v, why = HOLDS, f"{st} has no interval < 10 ms at any α_d"
    elif zero[a0]:
        v, why = PARTLY, (f"{st} has intervals < 10 ms at α_d = "
                          f"{', '.join(a + '°' for a in alphas if not zero[a])}")
    else:
        v, why = FAILS, (f"{st} has intervals < 10 ms at α_d = "
                         f"{', '.join(a + '°' for a in alphas if not zero[a])}")
    ps0, cis0 = _frac_below(inputs["alphad"][a0][st])
    tmin = ", ".join(f"{a}°: {inputs['alphad'][a][st]['interval_min']:.4g}" for a in alphas)
    fails = "".join(_failed_note(inputs["alphad"][a][st]).replace("; ", f"; α_d = {a}°: ") for a in alphas)
    return _mk(RULE_C6, st, f"α_d = {a0}°: {st} {ps0:.1%} CI {_ci_str(cis0, '{:.1%}')} below 10 ms; T_min (s) {tmin}"
               + fails, ps0, cis0, v, why)


RULE_C6 = Rule(
    "C6",
    statement="≈ 30% of ET intervals are below 0.01 s; 0% for ST, at α_d = 0° and for all α_d",
    rule_text=("Fraction of intervals < 10 ms over surviving runs (95% CI clustered by run; Wilson on pooled "
               "intervals when no short interval or no per-run data). Two parts, one row each. ET (row 'ET'): "
               f"consistent with the paper's 'nearly 30%' at an α_d if its 95% CI contains a value within "
               f"±{C6_TOL * 100:.0f} points of {C6_TARGET:.0%}, i.e. meets [{C6_TARGET - C6_TOL:.0%}, "
               f"{C6_TARGET + C6_TOL:.0%}]; holds: consistent at every α_d = 0°..50°; partly: at some α_d; "
               "does not hold: at none. ST (one row per variant): by construction if at every α_d it has no "
               f"interval < 10 ms and its T_min is within {CONSTRUCTION_RTOL:.0%} of the designed T(x(0)) ≥ 10 ms "
               "(its shortest interval is the calibrated one, docs/decisions.md#calibrated-c); holds: no interval < 10 ms at every α_d "
               "(not by construction); partly: none at α_d = 0° only; does not hold: otherwise."),
    evaluate=_c6_rows,
    figure="fig:distribution_TT, fig:distribution-TI-changing-formation",
    history=[("31d226c", "2026-12-13", "written: ET's CI overlaps [20%, 40%] and ST has none < 10 ms", _BEFORE),
             ("3040db8", "2026-12-14", "band [25%, 35%] (±5 points of 30%; stricter); ET and ST rows apart; ST "
              "'by construction'", _AFTER),
             (*_I19, "ST's by-construction text corrected: T_floor allows intervals below 10 ms; none occurred",
              _AFTER)],
)


def claim_c7(inputs: dict, st: str, et: str = "ET") -> Claim:
    df = inputs.get("deep_fade", {})
    if st not in df or et not in df:
        return _mk(RULE_C7, st, "deep fade not run", None, None, NOT_RUN, "deep-fade scenario not run")

    def large(d):
        ex = np.asarray(d.get("excursion_deg", []), float)
        k = int(np.sum(ex > C7_LARGE_DEG)) + int(d["failed"])
        n = len(ex) + int(d["failed"])
        return k, n, ex

    ke, ne, exe = large(df[et])
    ks, ns, exs = large(df[st])
    if ne == 0 or ns == 0:
        return _mk(RULE_C7, st, "no per-run data", None, None, NOT_RUN, "no sample paths")
    fe, fs = ke / ne, ks / ns
    cie, cis = wilson_interval(ke, ne), wilson_interval(ks, ns)
    me, mce = mean_ci(exe)
    ms, mcs = mean_ci(exs)
    if fe >= 0.5 and fs <= 0.05 and _disjoint(cie, cis):
        v, why = HOLDS, f"ET's α leaves the set-point by > {C7_LARGE_DEG:g}° in {ke}/{ne} runs, {st} in {ks}/{ns}"
    elif np.isfinite(mce[0]) and np.isfinite(mcs[0]) and me > ms and _disjoint(mce, mcs):
        v, why = PARTLY, (f"ET's excursion ({me:.3g}°) is larger than {st}'s ({ms:.3g}°), "
                          f"but not large (> {C7_LARGE_DEG:g}°) in most runs" if fe < 0.5 else
                          f"ET's excursion is larger, but {st} also has large ones in {ks}/{ns} runs")
    else:
        v, why = FAILS, f"mean excursion ET {me:.3g}° vs {st} {ms:.3g}°: ET is not clearly worse"
    return _mk(RULE_C7, st, f"large-excursion fraction ET {fe:.0%} CI {_ci_str(cie, '{:.0%}')}, {st} {fs:.0%} "
                         f"CI {_ci_str(cis, '{:.0%}')}; mean excursion ET {me:.3g}° CI {_ci_str(mce)}, "
                         f"{st} {ms:.3g}° CI {_ci_str(mcs)}", fe, cie, v, why)


RULE_C7 = Rule(
    "C7",
    statement="0.6 s deep fade near 3 s: ET's α makes a large excursion, ST's does not",
    rule_text=(f"Per run, excursion = max |α − α_d| over t ∈ [{C7_WINDOW[0]:g}, {C7_WINDOW[1]:g}] s minus "
               f"|α(3 s) − α_d| (clipped at 0); large if > {C7_LARGE_DEG:g}° (a failed run counts as large). "
               "Measured: fraction of runs with a large excursion, Wilson 95% CI, for ET and ST. "
               "holds: ET ≥ 0.5, ST ≤ 0.05 and the CIs are disjoint; partly: ET's mean excursion exceeds ST's "
               "with disjoint 95% CIs; does not hold: otherwise."),
    evaluate=_each_st_et(claim_c7),
    figure="fig:comp_alpha_L",
    history=[("31d226c", "2026-12-13", "written", _BEFORE)],
)


#: C1–C7 in the order of the claims table (C8, from the robot runs, is :data:`RULE_C8`).
PAPER_RULES = (RULE_C1, RULE_C2, RULE_C3, RULE_C4, RULE_C5, RULE_C6, RULE_C7)


def evaluate_claims(inputs: dict, st_schemes=("ST-sdebb", "ST-markov"), et: str = "ET") -> list[Claim]:
    """Every claim C1–C7 for every self-triggered variant, in order (pure: statistics in, verdicts out).

    C6 has one more row, ET's part (scheme ``et``), before the ST rows.
    """
    return [row for r in PAPER_RULES for row in r.evaluate(inputs, tuple(st_schemes), et)]

