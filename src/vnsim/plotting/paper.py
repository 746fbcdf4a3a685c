"""The paper's simulation figures (Hu & Lemmon, sec. "Simulation Results in Matlab") and two more.

Every function only reads results — :class:`~vnsim.metrics.SchemeStats`, or
plain dicts built from them — and returns the :class:`~matplotlib.figure.Figure`
(save it with :func:`vnsim.plotting.style.save`). Angles are radians in the
results and degrees on the axes.
"""

from __future__ import annotations

import functools

import numpy as np
from matplotlib.colors import TwoSlopeNorm
from matplotlib.figure import Figure

from vnsim.metrics import INTERVAL_EDGES, SchemeStats
from vnsim.plotting.style import COLUMN_W, FULL_W, new_figure, rc_context, scheme_style
from vnsim.records import SamplePaths, Transmissions

BIN_LABELS = [f"{int(round(a * 1000))}–{int(round(b * 1000))}" for a, b in zip(INTERVAL_EDGES[:-1], INTERVAL_EDGES[1:])] + ["≥100"]


def _styled(fn):
    @functools.wraps(fn)
    def wrapper(*a, **kw):
        with rc_context():
            return fn(*a, **kw)
    return wrapper


def _time(stats: SchemeStats, n: int) -> np.ndarray:
    return np.linspace(0.0, stats.horizon, n)


def _envelope(ax, stats: SchemeStats, j: int, conv, label: str, lw: float = 1.0, alpha: float = 1.0, **style):
    lo, hi = stats.env_min[:, j], stats.env_max[:, j]
    t = _time(stats, len(lo))
    lo = np.where(np.isfinite(lo), lo, np.nan)
    hi = np.where(np.isfinite(hi), hi, np.nan)
    ax.plot(t, conv(hi), ls="-.", color=style.get("color"), lw=lw, alpha=alpha, label=f"{label} max")
    ax.plot(t, conv(lo), ls="--", color=style.get("color"), lw=lw, alpha=alpha, label=f"{label} min")


def _setpoint_line(ax, y, label="set-point"):
    ax.axhline(y, color="k", ls=":", lw=0.8, label=label)


@_styled
def fig_states(stats: dict[str, SchemeStats], setpoint, schemes=("ST-sdebb", "ST-markov")) -> Figure:
    """fig:states — max/min of L and α over the runs (top) and one sample path's T_k and R_k per ST variant.

    Parameters
    ----------
    stats : by scheme name; each needs envelopes and at least one sample path (``tx`` log)
    setpoint : ``(L_d, α_d)`` in (m, rad)
    """
    schemes = [s for s in schemes if s in stats]
    fig, ax = new_figure(FULL_W, 1.9 * (1 + len(schemes)), 1 + len(schemes), 2)
    for k, name in enumerate(schemes):
        st = scheme_style(name, stats[name].kind)
        # the variants' states nearly coincide: draw the first one wide and pale underneath
        wide = dict(lw=2.6, alpha=0.45) if k == 0 and len(schemes) > 1 else {}
        _envelope(ax[0, 0], stats[name], 0, lambda v: v, name, **wide, **st)
        _envelope(ax[0, 1], stats[name], 1, np.degrees, name, **wide, **st)
    _setpoint_line(ax[0, 0], setpoint[0], f"L_d = {setpoint[0]:g} m")
    _setpoint_line(ax[0, 1], np.degrees(setpoint[1]), f"α_d = {np.degrees(setpoint[1]):g}°")
    n_runs = max(stats[s].runs for s in schemes) if schemes else 0
    ax[0, 0].set(xlabel="t (s)", ylabel="L (m)", title=f"L: max and min over {n_runs} runs")
    ax[0, 1].set(xlabel="t (s)", ylabel="α (deg)", title=f"α: max and min over {n_runs} runs")
    for a in ax[0]:
        a.legend(loc="best", ncols=2)
    for i, name in enumerate(schemes, start=1):
        s = stats[name]
        st = scheme_style(name, s.kind)
        path = int(SamplePaths.from_stats(s).path[0])
        tx = Transmissions.from_stats(s).of(path)
        t, R, T = tx.t, tx.R, tx.intervals
        ax[i, 0].step(t[:-1], T, where="post", color=st["color"], label=f"{name}, run {path}")
        ax[i, 0].set(xlabel="t_k (s)", ylabel="T_k (s)",
                     title=f"{name}: inter-transmission interval T_k (one sample path, run {path})",
                     ylim=(0, max(T.max() * 1.15, 0.01) if T.size else 1))
        ml, sl, bl = ax[i, 1].stem(t, R, linefmt="-", markerfmt="o", basefmt=" ", label=f"{name}, run {path}")
        for art in (ml, sl):
            art.set_color(st["color"])
        ml.set_markersize(2)
        sl.set_linewidth(0.5)
        ax[i, 1].set(xlabel="t_k (s)", ylabel="R_k (packets)",
                     title=f"{name}: packets received R_k (run {path})",
                     ylim=(-0.2, s.packets + 0.4), yticks=range(s.packets + 1))
    return fig


