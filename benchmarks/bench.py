"""Speed, compile time and memory of the fast engine, against a scalar C reference, the reference engine and solve_ivp.

Run ``python benchmarks/bench.py`` (full mode, about 6–12 minutes on 2 idle cores; it measures
1e6 ST-markov paths only where 1e5 paths say that takes at most ``--million-budget`` = 300 seconds,
else it extrapolates from 1e5, marked so) or ``python benchmarks/bench.py --quick`` (a few
minutes: fewer paths, shorter horizons, each marked in the results). Writes
``benchmarks/results.json``; ``benchmarks/table.py`` renders it as the README's table, with the
numbers of ``benchmarks/results_9b6f09b.json`` (the last full run before the lane engine) beside
the new ones.

Set-up: fig:states (``scenarios/paper/states.toml``: α–L defaults, Gilbert–Elliott, ST with
G = markov / sdebb, ET σ = 0.1591, periodic 0.04 s). A *sample-step* (path-step) is one path
advanced by one ``dt`` = 1 ms; *path-seconds per second* is simulated time × paths / wall time.

(a) The fast engine (``vnsim.engine.fast.run_scheme``), with 1 and 2 numba threads.

(C) ``c_reference/states_st_markov.c``: the ST-markov and ET schemes written in scalar C, one
path at a time (``scheme=``), built here with the system compiler (``$CC``, default ``cc``) into
a temporary directory, four ways:

* ``-DVNSIM_OWN_MATH -ffp-contract=off`` at ``-O2`` and at ``-O3 -march=native``: vnsim's own
  elementary functions in C (``c_reference/vnsim_elementary.h``), which both engines bind. These
  are checked against the fast engine path by path, on ``--check-paths`` paths of each scheme
  (every transmission's time, R_k, U and saturation, the R_k counts, failures, tracking errors,
  final states: equal to the bit), and as totals on a harsher variant with lost-link failures;
* libm, "as a user would write it", ``-O2`` and ``-O3 -march=native`` (GCC's default
  ``-ffp-contract=fast``: FMA where the CPU has it). These are timed: in a child process with
  ``NUMBA_NUM_THREADS=1``, C and fast runs alternate on the same paths (so both see the same
  load), for ST-markov and ET; the ratio reported is C time / fast time per core (above 1: the
  fast engine is faster), best of the rounds each;
* the same as a user sees it: ``vnsim run`` of 10 000 paths of fig:states ST-markov (a copy of
  states.toml with that trigger only) on one core (``taskset -c 0`` where present,
  ``NUMBA_NUM_THREADS=1``), warm numba cache, the whole process (start-up, writing the results)
  against the whole C process on the same paths, alternating.

(b) The reference engine (NumPy, vectorised over the paths of a chunk: 100 paths over 2 s).

(c) What a SciPy user would write: per path, ``solve_ivp`` (RK45, rtol 1e-6, atol 1e-9) from
one transmission to the next, the same blocks at each ``t_k`` (the SPEC 4 sequence
``semantics.transmission`` as the reference engine binds it, on one path), the tracking error
from ``t_eval`` on the 1 ms grid; for ET one ``solve_ivp`` call per 1 ms grid interval (the
condition is checked on the grid).

Many paths: ST-markov, 1e5 (and 1e6, see above) paths × 10 s with every core (numba's default
threads) through the API (``fast.run_scheme``), wall time and peak RSS in a fresh process.

Compile time: every trigger kind of a model × channel shares one compiled kernel, so the cold
compile is the first ``vnsim run paper/states --runs 1`` in a fresh process with an empty numba
cache (``NUMBA_CACHE_DIR`` a new temporary directory): the wall time of that whole process. Then
the cached start-up: the same command with that cache, best of 3 (both ``--no-plot``: the figure that
``vnsim run`` draws by default is timed beside them by ``benchmarks/startup.py``). Beside it, each in a fresh process
with an empty cache: the tests' plugin model (``tests/plugin_pkg``, installed as a dist-info on
``PYTHONPATH``: ``vnsim run scalar.toml --runs 1``) and ``vnsim warmup`` of every bundled scenario; and
``benchmarks/startup.py`` (``vnsim --help``, the cached run, its phases, ``-X importtime`` summaries).
CI's compile CPU is read from ``benchmarks/ci_compile.json`` (the numba compile seconds of the whole
suite run from an empty cache, ``VNSIM_TEST_PROFILE``; see that file's note).

The arithmetic bound (:func:`bench_bound`): the vector lane-operations per lane-step of each lane loop,
counted in its optimised LLVM IR, against this CPU's SIMD floating-point pipes × doubles per vector ×
clock, beside the measured ns per lane-step.

Accuracy of the elementary functions: read from ``elementary_accuracy.json`` (exp … power) and
``elementary_accuracy_trig.json`` (sin, cos, arctan2) where present (written by
``elementary_accuracy.py`` / ``elementary_accuracy_trig.py``: ~5 minutes each, not rerun here).

The machine may be shared: the load average is recorded at every stage (``load_average``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SCENARIO = ROOT / "scenarios" / "paper" / "states.toml"
C_DIR = HERE / "c_reference"
C_SOURCE = C_DIR / "states_st_markov.c"
C_SCHEMES = ("ST-markov", "ET")
#: the C builds: flags after ``$CC``; "own-*" use vnsim's elementary functions (checked to the bit),
#: "libm-*" the C library's, as a user would write it (timed)
C_BUILDS = {
    "own-O2": ["-O2", "-ffp-contract=off", "-DVNSIM_OWN_MATH"],
    "own-O3-native": ["-O3", "-march=native", "-ffp-contract=off", "-DVNSIM_OWN_MATH"],
    "libm-O2": ["-O2"],
    "libm-O3-native": ["-O3", "-march=native"],
}
CHECK_BUILDS = ("own-O2", "own-O3-native")
TIME_BUILDS = ("libm-O2", "libm-O3-native")
#: the last full run before the lane engine and vnsim's own elementary functions (its results.json)
BEFORE = HERE / "results_9b6f09b.json"
BEFORE_COMMIT = "9b6f09b"
ACCURACY_FILES = ("elementary_accuracy.json", "elementary_accuracy_trig.json")
PY = sys.executable


def states_scenario():
    """The fig:states scenario: the bundled file if present, else built directly."""
    if SCENARIO.exists():
        try:
            from vnsim.api import load_scenario
            return load_scenario(SCENARIO), str(SCENARIO.relative_to(ROOT))
        except ImportError:
            pass
    from vnsim.channel import SDEBB, GilbertElliott
    from vnsim.codec import BoxQuantizer
    from vnsim.dynamics import AlphaL
    from vnsim.scenario import Scenario
    from vnsim.triggers import EventTriggered, Periodic, SelfTriggered
    triggers = (SelfTriggered("ST-sdebb", "sdebb", 3.0, 1.0, 7.77, 0.001, SDEBB()),
                SelfTriggered("ST-markov", "markov", 3.0, 1.0, 3.33, 0.001, SDEBB()),
                EventTriggered("ET", 0.1591), Periodic("periodic-40ms", 0.04))
    return Scenario("paper-states", AlphaL(), GilbertElliott(), BoxQuantizer(), triggers, seed=1), "built in"


def rate(wall, paths, scn):
    steps = paths * scn.n_steps
    return {"wall_s": wall, "paths": paths, "horizon_s": scn.horizon, "sample_steps": steps,
            "ns_per_sample_step": wall / steps * 1e9, "path_s_per_s": paths * scn.horizon / wall}


def best_of(fn, repeat):
    best = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        dt = time.perf_counter() - t0
        best = dt if best is None else min(best, dt)
    return best, out


LOAD: dict = {}


def note_load(stage):
    """Record the 1/5/15-minute load average at ``stage`` (the machine may be shared)."""
    if hasattr(os, "getloadavg"):
        LOAD[stage] = [round(v, 2) for v in os.getloadavg()]


# --- (a) fast engine --------------------------------------------------------------------------------
def bench_fast(scn, runs, repeat):
    import numba

    from vnsim.engine import fast
    for trig in scn.triggers:  # compile / load from cache
        fast.run_chunk(scn, trig, np.arange(2))
    out = {}
    for threads in (1, 2):
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        row = {}
        for trig in scn.triggers:
            wall, stats = best_of(lambda: fast.run_scheme(scn, trig, runs=runs), repeat)
            per_run = stats.transmissions / max(stats.survivors, 1)
            row[trig.name] = rate(wall, runs, scn) | {"transmissions_per_run": per_run}
        row["all_triggers_wall_s"] = sum(r["wall_s"] for r in row.values())
        row["numba_threads"] = numba.get_num_threads()
        out[str(threads)] = row
        print(f"fast, {threads} thread(s): " + ", ".join(
            f"{k} {v['ns_per_sample_step']:.0f} ns" for k, v in row.items() if isinstance(v, dict))
            + f"; {runs} runs x 4 triggers {row['all_triggers_wall_s']:.2f} s", flush=True)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    return out


# --- (C) the scalar C reference of ST-markov ----------------------------------------------------------


# --- (C) the scalar C reference of ST-markov and ET -------------------------------------------------
def c_arguments(scn, trig) -> list[str]:
    """The C program's ``key=value`` arguments: the scheme and the loaded scenario's constants, as hex floats (exact).

    Refuses a scenario that is not the one the C program implements (α–L without disturbance,
    Gilbert–Elliott "prefix" without fades, box quantizer "count"/"none", ST with G = markov or ET).
    """
    from vnsim.channel.base import C_POWER, C_SLOT
    from vnsim.channel.gilbert_elliott import GilbertElliott
    from vnsim.codec.quantizer import Q_UMIN
    from vnsim.dynamics.alpha_l import P_ALPHAD, P_KALPHA, P_KL, P_KV, P_KW, P_LD, AlphaL
    from vnsim.engine import semantics
    from vnsim.triggers import EventTriggered
    from vnsim.triggers.self_triggered import T_C, T_FLOOR, T_LE, T_RHO, SelfTriggered
    cfg, inp = semantics.config(scn, trig), semantics.inputs(scn, trig)
    q = scn.quantizer
    st = type(trig) is SelfTriggered and trig.G == "markov"
    et = type(trig) is EventTriggered
    ok = (type(scn.model) is AlphaL and cfg.M == 0.0 and type(scn.channel) is GilbertElliott
          and scn.channel.received == "prefix" and not scn.channel.fades and q.bound == "none"
          and q.on_saturation == "count" and (st or et) and not np.any(inp.xh0) and len(inp.weights) == 2
          and cfg.packets <= 16)
    if not ok:
        raise ValueError(f"the C reference implements fig:states {' and '.join(C_SCHEMES)} only, "
                         f"not {trig.name!r} of {scn.name!r}")
    mp, cp, tp = inp.mp, inp.cp, inp.tp
    vals = dict(seed=cfg.seed, n_steps=cfg.n_steps, dt=cfg.dt, horizon=cfg.horizon, lost_link_s=cfg.lost_link_s,
                n_rate=cfg.n_rate, U0=cfg.U0, L_e_box=cfg.L_e, L_w=cfg.L_w, M=cfg.M, stab_m=cfg.stab_m,
                Ld=mp[P_LD], alphad=mp[P_ALPHAD], K_L=mp[P_KL], K_alpha=mp[P_KALPHA], kv=mp[P_KV], kw=mp[P_KW],
                power=cp[C_POWER], packets=cfg.packets, slot=cp[C_SLOT], U_min=inp.qp[Q_UMIN],
                L0=inp.x0[0], alpha0=inp.x0[1], w_L=inp.weights[0], w_alpha=inp.weights[1])
    if st:
        vals |= dict(L_e=tp[T_LE], rho=tp[T_RHO], c=tp[T_C], T_floor=tp[T_FLOOR])
    else:
        vals["sigma"] = tp[0]
    return [f"scheme={'ST-markov' if st else 'ET'}"] + [f"{k}={float(v).hex()}" for k, v in vals.items()]


def _compiler():
    return os.environ.get("CC", "cc")


def build_c(outdir: Path, name: str) -> tuple[Path, dict]:
    """Compile build ``name`` of :data:`C_BUILDS` of the C reference into ``outdir``."""
    cc, flags = _compiler(), C_BUILDS[name]
    exe = outdir / f"states_{name}"
    subprocess.run([cc, *flags, "-o", str(exe), str(C_SOURCE), "-lm"], check=True, capture_output=True, text=True,
                   cwd=C_DIR)
    version = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout.splitlines()[:1]
    return exe, {"command": " ".join([cc, *flags, "-o", exe.name, C_SOURCE.name, "-lm"]),
                 "compiler": version[0] if version else cc}


def run_c(exe, args, first, n, log=None):
    """Per-path rows, the wall and CPU time of the C program's simulation loop (not its start-up), and the
    transmissions it logged (``log``: a path or ``"all"``) as ``{path: array (k, 4): t, R, U_before, saturated}``."""
    cmd = [str(exe), *args, f"first={first}", f"paths={n}"] + ([f"log={log}"] if log is not None else [])
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.splitlines()
    cols = ("path", "n_tx", "failed", "code", "fail_time", "err_L", "err_alpha", "L_end", "alpha_end")
    rows, tx = [], {}
    for line in out:
        if line[:1].isdigit():
            v = line.split()
            rows.append(dict(zip(cols, map(float, v[:9]))) | {"R_counts": [int(r) for r in v[9:-1]],
                                                              "saturations": int(v[-1])})
        elif line.startswith("tx "):
            _, p, t, R, U, sat = line.split()
            tx.setdefault(int(p), []).append([float.fromhex(t), int(R), float.fromhex(U), int(sat)])
    wall = float(next(line.split()[1] for line in out if line.startswith("wall_s")))
    cpu = float(next(line.split()[1] for line in out if line.startswith("cpu_s")))
    return rows, (wall, cpu), {p: np.array(v, dtype=np.float64).reshape(-1, 4) for p, v in tx.items()}


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))) if a.size else 0.0


def _bits_equal(a, b) -> bool:
    """Equal to the bit (any NaN equals any NaN: C prints "nan")."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if a.shape != b.shape:
        return False
    both_nan = np.isnan(a) & np.isnan(b)
    return bool(np.all(both_nan | (a.view(np.uint64) == b.view(np.uint64))))


