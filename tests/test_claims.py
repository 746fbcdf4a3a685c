"""The claims C1–C8 verdicts on synthetic statistics: each must hold where built to hold, fail where built to fail."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from vnsim.experiments.reproduce import claims as C

ST = ("ST-sdebb", "ST-markov")
ALPHAS = ("0", "10", "20", "30", "40", "50")
RUNS = 100


def _scheme(T_min, T_mean, per_run_n, per_run_below, err_L, err_a, spread=0.001, seed=0):
    rng = np.random.default_rng(seed)
    n = [per_run_n] * RUNS
    k = [per_run_below] * RUNS
    return {"runs": RUNS, "failed": 0, "interval_min": T_min, "interval_mean": T_mean,
            "n_intervals": per_run_n * RUNS, "below_10ms": per_run_below * RUNS,
            "run_interval_mean": list(T_mean + spread * rng.standard_normal(RUNS)),
            "run_n_intervals": n, "run_below_10ms": k,
            "err_L": err_L, "err_L_ci": 0.02, "err_alpha_deg": err_a, "err_alpha_deg_ci": 0.2}


def holding_inputs() -> dict:
    """Statistics where every claim C1–C7 holds for both ST variants."""
    alphad = {}
    for a in ALPHAS:
        T = 0.065 - (0.0005 * (int(a) - 20) if int(a) > 20 else 0.0)  # falls from 20° on: 0.065 → 0.05
        alphad[a] = {st: _scheme(0.04, T, 150, 0, 1.0, 5.0 + int(a) / 10) for st in ST}
        alphad[a]["ET"] = _scheme(0.001, 0.5, 20, 6, 1.02, 5.1 + int(a) / 10, spread=0.05)
    states = {st: {"runs": RUNS, "failed": 0, "final_dev_L": [0.001] * RUNS, "final_dev_alpha_deg": [0.01] * RUNS,
                   "interval_ratio": list(1.5 + 0.01 * np.random.default_rng(1).standard_normal(RUNS))}
              for st in ST}
    fade = {st: {"runs": RUNS, "failed": 0, "excursion_deg": [0.5] * RUNS} for st in ST}
    fade["ET"] = {"runs": RUNS, "failed": 0, "excursion_deg": [8.0] * RUNS}
    return {"setpoint": {"L": 4.0, "alpha_deg": 20.0}, "states": states, "alphad": alphad, "deep_fade": fade}


def verdicts(inputs) -> dict:
    return {(c.id, c.scheme): c.verdict for c in C.evaluate_claims(inputs, ST, "ET")}


def test_every_claim_holds_on_holding_statistics():
    v = verdicts(holding_inputs())
    assert len(v) == 15  # C1–C7 for both ST variants, and C6's ET part
    assert v[("C6", "ET")] == C.HOLDS
    assert set(v.values()) == {C.HOLDS}, v


def test_claims_are_a_pure_function():
    inp = holding_inputs()
    before = copy.deepcopy(inp)
    a = [c.to_dict() for c in C.evaluate_claims(inp, ST)]
    b = [c.to_dict() for c in C.evaluate_claims(inp, ST)]
    assert a == b
    assert inp == before


def _set_st(inp, key, fn, schemes=ST):
    for a in ALPHAS:
        for st in schemes:
            inp["alphad"][a][st][key] = fn(a, inp["alphad"][a][st][key])


# each case: (mutation of the holding statistics, claim id, expected verdict for ST-sdebb)
def c1_fail(inp):
    inp["states"]["ST-sdebb"]["final_dev_alpha_deg"] = [3.0] * 50 + [0.01] * 50


def c1_partly(inp):
    inp["states"]["ST-sdebb"]["final_dev_alpha_deg"] = [3.0] * 5 + [0.01] * 95


def c1_failed_runs(inp):
    s = inp["states"]["ST-sdebb"]
    s["failed"] = 20
    s["final_dev_L"] = s["final_dev_L"][:80]
    s["final_dev_alpha_deg"] = s["final_dev_alpha_deg"][:80]


def c2_fail(inp):
    inp["states"]["ST-sdebb"]["interval_ratio"] = list(1.0 + 0.001 * np.random.default_rng(2).standard_normal(RUNS))


def c2_partly(inp):
    inp["states"]["ST-sdebb"]["interval_ratio"] = [1.1] * RUNS


def c2_partly_just_above_min(inp):
    inp["states"]["ST-sdebb"]["interval_ratio"] = [C.C2_MIN_GROWTH + 0.001] * RUNS


def c2_fail_just_below_min(inp):  # grows, but by less than the stated minimum
    inp["states"]["ST-sdebb"]["interval_ratio"] = [C.C2_MIN_GROWTH - 0.001] * RUNS


def c2_fail_tiny_growth(inp):  # ST-sdebb's measured 0.1%: "partly" under the old rule
    inp["states"]["ST-sdebb"]["interval_ratio"] = [1.001] * RUNS


def c3_fail(inp):
    _set_st(inp, "interval_min", lambda a, v: 0.002, ("ST-sdebb",))


def c3_partly(inp):
    _set_st(inp, "interval_min", lambda a, v: 0.01, ("ST-sdebb",))


def c4_fail(inp):
    _set_st(inp, "err_alpha_deg", lambda a, v: 2 * v, ("ST-sdebb",))


def c4_partly(inp):
    _set_st(inp, "err_alpha_deg", lambda a, v: 0.5 * v, ("ST-sdebb",))


def c4_partly_overlap_is_not_equivalence(inp):  # overlapping CIs that do not show equivalence: undecided
    _set_st(inp, "err_alpha_deg_ci", lambda a, v: 3.0, ("ST-sdebb",))


def _const_T(inp, Ts):
    for a, T in zip(ALPHAS, Ts):
        d = inp["alphad"][a]["ST-sdebb"]
        d["interval_mean"] = T
        d["run_interval_mean"] = list(T + 0.0001 * np.random.default_rng(int(a)).standard_normal(RUNS))


def c5_fail(inp):
    _const_T(inp, [0.0403] * 6)


def c5_partly(inp):
    _const_T(inp, [0.065, 0.065, 0.065, 0.067, 0.055, 0.05])  # 30° goes up, then down: not monotone


def c5_partly_drop_ci_below_margin(inp):  # a 6.1% drop whose CI reaches below the 5% margin (but not 0)
    for a, T in zip(ALPHAS, [0.065, 0.065, 0.06273, 0.06202, 0.06082, 0.0589]):
        d = inp["alphad"][a]["ST-sdebb"]
        d["interval_mean"] = T
        d["run_interval_mean"] = list(T + 0.004 * np.random.default_rng(int(a)).standard_normal(RUNS))


def c6_fail(inp):
    _set_st(inp, "below_10ms", lambda a, v: 1500, ("ST-sdebb",))
    _set_st(inp, "run_below_10ms", lambda a, v: [15] * RUNS, ("ST-sdebb",))


def c6_partly_only_at_0_counted(inp):
    for a in ALPHAS[1:]:
        d = inp["alphad"][a]["ST-sdebb"]
        d["below_10ms"] = 3


def c6_partly_only_at_0(inp):
    for a in ALPHAS[1:]:
        d = inp["alphad"][a]["ST-sdebb"]
        d["below_10ms"], d["run_below_10ms"] = 10, [1] * 10 + [0] * (RUNS - 10)


def c7_fail(inp):
    inp["deep_fade"]["ET"]["excursion_deg"] = [0.5] * RUNS


def c7_partly(inp):
    inp["deep_fade"]["ET"]["excursion_deg"] = list(3.0 + 0.1 * np.random.default_rng(3).standard_normal(RUNS))


def c7_failures_count_as_large(inp):
    inp["deep_fade"]["ET"] = {"runs": RUNS, "failed": 60, "excursion_deg": [0.5] * 40}


CASES = [
    (c1_fail, "C1", C.FAILS), (c1_partly, "C1", C.PARTLY), (c1_failed_runs, "C1", C.FAILS),
    (c2_fail, "C2", C.FAILS), (c2_partly, "C2", C.PARTLY), (c2_partly_just_above_min, "C2", C.PARTLY),
    (c2_fail_just_below_min, "C2", C.FAILS), (c2_fail_tiny_growth, "C2", C.FAILS),
    (c3_fail, "C3", C.FAILS), (c3_partly, "C3", C.PARTLY),
    (c4_fail, "C4", C.FAILS), (c4_partly, "C4", C.PARTLY), (c4_partly_overlap_is_not_equivalence, "C4", C.PARTLY),
    (c5_fail, "C5", C.FAILS), (c5_partly, "C5", C.PARTLY), (c5_partly_drop_ci_below_margin, "C5", C.PARTLY),
    (c6_fail, "C6", C.FAILS), (c6_partly_only_at_0_counted, "C6", C.PARTLY),
    (c6_partly_only_at_0, "C6", C.PARTLY),
    (c7_fail, "C7", C.FAILS), (c7_partly, "C7", C.PARTLY), (c7_failures_count_as_large, "C7", C.HOLDS),
]


@pytest.mark.parametrize("mutate, cid, expected", CASES, ids=[c[0].__name__ for c in CASES])
def test_claim_verdict_follows_the_rule(mutate, cid, expected):
    inp = holding_inputs()
    mutate(inp)
    v = verdicts(inp)
    assert v[(cid, "ST-sdebb")] == expected
    # the other variant's statistics were not touched: its verdict still holds (except shared ET changes)
    if not mutate.__name__.startswith("c7"):
        assert v[(cid, "ST-markov")] == C.HOLDS
    # and no other claim of ST-sdebb changed, nor ET's part of C6
    others = {k: x for k, x in v.items() if k[0] != cid and k[1] == "ST-sdebb"}
    assert set(others.values()) == {C.HOLDS}, others
    assert v[("C6", "ET")] == C.HOLDS


def test_missing_data_is_not_run():
    inp = holding_inputs()
    inp["deep_fade"] = {}
    inp["alphad"] = {}
    v = verdicts(inp)
    for cid in ("C3", "C4", "C5", "C6", "C7"):
        assert v[(cid, "ST-sdebb")] == C.NOT_RUN


def test_claim_rows_carry_rule_statement_and_ci():
    rows = C.evaluate_claims(holding_inputs(), ST)
    for r in rows:
        d = r.to_dict()
        assert d["rule"] == C.RULES[r.id] and d["statement"] == C.STATEMENTS[r.id]
        assert d["measured"] and d["why"]
    c6 = next(r for r in rows if r.id == "C6" and r.scheme == "ET")
    assert c6.ci[0] <= c6.value <= c6.ci[1]
    assert c6.value == pytest.approx(0.3)
    assert all(r.verdict in C.VERDICTS for r in rows)


def _robot_summary(seed, et=(1.0, 40.0, 49), st=(1.5, 1.3, 2), holds=True):
    return {"scenario": {"seed": seed, "sample_s": 0.02},
            "schemes": {"event": dict(zip(("rate_before", "rate_after", "peak_window_rate_after"), et)),
                        "self": dict(zip(("rate_before", "rate_after", "peak_window_rate_after"), st))},
            "c8": {"holds": holds, "event_rises_to_max": holds, "self_falls": True, "rule": "R"},
            "sensitivity": {"noise_free": {"schemes": {
                "event": {"rate_before": 1.0, "rate_after": 30.0, "peak_window_rate_after": 40},
                "self": {"rate_before": 1.5, "rate_after": 1.3, "peak_window_rate_after": 2}}}}}


def test_c8_needs_five_seeds_and_gives_a_ci():
    """C8's rule in RULES: >= 5 runs with different seeds, geometric-mean ratios with Student CIs."""
    from scipy.stats import t as student

    one = C.claim_c8(_robot_summary(0))
    assert one.verdict == C.NOT_RUN and "seed 0: holds" in one.measured and "at least 5" in one.why
    assert C.claim_c8([_robot_summary(k) for k in range(4)]).verdict == C.NOT_RUN
    rng = np.random.default_rng(0)
    runs = [_robot_summary(k, et=(1.0, 40.0 * np.exp(0.1 * rng.standard_normal()), 49),
                           st=(1.5, 1.3 * np.exp(0.05 * rng.standard_normal()), 2)) for k in range(5)]
    row = C.claim_c8(runs)
    assert row.verdict == C.HOLDS and row.rule == C.RULES["C8"] and "5 runs" in row.measured
    logs = np.log([r["schemes"]["event"]["rate_after"] for r in runs])
    h = student.ppf(0.975, 4) * logs.std(ddof=1) / np.sqrt(5)
    assert row.value == pytest.approx(np.exp(logs.mean()))
    assert row.ci == pytest.approx((np.exp(logs.mean() - h), np.exp(logs.mean() + h)))
    assert "without sensor noise" in row.why and "at its maximum in 0/5" in row.why  # 40/s < 45/s
    # ET below its maximum in one run: ET does not rise by the rule, ST falls → partly
    runs[2]["schemes"]["event"]["peak_window_rate_after"] = 30
    assert C.claim_c8(runs).verdict == C.PARTLY
    # ST rising too: neither → does not hold
    for r in runs:
        r["schemes"]["self"]["rate_after"] = 3.0
    assert C.claim_c8(runs).verdict == C.FAILS
    with pytest.raises(ValueError, match="different seeds"):
        C.claim_c8([_robot_summary(1)] * 5)


