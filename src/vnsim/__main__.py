"""Entry point of the ``vnsim`` command and of ``python -m vnsim``.

:func:`main` imports the command line inside its ``try``: start-up (numpy,
pydantic, the CLI itself) takes a good part of a second, and a Ctrl-C in that
time must end the program with one line, not a KeyboardInterrupt traceback.
This module imports nothing heavy itself, so the ``vnsim`` package must not
either (its ``__init__`` runs before this module). The command line imports the
library only in the commands that use it (``vnsim --help`` answers without it),
so :func:`main` imports it here too, inside the same ``try``, unless the
arguments only ask for help or the version: a command would otherwise import it
under typer, which ends a Ctrl-C there with exit status 130 and no message.
"""

import sys

#: arguments that are answered without the library (``vnsim --help``, ``vnsim run --help``, ``--version``)
_NO_LIBRARY = frozenset({"--help", "--version"})


def _needs_library(args) -> bool:
    """Whether the command line ``args`` runs a command (which imports the library), not only help or the version."""
    return bool(args) and not _NO_LIBRARY.intersection(args)


def main() -> int:
    """Run the ``vnsim`` command line; exit status 130 on a Ctrl-C before the command took over."""
    usage_error = click_exception = abort = ()  # matched by nothing until typer is imported
    try:
        import typer

        from vnsim.cli import app

        if _needs_library(sys.argv[1:]):
            import vnsim.api  # noqa: F401 - the library's start-up inside this try (module docstring)

        # typer's own copy of click's exceptions (typer >= 0.20 vendors click; older ones use it)
        usage_error = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError")
        click_exception = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException")
        abort = typer.Abort

        # not standalone: a bad option (``--runs 0``) is one line here, not click's 5-line box
        rv = app(standalone_mode=False)
    except KeyboardInterrupt:
        # commands handle their own Ctrl-C (vnsim run writes what finished); this is start-up
        print("interrupted; nothing written", file=sys.stderr)
        return 130
    except usage_error as exc:
        if type(exc).__name__ == "NoArgsIsHelpError":  # `vnsim` alone: the help, as before
            exc.show()
            return 2
        where = f" (see '{exc.ctx.command_path} --help')" if exc.ctx is not None else ""
        print(f"error: {' '.join(exc.format_message().split())}{where}", file=sys.stderr)
        return 2
    except click_exception as exc:
        print(f"error: {' '.join(exc.format_message().split())}", file=sys.stderr)
        return exc.exit_code
    except abort:
        print("interrupted; nothing written", file=sys.stderr)
        return 130
    return rv if isinstance(rv, int) else 0


if __name__ == "__main__":
    sys.exit(main())
