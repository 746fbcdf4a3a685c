"""``vnsim robots``: the robot experiment from the command line.

:func:`robots_command` is a plain typer-compatible function; the main CLI
registers it (``app.command("robots")(robots_command)``). The experiment (numpy, the road, the
robots' model) is imported when the command runs, not when the main CLI registers it (``vnsim
--help`` imports this module).
"""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table


def _fmt(x, spec=".2f"):
    return "—" if x is None else format(x, spec)


def robots_command(
    trigger: str = typer.Option("both", "--trigger", help="self | event | both"),
    out: Path = typer.Option(..., "--out", help="output folder"),
    seconds: float = typer.Option(20.0, "--seconds", help="simulated time (s), > 0"),
    seed: int = typer.Option(0, "--seed", help="root of every random draw"),
) -> None:
    """Leader-follower Pioneer 3-DX robots in MuJoCo (paper's MobileSim experiment, claim C8)."""
    from vnsim.experiments.robots.experiment import TRIGGERS, run_robots
    from vnsim.experiments.robots.model import MissingMuJoCo

    err = Console(stderr=True, markup=False, highlight=False)  # plain text: "[robots]" is not a style tag
    if trigger not in TRIGGERS:
        err.print(f"error: --trigger must be one of self|event|both, got {trigger!r}")
        raise typer.Exit(2)
    if not seconds > 0:
        err.print(f"error: --seconds must be > 0, got {seconds}")
        raise typer.Exit(2)
    try:
        summary = run_robots(trigger, out, seconds=seconds, seed=seed, progress=True)
    except MissingMuJoCo:
        err.print("error: MuJoCo is not installed; install the extra: pip install 'vnsim[robots]'")
        raise typer.Exit(2) from None
    except ValueError as exc:
        err.print(f"error: {exc}")
        raise typer.Exit(2) from None
    table = Table(title=f"vnsim robots — {seconds:g} s, seed {seed}")
    for col in ("scheme", "tx", "formation (s)", "before (/s)", "after (/s)", "peak after (/s)", "sat."):
        table.add_column(col, justify="right" if col != "scheme" else "left")
    for name, s in summary["schemes"].items():
        table.add_row(name, str(s["transmissions"]), _fmt(s["formation_time"]), _fmt(s["rate_before"]),
                      _fmt(s["rate_after"]), _fmt(s["peak_window_rate_after"], ".0f"), str(s["saturations"]))
    con = Console()
    con.print(table)
    c8 = summary["c8"]
    verdict = {True: "holds", False: "does not hold", None: "undetermined"}[c8["holds"]]
    con.print(f"C8 ({c8['rule']}): {verdict}")
    con.print(wrote_line(out, summary))


def wrote_line(out, summary: dict) -> str:
    """The closing line: every file the experiment wrote, not only its summary."""
    names = ["robots_summary.json", *(f"robots_{n}.npz" for n in summary["schemes"]), *summary.get("files", [])]
    return f"wrote {len(names)} files to {Path(out)}/: {', '.join(names)}"
