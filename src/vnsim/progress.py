"""Progress of long work, on a terminal, in Jupyter, and in logs.

On a terminal, and in Jupyter (where rich renders its bar as a live widget, given
``ipywidgets``), the work shows a rich progress bar. Anywhere else (a log file, CI, a cluster job, a pipe)
a bar would print nothing useful, so :class:`PlainProgress` writes one plain line
every ``every`` seconds instead: ``LABEL: done/total (pct), rate/s, ETA``, and a last
line when the work ends. The lines go to stderr, so results on stdout stay clean.
"""

from __future__ import annotations

import sys
import time

#: Seconds between two plain progress lines (off a terminal).
EVERY_S = 5.0


def in_jupyter() -> bool:
    """Whether the code runs in a Jupyter kernel (rich's bar works there)."""
    from rich.console import Console

    return bool(Console().is_jupyter)


def _has_ipywidgets() -> bool:
    import importlib.util

    return importlib.util.find_spec("ipywidgets") is not None


def mode(progress: bool, stream=None) -> str | None:
    """How to show progress: ``"bar"``, ``"lines"`` or ``None`` (off).

    A bar on a terminal, and in Jupyter when ``ipywidgets`` is installed (rich draws its live
    bar in a widget there, and draws nothing without one); plain lines anywhere else.
    """
    if not progress:
        return None
    stream = sys.stderr if stream is None else stream
    isatty = getattr(stream, "isatty", None)
    if (isatty is not None and isatty()) or (in_jupyter() and _has_ipywidgets()):
        return "bar"
    return "lines"


def _duration(s: float) -> str:
    s = max(0.0, float(s))
    if s < 60:
        return f"{s:.0f} s"
    if s < 3600:
        return f"{int(s // 60)} min {int(s % 60):02d} s"
    return f"{int(s // 3600)} h {int(s % 3600 // 60):02d} min"


class PlainProgress:
    """Plain progress lines: ``LABEL: done/total (pct), rate UNIT/s, ETA`` every ``every`` seconds.

    Parameters
    ----------
    label : what is counted (``"ST-markov runs"``, ``"sweep tasks"``)
    total : the amount of work (``None``: unknown, no ETA)
    every : seconds between lines (the first one ``every`` seconds after the start; default :data:`EVERY_S`)
    stream : where to write (default stderr)
    clock : a monotonic clock (tests pass a fake one)
    """

    def __init__(self, label: str, total: int | None, every: float | None = None, stream=None, done: int = 0,
                 clock=time.monotonic):
        self.label, self.total = label, total
        self.every = float(EVERY_S if every is None else every)
        self.stream = sys.stderr if stream is None else stream
        self.clock = clock
        self.note = ""  # what is running now (a scheme's name), shown at the end of the line
        self.start_done = self.done = int(done)
        self.t0 = self.t_last = clock()

    def line(self) -> str:
        """The progress line for the work done so far."""
        el = self.clock() - self.t0
        new = self.done - self.start_done
        rate = new / el if el > 0 else 0.0
        parts = [f"{self.label}: {self.done}/{self.total}" if self.total else f"{self.label}: {self.done}"]
        if self.total:
            parts[0] += f" ({self.done / self.total:.0%})"
        parts.append(f"{rate:.3g}/s")
        parts.append(f"{_duration(el)} elapsed")
        if self.total and rate > 0 and self.done < self.total:
            parts.append(f"ETA {_duration((self.total - self.done) / rate)}")
        return ", ".join(parts) + (f" ({self.note})" if self.note else "")

    def _emit(self):
        print(self.line(), file=self.stream, flush=True)
        self.t_last = self.clock()

    def advance(self, n: int = 1) -> None:
        """Count ``n`` more units; write a line when ``every`` seconds passed since the last one."""
        self.done += int(n)
        if self.clock() - self.t_last >= self.every:
            self._emit()

    def close(self) -> None:
        """A last line, when any line was written or the work took longer than ``every``."""
        if self.clock() - self.t0 >= self.every or self.t_last != self.t0:
            self._emit()
