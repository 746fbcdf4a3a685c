"""``summary.png``: one run's results at a glance, drawn as its model needs (``res.plot()``).

* α–L and the two unicycles (outputs ``L``, ``alpha``), and any model whose outputs fit
  on one row: the max/min envelope of every output over the runs with its set-point, the
  distribution of the intervals T_k, and transmissions per second over time (counted over a
  sliding 1 s window, :func:`rate_window`: 0.1 s bins alias a 40 ms schedule into 20 and 30 per second);
* a platoon: the spacing errors ``e_i(t)`` of every follower (the band between the min
  and max over runs, one colour per vehicle, one panel per scheme), the mean over runs of
  ``max_t |e_i|`` against ``i`` with its 95% CI, and transmissions per second per link;
* a linear plant: the envelope of each output, and the intervals as above.

Lines. Where schemes' curves coincide none hides another: the scheme drawn first is widest and
palest, later ones thinner and on top, each with its own markers (:func:`_layer`), and the legend
names curves equal within 1% of the axis (:func:`overlapping`: "ST-sdebb = periodic-40ms").

Failed runs. An envelope is taken over the paths alive at each time, so a path that
diverges before it fails (a lost link spins α far outside the antenna range) stretches
it. When a scheme has failed runs, the axes are set by what the failures cannot distort
(the set-point, the initial values, the survivors' final ranges, the surviving sample
paths, and for an angle the envelope inside the antenna range (−90°, 90°)); failed
sample paths are drawn up to their failure in grey and the failure times
are marked ``×`` on the time axis, so they are shown without setting the axes.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from vnsim.metrics import RATE_BIN, SchemeStats
from vnsim.plotting.style import FULL_W, rc_context, scheme_style

_RAD = "rad"


def _conv(unit):
    return (np.degrees, "deg") if unit == _RAD else ((lambda v: np.asarray(v, float)), unit)


def _finite(v) -> np.ndarray:
    v = np.asarray(v, float)
    return np.where(np.isfinite(v), v, np.nan)


def _samples(stats: SchemeStats, model):
    from vnsim.records import SamplePaths

    if not stats.samples:
        return None
    try:
        return SamplePaths.from_stats(stats, model=model)
    except (ValueError, KeyError):
        return None


def _trusted_range(schemes, j, out_name, conv, setpoint):
    """(lo, hi) of output ``j`` from what failed runs cannot stretch, or None when no scheme failed."""
    if not any(s.failed_runs for s in schemes):
        return None
    vals = [float(conv(setpoint))]
    for s, sp in schemes.pairs:
        if s.env_min is not None:
            vals += [float(conv(s.env_min[0, j])), float(conv(s.env_max[0, j]))]
            if conv is np.degrees:  # an angle: the envelope inside the antenna range (−90°, 90°) is kept
                env = conv(np.concatenate([s.env_min[:, j], s.env_max[:, j]]))
                vals += list(env[np.abs(env) < 90.0])
        if s.final_min is not None and s.survivors:
            vals += [float(conv(s.final_min[j])), float(conv(s.final_max[j]))]
        if sp is not None and out_name in sp.data:
            ok = ~sp.failed
            if ok.any():
                vals += list(np.ravel(conv(sp[out_name][ok])))
    v = np.asarray(vals, float)
    v = v[np.isfinite(v)]
    if not v.size:
        return None
    lo, hi = float(v.min()), float(v.max())
    pad = 0.08 * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.1
    return lo - pad, hi + pad


_SPARE = ("#2ca02c", "#ff7f0e", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#000000")


class _Schemes(list):
    """The schemes drawn, with their sample paths read once and one distinct style each."""

    def __init__(self, stats: dict[str, SchemeStats], names, model):
        super().__init__(stats[n] for n in names)
        self.names = list(names)
        self.pairs = [(stats[n], _samples(stats[n], model)) for n in names]
        self.styles, used = {}, set()
        for n in names:  # two schemes of one kind (periodic-10ms, periodic-100ms) get two colours
            st = scheme_style(n, stats[n].kind)
            if st["color"] in used:
                st["color"] = next((c for c in _SPARE if c not in used), st["color"])
            used.add(st["color"])
            self.styles[n] = st


def _layer(k: int, n: int) -> dict:
    """Line width, opacity, z-order and marker spacing of the k-th of n schemes in one panel.

    Schemes drawn first are wide and pale, later ones thinner and on top, and each has its own
    marker at its own places along the curve: where two schemes' curves coincide, both stay
    visible (a thin line inside a wide pale one, two kinds of markers in turn).
    """
    f = (n - 1 - k) / max(n - 1, 1)  # 1 for the first scheme drawn, 0 for the last
    return dict(lw=0.8 + 1.8 * f, alpha=1.0 - 0.5 * f, zorder=2.0 + 0.1 * k)


def _marks(n_pts: int, k: int, n: int):
    """``markevery`` for the k-th of n schemes: about 8 markers, staggered between the schemes."""
    every = max(n_pts // 8, 1)
    return (min(every * k // max(n, 1) + every // (2 * max(n, 1)), n_pts - 1), every)


#: Two curves closer than this fraction of the panel's y-range everywhere are said to overlap.
OVERLAP_TOL = 0.01


def overlapping(curves: dict[str, list[np.ndarray]], span: float, tol: float = OVERLAP_TOL) -> list[list[str]]:
    """Groups (two or more, in the given order) of names whose curves are equal within ``tol × span``.

    ``curves`` maps a name to its curves (e.g. ``[max, min]``), compared position by position where
    both are finite; curves of different lengths, or with no finite point in common, do not overlap.
    """
    names = list(curves)
    lim = tol * span if span > 0 and np.isfinite(span) else 0.0

    def same(a, b):
        if len(curves[a]) != len(curves[b]):
            return False
        for u, v in zip(curves[a], curves[b]):
            u, v = np.asarray(u, float), np.asarray(v, float)
            if u.shape != v.shape:
                return False
            ok = np.isfinite(u) & np.isfinite(v)
            if not ok.any() or np.any(np.isfinite(u) != np.isfinite(v)) or np.max(np.abs(u[ok] - v[ok])) > lim:
                return False
        return True

    groups: list[list[str]] = []
    for n in names:
        g = next((g for g in groups if same(g[0], n)), None)
        if g is None:
            groups.append([n])
        else:
            g.append(n)
    return [g for g in groups if len(g) > 1]


def _legend(ax, groups, **kw):
    """The axes' legend, with one line per group of overlapping curves (``A = B (overlap)``)."""
    from matplotlib.lines import Line2D

    handles, labels = ax.get_legend_handles_labels()
    for g in groups:
        handles.append(Line2D([], [], ls="none"))
        labels.append(" = ".join(g) + f"\n(overlap: within {OVERLAP_TOL:.0%} of the axis)")
    if handles:
        ax.legend(handles, labels, **kw)


