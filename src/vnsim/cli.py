"""Command line: ``vnsim run | sweep | scenarios | design | reproduce | robots`` (SPEC 9, 10)."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Optional

import numpy as np
import typer
from rich.markup import escape
from rich.table import Table

from vnsim import api
from vnsim.terminal import console, err_console, fail, warn  # noqa: F401 (err_console: used by commands)
from vnsim.config import MAX_RUNS, ConfigError, bundled_dir, bundled_scenarios, read_config

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Self-triggered vehicular networked systems over state-dependent bursty fading channels.")
def _load(scenario: str, runs: Optional[int] = None, overrides: Optional[dict] = None):
    """The scenario (with its ``.config``); bad input exits 2 with the one-line message."""
    try:
        scn = api.load_scenario(scenario, runs=runs, overrides=overrides)
    except ConfigError as exc:
        fail(str(exc))
    for msg in scn.config.likely_mistakes() if scn.config is not None else ():
        warn(msg)
    return scn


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
    out: str = typer.Option(..., "--out", help="Output directory (created; refused if it holds results)."),
    runs: Optional[int] = typer.Option(None, "--runs", min=1, max=MAX_RUNS, help="Override [scenario] runs."),
    engine: str = typer.Option("auto", "--engine",
                               help="auto (fast where it runs the scenario, default), fast (compiled) or "
                                    "reference (readable)."),
    chunk: Optional[int] = typer.Option(None, "--chunk", min=1,
                                        help="Paths per chunk (default: about 1 s of work; results do not depend on it)."),
    force: bool = typer.Option(False, "--force", help="Replace the results already in OUT."),
    ci_target: Optional[list[str]] = typer.Option(
        None, "--ci-target", help="METRIC=HALFWIDTH (repeatable), e.g. tracking_error.alpha_deg=0.05: run each "
        "scheme in blocks of --runs paths until every 95% CI half-width is at most its target (README).",
        show_default=False),
    max_runs: Optional[int] = typer.Option(None, "--max-runs", min=1, max=MAX_RUNS,
                                           help="With --ci-target: the most runs per scheme (default 100000)."),
):
    """Run every trigger of SCENARIO and write summary.json, manifest.json and sample paths to OUT.

    Exit status: 0 done; 2 bad input; 3 done, but the quantizer saturated (a warning names the
    scheme and the count); 130 interrupted by Ctrl-C, 143 by SIGTERM (what finished is
    written, marked partial); 1 writing failed (OUT is left as it was).
    """
    from vnsim import interrupts
    from vnsim.resultdir import OutDirError, ResultDir, ResultWriteError
    from vnsim.results import RESULT_FILES
    from vnsim.results import preload as preload_writer

    if engine not in api.ENGINES:
        fail(f"--engine: unknown value {engine!r}; allowed: {', '.join(map(repr, api.ENGINES))}")
    scn = _load(scenario, runs)
    try:
        _, used = api.choose_engine(scn, engine)
    except api.EngineError as exc:
        fail(f"--engine: {exc}")
    from vnsim.engine import memory

    try:  # refused before anything is written (issue 11, case 4)
        memory.check(scn, used)
    except memory.MemoryBudgetError as exc:
        fail(f"{scenario}: {exc}")
    targets = None
    if ci_target:
        from vnsim.ci_target import check_targets, parse_cli

        try:
            targets = check_targets(scn, parse_cli(ci_target))
        except ValueError as exc:
            fail(str(exc).replace("ci_target:", "--ci-target:", 1))
    elif max_runs is not None:
        fail("--max-runs: only with --ci-target (without it every scheme runs --runs paths)")
    # the result directory is a transaction opened before any work: a bad, busy or occupied
    # --out is refused now, not after the simulation (see vnsim.resultdir)
    try:
        tx = ResultDir(out, RESULT_FILES, force=force)
        tx.open()
    except OutDirError as exc:
        fail(str(exc))
    preload_writer()  # the writer's imports now, not between an interrupt and the exit
    t0 = time.perf_counter()
    try:
        with interrupts.graceful_stop():  # SIGTERM = Ctrl-C: stop between chunks, keep what finished
            res = simulate(scn, engine, chunk, progress=True, ci_target=targets, max_runs=max_runs)
            partial = res.partial
            if not res:
                fail("interrupted before any run finished; nothing written", interrupts.exit_status())
            try:
                doc = res.save(tx)
            except ResultWriteError as exc:
                fail(str(exc), 1)
            except KeyboardInterrupt:  # a second signal while writing: abandon the set
                fail(f"interrupted while writing; nothing written to {out!r}", interrupts.exit_status())
    finally:
        tx.close()
    print_summary(doc)
    for name, s in doc["schemes"].items():
        ct = s.get("ci_target")
        if ct:
            console.print(f"{name}: {ct['runs_used']} runs; " + ", ".join(
                f"{k} ±{_fmt(ct['half_width'][k])} ({'met' if ct['met'][k] else 'NOT met'}, target {v:g})"
                for k, v in ct["targets"].items()), highlight=False)
    console.print(f"wrote {tx.path}/summary.json, manifest.json, samples.parquet, transmissions.parquet, "
                  f"envelopes.parquet, stability.parquet, _complete.json ({'partial' if partial else 'complete'}, run "
                  f"{doc['run_id']}) in {time.perf_counter() - t0:.1f} s", highlight=False)
    saturated = {name: s["saturations"] for name, s in doc["schemes"].items() if s["saturations"]}
    for name, n in saturated.items():  # SPEC 3.2: must never happen with an honest bound; scripts must notice
        warn(f"scheme {name!r}: the quantizer saturated {n} time{'s' if n != 1 else ''} "
             f"(state outside the box; see 'saturations' in summary.json)")
    if partial or interrupts.requested() is not None:
        raise typer.Exit(interrupts.exit_status())
    if saturated:
        raise typer.Exit(3)


def _kinds_table() -> Table:
    """Every model, channel and trigger kind a scenario file can name (from :mod:`vnsim.registry`)."""
    from vnsim import registry

    t = Table(title="kinds a scenario file can name")
    for col in ("table", "tag", "block", "keys", "description"):
        t.add_column(col)
    for k in registry.kinds():
        tag_key = registry.FAMILIES[k.family][1]
        t.add_row(escape(f"[{k.table}]" if k.family != "trigger" else "[[trigger]]"), f'{tag_key} = "{k.tag}"',
                  k.block.__name__, escape(", ".join(k.keys)), escape(k.description))
    return t


@app.command()
def scenarios(
    kinds: bool = typer.Option(False, "--kinds", help="Also list the model, channel and trigger kinds "
                                                      "(TOML tag, block, keys)."),
):
    """List the bundled scenarios (and, with --kinds, every kind a scenario file can name)."""
    t = Table(title=f"bundled scenarios ({bundled_dir()})")
    t.add_column("name")
    t.add_column("description")
    for p in bundled_scenarios():
        name = str(p.relative_to(bundled_dir()).with_suffix(""))
        try:
            desc = read_config(p).scenario.description
        except ConfigError as exc:
            desc = f"[red]invalid: {escape(str(exc))}[/]"
        else:
            desc = escape(desc)
        t.add_row(name, desc)
    console.print(t)
    if kinds:
        console.print(_kinds_table())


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
    runs: Optional[int] = typer.Option(None, "--runs", min=1, max=MAX_RUNS,
                                       help="Runs per scenario (default 100, as the paper)."),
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


@app.command()
def sweep(
    sweep_file: str = typer.Argument(..., help="Sweep TOML file ([sweep] base, runs, block, mode; [[axis]] key, values)."),
    out: str = typer.Option(..., "--out", help="Sweep directory (created; rerun the same command to continue)."),
    executor: str = typer.Option("local", "--executor", help="local (process pool, default) or dask."),
    workers: Optional[int] = typer.Option(None, "--workers", min=1, help="Worker processes (default: the cores)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Address of a running dask scheduler."),
    resume: bool = typer.Option(False, "--resume", help="Continue the sweep in OUT (an error if there is none)."),
    force: bool = typer.Option(False, "--force", help="Replace a different sweep in OUT."),
    engine: str = typer.Option("auto", "--engine", help="auto (default), fast or reference."),
):
    """Run a parameter sweep: every point x trigger x block of paths is one task; results.parquet, sweep.json.

    Exit status: 0 done; 2 bad input; 1 some tasks failed (the failed points are named) or
    writing failed; 130 interrupted by Ctrl-C, 143 by SIGTERM (finished tasks are kept: rerun
    the same command to continue).
    """
    from vnsim import interrupts
    from vnsim.experiments import sweep as sw
    from vnsim.resultdir import OutDirError

    if executor not in sw.EXECUTORS:
        fail(f"--executor: unknown value {executor!r}; allowed: {', '.join(map(repr, sw.EXECUTORS))}")
    if scheduler and executor != "dask":
        fail("--scheduler: only with --executor dask")
    if engine not in api.ENGINES:
        fail(f"--engine: unknown value {engine!r}; allowed: {', '.join(map(repr, api.ENGINES))}")
    try:
        spec = sw.read_sweep(sweep_file, engine=engine)
    except ConfigError as exc:
        fail(str(exc))
    except KeyboardInterrupt:  # planning (validating every point) can take a while: one line, not silence
        fail("interrupted while planning the sweep; nothing written", 130)
    if executor == "dask":
        try:
            import dask.distributed  # noqa: F401
        except ImportError:
            fail("--executor dask: needs the extra: pip install 'vnsim[dist]'")
    n_tasks = len(spec.tasks)
    console.print(f"sweep {spec.file.sweep.name!r}: {len(spec.points)} points, {n_tasks} tasks "
                  f"({executor} executor)", highlight=False)
    try:
        with interrupts.graceful_stop():
            res = sw.run_sweep(spec, out, executor=executor, workers=workers, scheduler=scheduler, resume=resume,
                               force=force, progress=True)
    except OutDirError as exc:
        fail(str(exc))
    except OSError as exc:
        fail(f"sweep into {out!r}: writing failed: {exc.strerror or exc}; finished tasks are kept, "
             "rerun the same command to continue", 1)
    except KeyboardInterrupt:  # before the first task was started, or a second signal while writing
        fail("interrupted; finished tasks are kept, rerun the same command to continue",
             interrupts.exit_status())
    console.print(f"{res.status}: {res.reused} tasks reused, {res.computed} computed, {len(res.failed)} failed, "
                  f"of {res.tasks}; {res.wall_s:.1f} s wall, {res.task_s:.1f} s in tasks; wrote {res.out}/sweep.json, "
                  f"results.parquet", highlight=False)
    if res.status == "interrupted":
        err_console.print(f"interrupted: {len(res.incomplete_points)} points not complete; rerun the same command "
                          "to continue", highlight=False)
        raise typer.Exit(interrupts.exit_status())
    if res.failed:
        pts = sorted({f["point"] for f in res.failed})
        labels = "; ".join(f"point {i} ({spec.points[i].label()})" for i in pts)
        fail(f"{len(res.failed)} task(s) failed, at {len(pts)} point(s): {labels} (see sweep.json)", 1)


def _register_robots():
    try:
        from vnsim.experiments.robots.cli import robots_command
    except ImportError:
        return
    app.command("robots", help="Two Pioneer 3-DX robots on a road with a sharp curve (MuJoCo).")(robots_command)


_register_robots()


def _register_live():
    from vnsim.live.cli import live_command, live_node_command

    app.command("live", help="One path with the vehicle, the channel and the controller as processes over "
                             "UDP (README: Live mode).")(live_command)
    app.command("live-node", help="One node of vnsim live alone (vehicle, channel or controller).")(
        live_node_command)


_register_live()

if __name__ == "__main__":  # pragma: no cover
    from vnsim.__main__ import main

    sys.exit(main())
