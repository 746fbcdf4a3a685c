"""Command line: ``vnsim run | sweep | scenarios | design | reproduce | robots | learn``
(docs/semantics.md#user-contract).

The library (numpy, the configuration's pydantic schemas, the engines) is imported by the
commands that use it, not here: ``vnsim --help``, ``--version`` and a mistyped option answer
without it (tests/test_startup.py).
"""

from __future__ import annotations

import math
import re
import sys
import time
from pathlib import Path
from typing import Optional

import typer
from rich.markup import escape
from rich.table import Table

from vnsim.limits import MAX_DEPTH, MAX_RUNS
from vnsim.terminal import console, err_console, fail, warn  # noqa: F401 (err_console: used by commands)

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False, rich_markup_mode=None,
                  help="Self-triggered vehicular networked systems over state-dependent bursty fading channels.")
def _version_callback(value: bool):
    if value:
        from vnsim import __version__

        console.print(f"vnsim {__version__}", highlight=False)
        raise typer.Exit()


@app.callback()
def _main(version: bool = typer.Option(False, "--version", callback=_version_callback, is_eager=True,
                                       help="Print the version of vnsim and exit.")):
    """Self-triggered vehicular networked systems over state-dependent bursty fading channels."""


#: ``--set`` and ``--seed`` of run, sweep and design (one help text for the three).
SET_HELP = ("KEY=VALUE (repeatable): set a scenario key before validation, as the API's overrides do: "
            "a dotted key (vehicle.alphad_deg=30, trigger.ET.sigma=0.2, channel.model=ideal); VALUE is read "
            "as a TOML value (30, 0.2, true, [1, 2], \"text\"), else as text.")
SEED_HELP = "Set [scenario] seed (the same as --set scenario.seed=N)."


