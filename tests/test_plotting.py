"""Figures: built from (tiny) real results, they have the expected curves and bars (matplotlib objects, not pixels)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from matplotlib.container import BarContainer, ErrorbarContainer, StemContainer

from vnsim import plotting as VP
from vnsim.api import load_scenario
from vnsim.config import resolve_scenario
from vnsim.engine.reference import run_scheme
from vnsim.experiments.reproduce import sdebb_check as SC
from vnsim.records import Transmissions

RUNS = 3
SCHEMES = ("ST-sdebb", "ST-markov", "ET", "periodic-40ms")


def _run(name, horizon=0.4, **kw):
    scn = load_scenario(resolve_scenario(name), runs=RUNS)
    scn = dataclasses.replace(scn, horizon=horizon, sample_paths=RUNS, **kw)
    return scn, {t.name: run_scheme(scn, t) for t in scn.triggers}


@pytest.fixture(scope="module")
def states():
    return _run("paper/states")


@pytest.fixture(scope="module")
def sweep():
    return {float(a): _run(f"paper/alphad-{a:02d}", horizon=0.2)[1] for a in (0, 30)}


def test_states(states):
    scn, stats = states
    fig = VP.fig_states(stats, scn.model.setpoint)
    ax = fig.axes
    assert len(ax) == 6
    assert len(ax[0].lines) == 2 * 2 + 1  # max and min per ST variant + set-point
    assert len(ax[1].lines) == 2 * 2 + 1
    assert ax[0].get_ylabel() == "L (m)" and ax[1].get_ylabel() == "α (deg)"
    assert ax[0].get_legend() is not None
    for i, name in ((2, "ST-sdebb"), (4, "ST-markov")):
        tx = Transmissions.from_stats(stats[name]).of(0)
        (step,) = ax[i].lines
        assert len(step.get_xdata()) == len(tx) - 1  # one T_k per interval
        np.testing.assert_array_equal(step.get_ydata(), tx.intervals)
        stems = [c for c in ax[i + 1].containers if isinstance(c, StemContainer)]
        assert len(stems) == 1 and len(stems[0].markerline.get_xdata()) == len(tx)
        assert np.allclose(stems[0].markerline.get_ydata(), tx.R)
    # α is shown in degrees
    lo = np.degrees(np.nanmin(stats["ST-markov"].env_min[:, 1]))
    assert min(np.nanmin(l.get_ydata()) for l in ax[1].lines) == pytest.approx(lo, abs=1e-6)


def test_min_ave_tracking_error(sweep):
    fig = VP.fig_min_ave_tracking_error(sweep, SCHEMES)
    ax = fig.axes
    assert len(ax) == 4
    assert len(ax[0].lines) == 4 and len(ax[1].lines) == 4
    for a in ax[2:]:
        eb = [c for c in a.containers if isinstance(c, ErrorbarContainer)]
        assert len(eb) == 4
        assert all(len(c.lines[0].get_xdata()) == 2 for c in eb)  # one point per α_d
    assert ax[0].get_yscale() == "log"
    assert "deg" in ax[3].get_ylabel() and "(m)" in ax[2].get_ylabel()
    # T_min of ET is the 1 ms grid
    et = next(l for l in ax[0].lines if l.get_label() == "ET")
    assert np.allclose(et.get_ydata(), [sweep[a]["ET"].interval_min for a in sorted(sweep)])


def test_distribution_TT(sweep):
    fig = VP.fig_distribution_TT(sweep[0.0], 0.0)
    assert len(fig.axes) == 3
    for a, name in zip(fig.axes, ("ST-sdebb", "ST-markov", "ET")):
        (bars,) = [c for c in a.containers if isinstance(c, BarContainer)]
        assert len(bars) == 11  # 10 bins of 10 ms + overflow
        h = np.array([b.get_height() for b in bars])
        s = sweep[0.0][name]
        assert h.sum() == pytest.approx(1.0) if s.n_intervals else h.sum() == 0
        assert np.allclose(h, s.interval_hist / max(s.interval_hist.sum(), 1))
    assert fig.axes[-1].get_xlabel() == "T_k (ms)"


def test_distribution_TI(sweep):
    fig = VP.fig_distribution_TI_changing_formation(sweep)
    assert len(fig.axes) == 3
    for a in fig.axes:
        assert len(a.patches) == 11 * len(sweep)
        assert len([c for c in a.containers if isinstance(c, BarContainer)]) == len(sweep)
    assert fig.axes[0].get_legend() is not None


def test_comp_alpha_L():
    scn, stats = _fade()
    fig = VP.fig_comp_alpha_L(stats, scn.model.setpoint, scn.channel.fades)
    ax = fig.axes
    assert len(ax) == 6
    for a in ax:
        assert len(a.lines) == RUNS + 2 + 1  # every run + max/min envelope + set-point
        assert len(a.patches) == 1  # the shaded fade
    assert ax[0].get_ylabel() == "α (deg)" and ax[1].get_ylabel() == "L (m)"


def test_comp_alpha_L_reads_failures_from_the_record():
    """A run the record marks failed is cut at its fail_time and marked ✕ there; the others are not."""
    scn, stats = _fade()
    sp = stats["ET"].samples[1]
    stats = dict(stats, ET=dataclasses.replace(stats["ET"], samples=[
        stats["ET"].samples[0], {**sp, "failed": True, "fail_time": 0.2}, *stats["ET"].samples[2:]]))
    fig = VP.fig_comp_alpha_L(stats, scn.model.setpoint, scn.channel.fades)
    marks = [(a, l) for a in fig.axes for l in a.lines if l.get_marker() == "x"]
    assert len(marks) == 1 and marks[0][0].get_title().startswith("ET") and "1 failed" in marks[0][0].get_title()
    assert marks[0][1].get_xdata()[0] == pytest.approx(0.2)
    ax_alpha = marks[0][0]
    run1 = ax_alpha.lines[1]  # runs are drawn in path order
    t, y = run1.get_xdata(), run1.get_ydata()
    assert np.all(np.isnan(y[t > 0.2 + 1e-9])) and np.isfinite(y[t <= 0.2]).all()


def _fade():
    scn = load_scenario(resolve_scenario("paper/deep-fade"), runs=RUNS)
    ch = dataclasses.replace(scn.channel, fades=((0.1, 0.1),))
    scn = dataclasses.replace(scn, horizon=0.3, sample_paths=RUNS, channel=ch)
    return scn, {t.name: run_scheme(scn, t) for t in scn.triggers if t.name in ("ST-sdebb", "ST-markov", "ET")}


def test_sdebb_check(states):
    scn, _ = states
    sd = scn.triggers[0].sdebb
    grid = SC.check_grid(sd, scn.channel, np.linspace(0.5, 20, 12), np.linspace(-80, 80, 9))
    line = SC.check_line(sd, scn.channel, 20.0, np.linspace(0.5, 20, 30), (2.0, 4.0), 500)
    fig = VP.fig_sdebb_check(grid, line, marks=[(4.0, 20.0, "set-point")])
    a = fig.axes[0]
    assert len(fig.axes) == 4  # map, colour bar, G along L (log, linear)
    b, c = fig.axes[2], fig.axes[3]
    assert a.get_xlabel() == "L (m)" and a.get_ylabel() == "α (deg)"
    assert len(b.lines) >= 3 and len(c.lines) >= 3
    assert len([e for e in c.containers if isinstance(e, ErrorbarContainer)]) == 2  # sampled prefix, count
    assert b.get_yscale() == "log" and c.get_yscale() == "linear"
    assert a.collections  # the map and the hatched violated region
    # the headline: at the set-point the exact G is far above the SD-EBB G
    p = SC.check_point(sd, scn.channel, 4.0, 20.0)
    assert p["G_sdebb"] < 1e-15 and 0.2 < p["G_prefix"] < 0.25


def test_tradeoff():
    pts = [dict(family=f, label=f"p{i}", kind=k, rate=10.0 * (i + 1), err=5.0 - i, ci=0.2,
                failed=1 if (f == "ET" and i == 2) else 0, runs=10)
           for f, k in (("ST-markov", "self"), ("ET", "event"), ("periodic", "periodic")) for i in range(3)]
    fig = VP.fig_tradeoff(pts)
    (a,) = fig.axes
    eb = [c for c in a.containers if isinstance(c, ErrorbarContainer)]
    assert len(eb) == 3
    hollow = [l for l in a.lines if l.get_markerfacecolor() == "white"]
    assert len(hollow) == 1 and hollow[0].get_xdata()[0] == 30.0
    assert a.get_xscale() == "log" and "deg" in a.get_ylabel()
    assert len(a.texts) == 6  # parameter labels at both ends of each sweep (the failed ET point is an end)


def test_save_writes_png_and_pdf(tmp_path):
    pts = [dict(family="ET", label="x", kind="event", rate=1.0, err=1.0, ci=0.1, failed=0, runs=1)]
    paths = VP.save(VP.fig_tradeoff(pts), tmp_path, "t")
    assert [p.suffix for p in paths] == [".png", ".pdf"]
    assert all(p.stat().st_size > 1000 for p in paths)
    assert paths[0].read_bytes()[:4] == b"\x89PNG" and paths[1].read_bytes()[:4] == b"%PDF"


# --- issue 30: figures a reader of the paper trusts ---------------------------------------------


def _summary_stats(name, kind, L, horizon=10.0, counts=None):
    """A SchemeStats with the given L envelope (α a copy in radians) and rate counts per 0.1 s bin."""
    from vnsim.metrics import SchemeStats

    env = np.column_stack([L, np.radians(np.linspace(-30, 20, len(L)))])
    return SchemeStats(name=name, kind=kind, horizon=horizon, dt=0.001, packets=4, output_names=("L", "alpha"),
                       output_units=("m", "rad"), runs=5, env_min=env - 0.1, env_max=env + 0.1,
                       final_min=env[-1] - 0.1, final_max=env[-1] + 0.1,
                       rate_counts=np.zeros(int(round(horizon / 0.1)), np.int64) if counts is None else counts)


def test_summary_states_overlap_in_the_legend_and_draws_every_line_visible():
    """Two schemes with equal curves are named "A = B" in the legend; a third, different one is not; the lines
    of coinciding schemes differ in width and marker, and the one drawn first is under (lower z-order)."""
    from vnsim.plotting.summary import fig_summary

    scn = load_scenario(resolve_scenario("paper/states"), runs=1)
    L = np.linspace(15, 4, 201)
    stats = {"ST-sdebb": _summary_stats("ST-sdebb", "self", L),
             "periodic-40ms": _summary_stats("periodic-40ms", "periodic", L + 1e-4),
             "ET": _summary_stats("ET", "event", L + 2.0)}
    fig = fig_summary(stats, scn.model)
    ax_L = next(a for a in fig.axes if a.get_title().startswith("L: max"))
    texts = [t.get_text() for t in ax_L.get_legend().get_texts()]
    notes = [t for t in texts if "overlap" in t]
    assert len(notes) == 1 and notes[0].startswith("ST-sdebb = periodic-40ms") and "ET" not in notes[0]
    sd = next(l for l in ax_L.lines if l.get_label() == "ST-sdebb max/min")
    per = next(l for l in ax_L.lines if l.get_label() == "periodic-40ms max/min")
    assert sd.get_linewidth() > per.get_linewidth() and sd.get_zorder() < per.get_zorder()
    assert sd.get_marker() != per.get_marker() and sd.get_markevery() != per.get_markevery()


def test_overlapping_uses_its_tolerance():
    from vnsim.plotting.summary import overlapping

    # no overlap claimed for curves apart by more than the tolerance, nor for different lengths
    assert overlapping({"a": [np.zeros(5)], "b": [np.full(5, 0.5)]}, span=10.0) == []
    assert overlapping({"a": [np.zeros(5)], "b": [np.full(5, 0.05)]}, span=10.0) == [["a", "b"]]
    assert overlapping({"a": [np.zeros(5)], "b": [np.zeros(6)]}, span=10.0) == []


def test_summary_rate_panel_states_its_window_and_a_40ms_schedule_is_flat():
    """A 40 ms schedule counted in 0.1 s bins is 2, 3, 2, 3, ... per bin (20 and 30 per second); the panel counts
    over a sliding 1 s window, says so in its title, and draws that schedule as 25 per second throughout."""
    from vnsim.plotting.summary import fig_summary

    scn = load_scenario(resolve_scenario("paper/states"), runs=1)
    t = np.arange(0.0, 10.0, 0.04)  # a transmission every 40 ms, for 5 runs
    counts = np.bincount(np.floor(t / 0.1 + 1e-9).astype(int), minlength=100)[:100] * 5
    assert set(counts // 5) == {2, 3}
    s = _summary_stats("periodic-40ms", "periodic", np.linspace(15, 4, 201), counts=counts)
    fig = fig_summary({"periodic-40ms": s}, scn.model)
    ax = next(a for a in fig.axes if a.get_title().startswith("transmission rate over time"))
    assert "1 s window" in ax.get_title() and "0.1 s" in ax.get_title()
    (line,) = ax.lines
    assert np.allclose(line.get_ydata(), 25.0)

    from vnsim.plotting.summary import rate_window

    tm, r, width = rate_window(s)
    assert width == pytest.approx(1.0) and np.allclose(r, 25.0) and tm[0] == pytest.approx(0.5)
    # a horizon shorter than the window: one window over the whole horizon
    short = _summary_stats("x", "periodic", np.linspace(15, 4, 11), horizon=0.4, counts=np.array([5, 5, 5, 5]))
    tm, r, width = rate_window(short)
    assert width == pytest.approx(0.4) and np.allclose(r, 20 / 0.4 / 5)


def _tradeoff_points():
    """Points like reproduce's tradeoff.json where labels crowd: ST-markov's c=13.3 sits next to periodic's 10 ms."""
    rows = [("ST-sdebb", "self", [("c=1.94", 7.3, 6.42), ("c=7.77", 24.8, 5.32), ("c=31.1", 94.8, 5.08)]),
            ("ST-markov", "self", [("c=0.834", 5.8, 6.11), ("c=3.34", 16.0, 5.32), ("c=13.3", 56.3, 5.09)]),
            ("ET", "event", [("σ=0.04", 1.75, 6.17), ("σ=0.1591", 1.75, 7.74), ("σ=0.64", 1.6, 18.7)]),
            ("periodic", "periodic", [("10 ms", 100.0, 5.08), ("40 ms", 25.0, 5.32), ("160 ms", 6.3, 6.68)]),
            ("ET, antenna bound", None, [("σ=0.04, antenna bound", 1.65, 6.13),
                                         ("σ=0.1591, antenna bound", 1.6, 7.89),
                                         ("σ=0.64, antenna bound", 1.2, 11.07)])]
    return [dict(family=f, kind=k, label=lab, rate=x, err=y, ci=float("nan") if "0.64" in lab else 0.3 * y / 5,
                 failed=1 if "0.64" in lab else 0, runs=2)
            for f, k, pts in rows for lab, x, y in pts]


