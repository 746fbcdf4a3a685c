"""Stop a long run between chunks: Ctrl-C (SIGINT) and SIGTERM keep what finished.

Batch schedulers and ``timeout`` send SIGTERM; a user presses Ctrl-C. Both mean
"stop soon and keep what is done". Inside :func:`graceful_stop` the first of
these signals only records itself once something has finished; the work loop
(:func:`vnsim.engine.run_in_chunks`, the sweep driver) calls :func:`check`
between units of work, which raises ``KeyboardInterrupt`` there, so no finished
chunk is lost and a compiled kernel is never torn mid-chunk. Before anything
has finished there is nothing to keep, and the signal raises at once; a second
signal always does. Afterwards :func:`requested` says which signal it was, so
the command line can exit with ``128 + signum`` (130 for SIGINT, 143 for SIGTERM).
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager


class _State:
    signum: int | None = None  # the first stop signal received inside graceful_stop
    keep: bool = False  # something finished that a stop should keep
    active: bool = False


_state = _State()


def requested() -> int | None:
    """The signal number of a stop request received in the current :func:`graceful_stop`, else None."""
    return _state.signum


def finished_something() -> None:
    """Tell the handler that a unit of work finished: from now on the first signal waits for :func:`check`."""
    _state.keep = True


def check() -> None:
    """Raise ``KeyboardInterrupt`` if a stop was requested in the active :func:`graceful_stop`
    (call between units of work). Outside one, a request of an earlier one (which
    :func:`requested` still reports, for the exit status) stops nothing."""
    if _state.active and _state.signum is not None:
        raise KeyboardInterrupt


def exit_status(default: int = 130) -> int:
    """``128 + signum`` of the stop request (130 for Ctrl-C, 143 for SIGTERM), else ``default``."""
    return 128 + _state.signum if _state.signum is not None else default


@contextmanager
def graceful_stop(signals=(signal.SIGINT, signal.SIGTERM)):
    """Handle ``signals`` as a request to stop between units of work (see the module docstring).

    Outside the main thread (where Python cannot install handlers) this does nothing, and
    Ctrl-C raises ``KeyboardInterrupt`` wherever it lands, as usual.
    """
    if threading.current_thread() is not threading.main_thread() or _state.active:
        yield _state
        return

    def handler(signum, frame):
        first = _state.signum is None
        if first:
            _state.signum = signum
        if not first or not _state.keep:
            raise KeyboardInterrupt

    old = {s: signal.getsignal(s) for s in signals}
    _state.signum, _state.keep, _state.active = None, False, True
    try:
        for s in signals:
            signal.signal(s, handler)
        yield _state
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        _state.active = False
