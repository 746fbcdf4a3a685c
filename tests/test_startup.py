"""The ``vnsim`` command imports only what it uses (issue 28: start in under a second).

Not timed (times depend on the machine; ``benchmarks/startup.py`` measures them): each test runs
the command, or the import, in a fresh process and looks at ``sys.modules`` when it ends. A heavy
package imported at module level, or by a helper on the way (``pyarrow.array`` imports pandas on
its first call), shows up here as a failure naming the package.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

#: never imported by ``import vnsim`` nor by the command line's module (``vnsim --help``): the
#: library's API and configuration schemas, the simulation, the result files, the plots, the
#: sweeps' cluster, the robots and the gym each import theirs where they are used (pydantic is not
#: here: typer imports it to parse a command's options)
NOT_FOR_HELP = ("vnsim.api", "vnsim.config", "numpy", "pandas", "scipy", "pyarrow", "xarray", "matplotlib", "dask",
                "distributed", "numba", "mujoco", "gymnasium")
#: never imported by ``vnsim run`` (simulating, writing the result set): pandas is for
#: ``to_pandas()`` and reading, matplotlib for summary.png (``--no-plot`` here); of SciPy only ``scipy.special`` is used
#: (the Clopper–Pearson bounds of summary.json), and numba imports scipy and ``scipy.linalg`` itself
NOT_FOR_RUN = ("pandas", "xarray", "matplotlib", "dask", "distributed", "mujoco", "gymnasium", "scipy.stats",
               "scipy.optimize", "scipy.integrate", "scipy.interpolate", "rich.traceback")

#: runs ``sys.argv[1]`` (Python code) in this process and writes the names in sys.modules at exit
#: (also after a SystemExit: the command line exits through it) to the file ``sys.argv[2]``
CHILD = """
import atexit, json, sys
code, out = sys.argv[1], sys.argv[2]
atexit.register(lambda: open(out, "w").write(json.dumps(sorted(sys.modules))))
sys.argv = ["vnsim", *sys.argv[3:]]
exec(code)
"""
RUN_COMMAND = "from vnsim.__main__ import main; sys.exit(main())"


def modules_after(tmp_path, code: str, *argv: str, rc: int = 0) -> set[str]:
    """The modules a fresh Python has imported after running ``code`` (with ``sys.argv[1:] = argv``)."""
    out = tmp_path / "modules.json"
    proc = subprocess.run([sys.executable, "-c", CHILD, code, str(out), *argv], capture_output=True, text=True,
                          cwd=ROOT)
    assert proc.returncode == rc, proc.stderr[-3000:]
    return set(json.loads(out.read_text()))


def imported(modules: set[str], names) -> list[str]:
    """Those of ``names`` (a package, or one module of it) found in ``modules``."""
    return sorted(n for n in names if n in modules)


def test_the_check_sees_an_import(tmp_path):
    """The child reports what its code imports (so the checks below cannot pass on an empty list)."""
    mods = modules_after(tmp_path, "import vnsim, pyarrow")
    assert "vnsim" in mods and imported(mods, NOT_FOR_HELP) == ["numpy", "pyarrow"]  # pyarrow imports numpy


def test_import_vnsim_imports_nothing_heavy(tmp_path):
    """``import vnsim`` is instant: every public name is imported on first use (vnsim/__init__.py)."""
    mods = modules_after(tmp_path, "import vnsim")
    assert imported(mods, ("typer", "rich", "pydantic", *NOT_FOR_HELP)) == []


@pytest.mark.parametrize("argv", [[], ["--help"], ["run", "--help"], ["--version"]],
                         ids=["no-arguments", "help", "run-help", "version"])
def test_help_imports_nothing_heavy(tmp_path, argv):
    """``vnsim --help`` (which imports the whole command line, every command registered), a command's help
    and ``--version`` load neither the library nor its numerical stack (a command does: vnsim.__main__)."""
    mods = modules_after(tmp_path, RUN_COMMAND, *argv, rc=2 if not argv else 0)
    assert "vnsim.cli" in mods and "vnsim.experiments.robots.cli" in mods and "vnsim.live.cli" in mods
    assert imported(mods, NOT_FOR_HELP) == []


def _run_modules(tmp_path, engine: str, *extra: str) -> set[str]:
    return modules_after(tmp_path, RUN_COMMAND, "run", "paper/states", "--runs", "1", "--engine", engine,
                         "--out", str(tmp_path / "out"), "--no-plot", *extra)


def test_run_writes_results_without_pandas(tmp_path):
    """``vnsim run`` through to its files (the reference engine on 0.2 s: no kernel to compile)."""
    mods = _run_modules(tmp_path, "reference", "--set", "scenario.horizon=0.2")
    assert (tmp_path / "out" / "samples.parquet").is_file() and "pyarrow.parquet" in mods
    assert imported(mods, NOT_FOR_RUN) == []


@pytest.mark.slow
def test_fast_run_imports_only_what_it_uses(tmp_path):
    """The same with the fast engine (the kernels load from numba's cache; compiled first when it is cold)."""
    mods = _run_modules(tmp_path, "fast")
    assert (tmp_path / "out" / "samples.parquet").is_file() and "vnsim.engine.fast" in mods
    assert imported(mods, NOT_FOR_RUN) == []


@pytest.mark.parametrize("values", [
    np.arange(5.0), np.array([1.0, np.nan, -np.inf, -0.0]), np.arange(5), np.arange(5, dtype=np.int32),
    np.arange(5, dtype=np.uint8), np.float32([1.5, 2]), np.arange(10.0)[::3], np.array([True, False, True] * 5),
    np.array(["ST-sdebb", "ET", "périodique", ""]), np.asarray([]), np.array([], dtype="<U3"),
    ["a", "bc"], [1, 2], np.arange(4.0).reshape(2, 2), np.array(["2026-01-01"], dtype="datetime64[D]"),
    np.arange(3, dtype=">f8"), np.array(["x", 1], dtype=object),
], ids=repr)
def test_arrow_array_is_pyarrow_array(values):
    """The result files' columns built from their buffers are what ``pyarrow.array`` gives, to the byte."""
    import io

    import pyarrow as pa
    import pyarrow.parquet as pq

    from vnsim.results import arrow_array

    def parquet(column):
        buf = io.BytesIO()
        pq.write_table(pa.Table.from_arrays([column], names=["c"]), buf)
        return buf.getvalue()

    try:
        want = pa.array(np.asarray(values))
    except (pa.ArrowException, TypeError, ValueError) as exc:  # 2-D, mixed objects: the same error
        with pytest.raises(type(exc)):
            arrow_array(values)
        return
    got = arrow_array(values)
    got.validate(full=True)
    assert got.type == want.type and got.null_count == want.null_count
    assert parquet(got) == parquet(want)
