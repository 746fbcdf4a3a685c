"""Parameter sweeps at scale: ``vnsim sweep SWEEP.toml --out DIR`` on local processes or a Dask cluster.

A sweep file names a base scenario and axes of dotted override keys (the keys of
:func:`vnsim.load_scenario`)::

    [sweep]
    base = "paper/states"          # a scenario file (relative to the sweep file) or a bundled name
    runs = 2000                    # paths per point (optional; else the scenario's)
    block = 500                    # paths per task; results never depend on it
    mode = "product"               # or "zip"
    [[axis]]
    key = "vehicle.alphad_deg"
    values = [0, 10, 20, 30, 40, 50]
    [[axis]]
    key = "trigger.ET.sigma"
    values = [0.04, 0.1591, 0.32]

Every point × trigger × block of paths is one **task**; its result, the mergeable
:class:`~vnsim.metrics.SchemeStats` of those paths, is a **fragment** file
``DIR/fragments/<hash>.npz`` named by the SHA-256 of everything that determines it: the
validated point scenario with only this trigger (its name, description and ``runs``
left out, since they do not change the paths), the block, the engine, the package
version and the fragment format. Tasks with the same hash are one task (an axis of
``trigger.ET.sigma`` does not rerun the ST schemes). Fragments are written atomically
by the driver, so rerunning the same command after any interruption, ``kill -9``
included, skips every fragment already there and valid, and ends with the same bytes.

A point's result is the fragments of each trigger merged in path order: draws depend
only on (seed, path, counter) and the sums are exact, so it is bit for bit what
``vnsim run`` of that point with the same runs and seed gives.

Outputs: ``DIR/sweep.json`` (the definition, every point with its tasks and their
status, timings, package versions), ``DIR/results.parquet`` (one row per point × scheme:
the axis values and every summary metric, with CI columns), and :func:`load_sweep`
returns the same as an :class:`xarray.Dataset` with the axes as dimensions.

Executors: ``local`` (a process pool on this machine's cores, the default) and ``dask``
(``dask.distributed``: a ``LocalCluster`` of ``workers`` processes, or the scheduler of an
existing cluster). Workers import the engines (and use the numba cache); only the task
(a TOML-like dict and a few numbers) and its SchemeStats travel, nothing compiled.
Fragments are typed (``.npz`` arrays and a JSON schema, read with ``allow_pickle=False``) and
carry the SHA-256 of their content, checked whenever one is read: loading a sweep directory
executes no code from it, and a damaged fragment is recomputed (see "fragments" below).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import signal
import socket
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationError, model_validator

from vnsim.config import MAX_RUNS, ConfigError, _Strict, format_validation_error

#: Bump when the fragment layout or the meaning of its hash changes.
FRAGMENT_FORMAT = 2
#: Files a sweep directory holds besides ``fragments/``.
SWEEP_FILES = ("sweep.json", "results.parquet")
EXECUTORS = ("local", "dask")
#: ``serial`` (library only): tasks run one by one in this process, for debugging and tests.
_ALL_EXECUTORS = (*EXECUTORS, "serial")
#: Bounds on a sweep's size (README "Limits"): points, and tasks (points x triggers x blocks).
MAX_POINTS = 10_000
MAX_TASKS = 100_000
#: seconds the driver waits for a task before it looks at signals again (a stop is answered within this)
WAIT_S = 0.1
#: Retries of a task whose worker died (dask ``retries=``; the local pool is rebuilt this often).
RETRIES = 2


# --- the sweep file ------------------------------------------------------------------------------
class SweepSection(_Strict):
    base: Annotated[str, Field(min_length=1)]
    runs: Annotated[int, Field(ge=1, le=MAX_RUNS)] | None = None
    block: Annotated[int, Field(ge=1, le=MAX_RUNS)] = 500
    mode: Literal["product", "zip"] = "product"
    name: str = "sweep"
    description: str = ""


class Axis(_Strict):
    key: Annotated[str, Field(min_length=1)]
    values: Annotated[list[Any], Field(min_length=1)]


class SweepFile(_Strict):
    """The whole sweep file (unknown keys are errors, as in scenario files)."""

    sweep: SweepSection
    axis: Annotated[list[Axis], Field(min_length=1)]

    @model_validator(mode="after")
    def _axes(self):
        keys = [a.key for a in self.axis]
        dup = sorted({k for k in keys if keys.count(k) > 1})
        if dup:
            raise ValueError(f"axis.key: each key once; repeated: {dup}")
        if self.sweep.mode == "zip":
            n = {len(a.values) for a in self.axis}
            if len(n) > 1:
                raise ValueError(f"axis.values: mode = \"zip\" needs axes of one length; got "
                                 f"{ {a.key: len(a.values) for a in self.axis} }")
        else:
            for i, a in enumerate(self.axis):
                seen = [json.dumps(v, sort_keys=True) for v in a.values]
                if len(set(seen)) < len(seen):
                    raise ValueError(f"axis[{i}].values: repeated value in a product axis ({a.key})")
        return self


@dataclass(frozen=True)
class Point:
    """One point of a sweep: the axis values and the scenario they give."""

    index: int
    values: dict
    data: dict  # the TOML-like scenario document with the overrides applied
    config: Any  # its validated ScenarioConfig
    engine: str  # "fast" or "reference"

    def scenario(self):
        return self.config.build()

    def label(self) -> str:
        return ", ".join(f"{k}={v!r}" for k, v in self.values.items())


@dataclass(frozen=True)
class Task:
    """One point × trigger × block of paths: what a worker runs."""

    key: str
    trigger: str
    start: int
    stop: int
    data: dict
    engine: str
    threads: int | None = None

    @property
    def paths(self) -> range:
        return range(self.start, self.stop)


@dataclass
class Sweep:
    """A validated sweep: its file, definition (what makes two sweeps the same), points and tasks."""

    path: Path
    file: SweepFile
    base_path: Path
    definition: dict
    points: list[Point]
    #: per point, per trigger name, the task keys in path order
    plan: list[dict[str, list[str]]]
    tasks: dict[str, Task]

    @property
    def axes(self) -> list[str]:
        return [a.key for a in self.file.axis]


def _read_sweep_toml(path: Path) -> dict:
    from vnsim.config import parse_toml_text

    def read():
        try:
            return path.read_text(encoding="utf-8-sig")
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"cannot read sweep file {str(path)!r}: "
                              f"{exc.strerror if isinstance(exc, OSError) else exc}") from None

    return parse_toml_text(path, read)


def _resolve_base(base: str, sweep_path: Path) -> Path:
    from vnsim.config import resolve_scenario

    rel = sweep_path.parent / base
    return rel if rel.is_file() else resolve_scenario(base)


def _canonical(doc) -> str:
    return json.dumps(doc, sort_keys=True, separators=(",", ":"), default=str)


def fragment_key(config, trigger_name: str, start: int, stop: int, engine: str) -> str:
    """SHA-256 of everything that determines one task's result (see the module docstring)."""
    return _keys_of(config, trigger_name, engine)(start, stop)


