"""How much memory a run needs, estimated from its settings before it starts: a run that cannot fit is refused before it starts.

What a run holds (8-byte floats and integers):

* per scheme, for the whole run: the envelopes (``2 (N+1) n_out``) and the sample paths
  (``sample_paths (N+1) (n_state + n_tx + 1)``, plus their transmission logs, at most
  ``2 (N+1) + 16`` rows of 4), kept until the result files are written; writing them
  (``vnsim.results``: long-format columns) needs about :data:`WRITE_FACTOR` times that again;
* per chunk: the engine's envelope per block of paths (fast engine: ``n_blocks``
  blocks; reference: one) and the sample paths of the chunk;
* per path of a chunk: the accumulators (:class:`vnsim.metrics.PathAccumulators`), whose
  rate and stability bins grow with the horizon (``horizon / 0.1 s`` and ``horizon /
  step``), and the engine's working state (reference: ``~40 (n_state + n_tx)`` floats).

:func:`check` refuses (``MemoryBudgetError``) a run whose fixed part plus one path does
not fit in the memory available now, naming the estimate and the keys that change it;
:func:`max_chunk` caps the paths per chunk so a chunk stays within a quarter of it.
"""

from __future__ import annotations

import os
from typing import NamedTuple

from vnsim.metrics import RATE_BIN, stability_setup

#: bytes per stored number
_B = 8
#: the result writer's long-format columns hold each sample value again (and its time, path, scheme)
WRITE_FACTOR = 4.0


class MemoryBudgetError(ValueError):
    """A run that would not fit in memory; the message names the estimate and the keys to change."""


class MemoryEstimate(NamedTuple):
    """Bytes a run needs: ``fixed + per_chunk + per_path × paths in a chunk``."""

    fixed: float
    per_chunk: float
    per_path: float


def available_bytes() -> float:
    """Memory available to a new allocation now (Linux ``MemAvailable``; else physical memory)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return float("inf")


def estimate(scn, engine: str = "fast", n_blocks: int | None = None) -> MemoryEstimate:
    """:class:`MemoryEstimate` of ``scn`` run by ``engine`` ("fast" or "reference")."""
    m = scn.model
    N1 = scn.n_steps + 1
    K = int(getattr(m, "n_links", 1))  # one box column per link, per-link counters
    n_out, cols, R1 = len(m.output_names), m.n_state + m.n_tx + K, scn.quantizer.packets + 1
    S = len(scn.triggers)
    sample = min(scn.sample_paths, scn.runs)
    log_rows = 2 * N1 + 16
    per_scheme = (2 * N1 * n_out + sample * (N1 * cols + log_rows * 5)) * _B
    fixed = S * per_scheme * (1.0 + WRITE_FACTOR)
    if n_blocks is None:
        import numba

        n_blocks = 4 * numba.get_num_threads()
    blocks = n_blocks if engine == "fast" else 1
    per_chunk = (blocks * 2 * N1 * n_out + sample * (N1 * cols + log_rows * 5)) * _B
    n_rate = scn.horizon / RATE_BIN + 1
    n_pts = stability_setup(scn).n_pts
    per_path = (16 + 11 + R1 + 3 * n_out + n_rate + 2 * n_pts + 40 * (m.n_state + m.n_tx)
                + K * (6 + 11 + R1 + 8)) * _B
    return MemoryEstimate(float(fixed), float(per_chunk), float(per_path))


def _gb(b: float) -> str:
    return f"{b / 2**30:.3g} GiB"


def check_memory(scn, engine: str = "fast", available: float | None = None) -> MemoryEstimate:
    """Refuse a run whose fixed part and one path exceed the available memory (module docstring)."""
    est = estimate(scn, engine)
    avail = available_bytes() if available is None else available
    need = est.fixed + est.per_chunk + est.per_path
    if need > avail:
        raise MemoryBudgetError(
            f"scenario.horizon / scenario.dt: the run needs about {_gb(need)} of memory "
            f"({scn.n_steps + 1:,} grid points x {len(scn.triggers)} trigger(s); "
            f"{min(scn.sample_paths, scn.runs)} sample path(s) with full trajectories), but {_gb(avail)} is "
            "available; shorten scenario.horizon, make scenario.dt larger or lower scenario.sample_paths")
    return est


def max_chunk(scn, engine: str = "fast", available: float | None = None) -> int:
    """Most paths per chunk so that one chunk takes at most a quarter of the available memory."""
    est = estimate(scn, engine)
    avail = available_bytes() if available is None else available
    room = max(avail / 4.0 - est.per_chunk, est.per_path)
    return max(1, int(room // est.per_path))
