"""Task functions that fail on purpose, for the sweep's fault-tolerance tests.

They live in an importable module (not in a test file) because the workers of a
sweep import the task function by name.
"""

from __future__ import annotations

import os
from pathlib import Path

from vnsim.sweep import run_task

#: A point index: its tasks raise (``VNSIM_TEST_FAIL_POINT`` names the task data's alphad_deg).
FAIL_ENV = "VNSIM_TEST_FAIL_ALPHAD"
#: A file: the first task to find it missing creates it and kills its own process.
DIE_ENV = "VNSIM_TEST_DIE_MARKER"


def failing_task(task):
    """Raise for the point whose ``vehicle.alphad_deg`` equals ``$VNSIM_TEST_FAIL_ALPHAD``."""
    if float(task.data["vehicle"].get("alphad_deg", 20.0)) == float(os.environ[FAIL_ENV]):
        raise ValueError(f"injected failure at alphad_deg={task.data['vehicle']['alphad_deg']}")
    return run_task(task)


def dying_task(task):
    """The first task run kills its worker process (as the OOM killer would); later ones run."""
    marker = Path(os.environ[DIE_ENV])
    try:
        fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return run_task(task)
    os.close(fd)
    os._exit(9)


#: A directory: each task writes its worker's pid there, then sleeps (the orphan tests kill the driver).
SLEEP_ENV = "VNSIM_TEST_SLEEP_DIR"


def sleepy_task(task):
    """Write ``$VNSIM_TEST_SLEEP_DIR/<pid>`` and sleep a minute (the driver is killed meanwhile)."""
    import time

    (Path(os.environ[SLEEP_ENV]) / str(os.getpid())).write_text("started\n")
    time.sleep(60)
    return run_task(task)
