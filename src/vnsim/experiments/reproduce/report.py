"""``report.md`` and a self-contained ``report.html`` (PNG figures embedded as base64) from the claims document.

Both are rendered from one list of blocks (heading, paragraph, table, code,
image, list), so the two files always say the same thing.
"""

from __future__ import annotations

import base64
import html
import math
from pathlib import Path

import numpy as np

from vnsim.triggers import EventTriggered, Periodic, SelfTriggered

class Verdict(str):
    """A verdict cell: plain words in ``report.md``, a styled ``<span class="verdict …">`` in ``report.html``.

    Styled text, not emoji: a browser without an emoji font (headless Chromium) draws emoji as empty boxes.
    """

    @property
    def css(self) -> str:
        return "verdict " + {"holds": "holds", "partly": "partly", "does not hold": "fails",
                             "by construction": "construction", "not run": "notrun"}.get(str(self), "other")


def _cell_html(c) -> str:
    if isinstance(c, Verdict):
        return f"<span class='{c.css}'>{html.escape(str(c))}</span>"
    return _inline(str(c))

CAPTIONS = {
    "states": ("Max (dash-dot) and min (dashed) of L and α over all runs for both ST variants (top); one sample "
               "path's inter-transmission interval T_k (step) and packets received R_k (stems) per variant."),
    "min-ave-tracking-error": ("Minimum and mean transmission interval (log scale) and the tracking errors "
                               "E[(1/10)∫|x − x^d| dt] of L and α (95% CI bars) vs α_d, for ST-sdebb, ST-markov, "
                               "ET and the 40 ms periodic reference."),
    "distribution_TT": "Fractions of T_k in 10 ms bins on [0, 0.1] s plus the ≥ 0.1 s overflow bar, α_d = 0°.",
    "distribution-TI-changing-formation": "The same fractions for every α_d = 0°..50°, grouped bars, one panel per scheme.",
    "comp_alpha_L": ("α and L of every run under the deep fade (shaded), with the max/min envelopes over runs; "
                     "rows: ST-sdebb, ST-markov, ET."),
    "sdebb-check": ("Left: log10(G_exact / G_sdebb) over (L, α) with the exact E[2^-R] of the Gilbert–Elliott chain "
                    "(prefix rule); red/hatched = Lemma 1's bound violated, black line = equality. Right: G along L "
                    "at α = 20°: the SD-EBB G, the exact values (prefix, count) and Monte Carlo estimates of the "
                    "channel block with 95% CIs."),
    "tradeoff": ("Transmissions per second vs tracking error of α (95% CI) at α_d = 20° for sweeps of the margin c "
                 "(ST), the threshold σ (ET) and the period, and ET's σ values again with the antenna-bounded "
                 "decoder box; hollow markers: some runs failed (errors over the surviving runs)."),
}


# --- blocks ---------------------------------------------------------------------------------
def _md_cell(v) -> str:
    return str(v).replace("|", "\\|").replace("\n", " ")


def to_markdown(blocks) -> str:
    out = []
    for kind, *a in blocks:
        if kind == "h":
            out.append("#" * a[0] + " " + a[1])
        elif kind == "p":
            out.append(a[0])
        elif kind == "ul":
            out.append("\n".join(f"- {x}" for x in a[0]))
        elif kind == "code":
            out.append("```\n" + a[0].rstrip() + "\n```")
        elif kind == "table":
            head, rows = a
            out.append("| " + " | ".join(_md_cell(h) for h in head) + " |\n|"
                       + "|".join("---" for _ in head) + "|\n"
                       + "\n".join("| " + " | ".join(_md_cell(c) for c in r) + " |" for r in rows))
        elif kind == "img":
            path, caption = a
            out.append(f"![{caption}]({path})\n\n*{caption}*")
    return "\n\n".join(out) + "\n"


def _inline(s: str) -> str:
    """Escape, then render `code` and **bold** spans."""
    s = html.escape(s)
    parts = s.split("`")
    s = "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))
    parts = s.split("**")
    return "".join(f"<b>{p}</b>" if i % 2 else p for i, p in enumerate(parts))


