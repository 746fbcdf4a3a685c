"""``vnsim reproduce``: every simulation figure of the paper, the SD-EBB check, a trade-off plot and the report.

Steps (one rich console line each, with its wall time):

1. fig:states — ``paper/states``; every run's trajectory kept for the per-run claims C1, C2;
2. fig:min-ave-tracking-error, fig:distribution_TT, fig:distribution-TI-changing-formation —
   ``paper/alphad-00`` … ``alphad-50`` (a file whose system equals ``paper/states``
   is not simulated twice: same seed, same system, bit-identical results);
3. fig:comp_alpha_L — ``paper/deep-fade``, all runs overlaid;
4. the SD-EBB check on a grid of (L, α) (no simulation of the loop);
5. the trade-off sweep: the states scenario with the margin c (ST), σ (ET) and the period varied,
   and ET's σ values once more with ``[quantizer] bound = "antenna"`` (docs/decisions.md#antenna-bound);
6. claims C1–C7 (:mod:`vnsim.experiments.reproduce.claims`), C8 from every ``DIR/robots/**/robots_summary.json`` (one per seed);
7. ``report.md``, ``report.html`` (self-contained), ``claims.json``.

``--quick`` keeps the horizon at 10 s and every α_d, with 8 runs, 3-point sweeps
and a coarser SD-EBB grid.

Every simulation goes through :func:`vnsim.sweep.simulate_cached`: its blocks of
paths are kept in ``DIR/.vnsim-cache`` as they finish, so ``vnsim reproduce --out DIR`` run
again after an interruption continues where it stopped (the cache is removed at the end).
"""

from __future__ import annotations

import contextlib

import json
import sys
import time
from dataclasses import dataclass, replace
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from vnsim.config import read_config, resolve_scenario
from vnsim.experiments.reproduce import claims as C
from vnsim.experiments.reproduce import arguments as A
from vnsim.experiments.reproduce import data as D
from vnsim.experiments.reproduce import sdebb_check as SC
from vnsim.plotting import paper as P
from vnsim.plotting.style import save

ALPHAD = (0, 10, 20, 30, 40, 50)
ST_SCHEMES = ("ST-sdebb", "ST-markov")
FIGURES = {
    "states": "fig:states",
    "min-ave-tracking-error": "fig:min-ave-tracking-error",
    "distribution_TT": "fig:distribution_TT",
    "distribution-TI-changing-formation": "fig:distribution-TI-changing-formation",
    "comp_alpha_L": "fig:comp_alpha_L",
    "sdebb-check": "SD-EBB check (docs/semantics.md#theory, docs/decisions.md#sdebb-does-not-bound)",
    "tradeoff": "trade-off sweep",
}


@dataclass(frozen=True)
class Plan:
    """How much to simulate."""

    runs: int
    quick: bool
    c_factors: tuple
    sigmas: tuple
    periods: tuple
    sdebb_samples: int
    grid_L: int
    grid_alpha: int

    @classmethod
    def make(cls, runs: int | None, quick: bool) -> "Plan":
        if quick:
            return cls(runs or 8, True, (0.25, 1.0, 4.0), (0.04, 0.1591, 0.64), (0.01, 0.04, 0.16), 4000, 40, 41)
        return cls(runs or 100, False, (0.25, 0.5, 1.0, 2.0, 4.0), (0.04, 0.08, 0.1591, 0.32, 0.64),
                   (0.01, 0.02, 0.04, 0.08, 0.16), 20000, 96, 81)


class _Log:
    """One console line per step, with elapsed time."""

    def __init__(self, console, total: int):
        self.console, self.total, self.i, self.t0 = console, total, 0, time.perf_counter()
        self.times: dict[str, float] = {}

    def start(self, what: str):
        self.i += 1
        self.what, self.ts = what, time.perf_counter()
        self.console.print(f"[bold cyan][{self.i}/{self.total}][/] {what} …", highlight=False)

    def done(self, note: str = ""):
        dt = time.perf_counter() - self.ts
        self.times[self.what] = dt
        self.console.print(f"      [green]done[/] in {dt:.1f} s{('  ' + note) if note else ''}", highlight=False)