def test_every_rule_has_a_history_and_the_claim_rows_carry_it():
    for k in list(C.RULES) + list(C.FINDING_RULES):
        h = C.RULE_HISTORY[k]
        assert h and all(len(v) == 4 for v in h), k
        assert C.rule_fixed(k) == f"{h[-1][0]}, {h[-1][1]}"
    assert "1.05" in C.rule_history("C2") and "after results were seen" in C.rule_history("C2")
    assert "[25%, 35%]" in C.rule_history("C6") and "TOST" in C.rule_history("C4")
    row = C.evaluate_claims(holding_inputs(), ST)[0]
    assert row.history == C.rule_history("C1") and row.to_dict()["fixed"] == C.rule_fixed("C1")


def test_c4_is_a_tost_equivalence_test():
    # ratio 1, tight CIs: equivalent; same ratio, CIs wide enough to overlap anything: undecided
    assert C.c4_class(1.0, 0.01, 1.0, 0.01) == "equivalent"
    assert C.c4_class(1.0, 0.9, 1.0, 0.9) == "undecided"
    # ratio 1.2 (inside the margin) with a 90% CI reaching past 1.25: not equivalent; above 1 → ST-worse
    assert C.c4_class(1.2, 0.05, 1.0, 0.05) == "ST-worse"
    assert C.c4_class(1.2, 0.005, 1.0, 0.005) == "equivalent"
    assert C.c4_class(0.5, 0.01, 1.0, 0.01) == "ST-better"