def _span(arrays) -> float:
    v = np.concatenate([np.ravel(np.asarray(a, float)) for a in arrays]) if arrays else np.zeros(0)
    v = v[np.isfinite(v)]
    return float(v.max() - v.min()) if v.size else 0.0


def _envelope_panel(ax, schemes: _Schemes, j: int, name: str, unit: str, setpoint: float):
    conv, shown = _conv(unit)
    n_runs = max(s.runs for s in schemes)
    failed = 0
    drawn = {}
    n = len(schemes)
    for k, ((s, sp), label) in enumerate(zip(schemes.pairs, schemes.names)):
        st = schemes.styles[label]
        if s.env_min is None:
            continue
        lo, hi = _finite(s.env_min[:, j]), _finite(s.env_max[:, j])
        t = np.linspace(0.0, s.horizon, len(lo))
        lay = _layer(k, n)
        mk = dict(marker=st["marker"], ms=3.0, markevery=_marks(len(t), k, n), mfc="none", mew=0.7)
        ax.plot(t, conv(hi), ls="-", color=st["color"], label=f"{label} max/min", **lay, **mk)
        ax.plot(t, conv(lo), ls="--", color=st["color"], label=f"_{label} min", **lay, **mk)  # "_": not in the legend
        drawn[label] = [conv(hi), conv(lo)]
        if sp is not None and name in sp.data and sp.failed.any():
            for q in np.flatnonzero(sp.failed):
                ax.plot(sp.t, conv(sp[name][q]), color="0.55", lw=0.6, alpha=0.8,
                        label="failed sample path (to its failure)" if failed == 0 else None)
                failed += 1
        if s.failure_times:
            ft = np.asarray(s.failure_times, float)
            ax.plot(ft, np.zeros_like(ft), ls="none", marker="x", ms=4, mew=0.9, color=st["color"],
                    transform=ax.get_xaxis_transform(), clip_on=False,
                    label=f"{label}: {s.failed_runs} failed (× at the failure time)")
    ax.axhline(float(conv(setpoint)), color="k", ls=":", lw=0.8,
               label=f"set-point {float(conv(setpoint)):.4g} {shown}".rstrip())
    lim = _trusted_range(schemes, j, name, conv, setpoint)
    if lim is not None:
        ax.set_ylim(*lim)
    span = (lim[1] - lim[0]) if lim is not None else _span([c for cs in drawn.values() for c in cs])
    sym = {"alpha": "α"}.get(name, name)
    ax.set(xlabel="t (s)", ylabel=f"{sym} ({shown})" if shown else sym,
           title=f"{sym}: max (solid), min (dashed) over {n_runs} runs"
                 + ("\n(axes set without the failed runs)" if lim else ""))
    _legend(ax, overlapping(drawn, span), loc="best", fontsize=5)


