"""The driver: :func:`run_sweep` runs every task not already stored, then writes the outputs.

It owns the sweep directory (locked while it runs), the retries of a task whose worker died, the
failed and interrupted states, and the final status of ``sweep.json`` whatever stops it. The
functions it calls by name (:func:`~vnsim.sweep.executors.run_task`,
:func:`~vnsim.sweep.store.write_fragment`, the executor classes) are looked up in this module, so
a test replaces them here (``monkeypatch.setattr(vnsim.sweep.driver, "run_task", ...)``).
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from vnsim.sweep.executors import (ALL_EXECUTORS, RETRIES, DaskExecutor, LocalExecutor, SerialExecutor,
                                   WorkerDied, run_task)
from vnsim.sweep.outputs import sweep_doc, write_outputs
from vnsim.sweep.spec import Sweep, Task, canonical_json
from vnsim.sweep.store import read_fragment, write_fragment

#: Files a sweep directory holds besides ``fragments/``.
SWEEP_FILES = ("sweep.json", "results.parquet")
#: seconds the driver waits for a task before it looks at signals again (a stop is answered within this)
WAIT_S = 0.1


@dataclass
class SweepOutcome:
    """What a call of :func:`run_sweep` did."""

    out: Path
    status: str  # "complete", "failed", "interrupted"
    tasks: int
    reused: int
    computed: int
    failed: list = field(default_factory=list)  # dicts: point, values, trigger, paths, error
    wall_s: float = 0.0
    task_s: float = 0.0
    incomplete_points: list = field(default_factory=list)


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def _default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def run_sweep(sweep: Sweep, out, executor: str = "local", workers: int | None = None, scheduler: str | None = None,
              resume: bool = False, force: bool = False, progress: bool = False, task_fn=None,
              on_task=None) -> SweepOutcome:
    """Run every task of ``sweep`` not already in ``out``, then merge the points into the outputs.

    Parameters
    ----------
    sweep : from :func:`read_sweep`
    out : the sweep directory (created); locked while this runs
    executor : ``"local"`` (process pool), ``"dask"``, or ``"serial"`` (this process, one task at a time)
    workers : processes (default: this machine's cores); ignored with ``scheduler``
    scheduler : address of a running dask scheduler (``executor="dask"``)
    resume : ``out`` must already hold this sweep (an error otherwise); without it, the same
        sweep in ``out`` is continued anyway, and a new one is started
    force : replace a different sweep in ``out`` (fragments of identical tasks are still reused)
    progress : a progress bar over tasks on stderr (when it is a terminal)
    task_fn : the function a worker runs on a :class:`Task` (default :func:`run_task`; tests
        wrap it); it must be importable by the workers
    on_task : ``on_task(task, error_or_None)`` in the driver after each task finished

    Returns
    -------
    SweepOutcome
        ``status`` is ``"complete"``, ``"failed"`` (some tasks raised; the others finished and
        the failed points are listed) or ``"interrupted"`` (rerun to continue).

    Raises
    ------
    vnsim.resultdir.OutDirError
        ``out`` is not usable, busy, holds another sweep or a run's results (without ``force``).
    OSError
        writing a fragment or an output failed; every fragment written before is kept.
    """
    from vnsim import interrupts
    from vnsim.resultdir import DirLock, OutDirError, check_out
    from vnsim.results import RESULT_FILES

    if executor not in ALL_EXECUTORS:
        raise ValueError(f"executor: unknown value {executor!r}; allowed: {', '.join(map(repr, ALL_EXECUTORS))}")
    task_fn = task_fn or run_task
    label = f"--out {str(out)!r}"
    p = check_out(out, SWEEP_FILES, force=True, option="--out")
    lock = DirLock(p, label)
    lock.open()
    try:
        old = None
        if (p / "sweep.json").is_file():
            try:
                old = json.loads((p / "sweep.json").read_text())
            except (OSError, ValueError):
                old = None
        if resume and old is None:
            raise OutDirError(f"--resume: {label} holds no sweep to resume")
        if old is None and not force:
            held = [n for n in RESULT_FILES if (p / n).is_file()]
            if held:
                raise OutDirError(f"{label} holds the results of a vnsim run ({', '.join(held)}); "
                                  "pass --force to use it anyway, or choose another directory")
        if old is not None and old.get("definition") != json.loads(canonical_json(sweep.definition)) and not force:
            raise OutDirError(f"{label} holds a different sweep (from {old.get('sweep_file')!r}: its sweep file "
                              "or base scenario differ); pass --force to replace it, or choose another directory")
        (p / "fragments").mkdir(parents=True, exist_ok=True)
        for d in (p, p / "fragments"):  # temporary files of a killed driver (we hold the lock)
            for q in d.glob(".*.tmp*"):
                q.unlink(missing_ok=True)
        _refuse_odd_fragments(p, sweep, label)
        return _drive(sweep, p, executor, workers, scheduler, progress, task_fn, on_task, interrupts)
    finally:
        lock.close()


def odd_fragment(q: Path) -> str | None:
    """What is wrong with the fragment path ``q`` (``None``: no file there, or a regular file).

    Reading a FIFO there would block for ever, and a directory there makes every rerun fail when
    the fragment is written; neither is a fragment vnsim wrote, so the message says what it is and
    how to remove it (nothing is deleted that vnsim did not write).
    """
    import stat

    from vnsim.safeio import kind

    try:
        st = os.stat(q)  # through a symbolic link: what reading it would open
    except FileNotFoundError:
        return None
    except OSError as exc:
        return f"fragment {q} cannot be examined: {exc.strerror or exc}"
    what = kind(st.st_mode)
    if what is None:
        return None
    rm = "rm -r" if stat.S_ISDIR(st.st_mode) else "rm"
    return (f"fragments/{q.name} is {what} where a task's fragment belongs, not a file vnsim wrote; "
            f"remove it ({rm} {str(q)!r}) and run the same command again")


def _refuse_odd_fragments(p: Path, sweep: Sweep, label: str) -> None:
    """:class:`OutDirError` (one line) if a task's fragment path holds anything but a regular file."""
    from vnsim.resultdir import OutDirError
    from vnsim.sweep.store import fragment_path

    for task in sweep.tasks.values():
        why = odd_fragment(fragment_path(p, task.key))
        if why is not None:
            raise OutDirError(f"{label}: {why}")


def _drive(sweep, p, executor, workers, scheduler, progress, task_fn, on_task, interrupts) -> SweepOutcome:
    """:func:`_run_tasks`, and ``sweep.json`` ends in a final status whatever stops it (a write error such
    as a full disk, a second Ctrl-C while writing): ``failed`` or ``interrupted``, with the ``reason``."""
    box: dict = {}
    try:
        return _run_tasks(sweep, p, executor, workers, scheduler, progress, task_fn, on_task, interrupts, box)
    except BaseException as exc:
        if "running" in box and not box.get("final"):
            _final_status(p, box["running"], exc)
        raise


def _final_status(p: Path, doc: dict, exc: BaseException) -> None:
    """Write ``sweep.json`` as ``doc`` with the final status for ``exc``; on a full disk, in place (a compact
    document, shorter than the indented one there, so it needs no new blocks)."""
    from vnsim.results import write_json  # numpy and the metrics only when writing

    status = "interrupted" if isinstance(exc, KeyboardInterrupt) else "failed"
    reason = (f"{type(exc).__name__}: {exc}".splitlines() or [""])[0] if status == "failed" else "interrupted"
    doc = {**doc, "status": status, "reason": reason, "finished": _now()}
    try:
        write_json(p / "sweep.json", doc)
    except OSError:
        try:
            with open(p / "sweep.json", "r+b") as f:
                data = json.dumps(doc, separators=(",", ":"), default=str).encode() + b"\n"
                f.write(data)
                f.truncate(len(data))
        except OSError:
            pass  # nothing more can be done: the rerun rewrites it


def _run_tasks(sweep, p, executor, workers, scheduler, progress, task_fn, on_task, interrupts,
               box) -> SweepOutcome:
    from vnsim.results import write_json  # numpy and the metrics only when writing

    from rich.console import Console
    from rich.markup import escape
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    t_start = time.perf_counter()
    created = _now()
    state: dict[str, str] = {}
    seconds: dict[str, float] = {}
    for k, task in sweep.tasks.items():
        doc = read_fragment(p, task)
        if doc is not None:
            state[k] = "done"
            seconds[k] = float(doc.get("seconds", 0.0))
    reused = len(state)
    todo = [t for k, t in sweep.tasks.items() if k not in state]
    info = {"created": created, "executor": executor, "tasks_total": len(sweep.tasks)}
    # from now on the first Ctrl-C / SIGTERM waits for the loop, so that sweep.json ends in a final status
    interrupts.finished_something()
    import pandas  # noqa: F401 - the writer's imports now, not between a stop and the exit
    import pyarrow.parquet  # noqa: F401

    box["running"] = sweep_doc(sweep, "running", state, info)
    write_json(p / "sweep.json", box["running"])

    owner = {}  # task key -> the first point that uses it (for messages)
    for pt, per in zip(sweep.points, sweep.plan):
        for ks in per.values():
            for k in ks:
                owner.setdefault(k, pt)
    failed: list[dict] = []
    status = "complete"
    err_console = Console(stderr=True)
    nworkers = workers or _default_workers()
    show = progress and sys.stderr.isatty()
    ex = None
    try:
        with Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                      TimeRemainingColumn(), console=err_console, transient=True, disable=not show) as bar:
            job = bar.add_task("tasks", total=len(sweep.tasks), completed=reused)
            if todo:
                threads = max(1, _default_workers() // nworkers) if not scheduler else None
                todo = [_with_threads(t, threads) for t in todo]
                ex = (LocalExecutor(nworkers) if executor == "local" else SerialExecutor() if executor == "serial"
                      else DaskExecutor(nworkers, scheduler))
                pending = {ex.submit(task_fn, t): t for t in todo}
                deaths = 0
                while pending:
                    interrupts.check()
                    for fut in ex.wait(set(pending), timeout=WAIT_S):
                        task = pending.pop(fut)
                        res, exc = ex.outcome(fut)
                        if isinstance(exc, WorkerDied) and deaths < RETRIES:
                            # the local pool is broken for every task in it: rebuild it, submit the rest again
                            deaths += 1
                            rest = [task] + list(pending.values())
                            ex.restart()
                            pending = {ex.submit(task_fn, t): t for t in rest}
                            break
                        if exc is None:
                            write_fragment(p, task, res)
                            state[task.key], seconds[task.key] = "done", res.seconds
                        else:
                            state[task.key] = "failed"
                            pt = owner[task.key]
                            msg = f"{type(exc).__name__}: {exc}".splitlines()[0]
                            failed.append({"point": pt.index, "values": pt.values, "trigger": task.trigger,
                                           "paths": [task.start, task.stop], "error": msg})
                            err_console.print("[bold yellow]warning:[/] " + escape(
                                f"task failed: point {pt.index} ({pt.label()}), {task.trigger}, paths "
                                f"{task.start}-{task.stop - 1}: {msg}"), highlight=False, soft_wrap=True)
                        bar.advance(job)
                        if on_task is not None:
                            on_task(task, exc)
        if failed:
            status = "failed"
    except KeyboardInterrupt:
        status = "interrupted"
    finally:
        if ex is not None:
            ex.close()
    wall = time.perf_counter() - t_start
    info |= {"finished": _now(), "wall_s": wall, "task_s": sum(seconds.values()), "reused": reused,
             "computed": sum(1 for k in state if state[k] == "done") - reused, "failed": failed,
             "workers": nworkers if not scheduler else None, "scheduler": scheduler}
    incomplete = write_outputs(sweep, p, state, info, status)
    box["final"] = True
    return SweepOutcome(p, status, len(sweep.tasks), reused, info["computed"], failed, wall, info["task_s"],
                        incomplete)


def _with_threads(task: Task, threads):
    from dataclasses import replace

    return replace(task, threads=threads)
