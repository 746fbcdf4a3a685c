"""The findings that are not claims of the paper (docs/claims.md): two arguments computed from the scenario
(A1, A2) and one sentence of the text (T1), with their :class:`Rule` objects and :func:`evaluate_findings`."""

from __future__ import annotations

import math

from vnsim.experiments.reproduce.claims.rules import (
    _AFTER,
    FAILS,
    HOLDS,
    NOT_RUN,
    PARTLY,
    Claim,
    Rule,
    _each_st,
    _each_st_et,
    _mk,
)

#: The paper's reported ST T_min (s), the number c was calibrated to (docs/decisions.md#calibrated-c); A2 asks where it can come from.
PAPER_T_MIN = 0.04
#: A2: T(x(0)) "gives" the paper's T_min if within this relative distance.
A2_RTOL = 0.05
#: T1: the α_d (deg) where the text calls ST's mean interval "relatively close" to ET's, and what factor is close.
T1_ALPHAD, T1_FACTOR = ("0", "10", "20"), 2.0


def _a1_rows(inputs, st_schemes, et):
    return [claim_a1(inputs)]



def claim_a1(inputs: dict) -> Claim:
    """A1: the 2^−R̄ floor against Lemma 1's G_sdebb (docs/decisions.md#lemma1-floor); ``inputs["arguments"]["floor"]``."""
    f = inputs.get("arguments", {}).get("floor")
    if not f:
        return _mk(RULE_A1, "ST-sdebb", "—", None, None, NOT_RUN, "not computed")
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
    return _mk(RULE_A1, "ST-sdebb", measured, f["r_star"], None, v, why)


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
        return _mk(RULE_A2, st, "—", None, None, NOT_RUN, "not computed")
    d = a["schemes"][st]
    if a.get("c") is None:
        return _mk(RULE_A2, st, f"L_x = {a['L_x']:g} > 0", None, None, NOT_RUN,
                   "c = L_x χ̄1/(L_e w1) needs χ̄1, which the paper does not give")
    T = float(d["T_x0"])
    ok = math.isfinite(T) and abs(T - PAPER_T_MIN) <= A2_RTOL * PAPER_T_MIN
    measured = (f"L_x = {a['L_x']:g} → c = {a['c']:g}; G = {d['G']}: G(x(0)) = {d['G_x0']:.4g}, "
                f"T(x(0)) = (1/L_e) ln(1 + (1 − ρG)/(ρG + c)) = {T:.4g} s with L_e = {d['L_e']:g}, ρ = {d['rho']:g}"
                f" ({T / PAPER_T_MIN:.3g}× {PAPER_T_MIN:g} s)")
    why = (f"T(x(0)) = {T:.4g} s ≈ {PAPER_T_MIN:g} s" if ok else
           f"with the paper's constants the first interval is {T:.4g} s, not {PAPER_T_MIN:g} s; c = 0 is the "
           "longest any c ≥ 0 gives, so the 0.04 s needs a c the paper does not state (docs/decisions.md#calibrated-c calibrates it)")
    return _mk(RULE_A2, st, measured, T, None, HOLDS if ok else FAILS, why)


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
        return _mk(RULE_T1, st, "no α_d sweep", None, None, NOT_RUN, "α_d sweep not run")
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
    return _mk(RULE_T1, st, "; ".join(parts), hi, None, v, why)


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


#: The findings that are not claims of the paper, in the order of their table.
FINDINGS = (RULE_A1, RULE_A2, RULE_T1)


def evaluate_findings(inputs: dict, st_schemes=("ST-sdebb", "ST-markov"), et: str = "ET") -> list[Claim]:
    """A1, A2 (per ST variant) and T1 (per ST variant), in order; same contract as :func:`evaluate_claims`."""
    return [row for r in FINDINGS for row in r.evaluate(inputs, tuple(st_schemes), et)]
