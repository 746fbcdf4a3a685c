"""Start-up time of the ``vnsim`` command (issue 28: "start in under a second").

Each number comes from fresh processes (a start-up is a whole process), best of ``--repeat``:

* ``help``: ``vnsim --help`` (target at most 0.3 s);
* ``run_cached``: ``vnsim run scenarios/paper/states.toml --runs 1 --out TMP --force --no-plot`` with a warm
  numba cache (target at most 1.0 s): one run first fills the cache if it is cold (its time is
  ``warmup_s``; about 20 s to 2 min when it compiles), the timed runs load the kernels from it;
* ``python``: ``python -c pass``, the interpreter's own start, which every number above includes;
* ``run_cached_with_figure``: the same run as a user types it, which also draws ``summary.png``
  (matplotlib imported, the figure drawn and written; vnsim run's default);
* ``phases``: one process that does what ``vnsim run`` does, step by step, timed with
  ``perf_counter`` (best of the repeats per phase): importing the command line and the library's
  API (``imports``), loading the scenario, the first simulation (importing the fast engine and loading its kernels from the
  cache, then simulating), the same simulation again (simulating only, so the kernels' load is
  the difference) and writing the result set (the writer's imports and the files);
* the imports (``python -X importtime``) of ``import vnsim``, of ``vnsim --help`` and of the cached
  run: the total, the 10 outermost imports with the largest cumulative time (the outermost ones
  do not overlap, so they add up to the total; an import inside a function is outermost), the 10
  top-level packages with the most time of their own, and which heavy packages were imported.

Python's bytecode cache: the numbers above are taken as a user's Python runs (each module's
bytecode written once, read after), with ``PYTHONDONTWRITEBYTECODE`` unset and
``PYTHONPYCACHEPREFIX`` a temporary directory (so the source tree is left as it is; the warm-up
runs fill it). Where the environment sets ``PYTHONDONTWRITEBYTECODE`` (this project's dev
machines do), every start compiles vnsim's sources again: ``as_given`` times ``help`` and
``run_cached`` in the environment as it is, for comparison.

    python benchmarks/startup.py [--repeat 5] [--out benchmarks/startup.json]

The machine may be shared: the load average before and after is recorded. From another script
(``benchmarks/bench.py``): ``startup.measure(repeat)`` returns the same document, writing nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SCENARIO = ROOT / "scenarios" / "paper" / "states.toml"
PY = sys.executable
#: packages whose import costs a start-up a noticeable time: each only where it is used
HEAVY = ("pandas", "scipy", "pyarrow", "xarray", "matplotlib", "dask", "distributed", "mujoco", "gymnasium",
         "numba", "pydantic", "rich", "typer", "numpy")
#: the phases of a cached ``vnsim run`` in one process (``phases``); prints one JSON line
PHASES_CODE = """
import json, sys, tempfile, time
T = time.perf_counter
t0 = T()
import vnsim.cli
from vnsim import api
t1 = T()
scn = api.load_scenario(sys.argv[1], runs=1)
t2 = T()
res = api.simulate(scn)
t3 = T()
api.simulate(scn)
t4 = T()
with tempfile.TemporaryDirectory() as tmp:
    res.save(tmp, force=True)
    t5 = T()
print(json.dumps({"imports": t1 - t0, "load_scenario": t2 - t1, "first_simulate": t3 - t2,
                  "simulate_again": t4 - t3, "save": t5 - t4}))