@contextlib.contextmanager
def _block_progress(scn, engine: str, cache, block: int = 50):
    """Plain progress lines (:mod:`vnsim.progress`) while ``simulate_cached`` runs ``scn``: blocks done of
    the scenario's blocks of ``block`` paths, counted from the fragments in ``cache`` every half second
    (the cached simulation itself reports nothing until it returns)."""
    import threading

    from vnsim.api import choose_engine
    from vnsim.sweep import fragment_path, scenario_key
    from vnsim.progress import PlainProgress

    _, used = choose_engine(scn, engine)
    paths = [fragment_path(Path(cache), scenario_key(scn, t, a, min(a + block, scn.runs), used))
             for t in scn.triggers for a in range(0, scn.runs, block)]
    done0 = sum(p.exists() for p in paths)
    prog = PlainProgress(f"{scn.name}: blocks of {block} paths", len(paths), done=done0)
    stop = threading.Event()

    def watch():
        while not stop.wait(0.5):
            prog.advance(sum(p.exists() for p in paths) - prog.done)

    th = threading.Thread(target=watch, daemon=True)
    th.start()
    try:
        yield
    finally:
        stop.set()
        th.join()
        prog.advance(sum(p.exists() for p in paths) - prog.done)
        prog.close()


def _config_key(cfg) -> str:
    d = cfg.model_dump()
    d["scenario"] = {k: v for k, v in d["scenario"].items() if k not in ("name", "description")}
    return json.dumps(d, sort_keys=True, default=str)


def _simulate(scn, engine: str, cache=None):
    if cache is not None:  # every block of paths kept in ``cache``: a rerun after a stop continues
        from vnsim.sweep import simulate_cached

        with _block_progress(scn, engine, cache):
            return simulate_cached(scn, engine, cache)
    from vnsim.api import simulate

    res = simulate(scn, engine, progress=True)
    if res.partial:
        raise KeyboardInterrupt
    return res.stats, res.engine


def _summaries(stats) -> dict:
    from vnsim.results import scheme_summary

    return {n: scheme_summary(s) for n, s in stats.items()}


def _write_json(path: Path, doc):
    from vnsim.results import write_json

    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, doc)


#: ET with a weighted norm beside the paper's rule on the α_d sweep: the α component only
#: (x̄ = (L − L_d, α − α_d); weight 0 on metres, 1 on radians), so the threshold compares radians with radians.
ET_WEIGHTS = (0.0, 1.0)


def _et_point(s, scn) -> dict:
    """Rate (transmissions per second per surviving run) and tracking errors of one ET result."""
    mean, ci = s.tracking_error()
    return {"rate": float(s.transmissions / (s.survivors * s.horizon)) if s.survivors else float("nan"),
            "err_L": float(mean[0]), "err_L_ci": float(ci[0]),
            "err_alpha_deg": float(np.degrees(mean[1])), "err_alpha_deg_ci": float(np.degrees(ci[1])),
            "failed": int(s.failed_runs), "runs": int(s.runs), "saturations": int(s.saturations),
            "interval_mean": float(s.interval_mean)}


def _metres_dominate(s, scn) -> float | None:
    """Over the sample paths' grid points (alive), the fraction where |L − L_d| (m) > |α − α_d| (rad):
    where the paper's |x̄|∞ is the distance error's."""
    if not s.samples:
        return None
    Ld, ad = scn.model.setpoint
    k = n = 0
    for sp in s.samples:
        x = np.asarray(sp["state"], float)[:, :2]
        ok = np.all(np.isfinite(x), axis=1)
        k += int(np.sum(np.abs(x[ok, 0] - Ld) > np.abs(x[ok, 1] - ad)))
        n += int(ok.sum())
    return k / n if n else None