def _keys_of(config, trigger_name: str, engine: str):
    """``key(start, stop)`` of :func:`fragment_key` for one point and trigger (the dump made once)."""
    dump = config.model_dump(mode="json")
    for k in ("name", "description", "runs"):
        dump["scenario"].pop(k, None)
    dump["trigger"] = [t for t in dump["trigger"] if t["name"] == trigger_name]
    head = {"format": FRAGMENT_FORMAT, "vnsim": _version("vnsim"), "engine": engine, "config": dump}

    def key(start: int, stop: int) -> str:
        return hashlib.sha256(_canonical({**head, "paths": [start, stop]}).encode()).hexdigest()

    return key


def read_sweep(path, engine: str = "auto", overrides=None) -> Sweep:
    """Read and validate a sweep file and resolve every point (all problems raise :class:`ConfigError`).

    Parameters
    ----------
    path : the sweep TOML file
    engine : ``"auto"``, ``"fast"`` or ``"reference"``, resolved per point as :func:`vnsim.simulate` does
    overrides : dotted keys set in the base scenario before the axes (``vnsim sweep --set``); part
        of the sweep's definition, so a rerun with other overrides is another sweep
    """
    from vnsim.api import EngineError, apply_overrides, choose_engine
    from vnsim.config import parse_config, read_toml

    path = Path(path)
    raw = _read_sweep_toml(path)
    try:
        sf = SweepFile.model_validate(raw)
    except ValidationError as exc:
        raise ConfigError(f"{path}: {format_validation_error(exc)}") from None
    base_path = _resolve_base(sf.sweep.base, path)
    try:
        base = read_toml(base_path)
    except ConfigError as exc:
        raise ConfigError(f"{path}: sweep.base {sf.sweep.base!r}: {exc}") from None
    if overrides:
        clash = sorted(set(overrides) & {a.key for a in sf.axis})
        if clash:
            raise ConfigError(f"--set {clash[0]}: is an axis of the sweep {str(path)!r}; set it there")
        try:
            base = apply_overrides(base, overrides)
        except ConfigError as exc:
            raise ConfigError(f"--set: {exc}") from None
    n_points = len(sf.axis[0].values) if sf.sweep.mode == "zip" else math.prod(len(a.values) for a in sf.axis)
    if n_points > MAX_POINTS:  # counted before any point is made: a huge product is refused at once
        sizes = " x ".join(str(len(a.values)) for a in sf.axis)
        raise ConfigError(f"{path}: axis: {n_points} points ({sizes}); a sweep may have at most "
                          f"{MAX_POINTS} points")
    if sf.sweep.mode == "zip":
        combos = list(zip(*(a.values for a in sf.axis)))
    else:
        combos = list(itertools.product(*(a.values for a in sf.axis)))
    from vnsim.engine import memory
    points, plan, tasks = [], [], {}
    n_tasks = 0
    block = sf.sweep.block
    for i, combo in enumerate(combos):
        values = {a.key: v for a, v in zip(sf.axis, combo)}
        over = dict(values)
        if sf.sweep.runs is not None:
            over = {"scenario.runs": sf.sweep.runs, **over}
        where = f"{path}: point {i} ({', '.join(f'{k}={v!r}' for k, v in values.items())})"
        try:
            data = apply_overrides(base, over)
            cfg = parse_config(data, str(base_path))
            scn = cfg.build()
            _, used = choose_engine(scn, engine)
            memory.check(scn, used)  # the refusal of vnsim run, for every point
        except (ConfigError, EngineError, memory.MemoryBudgetError) as exc:
            for j, a in enumerate(sf.axis):  # a key the base does not accept is the axis's fault
                if f"{a.key}: unknown key" in str(exc) or f"override {a.key!r}" in str(exc):
                    why = str(exc).split(f"{a.key}: ", 1)[-1] if f"{a.key}: " in str(exc) else str(exc)
                    raise ConfigError(f"{path}: axis[{j}].key {a.key!r}: {why} (in the base scenario "
                                      f"{str(base_path)!r})") from None
            raise ConfigError(f"{where}: {exc}") from None
        points.append(Point(i, values, data, cfg, used))
        n_tasks += len(scn.triggers) * -(-scn.runs // block)
        if n_tasks > MAX_TASKS:  # counted before the tasks are made (identical ones not yet merged)
            raise ConfigError(f"{path}: more than {MAX_TASKS} tasks (points x triggers x blocks of "
                              f"sweep.block = {block} paths; {n_tasks} by point {i}); make sweep.block "
                              "larger or the sweep smaller")
        per = {}
        for trig in scn.triggers:
            keys = []
            key = _keys_of(cfg, trig.name, used)
            for start in range(0, scn.runs, block):
                stop = min(start + block, scn.runs)
                k = key(start, stop)
                tasks.setdefault(k, Task(k, trig.name, start, stop, data, used))
                keys.append(k)
            per[trig.name] = keys
        plan.append(per)
    definition = {"sweep": raw, "base": base}
    return Sweep(path, sf, base_path, definition, points, plan, tasks)


# --- one task (runs in a worker) -----------------------------------------------------------------
@dataclass
class TaskResult:
    key: str
    stats: Any  # SchemeStats
    seconds: float
    worker: str


def run_task(task: Task) -> TaskResult:
    """Simulate one task: the paths ``task.start..task.stop-1`` of one trigger of one point."""
    from vnsim.api import choose_engine
    from vnsim.config import parse_config
    from vnsim.engine import run_in_chunks

    t0 = time.perf_counter()
    scn = parse_config(task.data, "<sweep point>").build()
    trig = next(t for t in scn.triggers if t.name == task.trigger)
    mod, used = choose_engine(scn, task.engine)
    if used == "fast" and task.threads:
        import numba

        numba.set_num_threads(max(1, min(task.threads, numba.config.NUMBA_NUM_THREADS)))
    stats = run_in_chunks(mod.run_chunk, scn, trig, paths=task.paths, chunk=len(task.paths))
    return TaskResult(task.key, stats, time.perf_counter() - t0, f"{socket.gethostname()}:{os.getpid()}")


# --- fragments -----------------------------------------------------------------------------------
# A fragment is an uncompressed ``.npz`` (numpy's zip of ``.npy`` arrays) read with
# ``allow_pickle=False``, so reading one executes no code: member ``schema`` is the UTF-8 JSON
# of the header and of the SchemeStats as a tree of plain values (below), member ``a<i>`` the
# i-th array of the tree, member ``sha256`` the SHA-256 of the schema and of every array (name,
# dtype, shape, bytes); a fragment whose digest does not match is damaged and recomputed.
#
# The tree: JSON null/bool/int (exact at any size)/float/str/list; ``{"$a": i}`` array ``a<i>``;
# ``{"$s": i}`` the numpy scalar in 0-d array ``a<i>``; ``{"$t": [...]}`` a tuple;
# ``{"$d": [[k, v], ...]}`` a dict; ``{"$c": NAME, "f": {field: value}}`` a dataclass of
# :data:`_FRAGMENT_CLASSES`. Nothing else is written or accepted.
def _fragment_classes():
    from vnsim.metrics import SchemeStats, StabilitySetup

    return {"SchemeStats": SchemeStats, "StabilitySetup": StabilitySetup}


def _encode(v, arrays: list):
    import dataclasses

    import numpy as np

    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    if isinstance(v, np.ndarray) or isinstance(v, np.generic):
        a = np.asarray(v)
        if a.dtype.hasobject:
            raise TypeError(f"fragment: object array of shape {a.shape} cannot be stored")
        arrays.append(a)
        return {"$a" if isinstance(v, np.ndarray) else "$s": len(arrays) - 1}
    if isinstance(v, tuple):
        return {"$t": [_encode(x, arrays) for x in v]}
    if isinstance(v, list):
        return [_encode(x, arrays) for x in v]
    if isinstance(v, dict):
        return {"$d": [[_encode(k, arrays), _encode(x, arrays)] for k, x in v.items()]}
    name = type(v).__name__
    if dataclasses.is_dataclass(v) and _fragment_classes().get(name) is type(v):
        return {"$c": name, "f": {f.name: _encode(getattr(v, f.name), arrays) for f in dataclasses.fields(v)
                                  if f.init}}
    raise TypeError(f"fragment: a value of type {name} cannot be stored")


def _decode(v, arrays):
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    if isinstance(v, list):
        return [_decode(x, arrays) for x in v]
    if isinstance(v, dict) and len(v) == 1:
        (tag, x), = v.items()
        if tag == "$a":
            return arrays[x]
        if tag == "$s":
            return arrays[x][()]
        if tag == "$t":
            return tuple(_decode(y, arrays) for y in x)
        if tag == "$d":
            return {_decode(k, arrays): _decode(y, arrays) for k, y in x}
    if isinstance(v, dict) and set(v) == {"$c", "f"}:
        cls = _fragment_classes()[v["$c"]]  # KeyError: not a class a fragment may hold
        return cls(**{k: _decode(y, arrays) for k, y in v["f"].items()})
    raise ValueError(f"fragment: unknown node {str(v)[:60]!r}")


def _digest(schema: bytes, arrays) -> str:
    h = hashlib.sha256(schema)
    for i, a in enumerate(arrays):
        h.update(f"a{i}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _fragment_path(out: Path, key: str) -> Path:
    return out / "fragments" / f"{key}.npz"


def write_fragment(out: Path, task: Task, res: TaskResult) -> None:
    """Atomically (temporary name, fsync, rename) write one task's statistics (typed, checksummed)."""
    import numpy as np

    path = _fragment_path(out, task.key)
    arrays: list = []
    doc = {"format": FRAGMENT_FORMAT, "key": task.key, "trigger": task.trigger, "paths": [task.start, task.stop],
           "engine": task.engine, "vnsim": _version("vnsim"), "seconds": res.seconds, "worker": res.worker,
           "stats": _encode(res.stats, arrays)}
    schema = json.dumps(doc, separators=(",", ":")).encode()
    members = {"schema": np.frombuffer(schema, np.uint8),
               "sha256": np.frombuffer(_digest(schema, arrays).encode(), np.uint8),
               **{f"a{i}": a for i, a in enumerate(arrays)}}
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            np.savez(f, **members)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def load_fragment(path) -> dict:
    """The header and ``"stats"`` of a fragment file, after checking its SHA-256 (``ValueError`` if damaged).

    Reads arrays and JSON only (``allow_pickle=False``): a fragment from anywhere executes no code.
    """
    import numpy as np

    with np.load(path, allow_pickle=False) as z:
        names = set(z.files)
        schema = z["schema"].tobytes()
        want = z["sha256"].tobytes().decode("ascii")
        n = len(names - {"schema", "sha256"})
        if names != {"schema", "sha256", *(f"a{i}" for i in range(n))}:
            raise ValueError("fragment: unexpected members")
        arrays = [z[f"a{i}"] for i in range(n)]
    if _digest(schema, arrays) != want:
        raise ValueError("fragment: SHA-256 does not match its content (damaged)")
    doc = json.loads(schema)
    doc["stats"] = _decode(doc["stats"], arrays)
    return doc


def read_fragment(out: Path, task: Task):
    """The fragment of ``task`` if present and valid (its digest, key, paths and runs match), else None."""
    try:
        doc = load_fragment(_fragment_path(out, task.key))
        ok = (doc.get("format") == FRAGMENT_FORMAT and doc.get("key") == task.key
              and doc.get("paths") == [task.start, task.stop] and doc["stats"].runs == task.stop - task.start
              and doc["stats"].name == task.trigger)
    except Exception:  # missing, damaged (digest), truncated, or from another layout: recompute
        return None
    return doc if ok else None


# --- executors -----------------------------------------------------------------------------------
def _worker_init(driver: int | None = None):
    # the driver decides when to stop; a Ctrl-C in the terminal reaches every process of the group
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if driver is not None:  # a worker never outlives its driver, kill -9 included (vnsim.procs)
        from vnsim.procs import follow

        follow(driver)


class _LocalExecutor:
    """A process pool (spawned workers: no state forked from the driver, numba threads included)."""

    name = "local"

    def __init__(self, workers: int):
        self.workers = workers
        self._pool = None
        self._start()

    def _start(self):
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        self._pool = ProcessPoolExecutor(self.workers, mp_context=mp.get_context("spawn"),
                                         initializer=_worker_init, initargs=(os.getpid(),))

    def submit(self, fn, task):
        return self._pool.submit(fn, task)

    def wait(self, pending, timeout):
        from concurrent.futures import FIRST_COMPLETED, wait

        done, _ = wait(pending, timeout=timeout, return_when=FIRST_COMPLETED)
        return done

    @staticmethod
    def outcome(fut):
        """``(result, None)`` or ``(None, exception)``; a dead worker is ``(None, WorkerDied)``."""
        from concurrent.futures.process import BrokenProcessPool

        exc = fut.exception()
        if isinstance(exc, BrokenProcessPool):
            return None, WorkerDied(str(exc) or "a worker process died")
        return (fut.result(), None) if exc is None else (None, exc)

    def restart(self):
        self.close()
        self._start()

    def close(self):
        if self._pool is None:
            return
        procs = list(getattr(self._pool, "_processes", {}).values())
        self._pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:  # a stop must not wait for running tasks: their fragments are not needed
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=5)
        self._pool = None


class _SerialExecutor:
    """Every task in this process, one per :meth:`wait` (so the driver still sees signals between tasks)."""

    name = "serial"

    def __init__(self):
        self._queue: list = []

    def submit(self, fn, task):
        from concurrent.futures import Future

        fut = Future()
        self._queue.append((fut, fn, task))
        return fut

    def wait(self, pending, timeout):
        while self._queue:
            fut, fn, task = self._queue.pop(0)
            if fut not in pending:
                continue
            try:
                fut.set_result(fn(task))
            except Exception as exc:
                fut.set_exception(exc)
            return {fut}
        return set()

    outcome = staticmethod(_LocalExecutor.outcome)

    def restart(self):
        pass

    def close(self):
        self._queue = []


class _DaskExecutor:
    """``dask.distributed``: a LocalCluster of ``workers`` processes, or an existing scheduler."""

    name = "dask"

    def __init__(self, workers: int, scheduler: str | None):
        import logging

        try:
            from dask.distributed import Client, LocalCluster
        except ImportError as exc:
            raise ImportError(f"the dask executor needs the extra: pip install 'vnsim[dist]' ({exc})") from None
        self._cluster = None
        if scheduler:
            self.client = Client(scheduler, set_as_default=False)
        else:
            self._cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                         dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self._cluster, set_as_default=False)
            # the cluster's workers never outlive this driver (kill -9 included; vnsim.procs)
            register = getattr(self.client, "register_plugin", None) or self.client.register_worker_plugin
            from vnsim.experiments._dask_plugin import FollowDriver

            register(FollowDriver(os.getpid()), name="vnsim-follow-driver")
        self.workers = workers

    def submit(self, fn, task):
        return self.client.submit(fn, task, key=f"vnsim-task-{task.key}", pure=False, retries=RETRIES)

    def wait(self, pending, timeout):
        # poll: dask's wait() needs a default client, and the driver must look at signals often
        t_end = time.monotonic() + timeout
        while True:
            done = {f for f in pending if f.done()}
            if done or time.monotonic() >= t_end:
                return done
            time.sleep(0.02)

    @staticmethod
    def outcome(fut):
        if fut.status == "finished":
            return fut.result(), None
        try:
            return None, fut.exception()
        except Exception as exc:  # cancelled, or the scheduler lost it
            return None, exc

    def restart(self):
        pass

    def close(self):
        try:
            self.client.close()
        finally:
            if self._cluster is not None:
                self._cluster.close()