def check_c(exes, scn, trig, n_paths, engine=None):
    """Paths ``0..n_paths-1`` of each C build in ``exes`` against ``engine`` (a module with ``run_chunk``; default
    the fast engine), one path at a time, to the bit."""
    if engine is None:
        from vnsim.engine import fast as engine
    scn_s = dataclasses.replace(scn, sample_paths=n_paths)  # every path keeps its transmission log
    mine = []
    for p in range(n_paths):
        s = engine.run_chunk(scn_s, trig, np.array([p]))
        smp = s.samples[0]
        mine.append({"tx": smp["tx"], "failed": bool(smp["failed"]), "fail_time": smp["fail_time"],
                     "R_counts": [int(r) for r in s.R_counts], "err": s.err_sum, "final": s.final_min})
    args = c_arguments(scn, trig)
    out = {"paths": n_paths, "engine": engine.__name__, "transmissions_engine": int(sum(len(m["tx"]) for m in mine)),
           "failed_engine": int(sum(m["failed"] for m in mine)), "builds": {}}
    for name, exe in exes.items():
        rows, _, tx = run_c(exe, args, 0, n_paths, log="all")
        differ = set()
        same = dict.fromkeys(("transmissions", "R_counts", "failures", "tracking_error", "final_state"), True)
        err_c, err_f, fin_c, fin_f = [], [], [], []
        for r, m in zip(rows, mine):
            p = int(r["path"])
            ok = {"transmissions": _bits_equal(tx.get(p, np.zeros((0, 4))), m["tx"]),
                  "failures": bool(r["failed"]) == m["failed"] and _bits_equal(r["fail_time"], m["fail_time"])}
            if not m["failed"]:
                e = [r["err_L"] / scn.horizon, r["err_alpha"] / scn.horizon]
                ok |= {"R_counts": r["R_counts"] == m["R_counts"], "tracking_error": _bits_equal(e, m["err"]),
                       "final_state": _bits_equal([r["L_end"], r["alpha_end"]], m["final"])}
                err_c.append(e)
                err_f.append(m["err"])
                fin_c.append([r["L_end"], r["alpha_end"]])
                fin_f.append(m["final"])
            for k, v in ok.items():
                same[k] &= v
                if not v:
                    differ.add(p)
        out["builds"][name] = {f"{k}_equal": v for k, v in same.items()} | {
            "paths_compared": len(rows), "paths_differing": sorted(differ),
            "max_rel_diff_tracking_error": _rel(err_c, err_f), "max_rel_diff_final_state": _rel(fin_c, fin_f)}
    out["equal_to_the_bit"] = all(not b["paths_differing"] and b["paths_compared"] == n_paths
                                  for b in out["builds"].values())
    print(f"C vs fast, {trig.name}, path by path:", out, flush=True)
    return out