@_styled
def fig_min_ave_tracking_error(sweep: dict[float, dict[str, SchemeStats]],
                               schemes=("ST-sdebb", "ST-markov", "ET", "periodic-40ms")) -> Figure:
    """fig:min-ave-tracking-error — T_min, mean interval, tracking error of L and α vs α_d (95% CI bars).

    ``sweep`` maps α_d (deg) to the statistics of each scheme at that α_d.
    """
    alphas = sorted(sweep)
    fig, ax = new_figure(FULL_W, 4.6, 2, 2, sharex=True)
    schemes = [n for n in schemes if all(n in sweep[a] for a in alphas)]
    step = min(np.diff(alphas)) if len(alphas) > 1 else 1.0
    for k, name in enumerate(schemes):
        st = scheme_style(name, sweep[alphas[0]][name].kind)
        # several schemes coincide (ST-sdebb, ST-markov, periodic): dodge them sideways so each stays visible
        xs = np.asarray(alphas, float) + (k - (len(schemes) - 1) / 2) * 0.1 * step
        S = [sweep[a][name] for a in alphas]
        tmin = [s.interval_min for s in S]
        tmean = [s.interval_mean for s in S]
        errs = [s.tracking_error() for s in S]
        eL = np.array([e[0][0] for e in errs])
        hL = np.array([e[1][0] for e in errs])
        eA = np.degrees([e[0][1] for e in errs])
        hA = np.degrees([e[1][1] for e in errs])
        ax[0, 0].plot(xs, tmin, label=name, **st)
        ax[0, 1].plot(xs, tmean, label=name, **st)
        ax[1, 0].errorbar(xs, eL, yerr=hL, capsize=2, label=name, **st)
        ax[1, 1].errorbar(xs, eA, yerr=hA, capsize=2, label=name, **st)
    ax[0, 0].set(yscale="log", ylabel="T_min (s)", title="minimum interval")
    ax[0, 1].set(yscale="log", ylabel="mean T_k (s)", title="average interval")
    ax[1, 0].set(ylabel="E[(1/T)∫|L − L_d| dt] (m)", title="tracking error, L (95% CI)")
    ax[1, 1].set(ylabel="E[(1/T)∫|α − α_d| dt] (deg)", title="tracking error, α (95% CI)")
    for a in ax[1]:
        a.set_xlabel("α_d (deg)")
    for a in ax.ravel():
        a.set_xticks(alphas)
    ax[0, 0].legend(loc="center right")
    fig.text(0.5, -0.01, "markers are dodged sideways (by ≤ 1.5° of α_d) so coinciding schemes stay visible",
             ha="center", fontsize=5, color="0.4")
    return fig


def interval_fractions(s: SchemeStats) -> np.ndarray:
    """The fraction of a scheme's intervals in each bin of :data:`~vnsim.metrics.INTERVAL_EDGES` (zeros if none)."""
    n = s.interval_hist.sum()
    return s.interval_hist / n if n else np.zeros(len(s.interval_hist))