class WorkerDied(RuntimeError):
    """The process running a task died (killed, out of memory)."""


# --- the driver ----------------------------------------------------------------------------------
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


def _version(pkg: str):
    try:
        return metadata.version(pkg)
    except metadata.PackageNotFoundError:
        return None


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def _atomic_json(path: Path, doc: dict) -> None:
    from vnsim.results import write_json

    write_json(path, doc)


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

    if executor not in _ALL_EXECUTORS:
        raise ValueError(f"executor: unknown value {executor!r}; allowed: {', '.join(map(repr, _ALL_EXECUTORS))}")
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
        if old is not None and old.get("definition") != json.loads(_canonical(sweep.definition)) and not force:
            raise OutDirError(f"{label} holds a different sweep (from {old.get('sweep_file')!r}: its sweep file "
                              "or base scenario differ); pass --force to replace it, or choose another directory")
        (p / "fragments").mkdir(parents=True, exist_ok=True)
        for d in (p, p / "fragments"):  # temporary files of a killed driver (we hold the lock)
            for q in d.glob(".*.tmp*"):
                q.unlink(missing_ok=True)
        return _drive(sweep, p, executor, workers, scheduler, progress, task_fn, on_task, interrupts)
    finally:
        lock.close()


def _sweep_doc(sweep: Sweep, status: str, state: dict, info: dict) -> dict:
    f = sweep.file
    points = []
    for pt, per in zip(sweep.points, sweep.plan):
        points.append({"index": pt.index, "values": pt.values, "engine": pt.engine,
                       "runs": pt.config.scenario.runs, "seed": pt.config.scenario.seed,
                       "complete": all(state.get(k) == "done" for ks in per.values() for k in ks),
                       "tasks": {name: [{"fragment": k, "paths": [sweep.tasks[k].start, sweep.tasks[k].stop],
                                         "status": state.get(k, "pending")} for k in ks]
                                 for name, ks in per.items()}})
    return {"format": FRAGMENT_FORMAT, "status": status, "name": f.sweep.name, "description": f.sweep.description,
            "sweep_file": str(sweep.path), "base": str(sweep.base_path), "mode": f.sweep.mode,
            "runs": f.sweep.runs, "block": f.sweep.block,
            "axes": [{"key": a.key, "values": a.values} for a in f.axis],
            "definition": json.loads(_canonical(sweep.definition)),
            **info, "points": points,
            "versions": {k: _version(k) for k in ("vnsim", "numpy", "numba", "pyarrow", "dask", "distributed")}
            | {"python": sys.version.split()[0]}}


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
    status = "interrupted" if isinstance(exc, KeyboardInterrupt) else "failed"
    reason = (f"{type(exc).__name__}: {exc}".splitlines() or [""])[0] if status == "failed" else "interrupted"
    doc = {**doc, "status": status, "reason": reason, "finished": _now()}
    try:
        _atomic_json(p / "sweep.json", doc)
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

    box["running"] = _sweep_doc(sweep, "running", state, info)
    _atomic_json(p / "sweep.json", box["running"])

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
                ex = (_LocalExecutor(nworkers) if executor == "local" else _SerialExecutor() if executor == "serial"
                      else _DaskExecutor(nworkers, scheduler))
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