def _tradeoff_scenario(scn, plan: Plan):
    """The states scenario with one trigger per sweep point (names carry the parameter)."""
    from vnsim.triggers import EventTriggered, Periodic, SelfTriggered

    trigs, meta = [], {}
    for t in scn.triggers:
        if isinstance(t, SelfTriggered):
            for f in plan.c_factors:
                n = f"{t.name} c={t.c * f:.4g}"
                trigs.append(replace(t, name=n, c=t.c * f))
                meta[n] = (t.name, f"c={t.c * f:.3g}", t.kind, None)
        elif isinstance(t, EventTriggered):
            for s in plan.sigmas:
                n = f"{t.name} sigma={s:g}"
                trigs.append(replace(t, name=n, sigma=s))
                meta[n] = (t.name, f"σ={s:g}", t.kind, s)
        elif isinstance(t, Periodic):
            for p in plan.periods:
                n = f"periodic {p * 1000:g}ms"
                trigs.append(replace(t, name=n, period=p))
                meta[n] = ("periodic", f"{p * 1000:g} ms", t.kind, None)
    return replace(scn, triggers=tuple(trigs), sample_paths=0), meta


def _tradeoff_points(scn, meta, engine: str, bound: str = "none", cache=None):
    """One trade-off point per trigger of ``scn``: the survivors' statistics and, where runs failed, all runs'.

    A trigger with failed runs is simulated once more with every path kept (same seed and paths,
    so the same runs: the failure count is checked) to get the all-runs error
    (:data:`vnsim.experiments.reproduce.claims.ALL_RUNS`); the others need no trajectories.
    """
    stats, used = _simulate(scn, engine, cache)
    points = []
    for n, s in stats.items():
        fam, lab, kind, value = meta[n]
        err, ci = s.tracking_error()
        p = {"family": fam, "label": lab + ("" if bound == "none" else f", {bound} bound"), "kind": kind,
             "name": n, "sigma": value if kind == "event" else None, "bound": bound,
             "rate": s.transmissions / max(s.survivors, 1) / s.horizon,
             "err": float(np.degrees(err[1])), "ci": float(np.degrees(ci[1])),
             "err_L": float(err[0]), "ci_L": float(ci[0]),
             "failed": s.failed_runs, "runs": s.runs, "saturations": s.saturations,
             "interval_min": s.interval_min, "interval_mean": s.interval_mean,
             "err_all": None, "ci_all": None, "err_L_all": None, "ci_L_all": None}
        if s.failed_runs:
            trig = next(t for t in scn.triggers if t.name == n)
            again, _ = _simulate(replace(scn, triggers=(trig,), sample_paths=scn.runs), engine, cache)
            if again[n].failed_runs != s.failed_runs:
                raise RuntimeError(f"{n}: {again[n].failed_runs} failed runs on the second run, {s.failed_runs} "
                                   "on the first (draws must depend only on seed, path and counter)")
            a = D.all_runs_inputs(again[n], D.run_metrics(again[n], scn.model.setpoint))
            p.update(err_all=a["err_alpha_deg_all"], ci_all=a["err_alpha_deg_all_ci"],
                     err_L_all=a["err_L_all"], ci_L_all=a["err_L_all_ci"])
            del again
        points.append(p)
    return points, used