def parse_sets(items: Optional[list[str]], seed: Optional[int] = None) -> dict:
    """The overrides of ``--set KEY=VALUE`` items and ``--seed`` (VALUE a TOML value, else text)."""
    import tomllib

    out: dict = {}
    for item in items or ():
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key:
            fail(f"--set {item!r}: expected KEY=VALUE, e.g. --set vehicle.alphad_deg=30")
        if _nesting(raw) > MAX_DEPTH:  # tomllib recurses per level: RecursionError past a few hundred
            fail(f"--set {key}: VALUE nested deeper than {MAX_DEPTH} levels (arrays and inline tables); "
                 f"at most {MAX_DEPTH} allowed")
        try:
            value = tomllib.loads(f"v = {raw.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw.strip()  # a bare word: channel.model=ideal
        out[key] = value
    if seed is not None:
        out["scenario.seed"] = seed
    return out


def _nesting(text: str) -> int:
    """The deepest nesting of ``[`` and ``{`` in ``text`` outside quoted strings (linear, no parsing)."""
    depth = most = 0
    quote = None
    for c in text:
        if quote:
            quote = None if c == quote else quote
        elif c in "\"'":
            quote = c
        elif c in "[{":
            depth += 1
            most = max(most, depth)
        elif c in "]}":
            depth = max(depth - 1, 0)
    return most


def _load(scenario: str, runs: Optional[int] = None, overrides: Optional[dict] = None):
    """The scenario (with its ``.config``); bad input exits 2 with the one-line message."""
    from vnsim import api
    from vnsim.config import ConfigError

    _announce_compiles()
    try:
        scn = api.load_scenario(scenario, runs=runs, overrides=overrides)
    except ConfigError as exc:
        # a key that --set put there is not in the file: say where it came from
        culprit = next((k for k in (overrides or {}) if re.search(rf"[.\]]{re.escape(k.split('.')[-1])}: ", str(exc))
                        or str(exc).split(": ")[1:2] == [k.split(".")[0]]), None)
        fail(str(exc) + (f" (set by --set {culprit}=...)" if culprit and "override" not in str(exc) else ""))
    for msg in scn.config.likely_mistakes() if scn.config is not None else ():
        warn(msg)
    return scn


def _announce_compiles():
    """One line on stderr before a kernel compiles, on a terminal or not (logs, CI, a cluster job)."""
    from vnsim.engine import fast

    fast.COMPILE_NOTICE = lambda msg: err_console.print(escape(msg), highlight=False, soft_wrap=True)


def _check_engine(engine: str):
    """Exit 2 with the one line for an ``--engine`` that is not one of :data:`vnsim.api.ENGINES`."""
    from vnsim import api

    if engine not in api.ENGINES:
        fail(f"--engine: unknown value {engine!r}; allowed: {', '.join(map(repr, api.ENGINES))}")


def _check_out(out: Path):
    if out.exists() and not out.is_dir():
        fail(f"--out {str(out)!r} exists and is not a directory")
    parent = out if out.exists() else next((p for p in out.parents if p.exists()), Path("."))
    import os

    if not os.access(parent, os.W_OK):
        fail(f"--out {str(out)!r}: cannot write in {str(parent)!r}")


def simulate(*args, **kwargs):
    """:func:`vnsim.api.simulate`, called as this module's attribute (a test wraps it with an ``on_chunk`` hook)."""
    from vnsim import api

    return api.simulate(*args, **kwargs)


def _fmt(v, spec=".4g"):
    return "—" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def _spacing_cell(emax) -> str:
    """``e_1 / e_last / worst (i)`` of the mean max |e_i| per follower (all of them: summary.json)."""
    import numpy as np

    v = [np.nan if x is None else float(x) for x in emax]
    if not v or all(np.isnan(v)):
        return "—"
    i = int(np.nanargmax(v))
    return f"{_fmt(v[0], '.3f')} / {_fmt(v[-1], '.3f')} / {_fmt(v[i], '.3f')} ({i + 1})"


def _platoon_table(doc: dict) -> Table:
    """The console table of a platoon: its own columns (``summary.json``'s ``"platoon"`` block)."""
    import numpy as np

    t = Table(title=f"{doc['scenario']}  ({doc['engine']} engine{', PARTIAL' if doc['partial'] else ''})")
    for col in ("scheme", "runs", "failed", "sat.", "tx/s per link", "T_min (s)", "<10 ms",
                "max|e_i| (m): e_1 / last / worst (i)", "SS ratio ∞", "SS ratio L2", "min gap (m)", "collisions"):
        t.add_column(col, justify="right" if col != "scheme" else "left")
    for name, s in doc["schemes"].items():
        p = s["platoon"]
        rates = [v["transmissions_per_s"] for v in p["links"].values() if v["transmissions_per_s"] is not None]
        t.add_row(name, str(s["runs"]), str(s["failed_runs"]), str(s["saturations"]),
                  _fmt(float(np.mean(rates)) if rates else None, ".1f"), _fmt(s["interval"]["min"]),
                  _fmt(s["interval"]["frac_below_10ms"], ".1%"),
                  _spacing_cell(p["max_spacing_error"]),
                  _fmt(p["string_stability_inf"], ".3f"), _fmt(p["string_stability_l2"], ".3f"),
                  _fmt(p["min_gap"], ".2f"), str(p["collisions"]))
    return t


def print_summary(doc: dict):
    if all("platoon" in s for s in doc["schemes"].values()) and doc["schemes"]:
        console.print(_platoon_table(doc))
        return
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
        "scheme in two stages (Stein): a pilot of --runs paths sizes a second stage, whose 95% CI is reported (README).",
        show_default=False),
    max_runs: Optional[int] = typer.Option(None, "--max-runs", min=1, max=MAX_RUNS,
                                           help="With --ci-target: the most runs per scheme (default 100000)."),
    set_: Optional[list[str]] = typer.Option(None, "--set", metavar="KEY=VALUE", help=SET_HELP, show_default=False),
    seed: Optional[int] = typer.Option(None, "--seed", min=0, metavar="N", help=SEED_HELP),
    plot: bool = typer.Option(True, "--plot/--no-plot",
                              help="Draw OUT/summary.png (the default; the same as vnsim plot OUT). --plot is kept "
                                   "for older commands and does nothing more; --no-plot skips the figure."),
):
    """Run every trigger of SCENARIO and write summary.json, manifest.json, sample paths and summary.png to OUT.

    Exit status: 0 done; 2 bad input; 3 done, but the quantizer saturated (a warning names the
    scheme and the count); 130 interrupted by Ctrl-C, 143 by SIGTERM (what finished is
    written, marked partial); 1 writing failed (OUT is left as it was).
    """
    from vnsim import api, interrupts
    from vnsim.resultdir import OutDirError, ResultDir, ResultWriteError
    from vnsim.results import RESULT_FILES, SUMMARY_PNG
    from vnsim.results import preload as preload_writer

    _check_engine(engine)
    scn = _load(scenario, runs, parse_sets(set_, seed))
    try:
        _, used = api.choose_engine(scn, engine)
    except api.EngineError as exc:
        fail(f"--engine: {exc}")
    from vnsim.engine import memory

    try:  # a run that cannot fit in memory is refused before anything is written
        memory.check_memory(scn, used)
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
        # summary.png is derived: a commit moves the old one out with the old set (none outlives it)
        tx = ResultDir(out, RESULT_FILES, force=force, derived=(SUMMARY_PNG,))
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
        # drawn holding the lock, so that no other commit can come between the set and its figure; not
        # after Ctrl-C or SIGTERM: the stop is answered with the set, without the figure's seconds
        stopped = interrupts.requested() is not None
        png = (_draw(tx.path, res, f"the result set in {out!r} was written (run {doc['run_id']})")
               if plot and not stopped else None)
    finally:
        tx.close()
    print_summary(doc)
    for name, s in doc["schemes"].items():
        ct = s.get("ci_target")
        if ct:
            console.print(f"{name}: {ct['runs_used']} runs ({ct['procedure']}; CI from {ct['interval_runs']}); " + ", ".join(
                f"{k} ±{_fmt(ct['half_width'][k])} ({'met' if ct['met'][k] else 'NOT met'}, target {v:g})"
                for k, v in ct["targets"].items()), highlight=False)
    console.print(f"wrote {tx.path}/{', '.join(RESULT_FILES)}, _complete.json ({'partial' if partial else 'complete'}, "
                  f"run {doc['run_id']}) in {time.perf_counter() - t0:.1f} s", highlight=False)
    if png is not None:
        console.print(f"wrote {png}", highlight=False)
    elif plot and stopped:
        err_console.print(f"summary.png not drawn (interrupted); vnsim plot {out} draws it", highlight=False,
                          soft_wrap=True)
    saturated = {name: s["saturations"] for name, s in doc["schemes"].items() if s["saturations"]}
    # never with an honest bound (docs/semantics.md#quantizer); scripts must notice
    for name, n in saturated.items():
        warn(f"scheme {name!r}: the quantizer saturated {n} time{'s' if n != 1 else ''} "
             f"(state outside the box; see 'saturations' in summary.json)")
    if partial or interrupts.requested() is not None:
        raise typer.Exit(interrupts.exit_status())
    if saturated:
        raise typer.Exit(3)