def variant(scn, trig):
    """A harsher fig:states (weak channel, large initial bearing: lost-link failures; ST: small c)."""
    from vnsim.triggers.self_triggered import SelfTriggered
    var = dataclasses.replace(scn, channel=dataclasses.replace(scn.channel, power=2.0),
                              model=dataclasses.replace(scn.model, alpha0=float(np.deg2rad(-60.0))))
    if isinstance(trig, SelfTriggered):
        return var, dataclasses.replace(trig, c=0.05), "power 2, alpha0 -60 deg, c 0.05"
    return var, trig, "power 2, alpha0 -60 deg"


def check_c_variant(exes, scn, trig, n_paths):
    """:func:`variant` on each C build of ``exes`` against the fast engine, as totals over ``n_paths`` paths."""
    from vnsim.engine import fast
    from vnsim.metrics import exact_sum, from_fixed
    var, vtrig, what = variant(scn, trig)
    s = fast.run_chunk(var, vtrig, np.arange(n_paths))
    out = {"variant": what, "paths": n_paths, "failed_fast": s.failed_runs, "transmissions_fast": s.transmissions,
           "builds": {}}
    for name, exe in exes.items():
        rows, _, _ = run_c(exe, c_arguments(var, vtrig), 0, n_paths)
        ok = [r for r in rows if not r["failed"]]
        err = from_fixed(tuple(exact_sum([r[k] / var.horizon for r in ok]) for k in ("err_L", "err_alpha")))
        b = {"failed_c": len(rows) - len(ok),
             "failure_times_equal": sorted(r["fail_time"] for r in rows if r["failed"]) == sorted(s.failure_times),
             "transmissions_c": int(sum(r["n_tx"] for r in ok)),
             "R_counts_equal": [sum(r["R_counts"][k] for r in ok) for k in range(len(s.R_counts))] == list(s.R_counts),
             "tracking_error_sum_equal": _bits_equal(err, s.err_sum),
             "max_rel_diff_tracking_error_sum": _rel(err, s.err_sum)}
        b["equal"] = bool(b["failed_c"] == s.failed_runs and b["failure_times_equal"] and b["R_counts_equal"]
                          and b["transmissions_c"] == s.transmissions and b["tracking_error_sum_equal"])
        out["builds"][name] = b
    out["equal_to_the_bit"] = all(b["equal"] for b in out["builds"].values())
    print(f"C vs fast, {trig.name}, variant:", out, flush=True)
    return out


def time_c_vs_fast(spec: dict) -> dict:
    """Alternate C runs (each build of ``spec["exes"]``) and fast runs on the same paths (run in a child process
    with ``NUMBA_NUM_THREADS=1``); wall and CPU times of every run."""
    import numba

    from vnsim.engine import fast
    scn, _ = states_scenario()
    scn0 = dataclasses.replace(scn, sample_paths=0)  # the C program keeps no sample paths either
    paths = np.arange(spec["paths"])
    out = {"numba_threads": numba.get_num_threads()}
    for name in spec["schemes"]:
        trig = next(t for t in scn.triggers if t.name == name)
        args = c_arguments(scn, trig)
        fast.run_chunk(scn0, trig, paths[:2])  # load the kernel
        c = {b: {"wall_s": [], "cpu_s": []} for b in spec["exes"]}
        f = {"wall_s": [], "cpu_s": []}
        for _ in range(spec["rounds"]):
            for b, exe in spec["exes"].items():  # C, fast, C, fast, ...: both see the same load
                wall, cpu = run_c(exe, args, 0, len(paths))[1]
                c[b]["wall_s"].append(wall)
                c[b]["cpu_s"].append(cpu)
                t0, p0 = time.perf_counter(), time.process_time()
                stats = fast.run_chunk(scn0, trig, paths)
                f["wall_s"].append(time.perf_counter() - t0)
                f["cpu_s"].append(time.process_time() - p0)
        out[name] = {"c": c, "fast": f, "transmissions_per_run": stats.transmissions / max(stats.survivors, 1)}
    return out


TIMING_SNIPPET = """
import json, sys
import bench
print(json.dumps(bench.time_c_vs_fast(json.loads(sys.argv[1]))))
"""


def only_trigger(toml_text: str, name: str) -> str:
    """``toml_text`` (a scenario whose ``[[trigger]]`` tables come last) with only the trigger ``name``."""
    head, *blocks = re.split(r"(?m)^\[\[trigger\]\]\s*$", toml_text)
    keep = [b for b in blocks if re.search(rf'(?m)^name\s*=\s*"{re.escape(name)}"\s*$', b)]
    if len(keep) != 1:
        raise ValueError(f"no single trigger {name!r} in the scenario")
    return f"{head}[[trigger]]{keep[0]}"


def _vnsim_cmd() -> list[str]:
    """``vnsim`` as a user runs it: the console script next to this Python, else ``python -m vnsim``."""
    script = Path(PY).parent / "vnsim"
    return [str(script)] if script.exists() else [PY, "-m", "vnsim"]


def bench_cli(scn, exes, paths, rounds):
    """``vnsim run`` of ``paths`` paths of fig:states ST-markov on one core against the C builds ``exes`` on the same
    paths: whole processes (start-up included), warm numba cache, alternating; ns per path-step."""
    trig = next(t for t in scn.triggers if t.name == "ST-markov")
    args = c_arguments(scn, trig)
    pin = ["taskset", "-c", "0"] if shutil.which("taskset") else []
    env = _child_env(NUMBA_NUM_THREADS="1")
    steps = paths * scn.n_steps
    with tempfile.TemporaryDirectory(prefix="vnsim-cli-") as tmp:
        toml = Path(tmp) / "states_st_markov.toml"
        toml.write_text(only_trigger(SCENARIO.read_text(), "ST-markov"))
        # --no-plot: the simulation and its results against C's (the default figure is timed by startup.py)
        run = [*pin, *_vnsim_cmd(), "run", str(toml), "--no-plot", "--runs"]
        _run([*run, "1", "--out", str(Path(tmp) / "warm")], env)  # the numba cache is warm from here on
        walls = {"vnsim_run": [], **{b: [] for b in exes}}
        note_load("cli_start")
        for r in range(rounds):
            walls["vnsim_run"].append(_run([*run, str(paths), "--out", str(Path(tmp) / f"r{r}")], env)[0])
            for b, exe in exes.items():
                walls[b].append(_run([*pin, str(exe), *args, "first=0", f"paths={paths}"], env)[0])
        note_load("cli_end")
    best = {k: min(v) for k, v in walls.items()}
    out = {"paths": paths, "horizon_s": scn.horizon, "rounds": rounds, "pinned": " ".join(pin) or None,
           "walls_s": walls, "ns_per_path_step": {k: v / steps * 1e9 for k, v in best.items()},
           "ratio_c_over_vnsim_run": {b: best[b] / best["vnsim_run"] for b in exes},
           "note": f"whole processes, best of {rounds} alternating rounds: `vnsim run` (a copy of states.toml with "
                   f"ST-markov only, --runs {paths}, NUMBA_NUM_THREADS=1, numba cache warm; start-up, run and "
                   "writing the results) and the C program on the same paths"}
    print("CLI:", out, flush=True)
    return out