def test_c8_hook():
    assert C.claim_c8(None).verdict == C.NOT_RUN
    assert "vnsim robots" in C.claim_c8(None).why
    row = C.claim_c8({"claims": {"C8": {"verdict": "holds", "measured": "ET 50/s, ST 5/s", "why": "w"}}})
    assert (row.verdict, row.measured, row.why) == ("holds", "ET 50/s, ST 5/s", "w")
    assert C.claim_c8({"claims": [{"id": "C8", "verdict": "partly"}]}).verdict == "partly"
    assert C.claim_c8({"verdict": "does not hold"}).verdict == "does not hold"
    assert C.claim_c8([{"claims": {"C8": {"verdict": "partly"}}}]).verdict == "partly"  # what the pipeline passes


def test_cluster_fraction_ci():
    p, (lo, hi) = C.cluster_fraction_ci([3, 3, 3, 3], [10, 10, 10, 10])
    assert p == pytest.approx(0.3) and lo == pytest.approx(0.3) and hi == pytest.approx(0.3)
    p, (lo, hi) = C.cluster_fraction_ci([0, 6, 0, 6], [10, 10, 10, 10])
    assert lo < 0.3 < hi
    p, (lo, hi) = C.cluster_fraction_ci([0, 0], [100, 100])  # no event: Wilson upper bound
    assert p == 0 and lo == 0 and 0 < hi < 0.03