# --- resumable simulation of any Scenario (vnsim reproduce) --------------------------------------
def scenario_key(scn, trigger, start: int, stop: int, engine: str) -> str:
    """Like :func:`fragment_key` for a :class:`~vnsim.scenario.Scenario` built in code (no config):
    the hash of its resolved blocks (the dataclass ``repr``, exact for floats) with only ``trigger``."""
    from dataclasses import replace

    core = replace(scn, name="", runs=0, triggers=(trigger,))
    content = {"format": FRAGMENT_FORMAT, "vnsim": _version("vnsim"), "engine": engine, "scenario": repr(core),
               "paths": [start, stop]}
    return hashlib.sha256(_canonical(content).encode()).hexdigest()


def simulate_cached(scn, engine: str, cache, block: int = 50):
    """Every trigger of ``scn`` in blocks of ``block`` paths, each kept as a fragment in ``cache``.

    A block already in ``cache`` is read instead of simulated, so a caller interrupted (Ctrl-C,
    SIGTERM, ``kill -9``) and started again continues where it stopped; the merged result is bit
    for bit that of :func:`vnsim.simulate`. Returns ``(stats by trigger name, engine used)``;
    an interrupt raises ``KeyboardInterrupt`` with every finished block kept.
    """
    from vnsim.api import choose_engine
    from vnsim.engine import run_in_chunks

    cache = Path(cache)
    (cache / "fragments").mkdir(parents=True, exist_ok=True)
    mod, used = choose_engine(scn, engine)
    stats = {}
    for trig in scn.triggers:
        merged = None
        for start in range(0, scn.runs, block):
            stop = min(start + block, scn.runs)
            task = Task(scenario_key(scn, trig, start, stop, used), trig.name, start, stop, {}, used)
            doc = read_fragment(cache, task)
            if doc is None:
                t0 = time.perf_counter()
                part = run_in_chunks(mod.run_chunk, scn, trig, paths=task.paths)
                doc = {"stats": part}
                write_fragment(cache, task, TaskResult(task.key, part, time.perf_counter() - t0, "driver"))
            merged = doc["stats"] if merged is None else merged.merge(doc["stats"])
        stats[trig.name] = merged
    return stats, used