@_styled
def fig_distribution_TT(stats: dict[str, SchemeStats], alphad_deg: float = 0.0,
                        schemes=("ST-sdebb", "ST-markov", "ET")) -> Figure:
    """fig:distribution_TT — fractions of T_k in 10 ms bins on [0, 0.1] s plus an overflow bar, per scheme."""
    schemes = [s for s in schemes if s in stats]
    fig, ax = new_figure(COLUMN_W, 1.5 * len(schemes) + 0.4, len(schemes), 1, sharex=True)
    x = np.arange(11)
    for i, name in enumerate(schemes):
        s = stats[name]
        f = interval_fractions(s)
        st = scheme_style(name, s.kind)
        a = ax[i, 0]
        a.bar(x, f, color=st["color"], width=0.8, label=name)
        a.set(ylim=(0, 1.12), ylabel="fraction of T_k",
              title=f"{name}, α_d = {alphad_deg:g}°: {s.n_intervals} intervals, {s.survivors} runs")
        a.annotate(f"{f[0]:.1%} < 10 ms", (0, f[0]), xytext=(3, 3), textcoords="offset points", fontsize=6)
        a.legend(loc="upper right")
    ax[-1, 0].set_xticks(x, BIN_LABELS, rotation=45)
    ax[-1, 0].set_xlabel("T_k (ms)")
    return fig


@_styled
def fig_distribution_TI_changing_formation(sweep: dict[float, dict[str, SchemeStats]],
                                           schemes=("ST-sdebb", "ST-markov", "ET")) -> Figure:
    """fig:distribution-TI-changing-formation — the same fractions for every α_d, grouped bars, one panel per scheme."""
    import matplotlib

    alphas = sorted(sweep)
    schemes = [s for s in schemes if all(s in sweep[a] for a in alphas)]
    fig, ax = new_figure(FULL_W, 1.6 * len(schemes) + 0.5, len(schemes), 1, sharex=True)
    cmap = matplotlib.colormaps["viridis"]
    w = 0.8 / len(alphas)
    x = np.arange(11)
    for i, name in enumerate(schemes):
        a = ax[i, 0]
        for j, ad in enumerate(alphas):
            f = interval_fractions(sweep[ad][name])
            a.bar(x - 0.4 + (j + 0.5) * w, f, width=w, color=cmap(j / max(len(alphas) - 1, 1)),
                  label=f"α_d = {ad:g}°")
        a.set(ylim=(0, 1.22), ylabel="fraction of T_k", title=name)
    ax[0, 0].legend(loc="upper center", ncols=len(alphas))
    ax[-1, 0].set_xticks(x, BIN_LABELS)
    ax[-1, 0].set_xlabel("T_k (ms)")
    return fig