def test_mean_ci():
    m, (lo, hi) = C.mean_ci([1.0, 2.0, 3.0])
    assert m == 2.0 and lo < 2.0 < hi
    m, ci = C.mean_ci([])
    assert np.isnan(m)


# --- by construction (C3, ST's part of C6) ---------------------------------------------------------
DESIGN = {"dt": 0.001, "T_x0": {"ST-sdebb": 0.04, "ST-markov": 0.04}}


def test_calibrated_minima_are_by_construction():
    inp = holding_inputs()  # ST T_min = 0.04 s at every α_d, ET T_min = 1 ms
    inp["design"] = copy.deepcopy(DESIGN)
    v = verdicts(inp)
    for st in ST:
        assert v[("C3", st)] == C.BY_CONSTRUCTION
        assert v[("C6", st)] == C.BY_CONSTRUCTION
    assert v[("C6", "ET")] == C.HOLDS  # ET's part is judged, never by construction
    row = next(c for c in C.evaluate_claims(inp, ST) if c.id == "C3")
    assert "calibrated" in row.why and row.value == pytest.approx(40.0)


@pytest.mark.parametrize("T_x0, expected", [(0.0403, C.BY_CONSTRUCTION),  # within 1% of T_min = 0.04 s
                                            (0.0397, C.BY_CONSTRUCTION),
                                            (0.0405, C.HOLDS), (0.0395, C.HOLDS),  # not the calibrated interval
                                            (0.05, C.HOLDS)])