# --- outputs -------------------------------------------------------------------------------------
def merged_stats(sweep: Sweep, out, index: int) -> dict:
    """SchemeStats of point ``index`` by trigger name, merged from its fragments in path order."""
    out = Path(out)
    res = {}
    for name, keys in sweep.plan[index].items():
        stats = None
        for k in keys:
            doc = read_fragment(out, sweep.tasks[k])
            if doc is None:
                raise FileNotFoundError(f"fragment {k} of point {index} ({name}) is missing or damaged")
            stats = doc["stats"] if stats is None else stats.merge(doc["stats"])
        res[name] = stats
    return res


def _axis_cell(v):
    return v if isinstance(v, (int, float, str, bool)) else json.dumps(v)


def point_rows(sweep: Sweep, index: int, stats: dict) -> list[dict]:
    """Rows of ``results.parquet`` for one point: axis values, scheme and every summary metric."""
    from vnsim.api import _flat_row
    from vnsim.metrics import wilson_interval
    from vnsim.results import scheme_summary

    pt = sweep.points[index]
    rows = []
    for name, s in stats.items():
        row = {"point": index, **{k: _axis_cell(v) for k, v in pt.values.items()}, "scheme": name}
        row.update(_flat_row(scheme_summary(s)))
        lo, hi = wilson_interval(int(s.interval_hist[0]), int(s.n_intervals))
        row["interval_frac_below_10ms_ci95_low"], row["interval_frac_below_10ms_ci95_high"] = lo, hi
        row["failed_fraction"] = s.failed_runs / s.runs if s.runs else float("nan")
        lo, hi = wilson_interval(int(s.failed_runs), int(s.runs))
        row["failed_fraction_ci95_low"], row["failed_fraction_ci95_high"] = lo, hi
        rows.append(row)
    return rows