@_styled
def fig_comp_alpha_L(stats: dict[str, SchemeStats], setpoint, fades=((3.0, 0.6),),
                     schemes=("ST-sdebb", "ST-markov", "ET")) -> Figure:
    """fig:comp_alpha_L — α and L of every stored run under a deep fade (shaded), with max/min envelopes.

    A run that fails (docs/semantics.md#one-path; the sample record's ``failed`` and ``fail_time``) is drawn until it fails
    and marked there with ✕ (at the horizon if the engine gave no time); α beyond ±90° (outside the
    antenna range, where the angle winds up without bound) is not drawn.
    """
    schemes = [s for s in schemes if s in stats]
    fig, ax = new_figure(FULL_W, 1.9 * len(schemes) + 0.3, len(schemes), 2, sharex=True, sharey="col")
    lim = np.pi / 2
    a_lo, a_hi = np.inf, -np.inf
    exits = []  # (row, t, sign) where a run leaves the antenna range
    for i, name in enumerate(schemes):
        s = stats[name]
        st = scheme_style(name, s.kind)
        rec = SamplePaths.from_stats(s)
        t = rec.t
        n_failed = int(rec.failed.sum())
        for j in range(len(rec)):
            raw = rec["alpha"][j]
            alpha, L = np.where(np.abs(raw) < lim, raw, np.nan), rec["L"][j].copy()
            if rec.failed[j]:  # stop drawing where the record says it failed, mark it
                t_fail = rec.fail_time[j] if np.isfinite(rec.fail_time[j]) else t[-1]
                k = min(int(np.searchsorted(t, t_fail - 1e-9)), len(t) - 1)
                alpha[k + 1:], L[k + 1:] = np.nan, np.nan
                seen = np.flatnonzero(np.isfinite(raw[:k + 1]))  # rows from the failure on are not stored
                exits.append((i, t[k], np.sign(raw[seen[-1]]) if seen.size else 0.0))
            ax[i, 0].plot(t, np.degrees(alpha), color=st["color"], lw=0.5, alpha=0.5)
            ax[i, 1].plot(t, L, color=st["color"], lw=0.5, alpha=0.5)
            if np.isfinite(alpha).any():
                a_lo, a_hi = min(a_lo, np.nanmin(alpha)), max(a_hi, np.nanmax(alpha))
        for j, conv, unit in ((1, np.degrees, "α (deg)"), (0, lambda v: v, "L (m)")):
            a = ax[i, 0 if j == 1 else 1]
            lo, hi = s.env_min[:, j], s.env_max[:, j]
            bad = (lambda v: ~np.isfinite(v) | (np.abs(v) >= lim)) if j == 1 else (lambda v: ~np.isfinite(v))
            te = _time(s, len(lo))
            a.plot(te, conv(np.where(bad(hi), np.nan, hi)), color="k", ls="-.", lw=0.6, label="max over runs")
            a.plot(te, conv(np.where(bad(lo), np.nan, lo)), color="k", ls="--", lw=0.6, label="min over runs")
            a.set_ylabel(unit)
            for k, (start, dur) in enumerate(fades):
                a.axvspan(start, start + dur, color="0.6", alpha=0.3, lw=0,
                          label=f"deep fade {start:g}–{start + dur:g} s" if k == 0 else None)
        _setpoint_line(ax[i, 0], np.degrees(setpoint[1]), f"α_d = {np.degrees(setpoint[1]):g}°")
        _setpoint_line(ax[i, 1], setpoint[0], f"L_d = {setpoint[0]:g} m")
        n = len(rec)
        fails = f", {n_failed} failed" if n_failed else ""
        ax[i, 0].set_title(f"{name}: α, {n} runs overlaid{fails}")
        ax[i, 1].set_title(f"{name}: L, {n} runs overlaid{fails}")
    if np.isfinite(a_lo):
        pad = 0.08 * (a_hi - a_lo)
        ax[0, 0].set_ylim(max(np.degrees(a_lo - pad), -92.0), min(np.degrees(a_hi + pad), 92.0))
    # mark where a run fails, on the top or bottom edge (its α is then outside ±90°, or not finite)
    lo_y, hi_y = ax[0, 0].get_ylim()
    for n, (i, t_exit, sign) in enumerate(exits):
        first = all(e[0] != i for e in exits[:n])
        ax[i, 0].plot([t_exit], [hi_y if sign > 0 else lo_y], marker="x", color="k", ms=6, mew=1.2, ls="none",
                      clip_on=False, label="run fails (docs/semantics.md#one-path)" if first else None)
    for i in sorted({e[0] for e in exits}):
        ax[i, 0].legend(loc="lower right")
    ax[0, 0].legend(loc="lower right")
    for a in ax[-1]:
        a.set_xlabel("t (s)")
    return fig