@app.command()
def plot(
    result_dir: str = typer.Argument(..., help="A result directory written by vnsim run (or res.save)."),
):
    """Draw DIR/summary.png from the results in DIR (the figure vnsim run writes unless --no-plot, and res.plot()).

    α–L and unicycles: envelopes of each output with the set-point, the interval histogram and
    transmissions per second over time; platoons: spacing errors per vehicle, max |e_i| against i
    with 95% CIs and the rate per link; linear: the outputs. Exit status: 0 done; 2 not a
    complete result set.
    """
    from vnsim.resultdir import OutDirBusy, OutDirError, held
    from vnsim.results import RESULT_FILES, SUMMARY_PNG, load_result

    try:
        # under the directory's lock, after finishing an interrupted commit: no commit can come
        # between reading the set and writing its figure
        with held(result_dir, (*RESULT_FILES, SUMMARY_PNG), label=result_dir) as p:
            png = _draw(p, load_result(p), f"the result set in {result_dir!r} is unchanged")
    except OutDirBusy as exc:
        fail(f"{exc}; vnsim plot draws a set no run is writing: run it again when that run has finished")
    except OutDirError as exc:
        fail(f"{exc}; summary.png not drawn", 1)
    except ValueError as exc:
        fail(str(exc))
    console.print(f"wrote {png}", highlight=False)


