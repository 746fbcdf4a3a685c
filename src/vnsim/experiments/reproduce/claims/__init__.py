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
This package was the module ``vnsim.experiments.claims`` before, then ``claims.py`` here; the report
it feeds is byte for byte the same (``tests/test_claims.py::test_claims_report_text_is_unchanged``).
One module per concern: :mod:`.rules` (:class:`Rule`, :class:`Claim`, the verdicts, the rules' dates),
:mod:`.intervals` (the confidence intervals the rules read), :mod:`.paper` (C1–C7), :mod:`.robots`
(C8), :mod:`.findings` (A1, A2, T1), :mod:`.notes` (the trade-off sentences) and :mod:`.views` (the
dicts ``claims.json`` and the report read); every name is importable from this package.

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

from vnsim.experiments.reproduce.claims.findings import (
    A2_RTOL,
    FINDINGS,
    PAPER_T_MIN,
    RULE_A1,
    RULE_A2,
    RULE_T1,
    T1_ALPHAD,
    T1_FACTOR,
    claim_a1,
    claim_a2,
    claim_t1,
    evaluate_findings,
)
from vnsim.experiments.reproduce.claims.intervals import (
    cluster_fraction_ci,
    mean_ci,
)
from vnsim.experiments.reproduce.claims.notes import (
    SAME_RATE_RTOL,
    et_scaling_notes,
    tradeoff_notes,
)
from vnsim.experiments.reproduce.claims.paper import (
    C1_TOL_ALPHA_DEG,
    C1_TOL_L,
    C1_WINDOW_S,
    C2_EARLY_S,
    C2_LATE_S,
    C2_MIN_GROWTH,
    C4_MARGIN,
    C5_MARGIN,
    C6_TARGET,
    C6_TOL,
    C7_LARGE_DEG,
    C7_WINDOW,
    CONSTRUCTION_RTOL,
    PAPER_RULES,
    RULE_C1,
    RULE_C2,
    RULE_C3,
    RULE_C4,
    RULE_C5,
    RULE_C6,
    RULE_C7,
    _near_target,
    c4_class,
    claim_c1,
    claim_c2,
    claim_c3,
    claim_c4,
    claim_c5,
    claim_c6,
    claim_c6_et,
    claim_c7,
    evaluate_claims,
)
from vnsim.experiments.reproduce.claims.robots import (
    C8_MIN_RUNS,
    RULE_C8,
    claim_c8,
    claim_c8_runs,
)
from vnsim.experiments.reproduce.claims.rules import (
    ALL_RUNS,
    BY_CONSTRUCTION,
    FAILS,
    FIRST_TABLE,
    HOLDS,
    NOT_RUN,
    PARTLY,
    VERDICTS,
    Claim,
    Rule,
)
from vnsim.experiments.reproduce.claims.views import (
    FIGURES,
    FINDING_FIGURES,
    FINDING_RULES,
    FINDING_STATEMENTS,
    RULE_HISTORY,
    RULES,
    STATEMENTS,
    rule_fixed,
    rule_history,
)

__all__ = [
    "A2_RTOL",
    "ALL_RUNS",
    "BY_CONSTRUCTION",
    "C1_TOL_ALPHA_DEG",
    "C1_TOL_L",
    "C1_WINDOW_S",
    "C2_EARLY_S",
    "C2_LATE_S",
    "C2_MIN_GROWTH",
    "C4_MARGIN",
    "C5_MARGIN",
    "C6_TARGET",
    "C6_TOL",
    "C7_LARGE_DEG",
    "C7_WINDOW",
    "C8_MIN_RUNS",
    "CONSTRUCTION_RTOL",
    "Claim",
    "FAILS",
    "FIGURES",
    "FINDINGS",
    "FINDING_FIGURES",
    "FINDING_RULES",
    "FINDING_STATEMENTS",
    "FIRST_TABLE",
    "HOLDS",
    "NOT_RUN",
    "PAPER_RULES",
    "PAPER_T_MIN",
    "PARTLY",
    "RULES",
    "RULE_A1",
    "RULE_A2",
    "RULE_C1",
    "RULE_C2",
    "RULE_C3",
    "RULE_C4",
    "RULE_C5",
    "RULE_C6",
    "RULE_C7",
    "RULE_C8",
    "RULE_HISTORY",
    "RULE_T1",
    "Rule",
    "SAME_RATE_RTOL",
    "STATEMENTS",
    "T1_ALPHAD",
    "T1_FACTOR",
    "VERDICTS",
    "c4_class",
    "claim_a1",
    "claim_a2",
    "claim_c1",
    "claim_c2",
    "claim_c3",
    "claim_c4",
    "claim_c5",
    "claim_c6",
    "claim_c6_et",
    "claim_c7",
    "claim_c8",
    "claim_c8_runs",
    "claim_t1",
    "cluster_fraction_ci",
    "et_scaling_notes",
    "evaluate_claims",
    "evaluate_findings",
    "mean_ci",
    "rule_fixed",
    "rule_history",
    "tradeoff_notes",
]