def _interval_panel(ax, schemes: _Schemes):
    from vnsim.plotting.paper import BIN_LABELS, interval_fractions

    x = np.arange(11)
    w = 0.8 / max(len(schemes), 1)
    for k, (s, label) in enumerate(zip(schemes, schemes.names)):
        ax.bar(x - 0.4 + (k + 0.5) * w, interval_fractions(s), width=w, color=schemes.styles[label]["color"],
               label=f"{label} ({s.n_intervals} intervals)")
    ax.set_xticks(x, BIN_LABELS, rotation=45)
    ax.set(xlabel="T_k (ms)", ylabel="fraction of the intervals", title="distribution of the intervals T_k",
           ylim=(0, 1.35), yticks=np.linspace(0, 1, 6))  # room above 1 for the legend
    ax.legend(loc="upper center", fontsize=5, ncols=2)


#: Length of the window the rate panel counts transmissions over (s): 25 periods of 40 ms, 10 of 100 ms.
RATE_WINDOW = 1.0


def rate_window(stats: SchemeStats, window: float = RATE_WINDOW):
    """Transmissions per second per surviving run, counted over a sliding ``window`` (``(t_mid, rate, width)``).

    The engines count transmissions in bins of :data:`~vnsim.metrics.RATE_BIN` (0.1 s); a bin holds
    2 or 3 transmissions of a 40 ms schedule, so per-bin rates alternate between 20 and 30 per second
    and a regular schedule looks like events. The counts are summed over ``window`` (whole bins, at
    most the horizon) and the window slides by one bin: a schedule of period P then gives
    ``window / P`` per window when P divides the window (40 ms, 100 ms into 1 s), and otherwise
    varies by at most one transmission per window (``1 / window`` per second). ``t_mid`` is the
    middle of each window; ``width`` the window actually used (s).
    """
    t, rate = stats.rate_over_time()
    if not len(t):
        return np.zeros(0), np.zeros(0), 0.0
    b = t[1] - t[0] if len(t) > 1 else stats.horizon
    counts = rate * b  # transmissions per run in each bin
    nb = int(round(stats.horizon / b)) if stats.horizon > 0 else len(counts)
    counts = counts[:max(min(nb, len(counts)), 1)]  # the bins inside the horizon
    k = int(max(1, min(round(window / b), len(counts))))
    c = np.concatenate([[0.0], np.cumsum(counts)])
    per_window = c[k:] - c[:-k]
    starts = t[:len(per_window)]
    return starts + k * b / 2, per_window / (k * b), k * b


def _rate_panel(ax, schemes: _Schemes, window: float = RATE_WINDOW):
    width = None
    drawn = {}
    n = len(schemes)
    for k, (s, label) in enumerate(zip(schemes, schemes.names)):
        tm, r, width = rate_window(s, window)
        if not len(tm):
            continue
        st = schemes.styles[label]
        ax.plot(tm, r, ls="-", color=st["color"], label=label, marker=st["marker"], ms=3.0, mfc="none", mew=0.7,
                markevery=_marks(len(tm), k, n), **_layer(k, n))
        drawn[label] = [r]
    bin_w = RATE_BIN
    ax.set(xlabel="t (s) (middle of the window)", ylabel="transmissions per second",
           title="transmission rate over time (mean over surviving runs"
                 + (f",\nsliding {width:.3g} s window of {bin_w:g} s counts)" if width else ")"))
    ax.set_ylim(bottom=0)
    if ax.lines:
        _legend(ax, overlapping(drawn, max(ax.get_ylim()[1] - ax.get_ylim()[0], 0.0)), loc="best", fontsize=5)


def _grid(n: int, ncols: int):
    return (n + ncols - 1) // ncols, min(n, ncols)


def _fig(width, height):
    return Figure(figsize=(width, height), layout="constrained")