def reproduce(out, runs: int | None = None, quick: bool = False, engine: str = "auto", console=None) -> dict:
    """Regenerate every figure and the claims report into ``out``; return the claims document.

    Parameters
    ----------
    out : output folder (created); figures go to ``out/figures``, per-scenario summaries to ``out/data``
    runs : runs per scenario (default 100, 8 with ``quick``)
    quick : few runs and short sweeps (CI); the 10 s horizon and every α_d are kept
    engine : ``"auto"`` (fast where it runs the scenario), ``"fast"`` or ``"reference"``
    console : a :class:`rich.console.Console` for the step lines (default: stdout)
    """
    if console is None:
        from rich.console import Console

        # wide lines when output is piped (rich would fall back to 80 columns)
        console = Console(width=None if sys.stdout.isatty() else 160)
    con = console
    out = Path(out)
    figs, data = out / "figures", out / "data"
    figs.mkdir(parents=True, exist_ok=True)
    plan = Plan.make(runs, quick)
    # finished blocks of paths of every simulation (vnsim.sweep.simulate_cached): a
    # reproduction stopped by Ctrl-C, SIGTERM or kill -9 and started again continues where it
    # stopped; removed once the report is written
    cache = out / ".vnsim-cache"
    log = _Log(con, 7)
    t_all = time.perf_counter()
    engines: set[str] = set()
    files: dict[str, list[str]] = {}

    def fig_out(stem, fig):
        files[stem] = [str(p.relative_to(out)) for p in save(fig, figs, stem)]

    con.print(f"vnsim reproduce → {out}  ({plan.runs} runs per scenario{', quick' if quick else ''}, "
              f"engine {engine})", highlight=False)

    # 1. fig:states ---------------------------------------------------------------------------
    cfg_states = read_config(resolve_scenario("paper/states"))
    scn_states = replace(cfg_states.build(runs=plan.runs), sample_paths=plan.runs)
    log.start(f"fig:states — paper/states, {plan.runs} runs × {len(scn_states.triggers)} schemes")
    st_states, used = _simulate(scn_states, engine, cache)
    engines.add(used)
    model = scn_states.model
    setpoint = model.setpoint
    rm_states = {n: D.run_metrics(s, setpoint) for n, s in st_states.items()}
    states_slim = {n: D.slim(s, keep=1) for n, s in st_states.items()}
    quantizer = {"paper/states": {n: D.quantizer_summary(s, rm_states[n]) for n, s in st_states.items()}}
    fig_out("states", P.fig_states(states_slim, setpoint, ST_SCHEMES))
    _write_json(data / "paper-states.json", _summaries(st_states))
    del st_states
    log.done(f"({used} engine)")

    # 2. α_d sweep --------------------------------------------------------------------------------
    log.start(f"fig:min-ave-tracking-error, fig:distribution_TT, fig:distribution-TI-changing-formation — "
              f"paper/alphad-00..50, {plan.runs} runs each")
    sweep, sweep_inputs, reused, et_scaling = {}, {}, [], {}
    key_states = _config_key(cfg_states)
    for ad in ALPHAD:
        name = f"paper/alphad-{ad:02d}"
        cfg = read_config(resolve_scenario(name))
        if _config_key(cfg) == key_states:
            stats, rm = {n: states_slim[n] for n in states_slim}, rm_states
            reused.append(name)
        else:
            scn = replace(cfg.build(runs=plan.runs), sample_paths=plan.runs)
            stats, used = _simulate(scn, engine, cache)
            engines.add(used)
            rm = {n: D.run_metrics(s, scn.model.setpoint) for n, s in stats.items()}
        # ET with the weighted norm beside the paper's rule: same system, seed and runs
        from vnsim.triggers import EventTriggered

        scn_base = cfg.build(runs=plan.runs)
        et = next(t for t in scn_base.triggers if t.name == "ET")
        et_scaling[str(ad)] = {"paper": {**_et_point(stats["ET"], scn_base),
                                         "metres_dominate": _metres_dominate(stats["ET"], scn_base)}}
        w_stats, used = _simulate(replace(scn_base, sample_paths=0, triggers=(
            EventTriggered("ET-weighted", sigma=et.sigma, weights=ET_WEIGHTS),)), engine, cache)
        engines.add(used)
        et_scaling[str(ad)]["weighted"] = _et_point(w_stats["ET-weighted"], scn_base)
        _write_json(data / f"paper-alphad-{ad:02d}.json", _summaries(stats))
        sweep[float(ad)] = {n: D.slim(s, keep=0) for n, s in stats.items()}
        sweep_inputs[str(ad)] = {n: D.scheme_inputs(s, rm[n]) for n, s in stats.items()}
        con.print(f"      α_d = {ad}°{' (same system as paper/states: reused)' if name in reused else ''}",
                  highlight=False)
        del stats
    fig_out("min-ave-tracking-error", P.fig_min_ave_tracking_error(sweep))
    fig_out("distribution_TT", P.fig_distribution_TT(sweep[0.0], 0.0))
    fig_out("distribution-TI-changing-formation", P.fig_distribution_TI_changing_formation(sweep))
    log.done()

    # 3. deep fade --------------------------------------------------------------------------------
    cfg_fade = read_config(resolve_scenario("paper/deep-fade"))
    scn_fade = replace(cfg_fade.build(runs=plan.runs), sample_paths=plan.runs)
    fades = scn_fade.channel.fades
    log.start(f"fig:comp_alpha_L — paper/deep-fade (fade {', '.join(f'{a:g}–{a + d:g} s' for a, d in fades)}), "
              f"{plan.runs} runs")
    st_fade, used = _simulate(scn_fade, engine, cache)
    engines.add(used)
    rm_fade = {n: D.run_metrics(s, scn_fade.model.setpoint) for n, s in st_fade.items()}
    fade_plot = {n: D.slim(s, keep=None, stride=10) for n, s in st_fade.items() if n in (*ST_SCHEMES, "ET")}
    fig_out("comp_alpha_L", P.fig_comp_alpha_L(fade_plot, scn_fade.model.setpoint, fades))
    _write_json(data / "paper-deep-fade.json", _summaries(st_fade))
    fade_inputs = {n: D.fade_inputs(s, rm_fade[n]) for n, s in st_fade.items()}
    quantizer["paper/deep-fade"] = {n: D.quantizer_summary(s, rm_fade[n]) for n, s in st_fade.items()}
    del st_fade, fade_plot
    log.done()

    # 4. SD-EBB check ------------------------------------------------------------------------------
    log.start("SD-EBB check — paper's h, γ vs the exact and sampled E[2^-R] of the Gilbert–Elliott chain")
    sd = next(t.sdebb for t in scn_states.triggers if getattr(t, "G", None) == "sdebb")
    ch = scn_states.channel
    Ls, As = float(setpoint[0]), float(np.degrees(setpoint[1]))
    grid = SC.check_grid(sd, ch, np.linspace(0.5, 20.0, plan.grid_L), np.linspace(-80.0, 80.0, plan.grid_alpha))
    line = SC.check_line(sd, ch, As, np.linspace(0.5, 20.0, 200), (1.0, 2.0, Ls, 8.0, 15.0), plan.sdebb_samples,
                         seed=scn_states.seed)
    L0, a0 = float(model.initial_state()[0]), float(np.degrees(model.initial_state()[1]))
    fig_out("sdebb-check", P.fig_sdebb_check(grid, line, marks=[(Ls, As, "set-point"), (L0, a0, "x(0)")]))
    sdebb = {
        "setpoint": SC.check_point(sd, ch, Ls, As),
        "x0": SC.check_point(sd, ch, L0, a0),
        "grid": {"L_range": [0.5, 20.0], "alpha_deg_range": [-80.0, 80.0], "points": int(grid["G_sdebb"].size),
                 "bound_violated_fraction": float(1 - grid["bound_holds"].mean()),
                 "ebb_inequality_violated_fraction": float(1 - grid["ebb_holds"].mean())},
        "sampled": line["sampled"],
    }
    log.done(f"(G_sdebb(set-point) = {sdebb['setpoint']['G_sdebb']:.3g}, "
             f"exact = {sdebb['setpoint']['G_prefix']:.3g})")

    # 5. trade-off ------------------------------------------------------------------------------
    scn_trade, meta = _tradeoff_scenario(replace(scn_states, sample_paths=0), plan)
    log.start(f"trade-off — paper/states with {len(scn_trade.triggers)} parameter values, {plan.runs} runs each")
    points, used = _tradeoff_points(scn_trade, meta, engine, cache=cache)
    engines.add(used)
    # ET's σ points again with the decoder box bounded by the antenna range (docs/decisions.md#antenna-bound)
    bounded = replace(scn_trade, quantizer=replace(scn_trade.quantizer, bound="antenna"),
                      triggers=tuple(t for t in scn_trade.triggers if meta[t.name][2] == "event"))
    more, used = _tradeoff_points(bounded, meta, engine, bound="antenna", cache=cache)
    engines.add(used)
    points += more
    # the bounded ET is its own line in the figure (kind None: a style of its own, not ET's)
    fig_out("tradeoff", P.fig_tradeoff([p if p["bound"] == "none" else
                                        {**p, "family": f"{p['family']}, antenna bound", "kind": None}
                                        for p in points]))
    _write_json(data / "tradeoff.json", points)
    log.done()

    # 6. claims ---------------------------------------------------------------------------------
    log.start("claims C1–C8")
    inputs = {
        "setpoint": {"L": float(setpoint[0]), "alpha_deg": float(np.degrees(setpoint[1]))},
        "states": {n: D.states_inputs(states_slim[n], rm_states[n]) for n in states_slim},
        "alphad": sweep_inputs,
        "deep_fade": fade_inputs,
        "design": A.design_inputs(scn_states),
        "arguments": {"floor": A.floor_argument(sd, ch, np.linspace(0.5, 20.0, plan.grid_L),
                                                np.linspace(-80.0, 80.0, plan.grid_alpha),
                                                {"x(0)": (L0, a0), "set-point": (Ls, As)}),
                      "c0": A.c0_argument(scn_states)},
    }
    verdicts = C.evaluate_claims(inputs, ST_SCHEMES, "ET")
    findings = C.evaluate_findings(inputs, ST_SCHEMES, "ET")
    # C8: every `vnsim robots` summary under DIR/robots (robots/robots_summary.json and robots/*/…, one per seed)
    robots = []
    for robots_path in sorted((out / "robots").glob("**/robots_summary.json")):
        try:
            robots.append(json.loads(robots_path.read_text()))
        except (OSError, json.JSONDecodeError) as exc:
            con.print(f"      [yellow]cannot read {robots_path}: {exc}; left out of C8[/]")
    verdicts.append(C.claim_c8(robots if robots else None))
    log.done(", ".join(f"{v.id}/{v.scheme}: {v.verdict}" for v in verdicts))

    # 7. report -------------------------------------------------------------------------------
    from vnsim.experiments.reproduce.report import write_report

    log.start("report.md, report.html, claims.json")
    total = time.perf_counter() - t_all
    engine_used = "+".join(sorted(engines))
    doc = {
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "command": "vnsim " + " ".join(sys.argv[1:]) if sys.argv and sys.argv[0].endswith("vnsim")
                   else f"vnsim reproduce --out {out}" + (f" --runs {runs}" if runs else "")
                   + (" --quick" if quick else "") + f" --engine {engine}",
        "runs": plan.runs, "quick": quick, "horizon_s": scn_states.horizon, "dt_s": scn_states.dt,
        "engine_requested": engine, "engine_used": engine_used,
        "sweeps": {"c_factors": list(plan.c_factors), "sigmas": list(plan.sigmas), "periods_s": list(plan.periods)},
        "reused": reused,
        "claims": [v.to_dict() for v in verdicts],
        "rules": C.RULES,
        "rule_history": {k: C.rule_history(k) for k in C.RULE_HISTORY},
        "rule_fixed": {k: C.rule_fixed(k) for k in C.RULE_HISTORY},
        "first_table": C.FIRST_TABLE,
        "findings": [f.to_dict() for f in findings],
        "finding_rules": C.FINDING_RULES,
        "all_runs": C.ALL_RUNS,
        "tradeoff_notes": C.tradeoff_notes(points),
        "et_scaling": {"weights": list(ET_WEIGHTS), "alphad": et_scaling,
                       "notes": C.et_scaling_notes(points, et_scaling, ET_WEIGHTS, scn_states)},
        "sdebb": sdebb,
        "tradeoff": points,
        "quantizer": quantizer,
        "figures": files,
        "timings_s": {**log.times, "total": total},
        "inputs": inputs,
    }
    _write_json(out / "claims.json", doc)
    write_report(out, doc, scenario=scn_states, fade_scenario=scn_fade, sweep=sweep, states=states_slim,
                 figure_titles=FIGURES)
    log.done()
    import shutil

    shutil.rmtree(cache, ignore_errors=True)
    con.print(f"[bold]reproduction finished in {time.perf_counter() - t_all:.0f} s[/] → {out}/report.html",
              highlight=False)
    return doc