def write_outputs(sweep: Sweep, p: Path, state: dict, info: dict, status: str) -> list[int]:
    """``results.parquet`` (points whose every task is done) and ``sweep.json``; return the incomplete points."""
    import pandas as pd

    from vnsim.results import _atomic_write

    rows, incomplete = [], []
    for pt, per in zip(sweep.points, sweep.plan):
        if all(state.get(k) == "done" for ks in per.values() for k in ks):
            rows += point_rows(sweep, pt.index, merged_stats(sweep, p, pt.index))
        else:
            incomplete.append(pt.index)
    df = pd.DataFrame(rows)
    if not rows:
        df = pd.DataFrame({"point": pd.Series([], dtype="int64"), "scheme": pd.Series([], dtype="str")})
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(df, preserve_index=False)
    table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                           b"vnsim_sweep": _canonical({"axes": sweep.axes, "status": status}).encode()})
    _atomic_write(p / "results.parquet", lambda q: pq.write_table(table, q))
    h = hashlib.sha256((p / "results.parquet").read_bytes()).hexdigest()
    doc = _sweep_doc(sweep, status, state, info | {"incomplete_points": incomplete,
                                                  "results": {"file": "results.parquet", "sha256": h,
                                                              "rows": len(rows)}})
    _atomic_json(p / "sweep.json", doc)
    return incomplete