CSS = """body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;max-width:1100px;margin:2em auto;
padding:0 1em;line-height:1.45;color:#222}table{border-collapse:collapse;margin:1em 0;font-size:0.85em}
td,th{border:1px solid #ccc;padding:4px 6px;vertical-align:top}th{background:#f3f3f3}
code,pre{background:#f6f6f6;font-size:0.85em}pre{padding:0.6em;overflow-x:auto}
figure{margin:1.5em 0}figcaption{font-size:0.85em;color:#444}img{max-width:100%}
.verdict{display:inline-block;padding:1px 6px;border-radius:3px;font-weight:600;white-space:nowrap;border:1px solid}
.verdict.holds{color:#135c1f;background:#e3f4e5;border-color:#7cc287}
.verdict.partly{color:#6b4e00;background:#fdf3d1;border-color:#e0c060}
.verdict.fails{color:#8a1414;background:#fbe3e3;border-color:#e08a8a}
.verdict.construction{color:#2d3f73;background:#e6ebf7;border-color:#95a6d6}
.verdict.notrun,.verdict.other{color:#555;background:#eee;border-color:#bbb}"""


def to_html(blocks, root: Path, title: str) -> str:
    out = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
           f"<style>{CSS}</style></head><body>"]
    for kind, *a in blocks:
        if kind == "h":
            out.append(f"<h{a[0]}>{_inline(a[1])}</h{a[0]}>")
        elif kind == "p":
            out.append(f"<p>{_inline(a[0])}</p>")
        elif kind == "ul":
            out.append("<ul>" + "".join(f"<li>{_inline(x)}</li>" for x in a[0]) + "</ul>")
        elif kind == "code":
            out.append(f"<pre>{html.escape(a[0])}</pre>")
        elif kind == "table":
            head, rows = a
            out.append("<table><tr>" + "".join(f"<th>{_inline(str(h))}</th>" for h in head) + "</tr>"
                       + "".join("<tr>" + "".join(f"<td>{_cell_html(c)}</td>" for c in r) + "</tr>" for r in rows)
                       + "</table>")
        elif kind == "img":
            path, caption = a
            b64 = base64.b64encode((root / path).read_bytes()).decode("ascii")
            out.append(f"<figure><img alt='{html.escape(caption)}' src='data:image/png;base64,{b64}'>"
                       f"<figcaption>{_inline(caption)}</figcaption></figure>")
    out.append("</body></html>")
    return "\n".join(out)


# --- content --------------------------------------------------------------------------------
def _g(v, spec=".4g"):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return format(v, spec)


def constants_table(scn, fade_scn) -> list[list]:
    """Every constant of the reproduction, its value (read from the resolved blocks) and where it comes from."""
    m, ch, q = scn.model, scn.channel, scn.quantizer
    by_kind = {type(t): t for t in scn.triggers}
    st = {t.name: t for t in scn.triggers if isinstance(t, SelfTriggered)}
    et = by_kind.get(EventTriggered)
    per = by_kind.get(Periodic)
    rows = [
        ["L(0), α(0)", f"{m.L0:g} m, {math.degrees(m.alpha0):g}°", "the paper"],
        ["L_d, α_d", f"{m.Ld:g} m, {math.degrees(m.alphad):g}° (α_d = 0°..50° in the sweep files)", "the paper"],
        ["K_L, K_α", f"{m.K_L:g}, {m.K_alpha:g}", "the paper"],
        ["leader v1 = k_v L, ω1 = k_ω α", f"k_v = {m.kv:g}, k_ω = {m.kw:g}", "the paper"],
        ["disturbance M", f"{m.M:g}", "the paper (none)"],
        ["power p, packets R̄", f"{ch.power:g}, {ch.packets}", "the paper"],
        ["Gilbert–Elliott p12, p21", "0.08 √(π r / 2), 0.08 √(π/2) √r / (e^{0.25 r} − 1), r = L / (p cos α)", "the paper"],
        ["SD-EBB h, γ", "h = 0.8 R̄ e^{−0.25 r}, γ = 8 / r", "the paper"],
        ["runs, horizon", f"{scn.runs}, {scn.horizon:g} s", "the paper (100 runs, [0, 10] s)"],
        ["dt", f"{scn.dt * 1000:g} ms (RK4 step and event-check grid)", "docs/claims.md#claims"],
        ["received, slot", f"{ch.received}, {_g(ch.slot * 1000 if ch.slot else None, 'g')} ms", "docs/decisions.md#received-prefix, docs/decisions.md#channel-slots"],
        ["U0, U_min", f"{q.U0:.6g} rad (π/2, antenna half-range), {q.U_min:g}", "docs/semantics.md#quantizer, docs/semantics.md#one-path"],
    ]
    if et is not None:
        rows.append(["ET threshold σ", f"{et.sigma:g}", "the paper"])
    for t in st.values():
        rows.append([f"{t.name}: L_e, ρ, T_floor", f"{t.L_e:g}, {t.rho:g}, {t.T_floor * 1000:g} ms",
                     "docs/semantics.md#vehicle-dynamics: L_e = 2.2 + 0.8 derived from the gains by vnsim, ρ = w2/w1 = 1, W(e) = |e|"])
    for t in st.values():
        g0 = {"sdebb": "0.00808922 (sdebb)", "markov": "0.509555 (exact Markov E[2^-R], prefix)"}.get(t.G, "")
        rows.append([f"{t.name}: margin c", f"{t.c:g}",
                     "not in the paper. docs/decisions.md#calibrated-c: calibrated so that the first interval from x(0) equals the paper's "
                     "T_min = 0.04 s, with `vnsim design scenarios/paper/states.toml --calibrate-c 0.04`, which "
                     f"gives G(x(0)) = {g0} → c = {t.c:g}. x(0) does not depend on α_d, so the same c holds for "
                     "every file of the sweep."])
    if per is not None:
        rows.append(["periodic reference", f"period {per.period * 1000:g} ms", "the paper's T_min = 0.04 s (our choice, "
                                                                              "for comparison only)"])
    rows.append(["deep fade", ", ".join(f"{a:g}–{a + d:g} s" for a, d in fade_scn.channel.fades),
                 "docs/decisions.md#deep-fade (the text says 0.6 s, the caption 0.5 s)"])
    rows.append(["seed", f"{scn.seed}", "any seed; results are reproducible for a given seed"])
    return rows