def test_by_construction_needs_the_designed_interval(T_x0, expected):
    inp = holding_inputs()
    inp["design"] = {"dt": 0.001, "T_x0": {"ST-sdebb": T_x0, "ST-markov": 0.04}}
    v = verdicts(inp)
    assert v[("C3", "ST-sdebb")] == expected
    assert v[("C6", "ST-sdebb")] == expected
    assert v[("C3", "ST-markov")] == C.BY_CONSTRUCTION


def test_c3_not_by_construction_when_et_minimum_is_off_the_grid():
    inp = holding_inputs()
    inp["design"] = copy.deepcopy(DESIGN)
    for a in ALPHAS:
        inp["alphad"][a]["ET"]["interval_min"] = 0.003  # ET's minimum is not dt: the ratio is measured
    v = verdicts(inp)
    assert v[("C3", "ST-sdebb")] == C.PARTLY  # 0.04 / 0.003 = 13.3
    assert v[("C6", "ST-sdebb")] == C.BY_CONSTRUCTION  # ST's part does not depend on ET


def test_c6_st_short_intervals_are_never_by_construction():
    inp = holding_inputs()
    inp["design"] = copy.deepcopy(DESIGN)
    _set_st(inp, "below_10ms", lambda a, v: 5, ("ST-sdebb",))
    assert verdicts(inp)[("C6", "ST-sdebb")] == C.FAILS


# --- C6, ET's part: the CI must meet [25%, 35%] -----------------------------------------------------
def _et_fraction(inp, frac_by_alpha, n=1000):
    """ET fractions with zero spread between runs (the clustered CI is the point itself)."""
    for a, f in frac_by_alpha.items():
        d = inp["alphad"][a]["ET"]
        k = int(round(f * n))
        d["run_n_intervals"], d["run_below_10ms"] = [n] * RUNS, [k] * RUNS
        d["n_intervals"], d["below_10ms"] = n * RUNS, k * RUNS


@pytest.mark.parametrize("frac, expected", [(0.349, C.HOLDS), (0.251, C.HOLDS), (0.351, C.FAILS),
                                            (0.249, C.FAILS), (0.389, C.FAILS), (0.30, C.HOLDS)])
def test_c6_et_ci_against_the_band(frac, expected):
    inp = holding_inputs()
    _et_fraction(inp, dict.fromkeys(ALPHAS, frac))
    assert verdicts(inp)[("C6", "ET")] == expected


def test_c6_et_reported_interval_excluding_30_percent_does_not_pass():
    """The issue's case: 38.9% [36.9, 40.8] met the old band [0.2, 0.4]; it must not meet ±5 points of 30%."""
    assert not C._near_target((0.369, 0.408))
    assert C._near_target((0.34, 0.37))


def test_c6_et_partly_when_only_some_alphad_consistent():
    inp = holding_inputs()
    _et_fraction(inp, {"0": 0.389, "10": 0.36, "20": 0.34, "30": 0.37, "40": 0.36, "50": 0.38})
    row = next(c for c in C.evaluate_claims(inp, ST) if c.id == "C6" and c.scheme == "ET")
    assert row.verdict == C.PARTLY
    assert "20°" in row.why and "not at 0°" in row.why


# --- failures beside survivor statistics; all-runs statistics ----------------------------------------
def test_failures_are_shown_beside_survivor_statistics():
    inp = holding_inputs()
    inp["states"]["ST-sdebb"]["failed"] = 2
    inp["alphad"]["20"]["ET"]["failed"] = 3
    rows = {(c.id, c.scheme): c for c in C.evaluate_claims(inp, ST)}
    assert "2 of 100 runs failed" in rows[("C2", "ST-sdebb")].measured
    assert "ET 3 at α_d = 20°" in rows[("C4", "ST-sdebb")].measured
    assert "3/100 runs failed" in rows[("C6", "ET")].measured
    assert "α_d = 20° ET: 3 of 100 runs failed" in rows[("C3", "ST-sdebb")].measured
    assert "failed" not in rows[("C2", "ST-markov")].measured