def _draw(out, res, state: str):
    """Write ``out/summary.png`` (atomically); a failure (read-only, disk full) is one line, exit 1."""
    from vnsim.results import write_summary_png

    try:
        return write_summary_png(out, res)
    except OSError as exc:
        fail(f"cannot write {Path(out) / 'summary.png'}: {exc.strerror or exc}; {state}", 1)


def _kinds_table() -> Table:
    """Every model, channel and trigger kind a scenario file can name (from :mod:`vnsim.registry`)."""
    from vnsim import registry

    from vnsim.config import key_doc

    t = Table(title="kinds a scenario file can name (keys: default and unit; required: no default)")
    for col in ("table", "tag", "block", "keys", "description"):
        t.add_column(col)
    for k in registry.kinds():
        tag_key = registry.FAMILIES[k.family][1]
        t.add_row(escape(f"[{k.table}]" if k.family != "trigger" else "[[trigger]]"), f'{tag_key} = "{k.tag}"',
                  k.block.__name__, escape("\n".join(key_doc(k.schema, key) for key in k.keys)), escape(k.description))
    return t


@app.command()
def scenarios(
    kinds: bool = typer.Option(False, "--kinds", help="Also list the model, channel and trigger kinds "
                                                      "(TOML tag, block, keys with defaults and units)."),
    show: Optional[str] = typer.Option(None, "--show", metavar="NAME",
                                       help="Print bundled scenario NAME's TOML (a template: vnsim scenarios "
                                            "--show paper/states > my.toml)."),
):
    """List the bundled scenarios (and, with --kinds, every kind a scenario file can name)."""
    from vnsim.config import ConfigError, bundled_dir, bundled_names, bundled_scenarios, did_you_mean, read_config

    if show is not None:
        name = show.removesuffix(".toml")
        if name not in bundled_names():
            fail(f"--show {show!r}: no bundled scenario of that name (bundled: {', '.join(bundled_names())})"
                 f"{did_you_mean(name, bundled_names())}")
        sys.stdout.write((bundled_dir() / f"{name}.toml").read_text(encoding="utf-8-sig"))
        return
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


def _sdebb_cell(G: str, holds: bool, G_sdebb: float) -> str:
    """The SD-EBB column of ``vnsim design``: a scheme with ``G = "markov"`` does not use the bound."""
    verdict = "holds" if holds else f"VIOLATED (G_sdebb={G_sdebb:.3g})"
    if G != "sdebb":
        return f"not used by this scheme (bound {'holds' if holds else 'violated'} here)"
    return verdict


@app.command()
def design(
    scenario: str = typer.Argument(..., help="Scenario TOML file, or a bundled name."),
    calibrate_c: Optional[float] = typer.Option(None, "--calibrate-c", min=1e-9,
                                                help="Solve for the margin c that makes the first interval equal T (s)."),
    set_: Optional[list[str]] = typer.Option(None, "--set", metavar="KEY=VALUE", help=SET_HELP, show_default=False),
    seed: Optional[int] = typer.Option(None, "--seed", min=0, metavar="N", help=SEED_HELP),
):
    """Design quantities of each self-triggered trigger: G, T, Ω_x and the SD-EBB check at x(0) and the set-point."""
    import numpy as np

    from vnsim.theory import calibrate_c as calib
    from vnsim.theory import check_sdebb, exact_G
    from vnsim.triggers import SelfTriggered

    scn = _load(scenario, overrides=parse_sets(set_, seed))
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
                      _sdebb_cell(tr.G, chk.holds, float(chk.G_sdebb[0])),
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
    _check_engine(engine)
    _check_out(out)
    from vnsim.resultdir import OutDirError

    _announce_compiles()  # its first step compiles the kernels on a first run: say so, not 20 s of silence
    try:
        do_reproduce(out=out, runs=runs, quick=quick, engine=engine)
    except OutDirError as exc:  # a bad --out, or something odd in its fragment cache: one line
        fail(str(exc))


