"""Entry point of the ``vnsim`` command and of ``python -m vnsim``.

:func:`main` imports the command line inside its ``try``: start-up (numpy,
numba, pydantic, the CLI itself) takes about a second, and a Ctrl-C in that
time must end the program with one line, not a KeyboardInterrupt traceback.
This module imports nothing heavy itself, so the ``vnsim`` package must not
either (its ``__init__`` runs before this module).
"""

import sys


def main() -> int:
    """Run the ``vnsim`` command line; exit status 130 on a Ctrl-C before the command took over."""
    try:
        from vnsim.cli import app

        app()  # standalone: always ends with SystemExit carrying the exit status
    except KeyboardInterrupt:
        # commands handle their own Ctrl-C (vnsim run writes what finished); this is start-up
        print("interrupted; nothing written", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