def test_c4_all_runs_verdict_is_stated_when_it_differs():
    inp = holding_inputs()
    d = inp["alphad"]["20"]["ET"]
    d["failed"] = 10
    for a in ALPHAS:
        for x in (*ST, "ET"):
            e = inp["alphad"][a][x]
            e["err_L_all"], e["err_L_all_ci"] = e["err_L"], e["err_L_ci"]
            e["err_alpha_deg_all"], e["err_alpha_deg_all_ci"] = e["err_alpha_deg"], e["err_alpha_deg_ci"]
    d["err_alpha_deg_all"] = 30.0  # the failed ET runs held at their last (large) error
    row = next(c for c in C.evaluate_claims(inp, ST) if c.id == "C4")
    assert row.verdict == C.HOLDS  # on survivors, the paper's statistic
    assert "on all runs" in row.why and row.why.endswith(C.PARTLY)  # ST better than ET at 20° on all runs
    d["err_alpha_deg_all"] = d["err_alpha_deg"]
    row = next(c for c in C.evaluate_claims(inp, ST) if c.id == "C4")
    assert row.why.endswith("the same verdict")


# --- findings: A1 (floor), A2 (c = 0), T1 (relatively close) ------------------------------------------
def _floor(r_x0, r_sp, r_star=2.825):
    pts = {"x(0)": {"L": 15.0, "alpha_deg": -30.0, "r": r_x0, "G_sdebb": 0.008, "G_exact": 0.51},
           "set-point": {"L": 4.0, "alpha_deg": 20.0, "r": r_sp, "G_sdebb": 2e-17, "G_exact": 0.22}}
    return {"arguments": {"floor": {"Rbar": 4, "floor": 0.0625, "r_star": r_star, "grid_points": 100,
                                    "grid_fraction_below": 0.75, "points": pts}}}


@pytest.mark.parametrize("r_x0, r_sp, expected", [(2.165, 0.532, C.FAILS), (2.9, 0.532, C.PARTLY),
                                                  (2.9, 3.0, C.HOLDS), (2.824, 2.826, C.PARTLY)])
def test_a1_floor_verdict(r_x0, r_sp, expected):
    row = C.claim_a1(_floor(r_x0, r_sp))
    assert row.verdict == expected
    assert "2.825" in row.measured and "75%" in row.measured
    if expected == C.FAILS:
        assert "any" in row.why or "every channel" in row.why


def _c0(T, c=0.0):
    return {"arguments": {"c0": {"L_x": 0.0 if c is not None else 1.0, "c": c, "x0": {},
                                 "schemes": {"ST-markov": {"G": "markov", "G_x0": 0.5096, "L_e": 3.0, "rho": 1.0,
                                                           "T_x0": T}}}}}


@pytest.mark.parametrize("T, expected", [(0.2247, C.FAILS), (1.606, C.FAILS), (0.0419, C.HOLDS),
                                         (0.0381, C.HOLDS), (0.0421, C.FAILS)])
def test_a2_paper_constants_verdict(T, expected):
    assert C.claim_a2(_c0(T), "ST-markov").verdict == expected


def test_a2_not_run_without_the_constants():
    assert C.claim_a2(_c0(float("nan"), c=None), "ST-markov").verdict == C.NOT_RUN
    assert C.claim_a2({}, "ST-markov").verdict == C.NOT_RUN


@pytest.mark.parametrize("et_mean, expected", [(0.7, C.FAILS), (0.13, C.HOLDS), (0.131, C.FAILS),
                                               (0.0326, C.HOLDS), (0.0324, C.FAILS)])
def test_t1_relatively_close(et_mean, expected):
    inp = holding_inputs()  # ST mean interval 0.065 s at 0°..20°
    for a in C.T1_ALPHAD:
        inp["alphad"][a]["ET"]["interval_mean"] = et_mean
    row = C.claim_t1(inp, "ST-sdebb")
    assert row.verdict == expected
    if et_mean == 0.7:  # 10.8× apart
        assert "order of magnitude" in row.why


