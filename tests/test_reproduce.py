"""``vnsim reproduce --quick`` end to end: every figure (PNG + PDF), report.md, report.html, claims.json.

Runs the fast engine with 2 runs per scenario (~15 s once its kernels are compiled; the reference
engine took 5 min here, and the engines are equal to the bit: tests/test_fast_engine.py): those tests
are marked slow, since a cold cache compiles the paper's kernels first. The computed arguments and the
report rendering are tested fast, without a simulation.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from vnsim.cli import app
from vnsim.experiments.reproduce import claims as C

# one worker computes the module's reproduction fixture (``pytest -n auto --dist loadgroup``)
pytestmark = pytest.mark.xdist_group("reproduce")

FIGS = ("states", "min-ave-tracking-error", "distribution_TT", "distribution-TI-changing-formation",
        "comp_alpha_L", "sdebb-check", "tradeoff")


@pytest.fixture(scope="module")
def repro(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    # the C8 hook: a robots summary placed beforehand is picked up
    (out / "robots").mkdir()
    (out / "robots" / "robots_summary.json").write_text(json.dumps(
        {"claims": {"C8": {"verdict": "partly", "measured": "ET 12/s vs ST 4/s", "why": "synthetic"}}}))
    res = CliRunner().invoke(app, ["reproduce", "--out", str(out), "--quick", "--runs", "2", "--engine", "fast"])
    return out, res


@pytest.mark.slow
def test_exit_status_and_progress(repro):
    out, res = repro
    assert res.exit_code == 0, res.output
    for step in ("fig:states", "fig:min-ave-tracking-error", "fig:comp_alpha_L", "SD-EBB", "trade-off", "report"):
        assert step in res.output


@pytest.mark.slow
@pytest.mark.parametrize("stem", FIGS)
def test_every_figure_png_and_pdf(repro, stem):
    out, _ = repro
    png, pdf = out / "figures" / f"{stem}.png", out / "figures" / f"{stem}.pdf"
    assert png.read_bytes()[:4] == b"\x89PNG" and png.stat().st_size > 5000
    assert pdf.read_bytes()[:4] == b"%PDF" and pdf.stat().st_size > 5000


@pytest.mark.slow
def test_claims_json(repro):
    out, _ = repro
    doc = json.loads((out / "claims.json").read_text())
    assert doc["runs"] == 2 and doc["quick"] is True and doc["horizon_s"] == 10.0
    ids = [(c["id"], c["scheme"]) for c in doc["claims"]]
    for cid in ("C1", "C2", "C3", "C4", "C5", "C6", "C7"):
        assert (cid, "ST-sdebb") in ids and (cid, "ST-markov") in ids
    allowed = set(C.VERDICTS)
    assert all(c["verdict"] in allowed for c in doc["claims"] if c["id"] != "C8")
    c8 = next(c for c in doc["claims"] if c["id"] == "C8")
    assert c8["verdict"] == "partly" and c8["measured"] == "ET 12/s vs ST 4/s"
    # the verdicts are recomputable from the stored inputs
    again = [c.to_dict() for c in C.evaluate_claims(doc["inputs"])]
    assert [(c["id"], c["verdict"]) for c in again] == [(c["id"], c["verdict"]) for c in doc["claims"][:-1]]
    # the SD-EBB finding (SPEC 8.2)
    sp = doc["sdebb"]["setpoint"]
    assert sp["G_sdebb"] < 1e-15 and sp["G_prefix"] == pytest.approx(0.2218, abs=1e-3)
    # ST T_min is the calibrated 0.04 s, ET's the 1 ms grid
    assert doc["inputs"]["alphad"]["0"]["ST-markov"]["interval_min"] == pytest.approx(0.04, abs=1e-4)
    assert doc["inputs"]["alphad"]["0"]["ET"]["interval_min"] == pytest.approx(0.001, abs=1e-9)


@pytest.mark.slow
def test_reports(repro):
    out, _ = repro
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    for text in (md, html):
        assert "C1" in text and "C7" in text and "C8" in text
        assert "Quick mode" in text
        assert "7.7718" in text and "3.33717" in text  # calibrated margins c with their provenance
        assert "calibrate-c 0.04" in text
    for stem in FIGS:
        assert f"figures/{stem}.png" in md
    assert html.count("data:image/png;base64,") == len(FIGS)
    assert "src='figures/" not in html  # self-contained


@pytest.mark.slow
def test_reports_have_no_emoji_and_style_the_verdicts(repro):
    out, _ = repro
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    for mark in ("✅", "🟡", "❌", "⏸"):
        assert mark not in md and mark not in html
    assert "<span class='verdict " in html and ".verdict.construction{" in html
    doc = json.loads((out / "claims.json").read_text())
    # C3 is by construction for both variants where ST's T_min is the calibrated T(x(0)) and ET's is dt
    ad = doc["inputs"]["alphad"]
    assert all(ad[a][st]["interval_min"] == pytest.approx(0.04, abs=1e-4)
               for a in ad for st in ("ST-sdebb", "ST-markov"))
    if all(abs(ad[a]["ET"]["interval_min"] - doc["dt_s"]) <= 1e-9 for a in ad):
        assert {c["verdict"] for c in doc["claims"] if c["id"] == "C3"} == {C.BY_CONSTRUCTION}
    assert {c["verdict"] for c in doc["claims"] if c["id"] == "C6" and c["scheme"] != "ET"} == {C.BY_CONSTRUCTION}
    assert [f["id"] for f in doc["findings"]] == ["A1", "A2", "A2", "T1", "T1"]
    assert {f["verdict"] for f in doc["findings"] if f["id"] in ("A1", "A2")} == {C.FAILS}
    # the trade-off has ET's σ points with both bounds
    bounds = {(p["sigma"], p["bound"]) for p in doc["tradeoff"] if p["family"] == "ET"}
    assert {(0.64, "none"), (0.64, "antenna"), (0.04, "none"), (0.04, "antenna")} <= bounds
    assert "Two arguments computed from the scenario" in md


# --- the computed arguments against hand computations (fast: no simulation) --------------------------
def _bisect(f, lo, hi, n=200):
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(lo) * f(mid) > 0 else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.fixture(scope="module")
def states():
    import vnsim

    return vnsim.load_scenario("paper/states")


def _sdebb(scn):
    return next(t.sdebb for t in scn.triggers if getattr(t, "G", None) == "sdebb")


def test_floor_radius_by_hand(states):
    """r*: e^{-y}(1 + y) = 2^-R̄ solved for y = hγ, then h γ = 0.8 R̄ e^{-0.25 r} · 8 / r = y for r."""
    from vnsim.experiments.reproduce import arguments as A

    y_star = _bisect(lambda y: np.exp(-y) * (1 + y) - 2.0**-4, 1e-6, 50.0)
    r_star = _bisect(lambda r: 0.8 * 4 * np.exp(-0.25 * r) * 8.0 / r - y_star, 0.1, 50.0)
    assert A.floor_radius(_sdebb(states), 4) == pytest.approx(r_star, rel=1e-9)
    assert r_star == pytest.approx(2.825, abs=5e-4)


def test_floor_argument_grid_and_points_by_hand(states):
    from vnsim.experiments.reproduce import arguments as A

    L, a = np.linspace(0.5, 20.0, 40), np.linspace(-80.0, 80.0, 41)
    f = A.floor_argument(_sdebb(states), states.channel, L, a, {"x(0)": (15.0, -30.0), "set-point": (4.0, 20.0)})
    LL, AA = np.meshgrid(L, np.radians(a))
    r = LL / (8.0 * np.cos(AA))
    assert f["floor"] == 0.0625 and f["Rbar"] == 4
    assert f["grid_fraction_below"] == pytest.approx(np.mean(r < f["r_star"]))
    assert f["points"]["x(0)"]["r"] == pytest.approx(15 / (8 * np.cos(np.radians(30))))
    assert f["points"]["set-point"]["r"] == pytest.approx(4 / (8 * np.cos(np.radians(20))))
    for p in f["points"].values():
        assert p["G_sdebb"] < f["floor"] <= p["G_exact"]  # both below the floor no channel can go under


def _G_exact_prefix(L, alpha_deg, p=8.0, R=4):
    """SPEC 3.4 by hand: P(R ≥ j) = π_G (1 − p12)^(j−1), j ≥ 1, chain at stationarity."""
    r = L / (p * np.cos(np.radians(alpha_deg)))
    p12 = min(0.08 * np.sqrt(np.pi * r / 2), 1.0)
    p21 = min(0.08 * np.sqrt(np.pi / 2) * np.sqrt(r) / np.expm1(0.25 * r), 1.0)
    piG = p21 / (p12 + p21)
    ge = [1.0] + [piG * (1 - p12) ** (j - 1) for j in range(1, R + 1)] + [0.0]  # P(R ≥ j), j = 0..R+1
    return sum((ge[j] - ge[j + 1]) * 2.0**-j for j in range(R + 1))


def test_c0_argument_by_hand(states):
    """T(x(0)) from (TI) at c = 0: (1/L_e) ln(1 + (1 − ρG)/(ρG)), exact G and SD-EBB G by hand."""
    from vnsim.experiments.reproduce import arguments as A

    a = A.c0_argument(states)
    assert a["L_x"] == 0.0 and a["c"] == 0.0
    r0 = 15 / (8 * np.cos(np.radians(30)))
    y = 0.8 * 4 * np.exp(-0.25 * r0) * 8 / r0
    G = {"ST-sdebb": np.exp(-y) * (1 + y), "ST-markov": _G_exact_prefix(15.0, -30.0)}
    for st, g in G.items():
        d = a["schemes"][st]
        assert d["G_x0"] == pytest.approx(g, rel=1e-9)
        assert d["T_x0"] == pytest.approx(np.log(1 + (1 - g) / g) / 3.0, rel=1e-9)
    assert a["schemes"]["ST-markov"]["T_x0"] == pytest.approx(0.225, abs=1e-3)
    assert a["schemes"]["ST-sdebb"]["T_x0"] == pytest.approx(1.61, abs=5e-3)
    from vnsim.experiments.reproduce.claims import claim_a2

    assert {claim_a2({"arguments": {"c0": a}}, st).verdict for st in G} == {C.FAILS}


def test_design_inputs_are_the_calibrated_interval(states):
    from vnsim.experiments.reproduce import arguments as A

    d = A.design_inputs(states)
    assert d["dt"] == 0.001
    assert d["T_x0"] == {"ST-sdebb": pytest.approx(0.04, rel=1e-5), "ST-markov": pytest.approx(0.04, rel=1e-5)}


def test_held_error_counts_a_failed_run_at_its_last_value():
    from vnsim.experiments.reproduce.data import held_error

    t = np.linspace(0.0, 10.0, 11)
    v = np.array([0, 1, 2, 3, 4, np.nan, np.nan, np.nan, np.nan, np.nan, np.nan], float)  # fails at t = 4
    # ∫|v| = 8 on [0, 4] (trapezoid of a line), then 4 held for 6 s = 24 → 32 / 10
    assert held_error(t, v, 0.0, 10.0) == pytest.approx(3.2)
    v_frozen = np.array([0, 1, 2, 3, 4, 4, 4, 4, 4, 4, 4], float)  # the reference engine freezes the state
    assert held_error(t, v_frozen, 0.0, 10.0) == pytest.approx(3.2)
    assert held_error(t, np.full(11, 2.0), 1.0, 10.0) == pytest.approx(1.0)


def test_verdict_cells_render_as_styled_text():
    from vnsim.experiments.reproduce.report import Verdict, to_html, to_markdown

    blocks = [("table", ["id", "verdict"], [["C3", Verdict(C.BY_CONSTRUCTION)], ["C2", Verdict(C.FAILS)]])]
    h = to_html(blocks, None, "t")
    assert "<span class='verdict construction'>by construction</span>" in h
    assert "<span class='verdict fails'>does not hold</span>" in h
    md = to_markdown(blocks)
    assert "| C3 | by construction |" in md and "span" not in md


def test_quantizer_bound_key():
    import vnsim
    from vnsim.config import ConfigError

    assert vnsim.load_scenario("paper/states").quantizer.bound == "none"
    assert vnsim.load_scenario("paper/states", overrides={"quantizer.bound": "antenna"}).quantizer.bound == "antenna"
    with pytest.raises(ConfigError, match="quantizer.bound"):
        vnsim.load_scenario("paper/states", overrides={"quantizer.bound": "box"})
    # the bound is sound only where a reception says |α| < 90° (SPEC 8.8): refused on the ideal channel
    import tomllib

    from vnsim.config import resolve_scenario

    doc = tomllib.loads(resolve_scenario("paper/states").read_text())
    doc["channel"] = {"model": "ideal", "packets": 4}
    doc["quantizer"]["bound"] = "antenna"
    with pytest.raises(ConfigError, match="quantizer.bound: 'antenna' needs a directional channel"):
        vnsim.load_scenario(doc)
    doc["quantizer"]["bound"] = "none"
    assert vnsim.load_scenario(doc).quantizer.bound == "none"