def bench_c(scn, runs, rounds, n_check, n_variant, cli_paths, cli_rounds):
    """Build, check and time the C reference against the fast engine (module docstring)."""
    with tempfile.TemporaryDirectory(prefix="vnsim-cref-") as tmp:
        exes, builds = {}, {}
        for name in C_BUILDS:
            exes[name], builds[name] = build_c(Path(tmp), name)
        res = {"schemes": list(C_SCHEMES), "source": str(C_SOURCE.relative_to(ROOT)), "builds": builds,
               "check_builds": list(CHECK_BUILDS), "time_builds": list(TIME_BUILDS), "check": {},
               "check_variant": {}}
        own = {b: exes[b] for b in CHECK_BUILDS}
        for name in C_SCHEMES:
            trig = next(t for t in scn.triggers if t.name == name)
            res["check"][name] = check_c(own, scn, trig, n_check)
            res["check_variant"][name] = check_c_variant(own, scn, trig, n_variant)
        note_load("c_vs_fast_start")
        spec = {"exes": {b: str(exes[b]) for b in TIME_BUILDS}, "schemes": list(C_SCHEMES), "paths": runs,
                "rounds": rounds}
        _, stdout = _run([PY, "-c", TIMING_SNIPPET, json.dumps(spec)], _child_env(NUMBA_NUM_THREADS="1"))
        t = json.loads(stdout.strip().splitlines()[-1])
        note_load("c_vs_fast_end")
        res["timing"] = {"paths": runs, "horizon_s": scn.horizon, "rounds": rounds,
                         "numba_threads": t["numba_threads"],
                         "note": "best of the rounds each; C: the simulation loop inside the program (wall: "
                                 "CLOCK_MONOTONIC, CPU: CLOCK_PROCESS_CPUTIME_ID); fast: fast.run_chunk(scn, "
                                 "trigger, paths) in a child process with NUMBA_NUM_THREADS=1, sample_paths = 0 "
                                 "(wall: perf_counter, CPU: process_time); each C run is followed by a fast run"}
        for name in C_SCHEMES:
            row = t[name]
            f, fc = min(row["fast"]["wall_s"]), min(row["fast"]["cpu_s"])
            r = {"fast_1_thread": rate(f, runs, scn), "fast_walls_s": row["fast"]["wall_s"],
                 "fast_cpu_s": row["fast"]["cpu_s"], "transmissions_per_run": row["transmissions_per_run"]}
            for b in TIME_BUILDS:
                c = min(row["c"][b]["wall_s"])
                r[b] = rate(c, runs, scn) | {"walls_s": row["c"][b]["wall_s"], "cpu_s": row["c"][b]["cpu_s"],
                                             "ratio_c_over_fast": c / f,
                                             "ratio_c_over_fast_cpu": min(row["c"][b]["cpu_s"]) / fc}
            res["timing"][name] = r
            print(f"{name}: fast (1 thread) {r['fast_1_thread']['ns_per_sample_step']:.1f} ns/path-step; "
                  + "; ".join(f"C {b} {r[b]['ns_per_sample_step']:.1f} ns, C/fast {r[b]['ratio_c_over_fast']:.2f}"
                              for b in TIME_BUILDS), flush=True)
        res["cli"] = bench_cli(scn, {b: exes[b] for b in TIME_BUILDS}, cli_paths, cli_rounds)
    return res


# --- (b) reference engine ---------------------------------------------------------------------------
def bench_reference(scn, runs):
    from vnsim.engine import reference
    out = {}
    for trig in scn.triggers:
        t0 = time.perf_counter()
        reference.run_scheme(scn, trig, runs=runs, chunk=runs)
        out[trig.name] = rate(time.perf_counter() - t0, runs, scn)
        print(f"reference {trig.name}: {out[trig.name]['ns_per_sample_step']:.0f} ns/sample-step", flush=True)
    return out


# --- (c) solve_ivp baseline -------------------------------------------------------------------------
_BOUND: dict = {}


def bound_blocks(scn, trig):
    """SPEC 4 at a transmission (``semantics.start_link``, ``semantics.transmission``, one link) and the
    trigger's grid test, bound to the blocks as the reference engine binds them (NumPy with libm)."""
    from vnsim.engine import semantics
    from vnsim.kernel import binding
    key = (type(scn.model), type(scn.channel), type(trig))
    if key not in _BOUND:
        roles, memo = semantics.roles(scn.model, scn.channel, trig), {}
        fns = {name: binding.bind(fn, binding.LIBM, roles, _memo=memo) for name, fn in
               (("start_link", semantics.start_link), ("transmission", semantics.transmission),
                ("fires", roles["trigger_fires"]))}
        _BOUND[key] = argparse.Namespace(**fns)
    return _BOUND[key]


def solve_ivp_path(scn, trig, path):
    """One path the SciPy way (module docstring); returns the tracking-error integral (sanity value)."""
    from scipy.integrate import solve_ivp

    from vnsim.dynamics.alpha_l import alpha_predictor, closed_loop
    from vnsim.engine import rng, semantics
    from vnsim.metrics import PathAccumulators, stability_setup
    m = scn.model
    F = bound_blocks(scn, trig)
    cfg, inp = semantics.config(scn, trig), semantics.inputs(scn, trig)
    N, dt, T_end = cfg.n_steps, cfg.dt, cfg.horizon
    acc = PathAccumulators(1, cfg.n_out, cfg.packets, N + 1, cfg.n_rate, n_stab=stability_setup(scn).n_pts)
    link = np.zeros(semantics.LK_N)
    x, xh = inp.x0.copy(), inp.xh0.copy()
    with np.errstate(over="ignore"):  # the counter-based draws wrap mod 2**64 by design
        key_ch = int(rng.key(cfg.seed, path, rng.STREAM_CHANNEL))
        F.start_link(cfg, inp, x, float(rng.uniform(cfg.seed, path, rng.STREAM_INIT, 0)), link)
    work = (np.zeros(cfg.n_tx), np.zeros(cfg.packets + 1), np.zeros(cfg.packets, bool), np.zeros(cfg.packets + 1))

    def transmit(t):
        with np.errstate(over="ignore"):
            F.transmission(cfg, inp, float(t), x, xh, link, key_ch, acc, 0, *work)
        return np.array([x[0], x[1], xh[0]])

    def f(t, y):
        dL, da = closed_loop(y[0], y[1], y[2], 0.0, 0.0, m.Ld, m.alphad, m.K_L, m.K_alpha, m.kv, m.kw)
        return [dL, da, alpha_predictor(y[2], m.alphad, m.K_alpha)]

    def ivp(t0, t1, y, t_eval=None):
        return solve_ivp(f, (t0, t1), y, method="RK45", rtol=1e-6, atol=1e-9, t_eval=t_eval)

    err = 0.0
    setpoint = inp.setpoint
    y = transmit(0.0)
    if trig.kind == "event":
        for i in range(N):
            t1 = (i + 1) * dt
            y = ivp(i * dt, t1, y).y[:, -1]
            x[:], xh[:] = y[:2], y[2:]
            err += np.abs(y[:2] - setpoint).sum() * dt
            if i + 1 < N and F.fires(np.array([y[1] - y[2]]), y[:2] - setpoint, inp.tp):
                y = transmit(t1)
        return err
    t = 0.0
    while t < T_end:
        t_next = min(float(link[semantics.LK_TNEXT]), T_end)
        grid = np.arange(np.ceil(t / dt - 1e-9), np.floor(t_next / dt + 1e-9) + 1) * dt
        grid = grid[(grid > t) & (grid <= t_next)]
        if grid.size == 0 or grid[-1] < t_next:
            t_eval = np.append(grid, t_next)  # the state at t_next is needed for the transmission
        else:
            t_eval = grid
        sol = ivp(t, t_next, y, t_eval=t_eval)
        if grid.size:
            err += np.abs(sol.y[:2, :grid.size].T - setpoint).sum() * dt
        y = sol.y[:, -1]
        x[:], xh[:] = y[:2], y[2:]
        t = t_next
        if t < T_end:
            y = transmit(t)
    return err


