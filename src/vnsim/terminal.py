"""What every command prints on the terminal: the consoles and the one-line error and warning.

Shared by :mod:`vnsim.cli` and the command modules it registers (``vnsim live``), so that no
module needs to import the CLI itself (the CLI is a client of the library, not its base).
"""

from __future__ import annotations

import sys

import typer
from rich.console import Console
from rich.markup import escape

# wide tables when output is piped (rich would fall back to 80 columns)
console = Console(width=None if sys.stdout.isatty() else 160)
err_console = Console(stderr=True, width=None if sys.stderr.isatty() else 160)


def fail(msg: str, code: int = 2):
    """One clear line on stderr and exit status 2 (docs/semantics.md#user-contract: bad input)."""
    # escaped: a message quoting a key or a file name in brackets ("[robots]") is not markup
    err_console.print(f"[bold red]error:[/] {escape(msg)}", highlight=False, soft_wrap=True)
    raise typer.Exit(code)


def warn(msg: str):
    """One line on stderr for a valid input that is almost surely a mistake, or a result to notice."""
    err_console.print(f"[bold yellow]warning:[/] {escape(msg)}", highlight=False, soft_wrap=True)