def sweep_line(res) -> str:
    """The closing line of ``vnsim sweep``; the task time is this run's, never that of reused tasks."""
    head = f"{res.status}: {res.reused} tasks reused, {res.computed} computed, {len(res.failed)} failed, of {res.tasks}"
    if not (res.computed or res.failed):
        spent = f"{res.wall_s:.1f} s wall, nothing computed (every task was reused)"
    else:  # the sweep's task time sums every task's recorded time, reused ones included
        spent = (f"{res.wall_s:.1f} s wall, {res.task_s:.1f} s in tasks"
                 + (" (reused ones included)" if res.reused else ""))
    return f"{head}; {spent}; wrote {res.out}/sweep.json, results.parquet"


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
    set_: Optional[list[str]] = typer.Option(
        None, "--set", metavar="KEY=VALUE", show_default=False,
        help=SET_HELP + " Set in the base scenario of every point; an axis key cannot be set."),
    seed: Optional[int] = typer.Option(None, "--seed", min=0, metavar="N", help=SEED_HELP),
):
    """Run a parameter sweep: every point x trigger x block of paths is one task; results.parquet, sweep.json.

    Exit status: 0 done; 2 bad input; 1 some tasks failed (the failed points are named) or
    writing failed; 130 interrupted by Ctrl-C, 143 by SIGTERM (finished tasks are kept: rerun
    the same command to continue).
    """
    from vnsim import interrupts
    from vnsim import sweep as sw
    from vnsim.config import ConfigError
    from vnsim.resultdir import OutDirError
    from vnsim.sweep.executors import SchedulerUnreachable

    if executor not in sw.EXECUTORS:
        fail(f"--executor: unknown value {executor!r}; allowed: {', '.join(map(repr, sw.EXECUTORS))}")
    if scheduler and executor != "dask":
        fail("--scheduler: only with --executor dask")
    _check_engine(engine)
    try:
        spec = sw.read_sweep(sweep_file, engine=engine, overrides=parse_sets(set_, seed))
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
            from vnsim import progress as prog

            how = prog.mode(True)  # off a terminal the sweep's bar is silent: plain lines instead
            lines = prog.PlainProgress("sweep tasks", n_tasks) if how == "lines" else None
            res = sw.run_sweep(spec, out, executor=executor, workers=workers, scheduler=scheduler, resume=resume,
                               force=force, progress=how == "bar",
                               on_task=(lambda task, err: lines.advance(1)) if lines is not None else None)
            if lines is not None:
                lines.close()
    except (OutDirError, SchedulerUnreachable) as exc:
        fail(str(exc))
    except OSError as exc:
        fail(f"sweep into {out!r}: writing failed: {exc.strerror or exc}; finished tasks are kept, "
             "rerun the same command to continue", 1)
    except KeyboardInterrupt:  # before the first task was started, or a second signal while writing
        fail("interrupted; finished tasks are kept, rerun the same command to continue",
             interrupts.exit_status())
    console.print(sweep_line(res), highlight=False)
    if res.status == "interrupted":
        err_console.print(f"interrupted: {len(res.incomplete_points)} points not complete; rerun the same command "
                          "to continue", highlight=False)
        raise typer.Exit(interrupts.exit_status())
    if res.failed:
        pts = sorted({f["point"] for f in res.failed})
        labels = "; ".join(f"point {i} ({spec.points[i].label()})" for i in pts)
        fail(f"{len(res.failed)} task(s) failed, at {len(pts)} point(s): {labels} (see sweep.json)", 1)