def bench_solve_ivp(scn, paths_per_kind):
    out = {}
    for trig in scn.triggers:
        n = paths_per_kind[trig.kind]
        bound_blocks(scn, trig)  # binding the blocks is set-up, not integration
        t0 = time.perf_counter()
        for p in range(n):
            solve_ivp_path(scn, trig, p)
        out[trig.name] = rate(time.perf_counter() - t0, n, scn)
        print(f"solve_ivp {trig.name}: {out[trig.name]['ns_per_sample_step']:.0f} ns/sample-step", flush=True)
    return out

# --- compile time, start-up, many paths (subprocesses) ----------------------------------------------
MEMORY_SNIPPET = """
import time, resource, sys, dataclasses, json
import numpy as np, numba
from vnsim.engine import fast
import bench
scn, _ = bench.states_scenario()
scn = dataclasses.replace(scn, horizon=float(sys.argv[2]))
trig = next(t for t in scn.triggers if t.name == sys.argv[3])
fast.run_chunk(scn, trig, np.arange(2))
t0 = time.perf_counter()
stats = fast.run_scheme(scn, trig, runs=int(sys.argv[1]))
wall = time.perf_counter() - t0
print(json.dumps({"wall_s": wall, "peak_rss_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "threads": numba.get_num_threads(), "failed_runs": stats.failed_runs,
                  "transmissions_per_run": stats.transmissions / max(stats.survivors, 1)}))
"""


def _child_env(**extra):
    """The environment of a subprocess: it imports ``bench`` and the same ``vnsim`` as this process."""
    import vnsim
    paths = [str(Path(__file__).parent), str(Path(vnsim.__file__).resolve().parents[1])]
    if os.environ.get("PYTHONPATH"):
        paths.append(os.environ["PYTHONPATH"])
    return dict(os.environ, PYTHONPATH=os.pathsep.join(paths), **extra)


def _child_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _run(args, env=None, cwd=None, cpu=False):
    """Run ``args``; its wall time and stdout (and, with ``cpu``, its CPU time: user + system)."""
    t0, c0 = time.perf_counter(), _child_cpu()
    p = subprocess.run(args, capture_output=True, text=True, env=env, cwd=cwd)
    wall, cpu_s = time.perf_counter() - t0, _child_cpu() - c0
    if p.returncode not in (0, 3):  # 3: `vnsim run` finished, the quantizer saturated
        raise RuntimeError(f"{args[:3]} failed: {p.stderr[-2000:]}")
    return (wall, p.stdout, cpu_s) if cpu else (wall, p.stdout)


PLUGIN = ROOT / "tests" / "plugin_pkg"


def _plugin_env(env: dict, site: Path) -> dict:
    """``env`` with the tests' plugin (``tests/plugin_pkg``) as ``pip install`` leaves it: its package and a
    dist-info directory with its entry points on ``PYTHONPATH`` (as ``tests/test_plugin.py`` fakes it)."""
    import tomllib

    project = tomllib.loads((PLUGIN / "pyproject.toml").read_text())["project"]
    dist = site / f"{project['name'].replace('-', '_')}-{project['version']}.dist-info"
    dist.mkdir(parents=True, exist_ok=True)
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {project['name']}\nVersion: {project['version']}\n")
    eps = "".join(f"{k} = {v}\n" for k, v in project["entry-points"]["vnsim.blocks"].items())
    (dist / "entry_points.txt").write_text(f"[vnsim.blocks]\n{eps}")
    return dict(env, PYTHONPATH=os.pathsep.join([str(site), str(PLUGIN), env.get("PYTHONPATH", "")]))


#: a child process that compiles fig:states' kernel from an empty cache and prints numba's compile time per
#: function, exclusive of the functions it compiles on the way (numba's "numba:compile" events, nested)
COMPILE_PROFILE_SNIPPET = r"""
import collections, json, sys, time
from numba.core import event as ev
recs = []
class L(ev.Listener):
    def on_start(self, e): recs.append(("s", e, time.perf_counter()))
    def on_end(self, e): recs.append(("e", e, time.perf_counter()))
ev.register("numba:compile", L())
import vnsim
from vnsim.engine import fast
scn = vnsim.load_scenario(sys.argv[1], runs=1)
t0 = time.perf_counter()
fast.warmup(scn)
wall = time.perf_counter() - t0
stack, excl, count = [], collections.Counter(), collections.Counter()
for kind, e, t in recs:
    d = e.data if isinstance(e.data, dict) else {}
    name = d["dispatcher"].py_func.__qualname__.split("__")[0] if "dispatcher" in d else "?"
    if kind == "s":
        stack.append([name, t, 0.0])
    else:
        n, t1, child = stack.pop()
        excl[n] += (t - t1) - child
        count[n] += 1
        if stack:
            stack[-1][2] += t - t1
print(json.dumps({"wall_s": wall, "functions": [{"function": n, "exclusive_s": s, "compiles": count[n]}
                                                for n, s in excl.most_common()]}))
"""


def bench_compile_profile() -> dict:
    """Where a cold compile of fig:states' kernel goes: numba's compile time per function (exclusive), in a
    fresh process with an empty cache (:data:`COMPILE_PROFILE_SNIPPET`). A function's LLVM optimisation of
    what it inlines counts to it; a lane loop is compiled once."""
    with tempfile.TemporaryDirectory(prefix="vnsim-cprof-") as tmp:
        _, stdout = _run([PY, "-c", COMPILE_PROFILE_SNIPPET, str(SCENARIO)], _child_env(NUMBA_CACHE_DIR=tmp))
    out = json.loads(stdout.strip().splitlines()[-1])
    out["functions"] = out["functions"][:15]
    print("compile profile:", out, flush=True)
    return out


def bench_cold(repeat_help=5) -> dict:
    """Cold compiles as a new user meets them, each a fresh process with an empty numba cache: the tests'
    plugin model (``vnsim run tests/plugin_pkg/scalar.toml --runs 1``) and ``vnsim warmup`` of every bundled
    scenario (wall and CPU); and ``vnsim --help``, best of ``repeat_help``."""
    vnsim = _vnsim_cmd()
    out = {}
    with tempfile.TemporaryDirectory(prefix="vnsim-cold-") as tmp:
        tmp = Path(tmp)
        env = _child_env(NUMBA_CACHE_DIR=str(tmp / "cache-plugin"))
        note_load("plugin_start")
        wall, _, cpu = _run([*vnsim, "run", str(PLUGIN / "scalar.toml"), "--no-plot", "--runs", "1", "--out",
                             str(tmp / "p")],
                            _plugin_env(env, tmp / "site"), cpu=True)
        out["cold_plugin_run_s"], out["cold_plugin_run_cpu_s"] = wall, cpu
        note_load("warmup_start")
        wall, stdout, cpu = _run([*vnsim, "warmup"], _child_env(NUMBA_CACHE_DIR=str(tmp / "cache-warmup")), cpu=True)
        note_load("warmup_end")
        out["cold_warmup_s"], out["cold_warmup_cpu_s"] = wall, cpu
        out["warmup_lines"] = [ln for ln in stdout.splitlines() if ln.strip()]
    helps = [_run([*vnsim, "--help"], _child_env())[0] for _ in range(repeat_help)]
    out["help_s"], out["help_walls_s"] = min(helps), helps
    out["note"] = ("fresh processes, NUMBA_CACHE_DIR an empty temporary directory each: the tests' plugin "
                   "(tests/plugin_pkg, installed as a dist-info on PYTHONPATH) `vnsim run scalar.toml --runs 1`; "
                   f"`vnsim warmup` (every bundled scenario); `vnsim --help` best of {repeat_help}")
    print("cold:", {k: v for k, v in out.items() if k != "warmup_lines"}, flush=True)
    return out