def load_sweep(out):
    """The results of a sweep directory as an :class:`xarray.Dataset`.

    ``mode = "product"``: dimensions are the axes (named by their keys, e.g.
    ``"vehicle.alphad_deg"``) and ``"scheme"``; ``mode = "zip"``: ``"point"`` and ``"scheme"``,
    with the axis values as coordinates along ``"point"``. Variables are the numeric columns of
    ``results.parquet`` (seconds, metres, degrees, as in ``summary.json``); points not complete
    are NaN. ``attrs`` hold the sweep's name, mode, status, runs and block.
    """
    import pandas as pd

    p = Path(out)
    try:
        doc = json.loads((p / "sweep.json").read_text())
        df = pd.read_parquet(p / "results.parquet")
    except (OSError, ValueError) as exc:
        raise ValueError(f"{p}: not a sweep directory ({exc})") from None
    axes = [a["key"] for a in doc["axes"]]
    num = [c for c in df.columns if c not in ("point", "scheme", *axes) and pd.api.types.is_numeric_dtype(df[c])]
    if doc["mode"] == "product":
        import xarray as xr

        # built by hand: to_xarray() would sort the coordinates; keep the sweep file's order
        levels = [[_axis_cell(v) for v in a["values"]] for a in doc["axes"]] + [list(dict.fromkeys(df["scheme"]))]
        full = pd.MultiIndex.from_tuples(list(itertools.product(*levels)), names=[*axes, "scheme"])
        flat = df.set_index([*axes, "scheme"])[num].reindex(full)
        shape = [len(v) for v in levels]
        dims = [*axes, "scheme"]
        ds = xr.Dataset({c: (dims, flat[c].to_numpy().reshape(shape)) for c in num},
                        coords={d: v for d, v in zip(dims, levels)})
    else:
        ds = df.set_index(["point", "scheme"])[num].to_xarray()
        coords = {}
        for a in doc["axes"]:
            vals = {pt["index"]: _axis_cell(pt["values"][a["key"]]) for pt in doc["points"]}
            coords[a["key"]] = ("point", [vals[i] for i in ds["point"].values])
        ds = ds.assign_coords(coords)
    ds.attrs.update({k: doc.get(k) for k in ("name", "mode", "status", "block") if doc.get(k) is not None})
    if doc.get("runs") is not None:
        ds.attrs["runs"] = doc["runs"]
    return ds
