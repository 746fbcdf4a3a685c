"""Command line: ``vnsim run | scenarios | design | reproduce | robots`` (SPEC 9)."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Optional

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from vnsim import api
from vnsim.config import ConfigError, bundled_dir, bundled_scenarios, read_config

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Self-triggered vehicular networked systems over state-dependent bursty fading channels.")
# wide tables when output is piped (rich would fall back to 80 columns)
console = Console(width=None if sys.stdout.isatty() else 160)
err_console = Console(stderr=True, width=None if sys.stderr.isatty() else 160)


def fail(msg: str, code: int = 2):
    """One clear line on stderr and exit status 2 (SPEC 9: bad input)."""
    err_console.print(f"[bold red]error:[/] {msg}", highlight=False, soft_wrap=True)
    raise typer.Exit(code)


def _load(scenario: str, runs: Optional[int] = None, overrides: Optional[dict] = None):
    """The scenario (with its ``.config``); bad input exits 2 with the one-line message."""
    try:
        return api.load_scenario(scenario, runs=runs, overrides=overrides)
    except ConfigError as exc:
        fail(str(exc))


def _check_out(out: Path):
    if out.exists() and not out.is_dir():
        fail(f"--out {str(out)!r} exists and is not a directory")
    parent = out if out.exists() else next((p for p in out.parents if p.exists()), Path("."))
    import os

    if not os.access(parent, os.W_OK):
        fail(f"--out {str(out)!r}: cannot write in {str(parent)!r}")


#: The library's simulate (a module attribute, so a test can wrap it with an ``on_chunk`` hook).
simulate = api.simulate


def _fmt(v, spec=".4g"):
    return "—" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, spec)


def print_summary(doc: dict):
    t = Table(title=f"{doc['scenario']}  ({doc['engine']} engine{', PARTIAL' if doc['partial'] else ''})")
    for col in ("scheme", "runs", "failed", "sat.", "tx/run", "T_min (s)", "T_mean (s)", "<10 ms",
                "R mean", "err L (m)", "err α (°)", "outside Ω (s)"):
        t.add_column(col, justify="right" if col != "scheme" else "left")
    for name, s in doc["schemes"].items():
        te = s["tracking_error"]
        t.add_row(name, str(s["runs"]), str(s["failed_runs"]), str(s["saturations"]),
                  _fmt(s["transmissions_per_run"], ".1f"), _fmt(s["interval"]["min"]), _fmt(s["interval"]["mean"]),
                  _fmt(s["interval"]["frac_below_10ms"], ".1%"), _fmt(s["received_mean"], ".2f"),
                  _fmt(te.get("L")), _fmt(te.get("alpha_deg")), _fmt(s["time_outside_omega"]))
    console.print(t)


@app.command()
def run(
    scenario: str = typer.Argument(..., help="Scenario TOML file, or a bundled name such as paper/states."),
    out: Path = typer.Option(..., "--out", help="Output directory (created)."),
    runs: Optional[int] = typer.Option(None, "--runs", min=1, help="Override [scenario] runs."),
    engine: str = typer.Option("auto", "--engine",
                               help="auto (fast where it runs the scenario, default), fast (compiled) or "
                                    "reference (readable)."),
    chunk: Optional[int] = typer.Option(None, "--chunk", min=1, help="Paths per chunk (results do not depend on it)."),
):
    """Run every trigger of SCENARIO and write summary.json, manifest.json and sample paths to OUT."""
    if engine not in api.ENGINES:
        fail(f"--engine: unknown value {engine!r}; allowed: {', '.join(map(repr, api.ENGINES))}")
    scn = _load(scenario, runs)
    _check_out(out)
    try:
        api.choose_engine(scn, engine)
    except api.EngineError as exc:
        fail(f"--engine: {exc}")
    t0 = time.perf_counter()
    res = simulate(scn, engine, chunk, progress=True)
    partial = res.partial
    if not res:
        fail("interrupted before any run finished; nothing written", 130)
    doc = res.save(out)
    print_summary(doc)
    console.print(f"wrote {out}/summary.json, manifest.json, samples.parquet, transmissions.parquet, "
                  f"envelopes.parquet in {time.perf_counter() - t0:.1f} s", highlight=False)
    if partial:
        raise typer.Exit(130)


@app.command()
def scenarios():
    """List the bundled scenarios."""
    t = Table(title=f"bundled scenarios ({bundled_dir()})")
    t.add_column("name")
    t.add_column("description")
    for p in bundled_scenarios():
        name = str(p.relative_to(bundled_dir()).with_suffix(""))
        try:
            desc = read_config(p).scenario.description
        except ConfigError as exc:
            desc = f"[red]invalid: {exc}[/]"
        t.add_row(name, desc)
    console.print(t)


@app.command()
def design(
    scenario: str = typer.Argument(..., help="Scenario TOML file, or a bundled name."),
    calibrate_c: Optional[float] = typer.Option(None, "--calibrate-c", min=1e-9,
                                                help="Solve for the margin c that makes the first interval equal T (s)."),
):
    """Design quantities of each self-triggered trigger: G, T, Ω_x and the SD-EBB check at x(0) and the set-point."""
    from vnsim.theory import calibrate_c as calib
    from vnsim.theory import check_sdebb, exact_G
    from vnsim.triggers import SelfTriggered

    scn = _load(scenario)
    m, ch = scn.model, scn.channel
    x0 = m.initial_state()[None, :]
    L0, a0 = (float(v[0]) for v in m.channel_state(x0))
    if tuple(m.output_names[:2]) == ("L", "alpha"):
        Ls, As = (float(v) for v in m.setpoint[:2])
    else:
        Ls, As = (float(v[0]) for v in m.channel_state(m.setpoint[None, :]))
    sts = [t for t in scn.triggers if isinstance(t, SelfTriggered)]
    if not sts:
        fail(f"{scenario}: no self-triggered trigger (kind = \"self\") to design")
    t = Table(title=f"design: {scn.name}   x(0): L={L0:.3g} m, α={np.degrees(a0):.3g}°   "
                    f"set-point: L={Ls:.3g} m, α={np.degrees(As):.3g}°")
    for col in ("trigger", "G", "L_e", "ρ", "c", "state", "G(x)", "exact E[2^-R]", "SD-EBB bound",
                "in Ω_x", "T(x) (s)"):
        t.add_column(col)
    for tr in sts:
        for label, (L, a) in (("x(0)", (L0, a0)), ("set-point", (Ls, As))):
            G = float(tr.G_value(ch, np.array([L]), np.array([a]))[0])
            tn, outside = tr.schedule(ch, np.zeros(1), np.array([L]), np.array([a]))
            chk = check_sdebb(tr.sdebb, ch, L, a)
            t.add_row(tr.name, tr.G, f"{tr.L_e:.4g}", f"{tr.rho:.4g}", f"{tr.c:.4g}", label, f"{G:.4g}",
                      f"{float(exact_G(ch, L, a)):.4g}",
                      "holds" if chk.holds else f"VIOLATED (G_sdebb={float(chk.G_sdebb[0]):.3g})",
                      "no" if outside[0] else "yes", f"{float(tn[0]):.4g}")
    console.print(t)
    if calibrate_c is not None:
        c_tab = Table(title=f"margin c for a first interval of {calibrate_c} s at x(0)")
        c_tab.add_column("trigger")
        c_tab.add_column("G(x(0))")
        c_tab.add_column("c")
        for tr in sts:
            G0 = float(tr.G_value(ch, np.array([L0]), np.array([a0]))[0])
            try:
                c = calib(G0, tr.L_e, tr.rho, calibrate_c)
            except ValueError as exc:
                fail(f"--calibrate-c {calibrate_c}: trigger {tr.name!r}: {exc}")
            c_tab.add_row(tr.name, f"{G0:.6g}", f"{c:.6g}")
        console.print(c_tab)


@app.command()
def reproduce(
    out: Path = typer.Option(..., "--out", help="Output directory for figures and the report."),
    runs: Optional[int] = typer.Option(None, "--runs", min=1, help="Runs per scenario (default 100, as the paper)."),
    quick: bool = typer.Option(False, "--quick", help="Few runs, short sweeps (for CI)."),
    engine: str = typer.Option("auto", "--engine", help="auto (default), fast or reference."),
):
    """Regenerate every figure of the paper and the claims report (report.md, report.html)."""
    try:
        from vnsim.experiments.reproduce import reproduce as do_reproduce
    except ImportError as exc:  # pragma: no cover - during development only
        fail(f"reproduction is not available: {exc}")
    if engine not in api.ENGINES:
        fail(f"--engine: unknown value {engine!r}; allowed: {', '.join(map(repr, api.ENGINES))}")
    _check_out(out)
    do_reproduce(out=out, runs=runs, quick=quick, engine=engine)


def _register_robots():
    try:
        from vnsim.experiments.robots.cli import robots_command
    except ImportError:
        return
    app.command("robots", help="Two Pioneer 3-DX robots on a road with a sharp curve (MuJoCo).")(robots_command)


_register_robots()

if __name__ == "__main__":  # pragma: no cover
    app()