def test_tradeoff_labels_do_not_overlap_and_log_ticks_are_plain():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.text import Text

    fig = VP.fig_tradeoff(_tradeoff_points())
    (a,) = fig.axes
    if not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    boxes = [(t.get_text(), Text.get_window_extent(t, r)) for t in a.texts]
    assert len(boxes) == 10  # both ends of five sweeps (the failed σ=0.64 points are ends)
    assert any(n == "c=13.3" for n, _ in boxes) and any(n == "10 ms" for n, _ in boxes)
    for i, (n1, b1) in enumerate(boxes):
        for n2, b2 in boxes[i + 1:]:
            assert not b1.overlaps(b2), f"{n1!r} overlaps {n2!r}"
    legend = a.get_legend().get_window_extent(r)
    assert not any(b.overlaps(legend) for _, b in boxes)
    box = a.get_window_extent(r)
    assert all(box.x0 <= b.x0 and b.x1 <= box.x1 and box.y0 <= b.y0 and b.y1 <= box.y1 for _, b in boxes)
    for axis in (a.xaxis, a.yaxis):
        labels = [t.get_text() for t in axis.get_ticklabels() if t.get_text()]
        assert len(labels) >= 3
        assert all(float(s) > 0 and "×" not in s and "$" not in s and "^" not in s for s in labels), labels
        assert not [t.get_text() for t in axis.get_ticklabels(minor=True) if t.get_text()]
    # the figure saves as before (its layout fixed)
    assert a.get_xscale() == "log" and a.get_yscale() == "log"