"""


def vnsim_command() -> list[str]:
    """``vnsim`` as a user runs it: the console script next to this Python, else ``python -m vnsim``."""
    script = Path(PY).parent / "vnsim"
    return [str(script)] if script.exists() else [PY, "-m", "vnsim"]


def _git_commit() -> str | None:
    """The checkout's commit (``-dirty`` with uncommitted changes), None outside a git checkout."""
    try:
        return subprocess.run(["git", "describe", "--always", "--dirty"], capture_output=True, text=True, cwd=ROOT,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def _load() -> list[float] | None:
    return [round(v, 2) for v in os.getloadavg()] if hasattr(os, "getloadavg") else None


def bytecode_env(prefix: str) -> dict:
    """This environment with Python's bytecode cache on, kept under ``prefix`` (module docstring)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    return {**env, "PYTHONPYCACHEPREFIX": prefix}


def _run(cmd: list[str], env: dict | None = None) -> subprocess.CompletedProcess:
    """``cmd`` in a fresh process; a failure stops the benchmark with the command's own message."""
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {proc.returncode}:\n{proc.stderr[-2000:]}")
    return proc


def wall_times(cmd: list[str], repeat: int, env: dict | None = None) -> dict:
    """Wall times (s) of ``repeat`` fresh processes of ``cmd``: best, median and all of them; and the best
    CPU time (user + system, s), which another load on a shared machine disturbs less than the wall."""
    walls, cpus = [], []
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        _run(cmd, env)
        walls.append(time.perf_counter() - t0)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return {"best_s": min(walls), "median_s": sorted(walls)[len(walls) // 2], "walls_s": walls,
            "best_cpu_s": min(cpus)}


def parse_importtime(stderr: str) -> list[tuple[str, int, float, float]]:
    """``python -X importtime`` lines as ``(module, depth, self ms, cumulative ms)``, in the order printed."""
    rows = []
    for line in stderr.splitlines():
        m = re.match(r"import time:\s+(\d+) \|\s+(\d+) \| ( *)(\S+)", line)
        if m:  # the header line ("self [us] | cumulative | imported package") does not match
            rows.append((m[4], len(m[3]) // 2, int(m[1]) / 1e3, int(m[2]) / 1e3))
    return rows


def import_summary(stderr: str, top: int = 10) -> dict:
    """The totals and top lists of one process's ``-X importtime`` output (module docstring)."""
    rows = parse_importtime(stderr)
    outer = sorted((r for r in rows if r[1] == 0), key=lambda r: -r[3])
    own: dict[str, float] = {}
    for name, _, self_ms, _ in rows:
        own[name.split(".")[0]] = own.get(name.split(".")[0], 0.0) + self_ms
    loaded = {name.split(".")[0] for name, *_ in rows}
    return {"total_ms": round(sum(r[3] for r in outer), 1),
            "top_cumulative_ms": [[name, round(cum, 1)] for name, _, _, cum in outer[:top]],
            "top_packages_self_ms": [[k, round(v, 1)] for k, v in sorted(own.items(), key=lambda kv: -kv[1])[:top]],
            "heavy_imported": sorted(p for p in HEAVY if p in loaded)}


def importtime(cmd_args: list[str], repeat: int, env: dict | None = None) -> dict:
    """:func:`import_summary` of the run of ``python -X importtime`` with ``cmd_args`` whose total is smallest."""
    runs = [import_summary(_run([PY, "-X", "importtime", *cmd_args], env).stderr) for _ in range(repeat)]
    return min(runs, key=lambda s: s["total_ms"])


def measure(repeat: int = 5, scenario: Path = SCENARIO) -> dict:
    """Every number of the module docstring, as one JSON-able document (writes nothing but temporary files)."""
    vnsim = vnsim_command()
    load_before = _load()
    with tempfile.TemporaryDirectory(prefix="vnsim-startup-") as tmp:
        env = bytecode_env(str(Path(tmp) / "pycache"))
        # the run without its figure (what the start-up target measures: imports, kernel, simulation, results);
        # the default run, which also draws summary.png (matplotlib), is timed beside it
        run = [*vnsim, "run", str(scenario), "--runs", "1", "--out", str(Path(tmp) / "out"), "--force", "--no-plot"]
        run_plot = run[:-1]
        t0 = time.perf_counter()
        _run(run, env)  # fills the numba cache if it is cold, and the bytecode cache
        warmup = time.perf_counter() - t0
        for warm in ([*vnsim, "--help"], [PY, "-c", PHASES_CODE, str(scenario)]):
            _run(warm, env)  # the bytecode of what only these import
        doc = {
            "python": wall_times([PY, "-c", "pass"], repeat, env),
            "help": wall_times([*vnsim, "--help"], repeat, env),
            "run_cached": {**wall_times(run, repeat, env), "warmup_s": warmup},
            "run_cached_with_figure": wall_times(run_plot, repeat, env),
        }
        phases = [json.loads(_run([PY, "-c", PHASES_CODE, str(scenario)], env).stdout.splitlines()[-1])
                  for _ in range(repeat)]
        doc["phases_s"] = {k: min(p[k] for p in phases) for k in phases[0]}
        doc["phases_s"]["kernel_load"] = max(doc["phases_s"]["first_simulate"] - doc["phases_s"]["simulate_again"], 0.0)
        doc["imports"] = {
            "import vnsim": importtime(["-c", "import vnsim"], repeat, env),
            "vnsim --help": importtime(["-m", "vnsim", "--help"], repeat, env),
            "vnsim run (cached)": importtime(["-m", "vnsim", *run[len(vnsim):]], repeat, env),
        }
        doc["as_given"] = {"PYTHONDONTWRITEBYTECODE": os.environ.get("PYTHONDONTWRITEBYTECODE"),
                           "help": wall_times([*vnsim, "--help"], repeat),
                           "run_cached": wall_times(run, repeat)}
        package = _run([PY, "-c", "import vnsim; print(vnsim.__path__[0])"], env).stdout.strip()
    return {"scenario": str(scenario.relative_to(ROOT)) if scenario.is_relative_to(ROOT) else str(scenario),
            "commit": _git_commit(), "vnsim_package": package, "repeat": repeat, "targets_s": {"help": 0.3, "run_cached": 1.0}, **doc,
            "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
                        "load_average_before": load_before, "load_average_after": _load()},
            "note": "fresh processes, best of `repeat` (medians and every wall beside), Python's bytecode cache "
                    "on (as_given: the environment as it is); run_cached: `vnsim run <scenario> --runs 1 --out TMP "
                    "--force` with the numba cache warm; phases: one process doing what `vnsim run` does, "
                    "kernel_load = first_simulate - simulate_again"}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5, help="fresh processes per number (the best is reported)")
    ap.add_argument("--out", default=str(HERE / "startup.json"), help="where to write the JSON document")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error("--repeat: at least 1")
    doc = measure(args.repeat)
    Path(args.out).write_text(json.dumps(doc, indent=2) + "\n")
    print(f"vnsim --help {doc['help']['best_s']:.3f} s (target {doc['targets_s']['help']}), cached vnsim run "
          f"{doc['run_cached']['best_s']:.3f} s (target {doc['targets_s']['run_cached']}), python -c pass "
          f"{doc['python']['best_s']:.3f} s; phases "
          + ", ".join(f"{k} {v:.3f}" for k, v in doc["phases_s"].items())
          + f" s; as given (PYTHONDONTWRITEBYTECODE={doc['as_given']['PYTHONDONTWRITEBYTECODE']}): --help "
            f"{doc['as_given']['help']['best_s']:.3f} s, cached run {doc['as_given']['run_cached']['best_s']:.3f} s"
          + f"; wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