@app.command()
def warmup(
    scenarios_: Optional[list[str]] = typer.Argument(None, metavar="[SCENARIO]...",
                                                     help="Scenario files or bundled names (default: every bundled "
                                                          "scenario)."),
):
    """Compile the fast engine's kernels of these scenarios ahead of time (numba caches them on disk).

    A container image or a cluster node runs it once; later runs load the kernels in about a second.
    A line on stderr names each variant before it compiles or loads; one on stdout gives its time.
    """
    import dataclasses

    from vnsim.config import bundled_scenarios
    from vnsim.engine import fast

    names = scenarios_ or [str(p) for p in bundled_scenarios()]
    err_console.print(f"warmup: {len(names)} scenario{'s' if len(names) != 1 else ''}: compiling or loading "
                      "the fast engine's kernels", highlight=False, soft_wrap=True)
    for name in names:
        scn = _load(name, runs=1)
        label = escape(Path(name).stem if Path(name).exists() else name)
        done: set = set()
        for trig in scn.triggers:  # one variant at a time, each announced before it compiles or loads
            if not fast.supports(scn, trig) or fast._variant_key(scn, trig) in done:
                continue
            done.add(fast._variant_key(scn, trig))
            k = fast.kernel(scn, trig)
            fresh = not k.signatures and not fast.cached_on_disk(k)
            # fast's own compile notice would say it a second time
            notice, fast.COMPILE_NOTICE = fast.COMPILE_NOTICE, lambda msg: None
            err_console.print(f"{label}: {escape(fast.variant_name(scn, trig))}: "
                              + ("compiling (first run only, about 15-25 s on 2 cores) …" if fresh
                                 else "compiled already in this process" if k.signatures
                                 else "loading the compiled kernel from numba's cache …"), highlight=False,
                              soft_wrap=True)
            try:
                for variant, fresh, secs in fast.warmup(dataclasses.replace(scn, triggers=(trig,))):
                    console.print(f"{label}: {escape(variant)}: {'compiled' if fresh else 'cached'} in {secs:.1f} s")
            finally:
                fast.COMPILE_NOTICE = notice


@app.command()
def learn(
    scenario: str = typer.Argument(..., help="Scenario file or bundled name (its model and channel; its triggers "
                                             "are not used)."),
    out: str = typer.Option(..., "--out", help="Folder for policy.npz and learn.json (created)."),
    budget: int = typer.Option(300, "--budget", min=1, metavar="N", help="Candidate evaluations of CMA-ES."),
    hidden: int = typer.Option(4, "--hidden", min=0, help="Hidden units of the MLP (0: a linear rule)."),
    paths: int = typer.Option(200, "--paths", min=2, help="Training paths per evaluation (from path 10^6)."),
    lam: float = typer.Option(0.05, "--lam", min=0.0, help="Cost of one transmission per second, in error units."),
    output: str = typer.Option("alpha", "--output", help="The output whose tracking error is the cost."),
    seed: int = typer.Option(1, "--seed", min=0, help="Seed of CMA-ES and of the initial weights."),
):
    """Train a policy trigger with CMA-ES on the compiled engine (docs/learned.md); evaluate it on held-out paths.

    Exit status: 0 done; 2 bad input.
    """
    from vnsim.learn import learn_command

    _load(scenario, runs=1)  # bad input: one line, exit 2
    try:
        import cma  # noqa: F401
    except ImportError:
        fail("vnsim learn needs the extra: pip install 'vnsim[learn]'")
    try:
        learn_command(scenario, out, budget=budget, hidden=hidden, paths=paths, lam=lam, output=output, seed=seed,
                      log=lambda line: console.print(escape(line), highlight=False),
                      say=lambda line: err_console.print(escape(line), highlight=False, soft_wrap=True))
    except ValueError as exc:
        fail(str(exc))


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