def bench_compile(startup_repeat=3):
    """Cold compile (the first ``vnsim run paper/states --runs 1``, fresh process, empty numba cache) and the cached
    start-up of the same command (module docstring)."""
    env = _child_env()
    cache = tempfile.mkdtemp(prefix="vnsim-numba-cache-")
    vnsim = _vnsim_cmd()
    try:
        env["NUMBA_CACHE_DIR"] = cache  # an empty cache: a cold compile
        with tempfile.TemporaryDirectory(prefix="vnsim-compile-") as tmp:
            note_load("compile_start")
            cmd = [*vnsim, "run", str(SCENARIO), "--no-plot", "--runs", "1", "--out"]
            cold_wall, _, cold_cpu = _run([*cmd, str(Path(tmp) / "cold")], env, cpu=True)
            note_load("compile_end")
            kernels = sorted(p.name for p in Path(cache).rglob("*.nbi") if "_run_blocks" in p.name)
            walls, cpus = [], []
            for r in range(startup_repeat):
                wall, _, cpu = _run([*cmd, str(Path(tmp) / f"o{r}")], env, cpu=True)
                walls.append(wall)
                cpus.append(cpu)
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    out = {"cold_vnsim_run_s": cold_wall, "cold_vnsim_run_cpu_s": cold_cpu, "kernel_cache_indexes": kernels,
           "cold_note": "wall time of the first `vnsim run paper/states --runs 1` (its 4 triggers share one compiled "
                        "kernel per model x channel) in a fresh process, NUMBA_CACHE_DIR an empty temporary "
                        "directory: import, compile, 1 path x 4 triggers x 10 s, writing the results",
           "vnsim_run_cached_startup_s": min(walls), "vnsim_run_cached_startup_walls_s": walls,
           "vnsim_run_cached_startup_cpu_s": cpus,
           "vnsim_run_note": ("wall time of the whole process `vnsim run states.toml --runs 1` (1 path x "
                              f"4 triggers x 10 s, writes its results), numba cache warm, best of {startup_repeat}")}
    print("compile:", out, flush=True)
    return out


#: LLVM instructions of a vectorised loop body that occupy the CPU's floating-point (SIMD) pipes
_VECTOR_OPS = re.compile(r"= (?:tail )?(?:fadd|fsub|fmul|fdiv|fneg|fcmp \w+|select|and|or|xor|"
                         r"call <\d+ x \w+> @llvm\.(?:fma|fabs|sqrt|minnum|maxnum|floor|copysign|is\.fpclass))\b"
                         r"[^\n]*?<(\d+) x (?:double|i64|i1)>")


def fp_pipes() -> tuple[int, str]:
    """SIMD floating-point pipes per core (each takes one vector operation per cycle) and where that
    number comes from: AMD Zen (family >= 0x17) has four (two FMA/multiply, two add), Intel's cores two FMA
    ports. An approximation: selects, compares and logic share these pipes; divisions take several cycles."""
    info = Path("/proc/cpuinfo").read_text() if Path("/proc/cpuinfo").exists() else ""
    vendor = re.search(r"vendor_id\s*:\s*(\S+)", info)
    family = re.search(r"cpu family\s*:\s*(\d+)", info)
    if vendor and vendor.group(1) == "AuthenticAMD" and family and int(family.group(1)) >= 0x17:
        return 4, "AMD Zen: 2 FMA/multiply + 2 add pipes"
    return 2, "2 FMA ports (Intel cores; an assumption for other CPUs)"


def clock_ghz() -> float | None:
    """The core clock /proc/cpuinfo reports (GHz; a virtual machine reports its nominal clock)."""
    info = Path("/proc/cpuinfo").read_text() if Path("/proc/cpuinfo").exists() else ""
    mhz = [float(m) for m in re.findall(r"cpu MHz\s*:\s*([\d.]+)", info)]
    return max(mhz) / 1000.0 if mhz else None


def loop_ops(ir: str) -> dict:
    """Operations per lane in the vectorised body of a lane loop's optimised LLVM IR: every floating-point
    arithmetic, compare, select and bit operation on ``<N x …>`` vectors counts ``N`` lane-operations, and the
    body advances ``step`` lanes (the vector width times LLVM's interleave). Of several vectorised loops
    (a copy loop beside the lane loop), the one with the most operations; None if nothing is vectorised."""
    best = None
    for m in re.finditer(r"(?m)^vector\.body[\w.]*:", ir):
        blk = ir[m.start():ir.index("\n\n", m.start())]
        n_ops = sum(int(n) for n in _VECTOR_OPS.findall(blk))
        if best is None or n_ops > best[0]:
            best = (n_ops, blk)
    if best is None:
        return None
    lane_ops, body = best
    steps = re.findall(r"%index\.next[\w.]* = add (?:nuw )?(?:nsw )?i64 %index[\w.]*, (\d+)", body)
    if not steps:
        return None
    step = int(steps[0])
    fma = sum(int(n) for n in re.findall(r"@llvm\.fma\.v(\d+)f64", body))
    width = int(re.findall(r"<(\d+) x double>", body)[0])
    return {"ops_per_lane": lane_ops / step, "fma_per_lane": fma / step, "vector_doubles": width,
            "lanes_per_iteration": step}


def bench_bound() -> dict:
    """:func:`bound_here` of fig:states in a child process with one numba thread (this process has started
    numba's threads: the profile's one-thread setting cannot be set here)."""
    code = "import json, bench; print(json.dumps(bench.bound_here(bench.states_scenario()[0])))"
    _, stdout = _run([PY, "-c", code], _child_env(NUMBA_NUM_THREADS="1"))
    out = json.loads(stdout.strip().splitlines()[-1])
    print("bound:", out, flush=True)
    return out


def bound_here(scn) -> dict:
    """How far the lane loops are from this CPU's arithmetic bound ("know the limit").

    Each lane loop of α–L ST-markov and ET is bound and compiled as the kernel binds it
    (``benchmarks/profile_kernel.py``), its operations per lane-step counted from the optimised IR
    (:func:`loop_ops`), and the bound is ``ops / (pipes × vector doubles)`` cycles per lane-step at the
    reported clock. Beside it the measured ns per lane-step of the same loop and the whole kernel's ns
    per path-step (transmissions are scalar code: their measured share is given, not bounded)."""
    import profile_kernel

    pipes, pipes_note = fp_pipes()
    ghz = clock_ghz()
    out = {"fp_pipes": pipes, "fp_pipes_note": pipes_note, "clock_ghz": ghz, "loops": {}}
    for name, lane, args, _ in profile_kernel.bound_lane_loops(scn, tag="bound"):
        profile_kernel._caller(lane, len(args))(1, *args)  # compiles it
        ops = loop_ops(lane.inspect_llvm(lane.signatures[0]))
        if ops is None or ops["ops_per_lane"] < 2:  # only a copy loop is vectorised: the lane loop runs scalar
            out["loops"][name] = {"vectorised": False}
            continue
        cycles = ops["ops_per_lane"] / (pipes * ops["vector_doubles"])
        out["loops"][name] = ops | {"bound_cycles_per_lane_step": cycles,
                                    "bound_ns_per_lane_step": cycles / ghz if ghz else None}
    measured = profile_kernel.lane_loops(scn, 3)
    for name, row in out["loops"].items():
        row["measured_ns_per_lane_step"] = measured.get(name)
        if row.get("bound_ns_per_lane_step") and measured.get(name):
            row["measured_over_bound"] = measured[name] / row["bound_ns_per_lane_step"]
    lanes = ("lanes_noise", "lanes_rk4", "lanes_grid")
    out["lane_loops_ST_markov"] = {
        "ops_per_path_step": sum(out["loops"][n]["ops_per_lane"] for n in lanes),
        "bound_ns_per_path_step": (sum(out["loops"][n]["bound_ns_per_lane_step"] for n in lanes) if ghz else None),
        "measured_ns_per_path_step": sum(measured.get(n, 0.0) for n in lanes)}
    return out


