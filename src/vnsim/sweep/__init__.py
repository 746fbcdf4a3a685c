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

The package, one module per concern:

* :mod:`vnsim.sweep.spec` — the sweep file's schema, :func:`read_sweep` (points and tasks),
  :func:`fragment_key` (the hash that names a task's result);
* :mod:`vnsim.sweep.store` — fragments: typed, checksummed ``.npz`` files, written atomically;
* :mod:`vnsim.sweep.executors` — :func:`run_task` (what a worker runs) and the local, serial and
  Dask executors;
* :mod:`vnsim.sweep.driver` — :func:`run_sweep`: locking, submitting, retries, final status;
* :mod:`vnsim.sweep.outputs` — ``sweep.json``, ``results.parquet``, :func:`load_sweep`;
* :mod:`vnsim.sweep.cache` — :func:`simulate_cached`, the same fragments for a scenario built in
  code (``vnsim reproduce``).

The names below are the public API (``from vnsim import sweep``; ``vnsim.load_sweep`` is
:func:`load_sweep`). ``vnsim.experiments.sweep``, where this code lived before, re-exports
them for old imports; new code imports :mod:`vnsim.sweep`.
"""

from vnsim.sweep.cache import scenario_key, simulate_cached
from vnsim.sweep.driver import SWEEP_FILES, WAIT_S, SweepOutcome, run_sweep
from vnsim.sweep.executors import (ALL_EXECUTORS, EXECUTORS, RETRIES, DaskExecutor, LocalExecutor, SerialExecutor,
                                   WorkerDied, run_task)
from vnsim.sweep.outputs import load_sweep, merged_stats, point_rows, sweep_doc, write_outputs
from vnsim.sweep.spec import (FRAGMENT_FORMAT, MAX_POINTS, MAX_TASKS, Axis, Point, Sweep, SweepFile, SweepSection,
                              Task, TaskResult, canonical_json, fragment_key, package_version, read_sweep)
from vnsim.sweep.store import fragment_path, load_fragment, read_fragment, write_fragment

__all__ = ["ALL_EXECUTORS", "EXECUTORS", "FRAGMENT_FORMAT", "MAX_POINTS", "MAX_TASKS", "RETRIES", "SWEEP_FILES",
           "WAIT_S", "Axis", "DaskExecutor", "LocalExecutor", "Point", "SerialExecutor", "Sweep", "SweepFile",
           "SweepOutcome", "SweepSection", "Task", "TaskResult", "WorkerDied", "canonical_json", "fragment_key",
           "fragment_path", "load_fragment", "load_sweep", "merged_stats", "package_version", "point_rows",
           "read_fragment", "read_sweep", "run_sweep", "run_task", "scenario_key", "simulate_cached", "sweep_doc",
           "write_fragment", "write_outputs"]
