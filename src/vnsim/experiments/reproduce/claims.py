"""The paper's claims C1–C8 (docs/claims.md#claims) as :class:`Rule` objects, and the findings A1, A2, T1.

Each rule is one :class:`Rule`: its id, the paper's statement, the rule text the report prints,
the function that applies it and the rule's history, written right below the code that evaluates
it — change the text and the code together, never one to make a claim pass. Everything here is a
pure function of plain numbers (a JSON-able dict built by
:func:`vnsim.experiments.reproduce.data.claim_inputs`), so it can be tested on synthetic
statistics. Not every rule was fixed before a result was seen: each rule's ``history`` (and
:data:`RULE_HISTORY`) gives the commit and date of each version and whether a claims table had
been generated before it (the first one was, in the README, on 2026-12-13 at 22:58, commit
cbd5ab0); the report prints it beside the rule.

:data:`RULES`, :data:`FINDING_RULES`, :data:`STATEMENTS`, :data:`FIGURES` and :data:`RULE_HISTORY`
are views of the rule objects (the dicts ``claims.json`` and the report read), built at the end.
This module was ``vnsim.experiments.claims`` before; the report it feeds is byte for byte the
same (``tests/test_claims.py::test_claims_report_text_is_unchanged``).

Input layout (``inputs``)
-------------------------
``setpoint``: ``{"L": m, "alpha_deg": deg}`` of the states scenario.
``states``: ``{scheme: {"runs", "failed", "final_dev_L": [per run, m],
"final_dev_alpha_deg": [per run, deg], "interval_ratio": [per run]}}`` — the
fig:states scenario; final deviations are ``max |x − x^d|`` over the last
second, the ratio is ``T_late / T_early`` (module constants below).
``alphad``: ``{"0": {scheme: {...}}, "10": ..., "50": ...}`` — per α_d and scheme
``"runs", "failed", "interval_min", "interval_mean", "n_intervals",
"below_10ms", "run_interval_mean": [...], "run_n_intervals": [...],
"run_below_10ms": [...], "err_L", "err_L_ci", "err_alpha_deg",
"err_alpha_deg_ci"`` (``*_ci`` are 95% half-widths).
``deep_fade``: ``{scheme: {"runs", "failed", "excursion_deg": [per surviving run]}}``.
Per-run lists may be empty (then pooled estimates are used where possible).
Optional, over all runs (:data:`ALL_RUNS`; ``None`` where not every run's path was kept): per α_d
and scheme ``"err_L_all", "err_L_all_ci", "err_alpha_deg_all", "err_alpha_deg_all_ci",
"interval_mean_all", "run_n_intervals_all", "run_below_10ms_all"``.
``design`` (optional): ``{"dt": s, "T_x0": {scheme: s}}`` — the event-check grid and each ST
scheme's designed first interval; with it C3 and ST's part of C6 can be "by construction".
``arguments`` (optional): ``{"floor": …, "c0": …}`` from
:mod:`vnsim.experiments.reproduce.arguments`, for the findings A1 and A2.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from vnsim.stats import Z95, sample_ci, wilson_interval

HOLDS, PARTLY, FAILS, NOT_RUN = "holds", "partly", "does not hold", "not run"
#: The measured value is fixed by how the scenario was set up (a calibration, a grid), not by the system.
BY_CONSTRUCTION = "by construction"
VERDICTS = (HOLDS, PARTLY, FAILS, BY_CONSTRUCTION, NOT_RUN)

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
#: C8: the fewest robot runs (seeds) a verdict needs.
C8_MIN_RUNS = 5
#: C7: the fade window (s) and what counts as a large excursion (deg).
C7_WINDOW = (3.0, 5.0)
C7_LARGE_DEG = 5.0
#: The paper's reported ST T_min (s), the number c was calibrated to (docs/decisions.md#calibrated-c); A2 asks where it can come from.
PAPER_T_MIN = 0.04
#: A2: T(x(0)) "gives" the paper's T_min if within this relative distance.
A2_RTOL = 0.05
#: T1: the α_d (deg) where the text calls ST's mean interval "relatively close" to ET's, and what factor is close.
T1_ALPHAD, T1_FACTOR = ("0", "10", "20"), 2.0

#: How a statistic over all runs counts a failed run (docs/semantics.md#one-path keeps statistics over survivors; we show both).
ALL_RUNS = ("all runs: a failed run counts with what it did up to its failure time (its intervals, its "
            "error integral), and its |x − x^d| held at the value it had when it failed until the end of "
            "the horizon — the last measured cost of a run that lost the link, not a bound on it")


#: The first claims table (README, commit cbd5ab0, 2026-12-13 22:58 UTC): after it, results had been seen.
FIRST_TABLE = "cbd5ab0, 2026-12-13 22:58 UTC"
_AFTER = "after results were seen (the first claims table was generated before)"
_BEFORE = "before any claims table"
_I19 = ("the audit of the estimates", "2026-12-17")


@dataclass(frozen=True)
class Rule:
    """One claim of the paper (or finding) and the rule that gives its verdict.

    ``evaluate(inputs, st_schemes, et)`` returns its verdict rows (:class:`Claim`), one per
    self-triggered variant where the rule compares one (C6 adds ET's row first; A1 and C8 give one
    row; C8 reads ``inputs["robots"]``, the ``vnsim robots`` summaries). ``history``: the rule's
    versions, ``(commit, date, what changed, seen)``, the one in force last.
    """

    id: str
    statement: str
    rule_text: str
    evaluate: Callable[[dict, tuple, str], list]
    figure: str
    history: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "history", tuple(self.history))


def rule_history(cid: str) -> str:
    """One line per version of rule ``cid`` (:data:`RULE_HISTORY`), the rule in force last."""
    return "; ".join(f"{c} {d}: {what} — {seen}" for c, d, what, seen in RULE_HISTORY.get(cid, []))


def rule_fixed(cid: str) -> str:
    """The commit and date at which the rule in force was fixed."""
    h = RULE_HISTORY.get(cid)
    return f"{h[-1][0]}, {h[-1][1]}" if h else "—"





@dataclass(frozen=True)
class Claim:
    """One verdict row: the claim, for which scheme, what we measured and why the verdict."""

    id: str
    scheme: str
    statement: str
    measured: str
    value: float | None
    ci: tuple | None
    verdict: str
    why: str
    rule: str
    figure: str
    #: the rule's versions (:func:`rule_history`) and when the one in force was fixed (:func:`rule_fixed`)
    history: str = ""
    fixed: str = ""

    def __post_init__(self):
        if not self.history and self.id in RULE_HISTORY:
            object.__setattr__(self, "history", rule_history(self.id))
            object.__setattr__(self, "fixed", rule_fixed(self.id))

    def to_dict(self) -> dict:
        d = asdict(self)
        d["value"] = _num(self.value)
        d["ci"] = None if self.ci is None else [_num(v) for v in self.ci]
        return d


def _num(v):
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


# --- small statistics helpers (pure) -----------------------------------------------------------
def mean_ci(values):
    """Mean of the finite ``values`` (None and NaN left out) and its normal 95% CI ``(lo, hi)``; NaN where undefined."""
    m, h = sample_ci([x for x in values if x is not None and np.isfinite(x)])
    return m, (m - h, m + h)


def cluster_fraction_ci(k_runs, n_runs, z: float = Z95):
    """Pooled fraction ``Σk/Σn`` with a 95% CI clustered by run (ratio estimator), clipped to [0, 1].

    Intervals of one run are not independent, so the run is the sampling unit.
    Falls back to the Wilson interval on pooled counts when there are fewer
    than two runs or no event at all (the clustered variance would be 0).
    """
    k = np.asarray(k_runs, float)
    n = np.asarray(n_runs, float)
    K, N = float(k.sum()), float(n.sum())
    if N == 0:
        return float("nan"), (float("nan"), float("nan"))
    p = K / N
    m = len(n)
    if m < 2 or K == 0:
        return p, wilson_interval(int(K), int(N), z)
    nbar = N / m
    var = float(((k - p * n) ** 2).sum()) / (m * (m - 1) * nbar**2)
    h = z * math.sqrt(var)
    return p, (max(0.0, p - h), min(1.0, p + h))


def _disjoint(a, b) -> bool:
    return bool(a[1] < b[0] or b[1] < a[0])


def _overlap(a, b) -> bool:
    return not _disjoint(a, b)


def _ci_str(ci, fmt="{:.3g}"):
    if ci is None or any(v is None or not np.isfinite(v) for v in ci):
        return "—"
    return "[" + fmt.format(ci[0]) + ", " + fmt.format(ci[1]) + "]"


def _mk(cid, scheme, measured, value, ci, verdict, why):
    r = _BY_ID[cid]
    return Claim(cid, scheme, r.statement, measured, value, ci, verdict, why, r.rule_text, r.figure)


def _failed_note(d) -> str:
    """``"; k of n runs failed (not in this statistic)"`` or ``""``: every survivor statistic shows its failures."""
    k = int(d.get("failed", 0))
    return f"; {k} of {int(d['runs'])} runs failed (not in this statistic)" if k else ""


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


def _alphads(inputs) -> list[str]:
    return sorted(inputs.get("alphad", {}), key=float)


# --- how a rule's function gives its rows (Rule.evaluate) ------------------------------------
def _each_st(fn):
    """``fn(inputs, st)`` once per self-triggered variant."""
    return lambda inputs, st_schemes, et: [fn(inputs, st) for st in st_schemes]


def _each_st_et(fn):
    """``fn(inputs, st, et)`` once per self-triggered variant."""
    return lambda inputs, st_schemes, et: [fn(inputs, st, et) for st in st_schemes]


def _c6_rows(inputs, st_schemes, et):
    """C6: ET's part first, then one row per self-triggered variant."""
    return [claim_c6_et(inputs, et)] + [claim_c6(inputs, st, et) for st in st_schemes]