def test_t1_partly():
    inp = holding_inputs()
    for a in C.T1_ALPHAD:
        inp["alphad"][a]["ET"]["interval_mean"] = 0.1
    inp["alphad"]["0"]["ET"]["interval_mean"] = 0.5
    row = C.claim_t1(inp, "ST-sdebb")
    assert row.verdict == C.PARTLY and "at 2 of 3" in row.why


def test_findings_rows():
    inp = {**holding_inputs(), **_floor(2.165, 0.532)}
    inp["arguments"].update(_c0(0.2247)["arguments"])
    rows = C.evaluate_findings(inp, ST)
    assert [(r.id, r.scheme) for r in rows] == [("A1", "ST-sdebb"), ("A2", "ST-sdebb"), ("A2", "ST-markov"),
                                                ("T1", "ST-sdebb"), ("T1", "ST-markov")]
    assert {r.id: r.rule for r in rows} == {k: C.FINDING_RULES[k] for k in ("A1", "A2", "T1")}
    assert rows[2].verdict == C.FAILS and rows[1].verdict == C.NOT_RUN  # no c0 numbers for ST-sdebb given


# --- trade-off notes ---------------------------------------------------------------------------------
def _pt(sigma, rate, err, ci, bound="none", failed=0, err_all=None):
    return {"family": "ET", "sigma": sigma, "bound": bound, "rate": rate, "err": err, "ci": ci, "failed": failed,
            "runs": 100, "saturations": 0, "interval_mean": 1 / rate, "err_all": err_all,
            "ci_all": None if err_all is None else 1.0}


def test_tradeoff_notes_sigma_and_bound():
    pts = [_pt(0.04, 2.1, 3.0, 0.2), _pt(0.1591, 2.0, 5.0, 0.3), _pt(0.64, 1.0, 12.3, 2.0, failed=41, err_all=40.0),
           _pt(0.64, 1.2, 6.0, 0.5, bound="antenna")]
    notes = C.tradeoff_notes(pts)
    assert len(notes) == 2
    assert "about the same" in notes[0] and "smaller, disjoint" in notes[0] and "1.05×" in notes[0]
    assert "41/100 runs failed" in notes[1] and "40 ± 1° over all runs" in notes[1]
    assert "0/100 runs failed" in notes[1] and "antenna" in notes[1]
    pts[0] = _pt(0.04, 3.0, 4.9, 0.3)  # 1.5× the rate, overlapping errors
    notes = C.tradeoff_notes(pts)
    assert "not the same" in notes[0] and "not clearly smaller" in notes[0]


def test_et_scaling_notes_explain_the_units_and_set_the_weighted_rule_beside():
    from vnsim.api import load_scenario
    from vnsim.config import resolve_scenario

    scn = load_scenario(resolve_scenario("paper/states"))
    pts = [{"family": "ET", "sigma": s, "bound": "none", "rate": r, "err": e, "ci": 0.1}
           for s, r, e in ((0.1591, 1.87, 1.0), (0.32, 1.89, 1.4))]
    point = {"rate": 1.9, "err_alpha_deg": 1.0, "err_alpha_deg_ci": 0.1, "err_L": 0.5, "err_L_ci": 0.01,
             "failed": 0, "runs": 10}
    scaling = {"0": {"paper": {**point, "metres_dominate": 0.8}, "weighted": {**point, "rate": 9.0}}}
    notes = C.et_scaling_notes(pts, scaling, (0.0, 1.0), scn)
    assert len(notes) == 3
    assert "σ = 0.32: 1.89 transmissions/s" in notes[0]
    assert "11 m" in notes[1] and "metres and radians" in notes[1] and "0: 80%" not in notes[1]
    assert "0°: 80%" in notes[1] and f"{np.log(2) / 3:.3g} s" in notes[1]
    assert "rate 1.9 → 9 /s" in notes[2] and "weights = [0.0, 1.0]" in notes[2]


# --- the report text is unchanged by the move to Rule objects -------------------------------------------
GOLDEN = __import__("pathlib").Path(__file__).parent / "data" / "claims_report_golden.json.gz"