def bench_memory(counts, horizon, trigger="ST-markov"):
    """``fast.run_scheme`` of ``n`` paths for each ``n`` of ``counts``, every core, in a fresh process each."""
    env = _child_env()
    out = []
    for n in counts:
        _, stdout = _run([PY, "-c", MEMORY_SNIPPET, str(n), str(horizon), trigger], env)
        row = json.loads(stdout.strip().splitlines()[-1]) | {"paths": n, "horizon_s": horizon, "trigger": trigger}
        row["ns_per_sample_step_per_thread"] = row["wall_s"] * row["threads"] / (n * horizon / 0.001) * 1e9
        out.append(row)
        print("many paths:", row, flush=True)
    return out


def million(memory, target_paths=1_000_000, target_horizon=10.0):
    """Wall time of ``target_paths`` ST-markov paths × ``target_horizon`` s: measured, or extrapolated linearly
    from the largest run (marked so)."""
    if not memory:
        return None
    big = max(memory, key=lambda r: (r["paths"] * r["horizon_s"], r["paths"]))
    measured = big["paths"] >= target_paths and big["horizon_s"] == target_horizon
    wall = big["wall_s"] * target_paths / big["paths"] * target_horizon / big["horizon_s"]
    return {"wall_s": wall, "measured": bool(measured), "from_paths": big["paths"], "from_horizon_s": big["horizon_s"],
            "threads": big["threads"], "peak_rss_MiB": big["peak_rss_MiB"]}


def elementary_accuracy() -> dict | None:
    """The measured accuracy of vnsim's elementary functions, from :data:`ACCURACY_FILES` where present."""
    out, files = {}, []
    for name in ACCURACY_FILES:
        p = HERE / name
        if not p.exists():
            continue
        files.append(name)
        for fn, r in json.loads(p.read_text()).get("functions", {}).items():
            out.setdefault(fn, {k: r.get(k) for k in ("n", "max_ulp", "mean_ulp", "domain")} | {"file": name})
    return {"files": files, "functions": out} if out else None


# --- before / now -----------------------------------------------------------------------------------
def before_numbers(path: Path = BEFORE) -> dict | None:
    """The comparable numbers of the last full run before the lane engine (its results.json, older format)."""
    if not path.exists():
        return None
    old = json.loads(path.read_text())
    cr, comp = old.get("c_reference") or {}, old.get("compile") or {}
    f1 = old["fast"]["1"]
    tg = {t["target"]: t["achieved"] for t in old.get("targets", [])}
    ext = next((v for k, v in tg.items() if k.startswith("1e6 ST paths < 5 min, EXTRAPOLATED")), None)
    mem = max(old.get("memory", []), key=lambda r: r["paths"], default=None)
    sp = old.get("speedup_1_thread", {})
    return {
        "commit": BEFORE_COMMIT, "mode": old.get("mode"), "date": old.get("date"),
        "fast_ns": {"ST-markov": f1["ST-markov"]["ns_per_sample_step"], "ET": f1["ET"]["ns_per_sample_step"]},
        "fast_ns_kernel_check": {"ST-markov": (cr.get("fast_1_thread") or {}).get("ns_per_sample_step")},
        "c_ns": {"ST-markov": {"libm-O2": (cr.get("c") or {}).get("ns_per_sample_step")}},
        "ratio": {"ST-markov": {"libm-O2": cr.get("ratio_c_over_fast")}},
        "million_s": ext, "million_measured": False if ext is not None else None,
        "million_from_paths": mem["paths"] if mem else None,
        "peak_rss_MiB": mem["peak_rss_MiB"] if mem else None, "peak_rss_paths": mem["paths"] if mem else None,
        "cold_compile_s": comp.get("cold_import_and_compile_s"),
        "cold_compile_note": "import + first fast.run_chunk of each of the 3 trigger kinds (one kernel each), API",
        "cached_startup_s": comp.get("vnsim_run_cached_startup_s"),
        "solve_ivp_st": min((v["vs_solve_ivp"] for k, v in sp.items() if k.startswith("ST")), default=None),
        "solve_ivp_et": (sp.get("ET") or {}).get("vs_solve_ivp"),
    }


def headline(res) -> list[dict]:
    """The issue's numbers, before (:func:`before_numbers`) and now, with their targets (None where not measured)."""
    b = res.get("before") or {}
    cr = res.get("c_reference") or {}
    tm, cli = cr.get("timing") or {}, cr.get("cli") or {}
    comp = res.get("compile") or {}
    mil = res.get("million") or {}
    sp = res.get("speedup_1_thread") or {}
    rows = []

    def row(metric, now, before=None, goal=None, note=None):
        op, val = (goal.split()[0], float(goal.split()[1])) if goal else (None, None)
        met = None if now is None or op is None else {"<=": now <= val, ">=": now >= val}[op]
        rows.append({"metric": metric, "before": before, "now": now, "goal": goal, "met": met, "note": note})

    def get(d, *keys):
        for k in keys:
            d = d.get(k) if isinstance(d, dict) else None
        return d

    n = tm.get("paths")
    for s in C_SCHEMES:
        row(f"fast engine, {s}, 1 thread (ns/path-step; {n} paths x 10 s)",
            get(tm, s, "fast_1_thread", "ns_per_sample_step"), get(b, "fast_ns", s))
    for s in C_SCHEMES:
        for bld in TIME_BUILDS:
            row(f"C {bld}, {s} (ns/path-step)", get(tm, s, bld, "ns_per_sample_step"), get(b, "c_ns", s, bld))
    for s in C_SCHEMES:
        for bld in TIME_BUILDS:
            row(f"C time / fast time per core, {s}, C {bld}", get(tm, s, bld, "ratio_c_over_fast"),
                get(b, "ratio", s, bld), ">= 2.5")
    cp = cli.get("paths")
    row(f"`vnsim run`, {cp} paths ST-markov, 1 core, whole process (ns/path-step)",
        get(cli, "ns_per_path_step", "vnsim_run"), None, None,
        "measured the same way on another machine of this class before the lanes: 443 ns (the block-math rewrite) and 135 ns (b9988d3); not in results.json")
    for bld in TIME_BUILDS:
        row(f"C {bld}, same paths, whole process (ns/path-step)", get(cli, "ns_per_path_step", bld))
        row(f"C time / `vnsim run` time, C {bld}", get(cli, "ratio_c_over_vnsim_run", bld), None, ">= 2",
            "0.33 before the lanes, on another machine of this class" if bld == "libm-O3-native" else None)
    how = ""
    if mil:
        how = ("measured" if mil.get("measured") else
               f"EXTRAPOLATED from {mil.get('from_paths', 0):.0e} paths x {mil.get('from_horizon_s', 0):g} s")
    row(f"1e6 ST-markov paths x 10 s, {mil.get('threads', '?')} threads (s, {how})", mil.get("wall_s"),
        b.get("million_s"), "<= 250",
        f"before: extrapolated from {b['million_from_paths']:.0e} paths" if b.get("million_from_paths") else None)
    mem = max(res.get("memory") or [], key=lambda r: r["paths"], default=None)
    row(f"peak RSS of {mem['paths']:.0e} paths (MiB)" if mem else "peak RSS (MiB)",
        mem["peak_rss_MiB"] if mem else None, b.get("peak_rss_MiB"), None,
        f"before: {b['peak_rss_paths']:.0e} paths" if b.get("peak_rss_paths") else None)
    row("cold compile: first `vnsim run paper/states --runs 1`, fresh process, empty cache (s)",
        comp.get("cold_vnsim_run_s"), b.get("cold_compile_s"), "<= 20",
        f"before: {b['cold_compile_note']}" if b.get("cold_compile_note") else None)
    cold = res.get("cold") or {}
    row("cold compile: the tests' plugin model, `vnsim run scalar.toml --runs 1`, empty cache (s)",
        cold.get("cold_plugin_run_s"), None, "<= 30")
    row("cold compile: `vnsim warmup` of every bundled scenario, empty cache (s)", cold.get("cold_warmup_s"),
        None, "<= 120")
    ci = res.get("ci_compile") or {}
    row("CI's compile: the suite's numba compiles from an empty cache, summed over its tests (s)",
        ci.get("compile_cpu_s"), None, "<= 150", ci.get("note"))
    row("cached start-up, `vnsim run paper/states --runs 1` (s)", comp.get("vnsim_run_cached_startup_s"),
        b.get("cached_startup_s"), "<= 1.0")
    su = res.get("startup") or {}
    row("`vnsim --help` (s)", get(su, "help", "best_s") or cold.get("help_s"), None, "<= 0.3",
        "benchmarks/startup.py: fresh processes, bytecode cache warm, best of its rounds")
    if get(su, "run_cached", "best_s"):
        row("cached start-up, `vnsim run paper/states --runs 1`, as benchmarks/startup.py measures it (s)",
            get(su, "run_cached", "best_s"), None, "<= 1.0",
            "phases (s): " + ", ".join(f"{k} {v:.2f}" for k, v in (su.get("phases_s") or {}).items()))
    if get(su, "run_cached_with_figure", "best_s"):
        row("the same with its default figure (summary.png, which vnsim run draws by default: matplotlib "
            "imported, the figure drawn) (s)",
            get(su, "run_cached_with_figure", "best_s"), None, None,
            "the start-up target above is the run without its figure (--no-plot)")
    bd = (res.get("bound") or {}).get("lane_loops_ST_markov") or {}
    if bd.get("bound_ns_per_path_step"):
        bnd = res["bound"]
        row("lane loops of ST-markov (noise, RK4, grid): measured / arithmetic bound (x)",
            bd["measured_ns_per_path_step"] / bd["bound_ns_per_path_step"], None, None,
            f"{bd['ops_per_path_step']:.0f} vector lane-operations per path-step from the compiled IR; bound "
            f"{bd['bound_ns_per_path_step']:.1f} ns = ops / ({bnd['fp_pipes']} pipes x "
            f"{bnd['loops']['lanes_rk4']['vector_doubles']} doubles) at {bnd['clock_ghz']:.2f} GHz; measured "
            f"{bd['measured_ns_per_path_step']:.1f} ns")
    st = [v["vs_solve_ivp"] for k, v in sp.items() if k.startswith("ST")]
    row("fast vs solve_ivp, worst ST (x)", min(st) if st else None, b.get("solve_ivp_st"), ">= 100")
    row("fast vs solve_ivp, ET (x)", get(sp, "ET", "vs_solve_ivp"), b.get("solve_ivp_et"), ">= 1000")
    return rows


