"""Compatibility: the sweep layer moved to :mod:`vnsim.sweep` (a package, one module per concern).

Kept so that ``from vnsim.experiments import sweep`` and ``vnsim.experiments.sweep.read_sweep``
(older scripts, the README before the move) still work: every public name of :mod:`vnsim.sweep`,
the same objects, nothing else. New code imports :mod:`vnsim.sweep`. To replace a function the
driver calls (a test's ``monkeypatch``), patch :mod:`vnsim.sweep.driver`, not this module.
"""

from vnsim.sweep import (  # noqa: F401 - re-exported for old imports
    ALL_EXECUTORS, EXECUTORS, FRAGMENT_FORMAT, MAX_POINTS, MAX_TASKS, RETRIES, SWEEP_FILES, WAIT_S, Axis,
    DaskExecutor, LocalExecutor, Point, SerialExecutor, Sweep, SweepFile, SweepOutcome, SweepSection, Task,
    TaskResult, WorkerDied, canonical_json, fragment_key, fragment_path, load_fragment, load_sweep, merged_stats,
    package_version, point_rows, read_fragment, read_sweep, run_sweep, run_task, scenario_key, simulate_cached,
    sweep_doc, write_fragment, write_outputs,
)

from vnsim.sweep import __all__  # noqa: F401 - the same list