def design_table(scn) -> list[list]:
    from vnsim.theory import exact_G, interval_at

    m, ch = scn.model, scn.channel
    x0 = m.initial_state()
    sp = m.setpoint
    rows = []
    for t in scn.triggers:
        if not isinstance(t, SelfTriggered):
            continue
        cells = [t.name, t.G, f"{t.c:.6g}"]
        for L, a in ((x0[0], x0[1]), (sp[0], sp[1])):
            G = float(t.G_value(ch, np.array([L]), np.array([a]))[0])
            T = float(interval_at(t, ch, np.array([L]), np.array([a]))[0])
            cells += [f"{G:.4g}", f"{float(exact_G(ch, L, a)):.4g}", f"{T:.4g}"]
        rows.append(cells)
    return rows


def header_comments(path: Path) -> str:
    lines = []
    for ln in path.read_text(encoding="utf-8").splitlines():
        if not ln.startswith("#"):
            break
        lines.append(ln)
    return "\n".join(lines)


def _sweep_rows(sweep, inputs=None) -> list[list]:
    """Rows of the per-α_d table; ``inputs`` (the claims' ``alphad`` inputs) gives the all-runs α error."""
    rows = []
    inputs = inputs or {}
    for ad in sorted(sweep):
        for name, s in sweep[ad].items():
            err, ci = s.tracking_error()
            d = inputs.get(f"{ad:g}", {}).get(name, {})
            every = ("— (none failed)" if not s.failed_runs else
                     f"{d['err_alpha_deg_all']:.3g} ± {d['err_alpha_deg_all_ci']:.2g}"
                     if d.get("err_alpha_deg_all") is not None else "—")
            rows.append([f"{ad:g}", name, f"{s.runs}", f"{s.failed_runs}", f"{s.saturations}",
                         f"{s.transmissions / max(s.survivors, 1):.1f}", _g(s.interval_min), _g(s.interval_mean),
                         _g(s.frac_below_10ms, ".1%"), f"{err[0]:.3g} ± {ci[0]:.2g}",
                         f"{np.degrees(err[1]):.3g} ± {np.degrees(ci[1]):.2g}", every])
    return rows