def machine():
    import llvmlite.binding as llvm
    import numba
    import scipy
    cpu = platform.processor()
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    try:
        layer = numba.threading_layer()
    except ValueError:  # no parallel kernel has run yet
        layer = None
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "numba": numba.__version__,
            "numba_num_threads": numba.config.NUMBA_NUM_THREADS, "numba_threading_layer": layer,
            "load_average_at_start": LOAD.get("start"), "llvm_cpu": llvm.get_host_cpu_name(),
            "kernel": "groups of paths in SIMD lockstep (lanes), blocks of paths on numba's threads; "
                      "vnsim's own elementary functions"}


def source_state() -> dict:
    """The git commit and a hash of the package's sources (uncommitted edits included): what was measured."""
    import hashlib
    h = hashlib.sha256()
    for path in sorted((ROOT / "src" / "vnsim").rglob("*.py")):
        h.update(path.read_bytes())
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    # a snapshot of a commit (git archive) has no .git: its exporter names the commit
    return {"git_head": head.stdout.strip() or os.environ.get("VNSIM_SOURCE_COMMIT"),
            "sources_sha256": h.hexdigest()[:16]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer paths and shorter horizons (marked in the results)")
    ap.add_argument("--out", type=Path, default=HERE / "results.json")
    ap.add_argument("--skip-memory", action="store_true", help="skip the many-path runs")
    ap.add_argument("--memory-counts", type=int, nargs="+", default=None,
                    help="path counts of the many-path runs (default 1e4 1e5, then 1e6 within --million-budget; "
                         "quick 1e3 1e4 over 1 s)")
    ap.add_argument("--million-budget", type=float, default=300.0,
                    help="run 1e6 paths x 10 s only if 1e5 paths say it takes at most this many seconds")
    ap.add_argument("--check-paths", type=int, default=None, help="paths checked against C (default 20; quick 10)")
    a = ap.parse_args(argv)
    note_load("start")
    scn, source = states_scenario()
    q = a.quick
    res = {"mode": "quick" if q else "full", "scenario": source, "date": time.strftime("%Y-%m-%d %H:%M:%S"),
           "sources": source_state()}
    fast_runs = 100 if q else 1000
    res["fast"] = bench_fast(scn, fast_runs, repeat=1 if q else 3)
    res["machine"] = machine()  # after a parallel run: the threading layer is known
    res["c_reference"] = bench_c(scn, runs=100 if q else 1000, rounds=2 if q else 5,
                                 n_check=a.check_paths or (10 if q else 20), n_variant=100,
                                 cli_paths=1000 if q else 10_000, cli_rounds=1 if q else 2)
    ref_scn = dataclasses.replace(scn, horizon=2.0)  # ns per sample-step; the full horizon took minutes
    res["reference"] = bench_reference(ref_scn, runs=100)
    ivp_scn = dataclasses.replace(scn, horizon=1.0 if q else 10.0)
    res["solve_ivp"] = bench_solve_ivp(ivp_scn, {"self": 1 if q else 3, "periodic": 1 if q else 3,
                                                 "event": 1 if q else 2})
    f1 = res["fast"]["1"]
    res["speedup_1_thread"] = {
        name: {"vs_reference": res["reference"][name]["ns_per_sample_step"] / f1[name]["ns_per_sample_step"],
               "vs_solve_ivp": res["solve_ivp"][name]["ns_per_sample_step"] / f1[name]["ns_per_sample_step"]}
        for name in (t.name for t in scn.triggers)}
    res["compile"] = bench_compile()
    res["cold"] = bench_cold()
    res["compile_profile"] = bench_compile_profile()
    import startup
    res["startup"] = startup.measure(repeat=3 if q else 5)
    res["bound"] = bench_bound()
    ci_file = HERE / "ci_compile.json"
    res["ci_compile"] = json.loads(ci_file.read_text()) if ci_file.exists() else None
    res["accuracy"] = elementary_accuracy()
    res["before"] = before_numbers()
    res["load_average"] = LOAD
    a.out.write_text(json.dumps(res | {"headline": headline(res)}, indent=2) + "\n")  # in case the long runs are cut
    mem_h = 1.0 if q else scn.horizon
    if not a.skip_memory:
        counts = a.memory_counts or ([1_000, 10_000] if q else [10_000, 100_000])
        note_load("memory_start")
        res["memory"] = bench_memory(counts, mem_h)
        est = million(res["memory"])
        if not q and a.memory_counts is None and est and not est["measured"] and est["wall_s"] <= a.million_budget:
            res["memory"] += bench_memory([1_000_000], mem_h)
        note_load("memory_end")
        res["million"] = million(res["memory"])
        sizes = ", ".join(format(r["paths"], ".0e") for r in res["memory"])
        res["memory_note"] = (f"many-path runs: {sizes} paths over "
                              f"{mem_h:g} s, {res['memory'][-1]['threads']} threads (the issue asks for 1e6 x 10 s)")
    note_load("end")
    end = source_state()
    res["sources"]["changed_during_run"] = end["sources_sha256"] != res["sources"]["sources_sha256"]
    cr = res["c_reference"]
    res["notes"] = [
        "fast: %d paths per trigger, best of %d" % (fast_runs, 1 if q else 3),
        "reference: 100 paths vectorised in one chunk over 2 s",
        "solve_ivp: " + ("1 path over 1 s per trigger (quick)" if q else "3 paths (ET: 2) over 10 s per trigger"),
        "C vs fast: %d paths x 10 s, best of %d alternating rounds; `vnsim run` vs C: %d paths, best of %d rounds; "
        "the machine may be shared, see load_average" % (cr["timing"]["paths"], cr["timing"]["rounds"],
                                                         cr["cli"]["paths"], cr["cli"]["rounds"]),
    ]
    res["headline"] = headline(res)
    a.out.write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {a.out}")
    from table import render
    print(render(res))


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parent))
    main()
