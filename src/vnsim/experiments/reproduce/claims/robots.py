"""C8, the robots' claim (docs/claims.md#claims): its verdict from the summaries of several ``vnsim robots``
runs (one per seed), and the other shapes a C8 row computed elsewhere may take."""

from __future__ import annotations

import numpy as np

from vnsim.experiments.reproduce.claims.intervals import _ci_str, _log_mean_ci
from vnsim.experiments.reproduce.claims.rules import (
    _AFTER,
    _BEFORE,
    _I19,
    FAILS,
    HOLDS,
    NOT_RUN,
    PARTLY,
    Claim,
    Rule,
    _dated,
    _mk,
)
from vnsim.stats import wilson_interval

#: C8: the fewest robot runs (seeds) a verdict needs.
C8_MIN_RUNS = 5


def _c8_rows(inputs, st_schemes, et):
    return [claim_c8(inputs.get("robots"))]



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
        return _mk(RULE_C8, "ST vs ET", f"{len(runs)} robot run(s)" + (f" ({one} by the one-run rule of "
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
    return _mk(RULE_C8, "ST vs ET", measured, g_et, ci_et, v, why)


def claim_c8(robots_summary: dict | None) -> Claim:
    """C8 from ``vnsim robots`` summaries: a list of them (one per seed, :func:`claim_c8_runs`, the rule in
    :data:`RULES`), one of them (then "not run": one run is not enough), or "not run".

    Other accepted shapes (a row computed elsewhere): ``{"claims": {"C8": {...}}}``, ``{"claims": [{"id": "C8", ...}]}``,
    ``{"C8": {...}}`` or a top-level ``{"verdict": ...}``; the row's ``verdict``,
    ``measured`` (or ``value``) and ``why`` are copied as they are.
    """
    rule = "as computed by `vnsim robots` (see robots/robots_summary.json)"
    if robots_summary is None:
        return Claim("C8", "ST vs ET", RULE_C8.statement, "—", None, None, NOT_RUN,
                     "not run (vnsim robots)", rule, RULE_C8.figure, **_dated(RULE_C8))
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
    return Claim("C8", str(row.get("scheme", "ST vs ET")), RULE_C8.statement, str(measured),
                 row.get("value") if isinstance(row.get("value"), (int, float)) else None,
                 tuple(ci) if isinstance(ci, (list, tuple)) and len(ci) == 2 else None,
                 verdict, str(row.get("why", "")), str(row.get("rule", rule)), RULE_C8.figure,
                 **_dated(RULE_C8))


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
