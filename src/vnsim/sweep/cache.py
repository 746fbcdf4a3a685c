"""Resumable simulation of any :class:`~vnsim.scenario.Scenario` through the fragment store (``vnsim reproduce``)."""

from __future__ import annotations

import hashlib
import time
from pathlib import Path

from vnsim.sweep.spec import FRAGMENT_FORMAT, Task, TaskResult, canonical_json, package_version
from vnsim.sweep.store import read_fragment, write_fragment


def scenario_key(scn, trigger, start: int, stop: int, engine: str) -> str:
    """Like :func:`fragment_key` for a :class:`~vnsim.scenario.Scenario` built in code (no config):
    the hash of its resolved blocks (the dataclass ``repr``, exact for floats) with only ``trigger``."""
    from dataclasses import replace

    core = replace(scn, name="", runs=0, triggers=(trigger,))
    content = {"format": FRAGMENT_FORMAT, "vnsim": package_version("vnsim"), "engine": engine, "scenario": repr(core),
               "paths": [start, stop]}
    return hashlib.sha256(canonical_json(content).encode()).hexdigest()


def simulate_cached(scn, engine: str, cache, block: int = 50):
    """Every trigger of ``scn`` in blocks of ``block`` paths, each kept as a fragment in ``cache``.

    A block already in ``cache`` is read instead of simulated, so a caller interrupted (Ctrl-C,
    SIGTERM, ``kill -9``) and started again continues where it stopped; the merged result is bit
    for bit that of :func:`vnsim.simulate`. Returns ``(stats by trigger name, engine used)``;
    an interrupt raises ``KeyboardInterrupt`` with every finished block kept.

    Raises
    ------
    vnsim.resultdir.OutDirError
        a block's fragment path in ``cache`` holds a FIFO, directory, device or socket (one
        line naming it; reading a FIFO would block for ever).
    """
    from vnsim.api import choose_engine
    from vnsim.engine import run_in_chunks
    from vnsim.resultdir import OutDirError
    from vnsim.sweep.driver import odd_fragment
    from vnsim.sweep.store import fragment_path

    cache = Path(cache)
    (cache / "fragments").mkdir(parents=True, exist_ok=True)
    mod, used = choose_engine(scn, engine)
    stats = {}
    for trig in scn.triggers:
        merged = None
        for start in range(0, scn.runs, block):
            stop = min(start + block, scn.runs)
            task = Task(scenario_key(scn, trig, start, stop, used), trig.name, start, stop, {}, used)
            why = odd_fragment(fragment_path(cache, task.key))  # a FIFO there would block the read
            if why is not None:
                raise OutDirError(f"cache {str(cache)!r}: {why}")
            doc = read_fragment(cache, task)
            if doc is None:
                t0 = time.perf_counter()
                part = run_in_chunks(mod.run_chunk, scn, trig, paths=task.paths)
                doc = {"stats": part}
                write_fragment(cache, task, TaskResult(task.key, part, time.perf_counter() - t0, "driver"))
            merged = doc["stats"] if merged is None else merged.merge(doc["stats"])
        stats[trig.name] = merged
    return stats, used