def claims_report_document() -> str:
    """Everything the claims report (``claims.json``, ``report.md``) takes from the claims module, for a fixed set
    of synthetic inputs (every case above), as JSON text: the verdict rows, the findings, C8 from robot
    summaries, the rules, their histories, statements and the trade-off notes."""
    import json

    cases = {"holding": holding_inputs()}
    for mutate, _, _ in CASES:
        inp = holding_inputs()
        mutate(inp)
        cases[mutate.__name__] = inp
    missing = holding_inputs()
    missing["deep_fade"], missing["alphad"] = {}, {}
    cases["missing"] = missing
    doc = {"claims": {k: [c.to_dict() for c in C.evaluate_claims(v, ST, "ET")] for k, v in cases.items()}}
    findings = {**holding_inputs(), **_floor(2.165, 0.532)}
    findings["arguments"].update(_c0(0.2247)["arguments"])
    partly = {**holding_inputs(), **_floor(2.9, 0.532)}
    partly["arguments"].update(_c0(0.0419)["arguments"])
    doc["findings"] = {k: [c.to_dict() for c in C.evaluate_findings(v, ST, "ET")]
                       for k, v in (("fails", findings), ("partly", partly), ("none", holding_inputs()))}
    rng = np.random.default_rng(0)
    runs = [_robot_summary(k, et=(1.0, 40.0 * np.exp(0.1 * rng.standard_normal()), 49),
                           st=(1.5, 1.3 * np.exp(0.05 * rng.standard_normal()), 2)) for k in range(5)]
    doc["c8"] = [C.claim_c8(x).to_dict() for x in (None, _robot_summary(0), runs, runs[:4],
                                                    {"claims": {"C8": {"verdict": "holds", "measured": "m"}}},
                                                    [{"claims": {"C8": {"verdict": "partly"}}}])]
    doc["rules"], doc["finding_rules"] = C.RULES, C.FINDING_RULES
    doc["rule_history"] = {k: C.rule_history(k) for k in C.RULE_HISTORY}
    doc["rule_fixed"] = {k: C.rule_fixed(k) for k in C.RULE_HISTORY}
    doc["first_table"], doc["all_runs"] = C.FIRST_TABLE, C.ALL_RUNS
    doc["statements"], doc["figures"] = C.STATEMENTS, C.FIGURES
    pts = [_pt(0.04, 2.1, 3.0, 0.2), _pt(0.1591, 2.0, 5.0, 0.3), _pt(0.64, 1.0, 12.3, 2.0, failed=41, err_all=40.0),
           _pt(0.64, 1.2, 6.0, 0.5, bound="antenna")]
    doc["tradeoff_notes"] = C.tradeoff_notes(pts)
    return json.dumps(doc, ensure_ascii=False, indent=1) + "\n"


def test_claims_report_text_is_unchanged():
    """The report's claims part, byte for byte, as the claims module gave it before the rules became
    :class:`Rule` objects (``tests/data/claims_report_golden.json`` was written by
    :func:`claims_report_document` with ``vnsim/experiments/claims.py`` of commit 116695d, the last one with it;
    gzip'd: its rows repeat each rule's text)."""
    import gzip

    assert claims_report_document() == gzip.decompress(GOLDEN.read_bytes()).decode("utf-8")


def test_each_rule_object_gives_rows_with_its_own_text():
    """Rule(id, statement, rule_text, evaluate): a rule's rows carry its id, statement and text, and the views
    RULES / FINDING_RULES / STATEMENTS are those of the objects."""
    inp = {**holding_inputs(), **_floor(2.9, 3.0), "robots": [_robot_summary(k) for k in range(5)]}
    inp["arguments"].update(_c0(0.0419)["arguments"])
    sch = inp["arguments"]["c0"]["schemes"]
    sch["ST-sdebb"] = sch["ST-markov"]
    for a in C.T1_ALPHAD:  # T1 "relatively close": ET's mean interval within 2x of ST's 0.065 s
        inp["alphad"][a]["ET"]["interval_mean"] = 0.1
    for r in (*C.PAPER_RULES, C.RULE_C8, *C.FINDINGS):
        rows = r.evaluate(inp, ST, "ET")
        n = {"C6": 3, "C8": 1, "A1": 1}.get(r.id, 2)
        assert len(rows) == n, r.id
        assert {(x.id, x.statement, x.rule, x.figure) for x in rows} == {(r.id, r.statement, r.rule_text, r.figure)}
        assert {x.verdict for x in rows} == {C.HOLDS}, (r.id, [x.why for x in rows])
        assert (C.RULES | C.FINDING_RULES)[r.id] == r.rule_text and C.RULE_HISTORY[r.id] == list(r.history)
    assert list(C.RULES) == ["C1", "C2", "C3", "C4", "C5", "C6", "C8", "C7"]  # the report's order, kept
