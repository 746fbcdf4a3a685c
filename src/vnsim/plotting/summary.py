"""``summary.png``: one run's results at a glance, drawn as its model needs (``res.plot()``).

* α–L and the two unicycles (outputs ``L``, ``alpha``), and any model whose outputs fit
  on one row: the max/min envelope of every output over the runs with its set-point, the
  distribution of the intervals T_k, and transmissions per second over time;
* a platoon: the spacing errors ``e_i(t)`` of every follower (the band between the min
  and max over runs, one colour per vehicle, one panel per scheme), the mean over runs of
  ``max_t |e_i|`` against ``i`` with its 95% CI, and transmissions per second per link;
* a linear plant: the envelope of each output, and the intervals as above.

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

from vnsim.metrics import SchemeStats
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


def _envelope_panel(ax, schemes: _Schemes, j: int, name: str, unit: str, setpoint: float):
    conv, shown = _conv(unit)
    n_runs = max(s.runs for s in schemes)
    failed = 0
    for (s, sp), label in zip(schemes.pairs, schemes.names):
        st = schemes.styles[label]
        if s.env_min is None:
            continue
        lo, hi = _finite(s.env_min[:, j]), _finite(s.env_max[:, j])
        t = np.linspace(0.0, s.horizon, len(lo))
        ax.plot(t, conv(hi), ls="-", color=st["color"], lw=0.9, label=f"{label} max/min")
        ax.plot(t, conv(lo), ls="--", color=st["color"], lw=0.9, label=f"_{label} min")  # "_": not in the legend
        if sp is not None and name in sp.data and sp.failed.any():
            for k in np.flatnonzero(sp.failed):
                ax.plot(sp.t, conv(sp[name][k]), color="0.55", lw=0.6, alpha=0.8,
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
    sym = {"alpha": "α"}.get(name, name)
    ax.set(xlabel="t (s)", ylabel=f"{sym} ({shown})" if shown else sym,
           title=f"{sym}: max (solid), min (dashed) over {n_runs} runs"
                 + ("\n(axes set without the failed runs)" if lim else ""))
    ax.legend(loc="best", fontsize=5)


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


def _rate_panel(ax, schemes: _Schemes, bins: int = 50):
    width = None
    for s, label in zip(schemes, schemes.names):
        t, rate = s.rate_over_time()
        if not len(t):
            continue
        dt = t[1] - t[0] if len(t) > 1 else s.horizon
        k = max(1, len(t) // bins)  # about `bins` bins: 0.1 s bins alias a 40 ms period into 2-or-3 steps
        n = len(t) // k * k
        r = rate[:n].reshape(-1, k).mean(axis=1)
        edges = t[:n:k]
        width = k * dt
        ax.step(np.append(edges, edges[-1] + width), np.append(r, r[-1]), where="post",
                color=schemes.styles[label]["color"], label=label)
    ax.set(xlabel="t (s)", ylabel="transmissions per second",
           title="transmission rate over time (mean over surviving runs"
                 + (f", {width:.2g} s bins)" if width else ")"))
    ax.set_ylim(bottom=0)
    if ax.lines:
        ax.legend(loc="best", fontsize=5)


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