@_styled
def fig_sdebb_check(grid: dict, line: dict, marks=()) -> Figure:
    """SD-EBB check: log10(G_exact / G_sdebb) on a grid of (L, α) and G along L at one α.

    Parameters
    ----------
    grid : from :func:`vnsim.experiments.reproduce.sdebb_check.check_grid`
    line : from :func:`vnsim.experiments.reproduce.sdebb_check.check_line`
    marks : ``[(L, α_deg, label), ...]`` states to mark on the map
    """
    fig, ax = new_figure(FULL_W, 3.4, 1, 2)
    a = ax[0, 0]
    tiny = 1e-300
    ratio = np.log10(np.maximum(grid["G_prefix"], tiny) / np.maximum(grid["G_sdebb"], tiny))
    # the ratio spans hundreds of decades near L = 0: clip the colour scale, the colour bar says so
    norm = TwoSlopeNorm(vcenter=0.0, vmin=-2.0, vmax=30.0)
    m = a.pcolormesh(grid["L"], grid["alpha_deg"], np.clip(ratio, -2.0, 30.0), cmap="RdBu_r", norm=norm,
                     shading="auto")
    cb = fig.colorbar(m, ax=a, extend="both")
    cb.set_label("log10(G_exact / G_sdebb), clipped to [−2, 30]  (> 0: violated)")
    viol = (~grid["bound_holds"]).astype(float)
    a.contourf(grid["L"], grid["alpha_deg"], viol, levels=[0.5, 1.5], colors="none", hatches=["//"])
    a.contour(grid["L"], grid["alpha_deg"], ratio, levels=[0.0], colors="k", linewidths=0.8)
    for L, ad, lab in marks:
        a.plot([L], [ad], marker="*", color="k", mfc="yellow", ms=8, ls="none")
        a.annotate(lab, (L, ad), xytext=(5, 4), textcoords="offset points", fontsize=6,
                   bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.85))
    a.set(xlabel="L (m)", ylabel="α (deg)",
          title=r"Lemma 1: is $E[2^{-R}] \leq G_{sdebb}$? (prefix; hatched: no)")
    # right: G along L at one α, log scale (all three) and linear scale (exact vs sampled)
    sub = ax[0, 1].get_subplotspec().subgridspec(2, 1, hspace=0.05)
    ax[0, 1].remove()
    b = fig.add_subplot(sub[0])
    c = fig.add_subplot(sub[1], sharex=b)
    for axis in (b, c):
        axis.plot(line["L"], line["G_prefix"], color="k", label=r"exact $E[2^{-R}]$, prefix")
        axis.plot(line["L"], line["G_count"], color="k", ls="--", label=r"exact $E[2^{-R}]$, count")
        axis.plot(line["L"], line["G_sdebb"], color="#d62728",
                  label=r"$G_{sdebb} = e^{-h\gamma}(1+h\gamma)$ (paper's h, γ)")
        for L, ad, lab in marks:
            if abs(ad - line["alpha_deg"]) < 1e-9:
                axis.axvline(L, color="0.5", lw=0.6, ls=":")
    for L, ad, lab in marks:
        if abs(ad - line["alpha_deg"]) < 1e-9:
            c.annotate(lab, (L, 0.0), xytext=(2, 3), textcoords="offset points", fontsize=6, color="0.3")
    for rule, mk in (("prefix", "o"), ("count", "s")):
        pts = [p for p in line["sampled"] if p["rule"] == rule]
        if pts:
            Ls = [p["L"] for p in pts]
            ms = np.array([p["mean"] for p in pts])
            err = np.array([[p["mean"] - p["ci"][0] for p in pts], [p["ci"][1] - p["mean"] for p in pts]])
            c.errorbar(Ls, ms, yerr=err, marker=mk, ls="none", color="#2ca02c", mfc="none", capsize=2, ms=3,
                       label=f"sampled, {rule} (n = {pts[0]['n']}, 95% CI)")
    b.set(yscale="log", ylabel="G (log)", title=f"G along L at α = {line['alpha_deg']:g}°",
          ylim=(max(np.nanmin(line['G_sdebb']), 1e-30), 3))
    b.tick_params(labelbottom=False)
    c.set(xlabel="L (m)", ylabel=r"G = $E[2^{-R}]$", ylim=(0, 1.05))
    b.legend(loc="lower right", fontsize=5)
    c.legend(loc="upper left", fontsize=5, handles=c.get_legend_handles_labels()[0][-2:],
             labels=c.get_legend_handles_labels()[1][-2:])
    return fig


def plain_log_ticks(axis, lo: float, hi: float) -> None:
    """Ticks of a log ``axis`` on [lo, hi] labelled as plain numbers ("6", "20", "0.5"), not "6×10⁰".

    Ticks at 1, 2, 5 × 10^k, or at 1..9 × 10^k where the range holds fewer than three of those;
    the minor ticks keep no labels.
    """
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter

    if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
        return
    ks = range(int(np.floor(np.log10(lo))) - 1, int(np.ceil(np.log10(hi))) + 1)
    for subs in ((1, 2, 5), (1, 2, 3, 4, 5, 6, 8), (1, 2, 3, 4, 5, 6, 7, 8, 9)):
        ticks = [m * 10.0 ** k for k in ks for m in subs if lo <= m * 10.0 ** k <= hi]
        if len(ticks) >= 3:
            break
    axis.set_major_locator(FixedLocator(ticks))
    axis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:.6g}"))
    axis.set_minor_formatter(NullFormatter())