def build_blocks(doc: dict, scenario, fade_scenario, sweep, states, figure_titles) -> list:
    from vnsim.config import resolve_scenario

    B = []
    B.append(("h", 1, "Reproducing Hu & Lemmon, “Self-triggering in vehicular networked systems with "
                      "state-dependent bursty fading channels”"))
    quick_note = (" **Quick mode**: few runs and shortened sweeps; the 10 s horizon and every α_d are kept. "
                  "Verdicts from so few runs are indicative only." if doc["quick"] else "")
    B.append(("p", f"Generated {doc['created']} by `{doc['command']}` — {doc['runs']} runs per scenario, horizon "
                   f"{doc['horizon_s']:g} s, dt = {doc['dt_s'] * 1000:g} ms, engine: {doc['engine_used']} "
                   f"(requested {doc['engine_requested']}); total {doc['timings_s']['total']:.0f} s."
                   + quick_note))
    if doc.get("reused"):
        B.append(("p", f"{', '.join(doc['reused'])}: same system and seed as paper/states, so its results are "
                       "reused (they would be bit-identical)."))

    # claims
    B.append(("h", 2, "Claims of the paper (docs/claims.md#claims) and verdicts"))
    rows = []
    for c in doc["claims"]:
        rows.append([c["id"], c["scheme"], c["statement"], c["measured"], Verdict(c["verdict"]),
                     c["why"]])
    B.append(("table", ["id", "scheme", "the paper says", "we measure (95% CI)", "verdict", "why"], rows))
    B.append(("p", "**Rules** — applied by `vnsim.experiments.reproduce.claims` (a pure function of the "
                   "statistics, tested on synthetic data where each claim must hold and must fail). ST = each "
                   "self-triggered variant in turn. Not every rule was fixed before a result was seen: each rule's history says when each "
                   "version was written and whether a claims table existed then (the first one: "
                   f"{doc.get('first_table', 'cbd5ab0')})."))
    hist = doc.get("rule_history", {})
    B.append(("ul", [f"**{k}** (fixed {doc.get('rule_fixed', {}).get(k, '—')}): {v}"
                     + (f" *History*: {hist[k]}." if k in hist else "") for k, v in doc["rules"].items()]))
    B.append(("p", "**Verdicts**: holds / partly / does not hold, as each rule says; **by construction**: the "
                   "measured value is fixed by how the scenario was set up (the calibration of c, the event-check "
                   "grid), so agreeing with the paper says nothing about the system; not run: the data is missing. "
                   "Statistics over surviving runs (docs/semantics.md#one-path) carry the number of failed runs beside them, and where "
                   f"one exists the same statistic over all runs — {doc.get('all_runs', '')}."))

    # findings: two arguments computed from the scenario, and one sentence of the text
    if doc.get("findings"):
        B.append(("h", 2, "Two arguments computed from the scenario, and the text's “relatively close”"))
        B.append(("table", ["id", "scheme", "statement", "computed", "verdict", "why"],
                  [[f["id"], f["scheme"], f["statement"], f["measured"], Verdict(f["verdict"]), f["why"]]
                   for f in doc["findings"]]))
        B.append(("ul", [f"**{k}**: {v}" + (f" *History*: {hist[k]}." if k in hist else "")
                         for k, v in doc.get("finding_rules", {}).items()]))

    # SD-EBB
    s, x0 = doc["sdebb"]["setpoint"], doc["sdebb"]["x0"]
    g = doc["sdebb"]["grid"]
    B.append(("h", 2, "The SD-EBB finding (docs/decisions.md#sdebb-does-not-bound)"))
    B.append(("p", f"The paper's SD-EBB functions do not bound its own channel. At the set-point "
                   f"(L, α) = ({s['L']:g} m, {s['alpha_deg']:g}°): h = {s['h']:.3g} packets, γ = {s['gamma']:.3g}, so "
                   f"Lemma 1 gives G_sdebb = e^(−hγ)(1 + hγ) = {s['G_sdebb']:.2g}, while the exact E[2^−R] of the "
                   f"Gilbert–Elliott chain is {s['G_prefix']:.3g} (prefix rule; {s['G_count']:.3g} with the paper's "
                   f"count rule) — {s['G_prefix'] / s['G_sdebb']:.1e} times larger. At x(0) = ({x0['L']:g} m, "
                   f"{x0['alpha_deg']:g}°): G_sdebb = {x0['G_sdebb']:.3g} vs exact {x0['G_prefix']:.3g}. Over the "
                   f"grid L ∈ [{g['L_range'][0]:g}, {g['L_range'][1]:g}] m, α ∈ [{g['alpha_deg_range'][0]:g}°, "
                   f"{g['alpha_deg_range'][1]:g}°] ({g['points']} states) the bound G_exact ≤ G_sdebb fails at "
                   f"{g['bound_violated_fraction']:.0%} of the states, and the SD-EBB inequality "
                   f"Pr{{R ≤ h − σ}} ≤ e^(−γσ) itself at {g['ebb_inequality_violated_fraction']:.0%}. "
                   "The Monte Carlo estimates of the channel block agree with the exact values:"))
    B.append(("table", ["L (m)", "rule", "sampled E[2^-R] (95% CI)", "exact", "n"],
              [[f"{p['L']:g}", p["rule"], f"{p['mean']:.4f} [{p['ci'][0]:.4f}, {p['ci'][1]:.4f}]",
                f"{p['exact']:.4f}", p["n"]] for p in doc["sdebb"]["sampled"]]))
    B.append(("p", _sdebb_implication(doc, sweep)))

    # observations
    q = doc.get("quantizer", {})
    if q:
        B.append(("h", 2, "Observation: receptions after long silences move α̂ far (box quantizer, docs/semantics.md#quantizer)"))
        B.append(("p", "Between transmissions the box half-width U grows as e^(L_e τ); at a reception the decoder "
                       "jumps to the centre of the received cell, whose half-width is U·2^−R. The box is centred "
                       "at the prediction α̂(t_k^−) and split into an even number of cells, so the prediction lies on "
                       "a cell boundary and a reception moves α̂ by at least U·2^−R: after a long silence (ET's long intervals, or a deep fade) a "
                       "reception can move α̂ by many degrees even when the prediction was accurate, and the "
                       "follower then steers hard. Largest received-cell half-width U·2^−R per run, at receptions "
                       "after t = 1 s (the first second is the acquisition from U(0) = 90°):"))
        rows = []
        for scen, by in q.items():
            for n, d in by.items():
                rows.append([scen, n, f"{d['runs']}", f"{d['failed']}",
                             f"{d['runs_over']}/{d['runs']}", _g(d["median_deg"], ".3g"), _g(d["max_deg"], ".3g")])
        B.append(("table", ["scenario", "scheme", "surviving runs", "failed", f"runs with U·2^−R > "
                            f"{next(iter(next(iter(q.values())).values()))['threshold_deg']:g}°",
                            "median (°)", "max (°)"], rows))
        B.append(("p", "This is the paper's quantizer, as docs/semantics.md#quantizer states it. It is the mechanism behind the "
                       "sudden jumps of single ET runs in fig:comp_alpha_L, which can come seconds after the fade: "
                       "a long silence, then one reception with a coarse cell. ST transmits every 40–70 ms, so "
                       "its U stays small. `[quantizer] bound = \"antenna\"` (docs/decisions.md#antenna-bound) intersects the box with "
                       "the antenna range at each reception, which both ends may do because a packet is received "
                       "only for |α| < 90°; the trade-off section runs ET's σ values with and without it."))

    # figures
    B.append(("h", 2, "Figures"))
    for stem, paths in doc["figures"].items():
        png = next(p for p in paths if p.endswith(".png"))
        pdf = next((p for p in paths if p.endswith(".pdf")), "")
        B.append(("h", 3, figure_titles.get(stem, stem)))
        B.append(("img", png, CAPTIONS.get(stem, stem) + (f" (PDF: `{pdf}`)" if pdf else "")))

    # numbers
    B.append(("h", 2, "Numbers per α_d"))
    B.append(("table", ["α_d (°)", "scheme", "runs", "failed", "sat.", "tx/run", "T_min (s)", "T_mean (s)",
                        "< 10 ms", "err L (m) ± CI", "err α (°) ± CI", "err α (°) all runs ± CI"],
              _sweep_rows(sweep, doc.get("inputs", {}).get("alphad", {}))))
    B.append(("h", 2, "Trade-off sweep (α_d = 20°)"))
    B.append(("p", "Errors over surviving runs, as the paper's footnote; where runs failed, the all-runs error "
                   "beside it (failed runs held at their last value). `bound`: the decoder box as in the paper "
                   "(`none`) or intersected with the antenna range at each reception (`antenna`, docs/decisions.md#antenna-bound)."))
    B.append(("table", ["scheme", "parameter", "bound", "tx/s", "err α (°) survivors ± CI", "err α (°) all runs ± CI",
                        "err L (m) survivors ± CI", "T_min (s)", "T_mean (s)", "failed", "saturations"],
              [[p["family"], p["label"], p.get("bound", "none"), f"{p['rate']:.3g}", f"{p['err']:.3g} ± {p['ci']:.2g}",
                (f"{p['err_all']:.3g} ± {p['ci_all']:.2g}" if p.get("err_all") is not None else
                 "— (none failed)" if not p["failed"] else "—"),
                f"{p['err_L']:.3g} ± {p['ci_L']:.2g}", _g(p["interval_min"]), _g(p.get("interval_mean")),
                f"{p['failed']}/{p['runs']}", p["saturations"]] for p in doc["tradeoff"]]))
    if doc.get("tradeoff_notes"):
        B.append(("ul", doc["tradeoff_notes"]))
    es = doc.get("et_scaling")
    if es and es.get("alphad"):
        B.append(("h", 2, "ET's threshold: the paper's |x̄|∞ and a weighted norm"))
        B.append(("ul", es.get("notes", [])))
        rows = []
        for a, d in sorted(es["alphad"].items(), key=lambda kv: float(kv[0])):
            for name, x in (("ET (paper: |x̄|∞)", d["paper"]), (f"ET, weights {es['weights']}", d["weighted"])):
                rows.append([f"{a}°", name, f"{x['rate']:.3g}", f"{x['err_alpha_deg']:.3g} ± {x['err_alpha_deg_ci']:.2g}",
                             f"{x['err_L']:.3g} ± {x['err_L_ci']:.2g}", f"{x['failed']}/{x['runs']}"])
        B.append(("table", ["α_d", "scheme", "transmissions/s", "α error (°, 95% CI)", "L error (m, 95% CI)",
                            "failed"], rows))

    # constants
    B.append(("h", 2, "Scenario and constants"))
    B.append(("table", ["constant", "value", "where it comes from"], constants_table(scenario, fade_scenario)))
    B.append(("p", "Design quantities of the self-triggered law (TI) at x(0) and at the set-point "
                   "(`vnsim design paper/states`):"))
    B.append(("table", ["trigger", "G", "c", "G(x(0))", "exact E[2^-R] at x(0)", "T(x(0)) (s)", "G(set-point)",
                        "exact at set-point", "T(set-point) (s)"], design_table(scenario)))
    B.append(("p", "Provenance as written at the top of `scenarios/paper/states.toml`:"))
    B.append(("code", header_comments(resolve_scenario("paper/states"))))

    B.append(("h", 2, "Run time"))
    B.append(("table", ["step", "wall time (s)"], [[k, f"{v:.1f}"] for k, v in doc["timings_s"].items()]))
    B.append(("p", "Machine-readable: `claims.json` (verdicts, rules, the inputs they were computed from, the SD-EBB "
                   "numbers, the trade-off points); per-scenario summaries in `data/`."))
    return B