def _a1_rows(inputs, st_schemes, et):
    return [claim_a1(inputs)]


def _c8_rows(inputs, st_schemes, et):
    return [claim_c8(inputs.get("robots"))]


# --- the claims -----------------------------------------------------------------------------
def claim_c1(inputs: dict, st: str) -> Claim:
    s = inputs["states"][st]
    dl = np.asarray(s.get("final_dev_L", []), float)
    da = np.asarray(s.get("final_dev_alpha_deg", []), float)
    n, failed = int(s["runs"]), int(s["failed"])
    if len(dl) + failed == 0:
        return _mk("C1", st, "no per-run data", None, None, NOT_RUN, "no sample paths")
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
    return _mk("C1", st, f"converged {ok}/{total} = {frac:.1%}, CI {_ci_str(ci, '{:.1%}')}{worst}",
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
        return _mk("C2", st, "no per-run intervals", None, None, NOT_RUN, "no sample paths")
    m, ci = mean_ci(ratios)
    lo = ci[0] if np.isfinite(ci[0]) else m
    if lo >= 1.25:
        v, why = HOLDS, f"late intervals are {m:.3f}× the early ones"
    elif lo >= C2_MIN_GROWTH:
        v, why = PARTLY, f"intervals grow, but only by {m - 1:.1%} on average"
    else:
        v, why = FAILS, (f"late/early interval ratio {m:.4g} (CI lower bound {lo:.4g} < {C2_MIN_GROWTH:g}): "
                         + ("no growth" if lo <= 1 else f"growth under {C2_MIN_GROWTH - 1:.0%}"))
    return _mk("C2", st, f"T_late/T_early = {m:.4g}, CI {_ci_str(ci, '{:.4g}')} over {len(ratios)} surviving runs"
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
        return _mk("C3", st, "no α_d sweep", None, None, NOT_RUN, "α_d sweep not run")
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
    return _mk("C3", st, f"min ratio {r:.3g}× (α_d = {a}°; {ns} ST / {ne} ET intervals){fails}", r, None, v, why)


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


def _ratio_ci(a, ha, b, hb):
    """``a/b`` and a delta-method 95% CI from the two half-widths."""
    if b <= 0 or a < 0:
        return float("nan"), (float("nan"), float("nan"))
    r = a / b
    rel = math.sqrt((ha / a) ** 2 + (hb / b) ** 2) if a > 0 else float("inf")
    return r, (r * (1 - rel), r * (1 + rel))


def _log_ratio_se(a, ha, b, hb) -> float:
    """Standard error of ``log(a/b)`` from the two 95% half-widths (delta method, independent samples)."""
    if a <= 0 or b <= 0:
        return float("inf")
    return math.sqrt((ha / Z95 / a) ** 2 + (hb / Z95 / b) ** 2)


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
        return _mk("C4", st, "no α_d sweep", None, None, NOT_RUN, "α_d sweep not run")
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
    return _mk("C4", st, measured, far[1], far[2], v, why)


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
        return _mk("C5", st, "α_d = 20°..50° not all run", None, None, NOT_RUN, "α_d sweep incomplete")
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
    return _mk("C5", st, f"T̄ (s) {seq}; drop 20°→50° = {drop:.1%}, CI {_ci_str(dci, '{:.1%}')} "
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
        return _mk("C6", et, "no α_d sweep", None, None, NOT_RUN, "α_d sweep not run")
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
    return _mk("C6", et, "ET fraction < 10 ms by α_d: " + ", ".join(parts), fr[a0][0], fr[a0][1], v, why)


def claim_c6(inputs: dict, st: str, et: str = "ET") -> Claim:
    """C6, ST's part: ST has no interval below 10 ms (ET's part is :func:`claim_c6_et`)."""
    alphas = _alphads(inputs)
    if not alphas:
        return _mk("C6", st, "no α_d sweep", None, None, NOT_RUN, "α_d sweep not run")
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
    return _mk("C6", st, f"α_d = {a0}°: {st} {ps0:.1%} CI {_ci_str(cis0, '{:.1%}')} below 10 ms; T_min (s) {tmin}"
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
        return _mk("C7", st, "deep fade not run", None, None, NOT_RUN, "deep-fade scenario not run")

    def large(d):
        ex = np.asarray(d.get("excursion_deg", []), float)
        k = int(np.sum(ex > C7_LARGE_DEG)) + int(d["failed"])
        n = len(ex) + int(d["failed"])
        return k, n, ex

    ke, ne, exe = large(df[et])
    ks, ns, exs = large(df[st])
    if ne == 0 or ns == 0:
        return _mk("C7", st, "no per-run data", None, None, NOT_RUN, "no sample paths")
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
    return _mk("C7", st, f"large-excursion fraction ET {fe:.0%} CI {_ci_str(cie, '{:.0%}')}, {st} {fs:.0%} "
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


def evaluate_claims(inputs: dict, st_schemes=("ST-sdebb", "ST-markov"), et: str = "ET") -> list[Claim]:
    """Every claim C1–C7 for every self-triggered variant, in order (pure: statistics in, verdicts out).

    C6 has one more row, ET's part (scheme ``et``), before the ST rows.
    """
    return [row for r in PAPER_RULES for row in r.evaluate(inputs, tuple(st_schemes), et)]


# --- findings that are not claims of the paper (FINDING_RULES) ---------------------------------------
def claim_a1(inputs: dict) -> Claim:
    """A1: the 2^−R̄ floor against Lemma 1's G_sdebb (docs/decisions.md#lemma1-floor); ``inputs["arguments"]["floor"]``."""
    f = inputs.get("arguments", {}).get("floor")
    if not f:
        return _mk("A1", "ST-sdebb", "—", None, None, NOT_RUN, "not computed")
    pts = f["points"]
    below = {k: bool(p["r"] < f["r_star"]) for k, p in pts.items()}
    n_in = sum(below.values())
    v = HOLDS if n_in == 0 else PARTLY if n_in < len(below) else FAILS
    where = ", ".join(f"{k} (r = {p['r']:.3g}: G_sdebb = {p['G_sdebb']:.3g}, exact E[2^−R] = {p['G_exact']:.3g})"
                      for k, p in pts.items())
    measured = (f"floor 2^−R̄ = 2^−{f['Rbar']} = {f['floor']:.4g}; G_sdebb < floor where r < r* = "
                f"{f['r_star']:.4g}: {f['grid_fraction_below']:.0%} of the {f['grid_points']} grid states; {where}")
    inside = [k for k in pts if below[k]]
    why = ((f"{' and '.join(inside)} {'lies' if len(inside) == 1 else 'lie'} where G_sdebb < 2^−R̄ ≤ E[2^−R] for "
            "every channel: no channel can satisfy Lemma 1 there, not only this Markov chain") if inside
           else "G_sdebb ≥ 2^−R̄ at both: the floor does not rule Lemma 1 out there")
    return _mk("A1", "ST-sdebb", measured, f["r_star"], None, v, why)


RULE_A1 = Rule(
    "A1",
    statement="Lemma 1's G_sdebb can bound E[2^−R] at x(0) and at the set-point (for some channel)",
    rule_text=("R ≤ R̄ packets, so E[2^−R] ≥ 2^−R̄ for any channel; Lemma 1's G_sdebb can bound E[2^−R] at a state "
               "only if G_sdebb ≥ 2^−R̄ there. G_sdebb = e^(−hγ)(1 + hγ) is increasing in r = L/(p cos α) for the "
               "paper's h, γ (hγ falls with r), so G_sdebb < 2^−R̄ exactly where r < r*, r* solving "
               "G_sdebb(r*) = 2^−R̄ (computed from the scenario's h, γ and R̄). Measured: r*, the fraction of the "
               "SD-EBB-check grid with r < r*, and whether x(0) and the set-point have r < r*. holds (Lemma 1 can "
               "bound at both): neither is in r < r*; partly: one is; does not hold: both are."),
    evaluate=_a1_rows,
    figure="SD-EBB check (docs/decisions.md#lemma1-floor)",
    history=[("3040db8", "2026-12-14", "written", _AFTER)],
)


def claim_a2(inputs: dict, st: str) -> Claim:
    """A2: T(x(0)) at the paper's own c (c = 0 for α–L) against its T_min = 0.04 s; ``inputs["arguments"]["c0"]``."""
    a = inputs.get("arguments", {}).get("c0")
    if not a or st not in a.get("schemes", {}):
        return _mk("A2", st, "—", None, None, NOT_RUN, "not computed")
    d = a["schemes"][st]
    if a.get("c") is None:
        return _mk("A2", st, f"L_x = {a['L_x']:g} > 0", None, None, NOT_RUN,
                   "c = L_x χ̄1/(L_e w1) needs χ̄1, which the paper does not give")
    T = float(d["T_x0"])
    ok = math.isfinite(T) and abs(T - PAPER_T_MIN) <= A2_RTOL * PAPER_T_MIN
    measured = (f"L_x = {a['L_x']:g} → c = {a['c']:g}; G = {d['G']}: G(x(0)) = {d['G_x0']:.4g}, "
                f"T(x(0)) = (1/L_e) ln(1 + (1 − ρG)/(ρG + c)) = {T:.4g} s with L_e = {d['L_e']:g}, ρ = {d['rho']:g}"
                f" ({T / PAPER_T_MIN:.3g}× {PAPER_T_MIN:g} s)")
    why = (f"T(x(0)) = {T:.4g} s ≈ {PAPER_T_MIN:g} s" if ok else
           f"with the paper's constants the first interval is {T:.4g} s, not {PAPER_T_MIN:g} s; c = 0 is the "
           "longest any c ≥ 0 gives, so the 0.04 s needs a c the paper does not state (docs/decisions.md#calibrated-c calibrates it)")
    return _mk("A2", st, measured, T, None, HOLDS if ok else FAILS, why)


RULE_A2 = Rule(
    "A2",
    statement=f"the paper's T_min = {PAPER_T_MIN:g} s follows from the paper's constants",
    rule_text=("The paper's constants give c = L_x χ̄1 / (L_e w1) (Theorem 1); for α–L its own L_x = 0 gives c = 0 "
               "whatever χ̄1 is, and c = 0 gives the longest interval any c ≥ 0 can give. T(x(0)) from (TI) at that c "
               "with this scheme's G. holds (the paper's T_min = 0.04 s can come from its constants): T(x(0)) within "
               f"{A2_RTOL:.0%} of {PAPER_T_MIN:g} s; does not hold: otherwise; not run: L_x > 0 (c needs χ̄1, not given)."),
    evaluate=_each_st(claim_a2),
    figure="eq. (TI), docs/decisions.md#calibrated-c",
    history=[("3040db8", "2026-12-14", "written", _AFTER)],
)


def claim_t1(inputs: dict, st: str, et: str = "ET") -> Claim:
    """T1: ST's mean interval "relatively close" to ET's at α_d = 0°, 10°, 20° (the text)."""
    need = [a for a in T1_ALPHAD if a in inputs.get("alphad", {})]
    if not need:
        return _mk("T1", st, "no α_d sweep", None, None, NOT_RUN, "α_d sweep not run")
    factor, parts = {}, []
    for a in need:
        ds, de = inputs["alphad"][a][st], inputs["alphad"][a][et]
        r = de["interval_mean"] / ds["interval_mean"] if ds["interval_mean"] > 0 else float("inf")
        factor[a] = max(r, 1 / r) if r > 0 else float("inf")  # how far apart, ≥ 1 either way
        parts.append(f"{a}°: ET {de['interval_mean']:.3g} s / {st} {ds['interval_mean']:.3g} s = {r:.3g}×"
                     + "".join(f" ({x} {d['failed']}/{d['runs']} failed)" for x, d in ((et, de), (st, ds))
                               if d.get("failed")))
    n = sum(f <= T1_FACTOR for f in factor.values())
    v = HOLDS if n == len(need) else PARTLY if n else FAILS
    lo, hi = min(factor.values()), max(factor.values())
    why = (f"within a factor {T1_FACTOR:g} at {n} of {len(need)} α_d" if n else
           f"the mean intervals are {lo:.3g}–{hi:.3g}× apart"
           + (": an order of magnitude, not 'relatively close'" if lo >= 10 else f", more than {T1_FACTOR:g}×"))
    return _mk("T1", st, "; ".join(parts), hi, None, v, why)


RULE_T1 = Rule(
    "T1",
    statement="ST's average interval is relatively close to ET's in good channel regions (α_d = 0°, 10°, 20°)",
    rule_text=(f"The text: ST's average interval is 'relatively close' to ET's at α_d = "
               f"{', '.join(a + '°' for a in T1_ALPHAD)}. close at an α_d = the pooled mean intervals (surviving "
               f"runs) are within a factor {T1_FACTOR:g} of each other. holds: close at all of them; partly: at some; "
               "does not hold: at none."),
    evaluate=_each_st_et(claim_t1),
    figure="fig:min-ave-tracking-error",
    history=[("3040db8", "2026-12-14", "written", _AFTER)],
)


def evaluate_findings(inputs: dict, st_schemes=("ST-sdebb", "ST-markov"), et: str = "ET") -> list[Claim]:
    """A1, A2 (per ST variant) and T1 (per ST variant), in order; same contract as :func:`evaluate_claims`."""
    return [row for r in FINDINGS for row in r.evaluate(inputs, tuple(st_schemes), et)]


#: Trade-off notes: two rates are "about the same" within this relative distance.
SAME_RATE_RTOL = 0.25


def tradeoff_notes(points: list[dict], et: str = "ET", sigma_small: float = 0.04, sigma_paper: float = 0.1591) -> list[str]:
    """Sentences about the trade-off sweep, computed from its points (rules stated in each sentence).

    ``points``: dicts as ``tradeoff.json`` (``family``, ``sigma`` for ET points, ``bound``, ``rate``, ``err``,
    ``ci``, ``err_all``, ``ci_all``, ``failed``, ``runs``, ``saturations``, ``interval_mean``).
    """
    notes = []
    et_pts = {(p.get("sigma"), p.get("bound", "none")): p for p in points if p["family"] == et}
    a, b = et_pts.get((sigma_small, "none")), et_pts.get((sigma_paper, "none"))
    if a and b:
        rr = a["rate"] / b["rate"] if b["rate"] > 0 else float("inf")
        same = abs(rr - 1) <= SAME_RATE_RTOL
        lower = a["err"] + a["ci"] < b["err"] - b["ci"]
        notes.append(
            f"ET at σ = {sigma_small:g} transmits {a['rate']:.3g}/s, {rr:.2f}× the {b['rate']:.3g}/s of the paper's "
            f"σ = {sigma_paper:g} (" + ("about the same" if same else "not the same") + f" rate: within "
            f"±{SAME_RATE_RTOL:.0%} counts as the same), with α error {a['err']:.3g} ± {a['ci']:.2g}° vs "
            f"{b['err']:.3g} ± {b['ci']:.2g}° (" + ("smaller, disjoint 95% CIs" if lower else "not clearly smaller")
            + f"); failed runs {a['failed']}/{a['runs']} vs {b['failed']}/{b['runs']}.")
    for (sig, bound), p in sorted(et_pts.items(), key=lambda kv: (kv[0][0] or 0, kv[0][1])):
        if bound != "antenna" or (sig, "none") not in et_pts:
            continue
        q = et_pts[(sig, "none")]

        def show(x):
            e = f"α error {x['err']:.3g} ± {x['ci']:.2g}° over {x['runs'] - x['failed']} survivors"
            if x["failed"] and x.get("err_all") is not None:
                e += f", {x['err_all']:.3g} ± {x['ci_all']:.2g}° over all runs"
            return (f"{x['failed']}/{x['runs']} runs failed, {x['saturations']} saturations, {e}, "
                    f"mean interval {x.get('interval_mean', float('nan')):.3g} s")
        notes.append(f"ET σ = {sig:g}: without the antenna bound {show(q)}; with `bound = \"antenna\"` {show(p)}.")
    return notes


def et_scaling_notes(points: list[dict], et_scaling: dict, weights, scn, et: str = "ET") -> list[str]:
    """Why ET's rate barely moves with σ, and ET with a weighted norm beside the paper's rule.

    ``points``: the trade-off sweep (``tradeoff.json``); ``et_scaling``: per α_d ``{"paper": {...},
    "weighted": {...}}`` (rate, errors, ``metres_dominate``); ``scn``: the states scenario (x(0), L_e, σ).
    """
    notes = []
    et_pts = sorted((p for p in points if p["family"] == et and p.get("bound", "none") == "none"),
                    key=lambda p: p["sigma"])
    if et_pts:
        notes.append("ET over the σ sweep (paper's norm): " + ", ".join(
            f"σ = {p['sigma']:g}: {p['rate']:.3g} transmissions/s, α error {p['err']:.3g} ± {p['ci']:.2g}°"
            for p in et_pts) + ".")
    m = scn.model
    x0, sp = np.asarray(m.initial_state(), float), np.asarray(m.setpoint, float)
    et_trig = next((t for t in scn.triggers if t.name == et), None)
    L_e = float(m.error_bound().L_e)
    if et_trig is not None and x0.size >= 2:
        dL, da = abs(x0[0] - sp[0]), abs(x0[1] - sp[1])
        thr = et_trig.sigma * max(dL, da)
        dom = {a: d["paper"].get("metres_dominate") for a, d in et_scaling.items()}
        dom_txt = ", ".join(f"{a}°: {v:.0%}" for a, v in sorted(dom.items(), key=lambda kv: float(kv[0]))
                            if v is not None)
        notes.append(
            f"Why σ barely moves ET's rate: ET sends when |α − α̂| > σ|x̄|∞ with x̄ = (L − L_d, α − α_d), metres and "
            f"radians in one norm. At x(0) the distance error is {dL:.3g} m and the bearing error {da:.3g} rad "
            f"({np.degrees(da):.3g}°), so the norm is the metres' and the threshold on the α error is "
            f"σ·{dL:.3g} = {thr:.3g} rad ({np.degrees(thr):.3g}°) at σ = {et_trig.sigma:g}: a bearing error that "
            "large is reached only by a path that has already lost track. The distance error is the larger "
            "component of the norm at " + (f"this fraction of ET's grid points (per α_d): {dom_txt}; " if dom_txt
                                           else "most grid points; ")
            + f"it decays at the controller's own rate, whatever σ is. Between events the estimation error grows "
            f"about as e^(L_e τ) (L_e = {L_e:g}/s) from the cell half-width, so the time to reach a threshold θ is "
            f"about (1/L_e) ln(θ/e⁺): doubling σ lengthens an interval by at most ln 2/L_e = "
            f"{math.log(2) / L_e:.3g} s, while the α error, which the threshold does not read in its own unit, "
            "grows with σ.")
    rows = []
    for a, d in sorted(et_scaling.items(), key=lambda kv: float(kv[0])):
        p, w = d.get("paper"), d.get("weighted")
        if p and w:
            rows.append(f"α_d = {a}°: rate {p['rate']:.3g} → {w['rate']:.3g} /s, α error {p['err_alpha_deg']:.3g} ± "
                        f"{p['err_alpha_deg_ci']:.2g}° → {w['err_alpha_deg']:.3g} ± {w['err_alpha_deg_ci']:.2g}°, "
                        f"L error {p['err_L']:.3g} → {w['err_L']:.3g} m, failed {p['failed']} → {w['failed']}")
    if rows:
        notes.append(f"ET with `weights = {list(weights)}` (only the α deviation, in rad, sets the threshold) beside "
                     "the paper's rule (paper → weighted): " + "; ".join(rows) + ".")
    return notes


def _robot_runs(summaries) -> list[dict]:
    return [r for r in summaries if isinstance(r, dict) and isinstance(r.get("c8"), dict) and "schemes" in r]


def _c8_stats(runs: list[dict], key=None):
    """Per scheme, the per-run ratios after/before and whether ET reached its maximum (``key``: a sensitivity)."""
    from vnsim.experiments.robots.summary import MAX_FRACTION

    ratio = {"event": [], "self": []}
    top = []
    for r in runs:
        sch = r["schemes"] if key is None else (r.get("sensitivity", {}).get(key, {}) or {}).get("schemes", {})
        grid_max = 1.0 / float(r.get("scenario", {}).get("sample_s", 0.02))
        for name in ratio:
            d = sch.get(name) or {}
            if d.get("rate_before") and d.get("rate_after") is not None and d["rate_before"] > 0 and d["rate_after"] > 0:
                ratio[name].append(d["rate_after"] / d["rate_before"])
        e = sch.get("event") or {}
        if e.get("peak_window_rate_after") is not None:
            top.append(bool(e["peak_window_rate_after"] >= MAX_FRACTION * grid_max))
    return ratio, top


def _log_mean_ci(values):
    """Geometric mean of positive ``values`` and its 95% Student CI (from the mean and spread of the logs)."""
    m, h = sample_ci(np.log(np.asarray(values, float)), student=True)
    return float(np.exp(m)), (float(np.exp(m - h)), float(np.exp(m + h)))


def _c8_verdict(ratio, top):
    g_et, ci_et = _log_mean_ci(ratio["event"])
    g_st, ci_st = _log_mean_ci(ratio["self"])
    rises = bool(np.isfinite(ci_et[0]) and ci_et[0] > 1 and top and all(top))
    falls = bool(np.isfinite(ci_st[1]) and ci_st[1] < 1)
    v = HOLDS if rises and falls else PARTLY if rises or falls else FAILS
    return v, rises, falls, (g_et, ci_et), (g_st, ci_st)


def claim_c8_runs(summaries) -> Claim:
    """C8 by its rule in :data:`RULES` from the summaries of several ``vnsim robots`` runs (one per seed)."""
    runs = _robot_runs(summaries)
    seeds = sorted({r.get("scenario", {}).get("seed") for r in runs}, key=str)
    if len(runs) != len(seeds):
        raise ValueError(f"C8: the robot runs must have different seeds (got seeds {seeds} for {len(runs)} runs)")
    if len(runs) < C8_MIN_RUNS:
        one = "; ".join(f"seed {r.get('scenario', {}).get('seed')}: "
                        + {True: "holds", False: "does not hold", None: "undetermined"}[r["c8"].get("holds")]
                        for r in runs)
        return _mk("C8", "ST vs ET", f"{len(runs)} robot run(s)" + (f" ({one} by the one-run rule of "
                   "`vnsim robots`)" if runs else ""), None, None, NOT_RUN,
                   f"C8 needs at least {C8_MIN_RUNS} robot runs with different seeds (vnsim robots --seed K)")
    ratio, top = _c8_stats(runs)
    v, rises, falls, (g_et, ci_et), (g_st, ci_st) = _c8_verdict(ratio, top)
    k = sum(top)
    wci = wilson_interval(k, len(top)) if top else (float("nan"), float("nan"))
    measured = (f"{len(runs)} runs (seeds {', '.join(map(str, seeds))}): rate after/before formation ET "
                f"{g_et:.3g}× CI {_ci_str(ci_et)}, ST {g_st:.3g}× CI {_ci_str(ci_st)}; ET at its maximum in "
                f"{k}/{len(top)} runs, CI {_ci_str(wci, '{:.0%}')}")
    why = f"ET rises to its maximum: {rises}; ST falls: {falls}"
    clean = _c8_stats(runs, "noise_free")
    if clean[0]["event"] or clean[0]["self"]:
        cv, cr, cf, (ce, cce), (cs, ccs) = _c8_verdict(*clean)
        why += (f"; without sensor noise: ET {ce:.3g}× CI {_ci_str(cce)}, at its maximum in {sum(clean[1])}/"
                f"{len(clean[1])} runs; ST {cs:.3g}× CI {_ci_str(ccs)} → {cv}")
    return _mk("C8", "ST vs ET", measured, g_et, ci_et, v, why)


def claim_c8(robots_summary: dict | None) -> Claim:
    """C8 from ``vnsim robots`` summaries: a list of them (one per seed, :func:`claim_c8_runs`, the rule in
    :data:`RULES`), one of them (then "not run": one run is not enough), or "not run".

    Other accepted shapes (a row computed elsewhere): ``{"claims": {"C8": {...}}}``, ``{"claims": [{"id": "C8", ...}]}``,
    ``{"C8": {...}}`` or a top-level ``{"verdict": ...}``; the row's ``verdict``,
    ``measured`` (or ``value``) and ``why`` are copied as they are.
    """
    rule = "as computed by `vnsim robots` (see robots/robots_summary.json)"
    if robots_summary is None:
        return Claim("C8", "ST vs ET", STATEMENTS["C8"], "—", None, None, NOT_RUN,
                     "not run (vnsim robots)", rule, FIGURES["C8"])
    if isinstance(robots_summary, list):  # several `vnsim robots` runs: C8's rule in RULES
        if _robot_runs(robots_summary) or len(robots_summary) != 1:
            return claim_c8_runs(robots_summary)
        robots_summary = robots_summary[0]  # one row computed elsewhere (the shapes below)
    if isinstance(robots_summary.get("c8"), dict) and "schemes" in robots_summary:
        return claim_c8_runs([robots_summary])  # one run: not enough for the rule
    row = robots_summary
    c = robots_summary.get("claims")
    if isinstance(c, dict) and "C8" in c:
        row = c["C8"]
    elif isinstance(c, list):
        row = next((r for r in c if isinstance(r, dict) and r.get("id") == "C8"), robots_summary)
    elif isinstance(robots_summary.get("C8"), dict):
        row = robots_summary["C8"]
    verdict = str(row.get("verdict", "unknown"))
    measured = row.get("measured", row.get("value", "—"))
    ci = row.get("ci")
    return Claim("C8", str(row.get("scheme", "ST vs ET")), STATEMENTS["C8"], str(measured),
                 row.get("value") if isinstance(row.get("value"), (int, float)) else None,
                 tuple(ci) if isinstance(ci, (list, tuple)) and len(ci) == 2 else None,
                 verdict, str(row.get("why", "")), str(row.get("rule", rule)), FIGURES["C8"])


RULE_C8 = Rule(
    "C8",
    statement="robots: ET's transmission rate rises to its maximum once in formation; ST's falls",
    rule_text=(f"Per robot run (`vnsim robots`, one seed): ratio = transmissions per second after the formation is "
               "reached / before, for ET and for ST; ET reaches its maximum in a run if its peak 1-s window rate after "
               "the formation is ≥ 90% of 1/sample. Measured over the runs with different seeds (at least "
               f"{C8_MIN_RUNS}): the mean of log ratio per scheme with its 95% Student CI, shown as a ratio, and the runs "
               "in which ET reaches its maximum (Wilson 95% CI). ET rises: its ratio's CI lower bound > 1 and it reaches "
               "its maximum in every run; ST falls: its ratio's CI upper bound < 1. holds: both; partly: one; does not "
               f"hold: neither; not run: fewer than {C8_MIN_RUNS} runs (one run's verdict is shown beside it)."),
    evaluate=_c8_rows,
    figure="fig:snapshots-*",
    history=[("f9fc9c2", "2026-12-13", "the rule of `vnsim robots` (robots/summary.py), one run, outside RULES",
              _BEFORE),
             (*_I19, f"in RULES: at least {C8_MIN_RUNS} runs with different seeds, ratios with CIs", _AFTER)],
)


# --- the rules, and the views of them that claims.json and the report read --------------------------
#: C1–C7 in the order of the claims table (C8, from the robot runs, is :data:`RULE_C8`).
PAPER_RULES = (RULE_C1, RULE_C2, RULE_C3, RULE_C4, RULE_C5, RULE_C6, RULE_C7)
#: The findings that are not claims of the paper, in the order of their table.
FINDINGS = (RULE_A1, RULE_A2, RULE_T1)
_BY_ID = {r.id: r for r in (*PAPER_RULES, RULE_C8, *FINDINGS)}

#: The claims' rule texts, in the order the report lists them (C8's rule came in before C7's in this list).
RULES = {r.id: r.rule_text for r in (*PAPER_RULES[:6], RULE_C8, RULE_C7)}
STATEMENTS = {r.id: r.statement for r in (*PAPER_RULES, RULE_C8)}
FIGURES = {r.id: r.figure for r in (*PAPER_RULES, RULE_C8)}
#: Rules of the findings that are not claims of the paper: two arguments computed from the scenario (A1, A2)
#: and one sentence of the text (T1). Same discipline as RULES.
FINDING_RULES = {r.id: r.rule_text for r in FINDINGS}
FINDING_STATEMENTS = {r.id: r.statement for r in FINDINGS}
FINDING_FIGURES = {r.id: r.figure for r in FINDINGS}
#: Per rule, its versions: ``(commit, date, what changed, seen)``; the last one is the rule in force. Found
#: with ``git log -p src/vnsim/experiments/claims.py`` (this module's old place) and the README's history
#: (``git log -S C2 README.md``).
RULE_HISTORY = {r.id: list(r.history) for r in (*PAPER_RULES, RULE_C8, *FINDINGS)}
