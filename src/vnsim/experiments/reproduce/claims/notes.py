"""Sentences for the report computed from the trade-off sweep: ET's rate against σ, the antenna bound, and ET
with a weighted norm beside the paper's rule (each sentence states its own rule)."""

from __future__ import annotations

import math

import numpy as np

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