def _sdebb_implication(doc, sweep) -> str:
    def rng(name, attr):
        v = [getattr(sweep[a][name], attr) for a in sweep if name in sweep[a]]
        return (min(v), max(v)) if v else (float("nan"), float("nan"))

    ms = rng("ST-sdebb", "interval_mean")
    mm = rng("ST-markov", "interval_mean")
    return ("What it implies for the two ST variants: with G_sdebb ≈ 0 over most of the trajectory, (TI) reduces "
            "to T ≈ (1/L_e) ln(1 + 1/c), a constant set by the calibration of c — ST-sdebb is in effect a "
            f"periodic scheme (mean interval {ms[0]:.4g}–{ms[1]:.4g} s over α_d = 0°..50°) that neither reacts to "
            "the channel nor enjoys Theorem 1's guarantee, since Lemma 1's premise is false for this channel. "
            "ST-markov uses the exact E[2^−R] of the chain (the sound version of the paper's idea): its interval "
            f"follows the channel (mean {mm[0]:.4g}–{mm[1]:.4g} s over α_d). Claims that rely on T_k adapting to the "
            "channel (C2, C5) can only hold for ST-markov; where ST-sdebb matches the paper it does so through the "
            "calibration of c, not through the SD-EBB model.")


def write_report(out: Path, doc: dict, scenario, fade_scenario, sweep, states, figure_titles) -> None:
    """Write ``report.md`` and ``report.html`` into ``out``."""
    from vnsim.results import atomic_write

    blocks = build_blocks(doc, scenario, fade_scenario, sweep, states, figure_titles)
    md = to_markdown(blocks)
    page = to_html(blocks, out, "vnsim reproduce — report")
    atomic_write(out / "report.md", lambda p: p.write_text(md, encoding="utf-8"))
    atomic_write(out / "report.html", lambda p: p.write_text(page, encoding="utf-8"))