#: Offsets (points) tried for a label, nearest first: right, left, above, below, then the diagonals.
_LABEL_OFFSETS = [(d * ux, d * uy) for d in (4, 9, 15, 22)
                  for ux, uy in ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1))]


def _freeze(fig: Figure) -> None:
    """Draw ``fig`` on an Agg canvas and fix its layout (the axes stay where the layout put them)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    if not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    fig.canvas.draw()
    fig.set_layout_engine("none")


def place_labels(fig: Figure, ax, labels: list[tuple[str, float, float, dict]], avoid=(), soft=()) -> list:
    """Annotate ``(text, x, y, text_kw)`` in ``ax`` so that no two labels' boxes overlap.

    Each label takes the first offset of :data:`_LABEL_OFFSETS` whose box lies inside the axes and
    overlaps nothing: no label placed before it, no box of ``avoid`` (display units: the legend),
    and none of ``soft`` (markers, lines). Where no offset is free, the one with the least overlap
    wins, the labels, ``avoid`` and the axes' edge weighing far more than ``soft``. The figure is
    drawn first and its layout is then fixed (a later layout pass would move the axes under placed
    labels). A label placed 15 pt or more from its point gets a thin leader line. Returns the annotations.
    """
    _freeze(fig)
    r = fig.canvas.get_renderer()
    box = ax.get_window_extent(r)
    hard = [list(b.extents) for b in avoid]
    light = np.array([list(b.extents) for b in soft], float).reshape(-1, 4)
    out = []

    def area(bb, boxes):
        if not len(boxes):
            return 0.0
        B = np.asarray(boxes, float)
        w = np.clip(np.minimum(bb.x1, B[:, 2]) - np.maximum(bb.x0, B[:, 0]), 0, None)
        h = np.clip(np.minimum(bb.y1, B[:, 3]) - np.maximum(bb.y0, B[:, 1]), 0, None)
        return float((w * h).sum())

    def cost(bb):
        inside = area(bb, [list(box.extents)])
        return 1e3 * (area(bb, hard) + bb.width * bb.height - inside) + area(bb, light)

    for text, x, y, kw in labels:
        best = None
        for dx, dy in _LABEL_OFFSETS:
            a = ax.annotate(text, (x, y), xytext=(dx, dy), textcoords="offset points",
                            ha="left" if dx > 0 else "right" if dx < 0 else "center",
                            va="bottom" if dy > 0 else "top" if dy < 0 else "center", **kw)
            bb = a.get_window_extent(r)
            c = cost(bb)
            if best is None or c < best[0]:
                if best is not None:
                    best[1].remove()
                best = (c, a, bb)
            else:
                a.remove()
            if c == 0:
                break
        c, a, bb = best
        dx, dy = a.xyann
        if np.hypot(dx, dy) >= 15:  # far from its point: a thin leader line says which point it names
            a.remove()
            a = ax.annotate(text, (x, y), xytext=(dx, dy), textcoords="offset points", ha=a.get_ha(),
                            va=a.get_va(), arrowprops=dict(arrowstyle="-", lw=0.3, color=kw.get("color", "0.3"),
                                                           shrinkA=0.5, shrinkB=2.5), **kw)
        hard.append(list(bb.extents))
        out.append(a)
    return out


def _marker_boxes(fig: Figure, ax, xy, size_pt: float) -> list:
    """Display-unit boxes of markers of ``size_pt`` points at the data points ``xy``."""
    from matplotlib.transforms import Bbox

    h = size_pt / 2 * fig.dpi / 72
    pts = ax.transData.transform(np.asarray(xy, float).reshape(-1, 2)) if len(xy) else np.zeros((0, 2))
    return [Bbox([[px - h, py - h], [px + h, py + h]]) for px, py in pts]


def _line_boxes(ax, step_px: float = 2.0) -> list:
    """Small display-unit boxes along every line and error bar drawn in ``ax`` (what a label should not cross)."""
    from matplotlib.transforms import Bbox

    segs = []
    for ln in ax.lines:
        xy = np.column_stack([ln.get_xdata(), ln.get_ydata()]).astype(float)
        if len(xy) > 1 and ln.get_linestyle() not in ("None", "none", " ", ""):
            segs.append(ln.get_transform().transform(xy))
    for col in ax.collections:  # the error bars
        for path in col.get_paths():
            segs.append(col.get_transform().transform(path.vertices))
    out = []
    for pts in segs:
        for p, q in zip(pts[:-1], pts[1:]):
            if not (np.isfinite(p).all() and np.isfinite(q).all()):
                continue
            n = int(np.hypot(*(q - p)) // step_px) + 1
            for u in np.linspace(0.0, 1.0, n + 1):
                cx, cy = p + u * (q - p)
                out.append(Bbox([[cx - 1, cy - 1], [cx + 1, cy + 1]]))
    return out


@_styled
def fig_tradeoff(points: list[dict]) -> Figure:
    """Transmissions per second vs tracking error of α for sweeps of each scheme's parameter.

    ``points``: dicts with ``family`` (legend entry), ``label`` (parameter value as text), ``rate``
    (transmissions per second per run), ``err`` and ``ci`` (α tracking error and its 95% half-width, deg;
    ``None`` or NaN where there is none), ``failed`` and ``runs``. Points with failed runs are drawn
    hollow and annotated. The labels are placed so that none overlaps another, a marker or the
    legend (:func:`place_labels`), and the log axes are labelled with plain numbers (:func:`plain_log_ticks`).
    """
    fig, ax = new_figure(COLUMN_W, 3.0, 1, 1)
    a = ax[0, 0]
    fams = list(dict.fromkeys(p["family"] for p in points))
    labels = []

    def num(v):
        return float("nan") if v is None else float(v)

    for fam in fams:
        pts = sorted((p for p in points if p["family"] == fam), key=lambda p: p["rate"])
        st = scheme_style(fam, pts[0].get("kind"))
        x = [p["rate"] for p in pts]
        y = [p["err"] for p in pts]
        ci = [num(p.get("ci")) for p in pts]
        # log scale: keep the lower bar above zero; no bar where there is no interval
        e = np.nan_to_num(np.array([[min(c, 0.95 * p["err"]) for c, p in zip(ci, pts)], ci]), nan=0.0)
        a.errorbar(x, y, yerr=e, capsize=2, label=fam, ms=4, **st)
        for k, p in enumerate(pts):
            if p["failed"] > 0:
                a.plot([p["rate"]], [p["err"]], marker=st["marker"], ms=6, mfc="white", mec=st["color"], ls="none")
            if not (p["failed"] or k in (0, len(pts) - 1)):
                continue  # label the ends of each sweep and every point with failures (the table has the rest)
            labels.append((p["label"] + (f" ({p['failed']}/{p['runs']} failed)" if p["failed"] else ""),
                           p["rate"], p["err"], dict(fontsize=4.5, color=st["color"])))
    a.set(xscale="log", yscale="log", xlabel="transmissions per second (per run)",
          ylabel="tracking error of α (deg, 95% CI)",
          title="trade-off (α_d = 20°); hollow: some runs failed")
    if points:
        lo = min(p["err"] for p in points)
        a.set_ylim(bottom=0.85 * lo)
        # room for the labels at the ends of the sweeps
        xs = [p["rate"] for p in points]
        a.set_xlim(min(xs) / 1.6, max(xs) * 1.9)
        a.set_ylim(top=a.get_ylim()[1] * 1.15)
    plain_log_ticks(a.xaxis, *a.get_xlim())
    plain_log_ticks(a.yaxis, *a.get_ylim())
    leg = a.legend(loc="best")
    if labels:
        _freeze(fig)
        r = fig.canvas.get_renderer()
        # keep the legend where "best" put it (the labels placed below must not move it)
        bb = leg.get_window_extent(r)
        leg.set_loc(tuple(a.transAxes.inverted().transform((bb.x0, bb.y0))))
        fig.canvas.draw()
        marks = _marker_boxes(fig, a, [(p["rate"], p["err"]) for p in points], 9)
        place_labels(fig, a, labels, avoid=[leg.get_window_extent(r)], soft=marks + marks + _line_boxes(a))
    return fig
