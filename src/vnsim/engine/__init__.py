"""Engines: ``reference`` (readable, the meaning) and ``fast`` (compiled, same numbers).

Both expose ``run_chunk(scn, trigger, paths) -> SchemeStats``, the unit of
distribution; :func:`run_in_chunks` drives either over all paths.
"""

from __future__ import annotations

import time

import numpy as np


def scheme_meta(scn, trigger) -> dict:
    """The descriptive fields of :class:`vnsim.metrics.SchemeStats` for ``trigger`` on ``scn``."""
    from vnsim.metrics import stability_setup
    from vnsim.records import sample_columns

    m = scn.model
    names, units = sample_columns(m)
    return dict(name=trigger.name, kind=trigger.kind, horizon=scn.horizon, dt=scn.dt,
                packets=scn.quantizer.packets, output_names=tuple(m.output_names),
                output_units=tuple(m.output_units), sample_names=names, sample_units=units,
                stability=stability_setup(scn))


#: Wall time one chunk aims at (s): an interrupt is answered, keeping every finished path, within about this.
CHUNK_SECONDS = 1.0
#: Paths in the first chunk when chunks are sized by wall time (one lockstep group of the fast engine).
FIRST_CHUNK = 16


class ChunkSizer:
    """Paths per chunk so that a chunk takes about ``target`` seconds of wall time.

    The time of a chunk of ``n`` paths is modelled as ``a + b n`` (``a``: per-chunk cost, the
    reference engine's Python loop over the grid; ``b``: per path), fitted by least squares to
    the last chunks, leaving out the first (it pays for compilation and caches, so the chunk
    after it is never smaller) and only once their sizes differ by 2x or more (else ``a = 0``).
    Where the per-chunk cost alone exceeds ``target`` a chunk may take twice that cost, so at
    least half of its time is useful work. A chunk grows at most ``grow`` times over the previous one.
    """

    def __init__(self, target: float = CHUNK_SECONDS, first: int = FIRST_CHUNK, grow: float = 4.0):
        self.target, self.size, self.grow = target, first, grow
        self._obs: list[tuple[int, float]] = []
        self._seen_first = False

    def observe(self, n: int, seconds: float) -> int:
        """Record that ``n`` paths took ``seconds``; return the size of the next chunk."""
        a, b = 0.0, max(seconds, 1e-9) / n
        if not self._seen_first:  # its time may be mostly compilation: never shrink after it
            self._seen_first = True
            self.size = int(max(n, min(self.target / b, self.grow * n)))
            return self.size
        self._obs = (self._obs + [(n, max(seconds, 1e-9))])[-6:]
        ns = np.array([o[0] for o in self._obs], float)
        ts = np.array([o[1] for o in self._obs], float)
        if ns.max() >= 2 * ns.min():  # sizes spread enough to tell a per-chunk cost from noise
            slope, icept = np.polyfit(ns, ts, 1)
            if slope > 0:
                a, b = min(max(icept, 0.0), ts.min()), slope
        budget = max(self.target, 2.0 * a)
        self.size = int(max(1, min((budget - a) / b, self.grow * n)))
        return self.size


def run_in_chunks(run_chunk, scn, trigger, runs: int | None = None, chunk: int | None = None, on_chunk=None,
                  paths: range | None = None, target_s: float = CHUNK_SECONDS, max_chunk: int | None = None):
    """All paths ``0..runs-1`` (or ``paths``) of one scheme, a chunk at a time; results do not depend on chunks.

    Parameters
    ----------
    run_chunk : an engine's ``run_chunk(scn, trigger, paths) -> SchemeStats``
    runs : paths ``0..runs-1`` (default ``scn.runs``); ignored when ``paths`` is given
    chunk : paths per chunk; ``None`` sizes chunks to take about ``target_s`` seconds of wall
        time (:class:`ChunkSizer`), so that an interrupt is answered soon and keeps every
        finished path. Draws depend only on (seed, path, counter) and sums are exact, so the
        result is bit for bit the same for any chunking.
    on_chunk : ``on_chunk(stats_so_far, chunk_stats)`` after every chunk, so a caller can show
        progress and keep what finished if it is interrupted
    paths : a ``range`` of path indices to run instead of ``0..runs-1`` (a block of a sweep)
    max_chunk : most paths per chunk (memory, :func:`vnsim.engine.memory.max_chunk`)

    Before every chunk :func:`vnsim.interrupts.check` raises ``KeyboardInterrupt`` if a stop was
    requested inside :func:`vnsim.interrupts.graceful_stop` (Ctrl-C, SIGTERM).
    """
    from vnsim import interrupts

    if chunk is not None and not (isinstance(chunk, (int, np.integer)) and chunk >= 1):
        raise ValueError(f"chunk: paths per chunk must be a whole number >= 1 (or None), got {chunk!r}")
    paths = range(scn.runs if runs is None else runs) if paths is None else paths
    sizer = ChunkSizer(target_s) if chunk is None else None
    size = sizer.size if sizer else chunk
    cap = max_chunk if max_chunk is not None else len(paths) or 1
    stats = None
    i = 0
    while i < len(paths):
        interrupts.check()
        block = np.asarray(paths[i:i + min(size, cap)], dtype=np.int64)
        t0 = time.perf_counter()
        part = run_chunk(scn, trigger, block)
        seconds = time.perf_counter() - t0
        stats = part if stats is None else stats.merge(part)
        i += len(block)
        if on_chunk is not None:
            on_chunk(stats, part)
        interrupts.finished_something()
        if sizer is not None:
            size = sizer.observe(len(block), seconds)
    return stats