def _outputs_figure(schemes: _Schemes, model) -> Figure:
    outs = list(zip(model.output_names, model.output_units))
    ncols = max(2 if len(outs) <= 2 else 3, 2)
    rows, _ = _grid(len(outs), ncols)
    fig = _fig(FULL_W, 2.3 * (rows + 1))
    gs = fig.add_gridspec(rows + 1, ncols)
    setpoint = np.asarray(model.setpoint, float)
    for j, (name, unit) in enumerate(outs):
        ax = fig.add_subplot(gs[j // ncols, j % ncols])
        _envelope_panel(ax, schemes, j, name, unit, setpoint[j])
    last = rows
    _interval_panel(fig.add_subplot(gs[last, 0]), schemes)
    _rate_panel(fig.add_subplot(gs[last, 1:]), schemes)
    return fig


def _platoon_figure(schemes: _Schemes, model) -> Figure:
    from matplotlib import colormaps

    from vnsim.dynamics.platoon import platoon_summary

    n = model.vehicles - 1
    cmap = colormaps["viridis"]
    colours = [cmap(i / max(n - 1, 1)) for i in range(n)]
    ncols = min(len(schemes), 4)
    rows, _ = _grid(len(schemes), ncols)
    fig = _fig(FULL_W, 2.0 * rows + 2.4)
    gs = fig.add_gridspec(rows + 1, 2 * ncols)
    e_axes = []
    for k, (s, label) in enumerate(zip(schemes, schemes.names)):
        ax = fig.add_subplot(gs[k // ncols, 2 * (k % ncols):2 * (k % ncols) + 2],
                             sharey=e_axes[0] if e_axes else None)
        e_axes.append(ax)
        if s.env_min is not None:
            t = np.linspace(0.0, s.horizon, len(s.env_min))
            for i in range(n):
                lo, hi = _finite(s.env_min[:, i]), _finite(s.env_max[:, i])
                ax.fill_between(t, lo, hi, color=colours[i], alpha=0.35, lw=0, label=f"e{i + 1}")
                ax.plot(t, hi, color=colours[i], lw=0.4)
                ax.plot(t, lo, color=colours[i], lw=0.4)
        ax.axhline(0.0, color="k", ls=":", lw=0.8)
        ax.set(xlabel="t (s)", ylabel="spacing error e_i (m)" if k % ncols == 0 else None,
               title=label + (f" ({s.failed_runs} of {s.runs} failed)" if s.failed_runs else ""))

    # the vehicles' legend goes where it hides least: the panel with the narrowest band
    spread = [np.nanmax(_finite(s.env_max[:, :n])) - np.nanmin(_finite(s.env_min[:, :n])) if s.env_min is not None
              else np.inf for s in schemes]
    e_axes[int(np.argmin(spread))].legend(loc="lower right", fontsize=5, ncols=max(1, (n + 3) // 4),
                                          title="vehicle i", title_fontsize=5)
    fig.suptitle(f"spacing errors e_i(t) of followers i = 1..{n}: band between the min and max over "
                 f"{max(s.runs for s in schemes)} runs", fontsize=7)
    half = ncols
    ax_s = fig.add_subplot(gs[rows, :half])
    ax_r = fig.add_subplot(gs[rows, half:])
    i = np.arange(1, n + 1)
    for k, (s, label) in enumerate(zip(schemes, schemes.names)):
        st = schemes.styles[label]
        blk = platoon_summary(model, s)
        dx = (k - (len(schemes) - 1) / 2) * 0.08
        ax_s.errorbar(i + dx, blk["max_spacing_error"], yerr=np.nan_to_num(blk["max_spacing_error_ci95"]),
                      capsize=2, marker=st["marker"], ms=3, color=st["color"], lw=0.8, label=label)
        rates = [blk["links"].get(str(l), {}).get("transmissions_per_s", np.nan) for l in i]
        ax_r.plot(i + dx, rates, marker=st["marker"], ms=3, color=st["color"], lw=0.8, label=label)
    ax_s.set(xlabel="follower i", ylabel="mean over runs of max_t |e_i| (m)",
             title="largest spacing error along the platoon (95% CI)", xticks=i)
    ax_r.set(xlabel="link i (vehicle i−1 → i)", ylabel="transmissions per second", yscale="log",
             title="transmission rate per link (mean over surviving runs)", xticks=i)
    ax_s.legend(loc="best", fontsize=5)
    ax_r.legend(loc="best", fontsize=5)
    return fig


def fig_summary(stats: dict[str, SchemeStats], model, schemes=None) -> Figure:
    """The summary figure of one run (``summary.png``, ``SimulationResult.plot()``); see the module docstring.

    Parameters
    ----------
    stats : by scheme name (``SimulationResult.stats``)
    model : the scenario's vehicle model (its outputs, set-point, and for a platoon its vehicles)
    schemes : which schemes to draw (default: all, in order)
    """
    from vnsim.dynamics.platoon import Platoon

    names = [n for n in (schemes or stats) if n in stats]
    if not names:
        raise ValueError(f"no scheme to draw; schemes: {list(stats)}")
    with rc_context():
        sch = _Schemes(stats, names, model)
        if isinstance(model, Platoon):
            return _platoon_figure(sch, model)
        return _outputs_figure(sch, model)
