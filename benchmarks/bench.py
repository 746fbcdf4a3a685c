"""Speed, compile time and memory of the fast engine, against a scalar C reference, the reference engine and solve_ivp.

Run ``python benchmarks/bench.py`` (full mode; its memory runs of 1e5 and 1e6 paths take most
of the time, pass ``--memory-counts`` or ``--skip-memory`` for a shorter run) or
``python benchmarks/bench.py --quick`` (a few minutes: fewer paths, shorter horizons, each
marked in the results). Writes ``benchmarks/results.json``; ``benchmarks/table.py`` renders it
as the README's table.

Set-up: fig:states (``scenarios/paper/states.toml``: α–L defaults, Gilbert–Elliott, ST with
G = markov / sdebb, ET σ = 0.1591, periodic 0.04 s). A *sample-step* is one path advanced by
one ``dt`` = 1 ms; *path-seconds per second* is simulated time × paths / wall time.

(a) The fast engine (``vnsim.engine.fast.run_chunk``), with 1 and 2 numba threads.

(C) ``c_reference/states_st_markov.c``: the ST-markov scheme written in scalar C, one path at
a time with the C library's sin/cos (built here with the system compiler, ``cc -O2 ... -lm``,
into a temporary directory). It is first checked against the fast engine path by path (same
transmissions and R_k, tracking errors and final states), then timed against the fast engine
with one numba thread on the same paths, alternating C and fast runs so that both see the same
load; the ratio reported is C time / fast time per core (above 1: the fast engine is faster).

(b) The reference engine (NumPy, vectorised over the paths of a chunk).

(c) What a SciPy user would write: per path, ``solve_ivp`` (RK45, rtol 1e-6, atol 1e-9) from
one transmission to the next, the same blocks at each ``t_k`` (the SPEC 4 sequence
``semantics.transmission`` as the reference engine binds it, on one path), the tracking error
from ``t_eval`` on the 1 ms grid; for ET one ``solve_ivp`` call per 1 ms grid interval (the
condition is checked on the grid).

Compile time: an empty numba cache (``NUMBA_CACHE_DIR`` a fresh temporary directory), the
first call of each trigger kind (self, event, periodic: one compiled variant each) in a fresh
process; then the same with that cache, and the wall time of the whole ``vnsim run
states.toml --runs 1`` process with it.

The machine may be shared: the load average is recorded at every stage (``load_average``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "paper" / "states.toml"
C_SOURCE = Path(__file__).resolve().parent / "c_reference" / "states_st_markov.c"
C_SCHEME = "ST-markov"
PY = sys.executable


def states_scenario():
    """The fig:states scenario: the bundled file if present, else built directly."""
    if SCENARIO.exists():
        try:
            from vnsim.config import load_scenario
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
            row[trig.name] = rate(wall, runs, scn) | {"transmissions_per_run": stats.transmissions / max(stats.survivors, 1)}
        row["all_triggers_wall_s"] = sum(r["wall_s"] for r in row.values())
        row["numba_threads"] = numba.get_num_threads()
        out[str(threads)] = row
        print(f"fast, {threads} thread(s): " + ", ".join(
            f"{k} {v['ns_per_sample_step']:.0f} ns" for k, v in row.items() if isinstance(v, dict))
            + f"; {runs} runs x 4 triggers {row['all_triggers_wall_s']:.2f} s", flush=True)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    return out


# --- (C) the scalar C reference of ST-markov ----------------------------------------------------------
def c_arguments(scn, trig) -> list[str]:
    """The C program's ``key=value`` arguments: the loaded scenario's constants, as hex floats (exact).

    Refuses a scenario that is not the one the C program implements (α–L without disturbance,
    Gilbert–Elliott "prefix" without fades, box quantizer "count"/"none", ST with G = markov).
    """
    from vnsim.channel.base import C_POWER, C_SLOT
    from vnsim.dynamics.alpha_l import P_ALPHAD, P_KALPHA, P_KL, P_KV, P_KW, P_LD, AlphaL
    from vnsim.channel.gilbert_elliott import GilbertElliott
    from vnsim.codec.quantizer import Q_UMIN
    from vnsim.engine import semantics
    from vnsim.triggers.self_triggered import T_C, T_FLOOR, T_LE, T_RHO, SelfTriggered
    cfg, inp = semantics.config(scn, trig), semantics.inputs(scn, trig)
    q = scn.quantizer
    ok = (type(scn.model) is AlphaL and cfg.M == 0.0 and type(scn.channel) is GilbertElliott
          and scn.channel.received == "prefix" and not scn.channel.fades and q.bound == "none"
          and q.on_saturation == "count" and type(trig) is SelfTriggered and trig.G == "markov"
          and not np.any(inp.xh0) and len(inp.weights) == 2 and cfg.packets <= 16)
    if not ok:
        raise ValueError(f"the C reference implements fig:states {C_SCHEME} only, not {trig.name!r} of {scn.name!r}")
    mp, cp, tp = inp.mp, inp.cp, inp.tp
    vals = dict(seed=cfg.seed, n_steps=cfg.n_steps, dt=cfg.dt, horizon=cfg.horizon, lost_link_s=cfg.lost_link_s,
                n_rate=cfg.n_rate, U0=cfg.U0, L_e_box=cfg.L_e, L_w=cfg.L_w, M=cfg.M, stab_m=cfg.stab_m,
                Ld=mp[P_LD], alphad=mp[P_ALPHAD], K_L=mp[P_KL], K_alpha=mp[P_KALPHA], kv=mp[P_KV], kw=mp[P_KW],
                power=cp[C_POWER], packets=cfg.packets, slot=cp[C_SLOT], U_min=inp.qp[Q_UMIN],
                L_e=tp[T_LE], rho=tp[T_RHO], c=tp[T_C], T_floor=tp[T_FLOOR], L0=inp.x0[0], alpha0=inp.x0[1],
                w_L=inp.weights[0], w_alpha=inp.weights[1])
    return [f"{k}={float(v).hex()}" for k, v in vals.items()]


def build_c(outdir: Path) -> tuple[Path, dict]:
    """Compile the C reference with the system C compiler (``$CC``, default ``cc``) into ``outdir``."""
    cc = os.environ.get("CC", "cc")
    exe = outdir / "states_st_markov"
    cmd = [cc, "-O2", "-o", str(exe), str(C_SOURCE), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    version = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout.splitlines()[:1]
    return exe, {"command": " ".join([cc, "-O2", "-o", exe.name, C_SOURCE.name, "-lm"]),
                 "compiler": version[0] if version else cc}


def run_c(exe, args, first, n, log=None):
    """Per-path rows, the wall and CPU time of the C program's simulation loop (not its start-up), path ``log``'s
    transmissions."""
    cmd = [str(exe), *args, f"first={first}", f"paths={n}"] + ([f"log={log}"] if log is not None else [])
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.splitlines()
    cols = ("path", "n_tx", "failed", "code", "fail_time", "err_L", "err_alpha", "L_end", "alpha_end")
    rows = []
    for line in out:
        if line[:1].isdigit():
            v = line.split()
            rows.append(dict(zip(cols, map(float, v[:9]))) | {"R_counts": [int(r) for r in v[9:-1]],
                                                              "saturations": int(v[-1])})
    wall = float(next(line.split()[1] for line in out if line.startswith("wall_s")))
    cpu = float(next(line.split()[1] for line in out if line.startswith("cpu_s")))
    tx = np.array([[float.fromhex(a), int(b), float.fromhex(c), int(d)]
                   for _, a, b, c, d in (line.split() for line in out if line.startswith("tx "))]).reshape(-1, 4)
    return rows, (wall, cpu), tx


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))) if a.size else 0.0


def check_c(exe, scn, trig, n_paths):
    """Paths ``0..n_paths-1`` of the C program against the fast engine, one path at a time."""
    from vnsim.engine import fast
    scn_s = dataclasses.replace(scn, sample_paths=n_paths)  # every path keeps its transmission log
    rows, _, tx_c = run_c(exe, c_arguments(scn, trig), 0, n_paths, log=0)
    same_tx = same_R = same_fail = True
    err_c, err_f, fin_c, fin_f = [], [], [], []
    tx_f = None
    for r in rows:
        p = int(r["path"])
        s = fast.run_chunk(scn_s, trig, np.array([p]))
        smp = s.samples[0]
        same_tx &= len(smp["tx"]) == r["n_tx"]
        same_fail &= bool(smp["failed"]) == bool(r["failed"])
        if p == 0:
            tx_f = smp["tx"]
        if not smp["failed"]:
            same_R &= list(s.R_counts) == r["R_counts"]
            err_c.append([r["err_L"] / scn.horizon, r["err_alpha"] / scn.horizon])
            err_f.append(s.err_sum)  # (1/T) ∫|x_i − x_i^d| dt of the one path (to 2**-60)
            fin_c.append([r["L_end"], r["alpha_end"]])
            fin_f.append(s.final_min)
    log_ok = tx_f is not None and tx_f.shape == tx_c.shape
    out = {"paths": n_paths, "transmission_counts_equal": bool(same_tx), "R_counts_equal": bool(same_R),
           "failures_equal": bool(same_fail), "max_rel_diff_tracking_error": _rel(err_c, err_f),
           "max_rel_diff_final_state": _rel(fin_c, fin_f),
           "path0_tx_times_max_abs_diff_s": float(np.abs(tx_c[:, 0] - tx_f[:, 0]).max()) if log_ok else None,
           "path0_tx_R_equal": bool(log_ok and np.array_equal(tx_c[:, 1], tx_f[:, 1])),
           "path0_tx_U_max_rel_diff": _rel(tx_c[:, 2], tx_f[:, 2]) if log_ok else None}
    print("C vs fast, path by path:", out, flush=True)
    return out


def check_c_variant(exe, scn, trig, n_paths):
    """A harsher variant (weak channel, large initial bearing: lost-link failures), as totals over paths."""
    from vnsim.engine import fast
    from vnsim.metrics import exact_sum, from_fixed
    var = dataclasses.replace(scn, channel=dataclasses.replace(scn.channel, power=2.0),
                              model=dataclasses.replace(scn.model, alpha0=float(np.deg2rad(-60.0))))
    vtrig = dataclasses.replace(trig, c=0.05)
    rows, _, _ = run_c(exe, c_arguments(var, vtrig), 0, n_paths)
    s = fast.run_chunk(var, vtrig, np.arange(n_paths))
    ok = [r for r in rows if not r["failed"]]
    err = from_fixed(tuple(exact_sum([r[k] / var.horizon for r in ok]) for k in ("err_L", "err_alpha")))
    out = {"variant": "power 2, alpha0 -60 deg, c 0.05", "paths": n_paths,
           "failed_c": len(rows) - len(ok), "failed_fast": s.failed_runs,
           "failure_times_equal": sorted(r["fail_time"] for r in rows if r["failed"]) == sorted(s.failure_times),
           "transmissions_c": int(sum(r["n_tx"] for r in ok)), "transmissions_fast": s.transmissions,
           "R_counts_equal": [sum(r["R_counts"][k] for r in ok) for k in range(len(s.R_counts))] == list(s.R_counts),
           "max_rel_diff_tracking_error_sum": _rel(err, s.err_sum)}
    print("C vs fast, variant:", out, flush=True)
    return out


def bench_c(scn, runs, rounds, n_check):
    """Build, check and time the C reference against the fast engine with one numba thread (module docstring)."""
    import numba

    from vnsim.engine import fast
    trig = next(t for t in scn.triggers if t.name == C_SCHEME)
    with tempfile.TemporaryDirectory(prefix="vnsim-cref-") as tmp:
        exe, build = build_c(Path(tmp))
        res = {"scheme": C_SCHEME, "source": str(C_SOURCE.relative_to(ROOT)), "build": build,
               "check": check_c(exe, scn, trig, n_check), "check_variant": check_c_variant(exe, scn, trig, 100)}
        # timing: the same paths; no sample paths kept (the C program keeps none); one numba thread
        scn0 = dataclasses.replace(scn, sample_paths=0)
        paths = np.arange(runs)
        args = c_arguments(scn, trig)
        numba.set_num_threads(1)
        fast.run_chunk(scn0, trig, paths[:2])
        note_load("c_vs_fast_start")
        c_walls, f_walls, c_cpu, f_cpu = [], [], [], []
        for _ in range(rounds):  # alternate, so that both see the same load
            wall, cpu = run_c(exe, args, 0, runs)[1]
            c_walls.append(wall)
            c_cpu.append(cpu)
            t0, p0 = time.perf_counter(), time.process_time()
            stats = fast.run_chunk(scn0, trig, paths)
            f_walls.append(time.perf_counter() - t0)
            f_cpu.append(time.process_time() - p0)
        note_load("c_vs_fast_end")
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    c, f = min(c_walls), min(f_walls)
    res |= {"paths": runs, "horizon_s": scn.horizon, "rounds": rounds, "c_walls_s": c_walls, "fast_walls_s": f_walls,
            "c_cpu_s": c_cpu, "fast_cpu_s": f_cpu, "c": rate(c, runs, scn), "fast_1_thread": rate(f, runs, scn),
            "transmissions_per_run": stats.transmissions / max(stats.survivors, 1),
            "ratio_c_over_fast": c / f, "ratio_c_over_fast_cpu": min(c_cpu) / min(f_cpu),
            "note": "best of the rounds each; C: the simulation loop inside the program (wall: CLOCK_MONOTONIC, "
                    "CPU: CLOCK_PROCESS_CPUTIME_ID); fast: fast.run_chunk(scn, ST-markov, paths) with "
                    "numba.set_num_threads(1), sample_paths = 0 (wall: perf_counter, CPU: process_time)"}
    print(f"C reference {res['c']['ns_per_sample_step']:.0f} ns/sample-step, fast (1 thread) "
          f"{res['fast_1_thread']['ns_per_sample_step']:.0f} ns: C time / fast time = {c / f:.3f} "
          f"(CPU time: {res['ratio_c_over_fast_cpu']:.3f})", flush=True)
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
    from vnsim.engine import _bind, semantics
    key = (type(scn.model), type(scn.channel), type(trig))
    if key not in _BOUND:
        roles, memo = semantics.roles(scn.model, scn.channel, trig), {}
        fns = {name: _bind.bind(fn, _bind.LIBM, roles, _memo=memo) for name, fn in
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


# --- compile time, start-up, memory (subprocesses) --------------------------------------------------
COMPILE_SNIPPET = """
import time, json
t0 = time.perf_counter()
import numpy as np, dataclasses
from vnsim.engine import fast
import bench
scn, _ = bench.states_scenario()
scn = dataclasses.replace(scn, horizon=0.05)
t_import = time.perf_counter() - t0
kinds = {}
for trig in scn.triggers:
    t1 = time.perf_counter()
    fast.run_chunk(scn, trig, np.arange(2))
    kinds[trig.kind] = kinds.get(trig.kind, 0.0) + time.perf_counter() - t1
print(json.dumps({"import_s": t_import, "total_s": time.perf_counter() - t0, "per_kind_s": kinds}))
"""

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


def bench_compile(startup_repeat=3):
    env = _child_env()
    cache = tempfile.mkdtemp(prefix="vnsim-numba-cache-")
    try:
        env["NUMBA_CACHE_DIR"] = cache  # an empty cache: a cold compile
        note_load("compile_start")
        cold_wall, cold_out, cold_cpu = _run([PY, "-c", COMPILE_SNIPPET], env, cpu=True)
        warm_wall, warm_out, warm_cpu = _run([PY, "-c", COMPILE_SNIPPET], env, cpu=True)
        cold, warm = json.loads(cold_out.strip().splitlines()[-1]), json.loads(warm_out.strip().splitlines()[-1])
        out = {"cold_import_and_compile_s": cold["total_s"], "cold_import_s": cold["import_s"],
               "cold_compile_per_kind_s": cold["per_kind_s"], "cold_process_wall_s": cold_wall,
               "cold_process_cpu_s": cold_cpu, "cached_process_cpu_s": warm_cpu,
               "cached_import_and_load_s": warm["total_s"], "cached_load_per_kind_s": warm["per_kind_s"],
               "cached_process_wall_s": warm_wall,
               "compile_note": "fresh process, NUMBA_CACHE_DIR an empty temporary directory; the first "
                               "fast.run_chunk of each trigger kind of states.toml (2 paths, 0.05 s)"}
        vnsim = shutil.which("vnsim") or str(Path(PY).parent / "vnsim")
        if Path(vnsim).exists() and SCENARIO.exists():
            with tempfile.TemporaryDirectory() as tmp:
                walls, cpus = [], []
                for r in range(startup_repeat):
                    cmd = [vnsim, "run", str(SCENARIO), "--runs", "1", "--out", str(Path(tmp) / f"o{r}")]
                    wall, _, cpu = _run(cmd, env, cpu=True)
                    walls.append(wall)
                    cpus.append(cpu)
                out["vnsim_run_cached_startup_s"] = min(walls)
                out["vnsim_run_cached_startup_walls_s"] = walls
                out["vnsim_run_cached_startup_cpu_s"] = cpus
                out["vnsim_run_note"] = ("wall time of the whole process `vnsim run states.toml --runs 1` (1 path x "
                                         f"4 triggers x 10 s, writes its results), numba cache warm, best of {startup_repeat}")
        else:
            out["vnsim_run_note"] = "skipped: no vnsim CLI or no bundled states.toml"
        note_load("compile_end")
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    print("compile:", out, flush=True)
    return out


def bench_memory(counts, horizon, trigger="ST-markov"):
    env = _child_env()
    out = []
    for n in counts:
        _, stdout = _run([PY, "-c", MEMORY_SNIPPET, str(n), str(horizon), trigger], env)
        row = json.loads(stdout.strip().splitlines()[-1]) | {"paths": n, "horizon_s": horizon, "trigger": trigger}
        row["ns_per_sample_step_per_thread"] = row["wall_s"] * row["threads"] / (n * horizon / 0.001) * 1e9
        out.append(row)
        print("memory:", row, flush=True)
    return out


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
            "kernel": "one path at a time per numba thread (prange over blocks of paths); scalar libm sin/cos"}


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
    ap.add_argument("--out", type=Path, default=Path(__file__).with_name("results.json"))
    ap.add_argument("--skip-memory", action="store_true", help="skip the 1e5/1e6-path runs")
    ap.add_argument("--memory-counts", type=int, nargs="+", default=None,
                    help="path counts of the memory runs (default 1e5 1e6; quick 1e4 1e5)")
    a = ap.parse_args(argv)
    note_load("start")
    scn, source = states_scenario()
    q = a.quick
    res = {"mode": "quick" if q else "full", "scenario": source, "date": time.strftime("%Y-%m-%d %H:%M:%S"),
           "sources": source_state()}
    fast_runs = 100
    res["fast"] = bench_fast(scn, fast_runs, repeat=1 if q else 3)
    res["machine"] = machine()  # after a parallel run: the threading layer is known
    res["c_reference"] = bench_c(scn, fast_runs, rounds=3 if q else 5, n_check=10 if q else 20)
    ref_scn = dataclasses.replace(scn, horizon=2.0) if q else scn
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
    res["load_average"] = LOAD
    a.out.write_text(json.dumps(res | {"targets": targets(res)}, indent=2) + "\n")  # in case the long runs are cut
    mem_h = 1.0 if q else scn.horizon
    if not a.skip_memory:
        counts = a.memory_counts or ([10_000, 100_000] if q else [100_000, 1_000_000])
        note_load("memory_start")
        res["memory"] = bench_memory(counts, mem_h)
        note_load("memory_end")
        if q or a.memory_counts:
            res["memory_note"] = (f"memory runs: {', '.join(f'{n:.0e}' for n in counts)} paths over "
                                  f"{mem_h:g} s (the issue asks for 1e5 and 1e6 over 10 s)")
    note_load("end")
    end = source_state()
    res["sources"]["changed_during_run"] = end["sources_sha256"] != res["sources"]["sources_sha256"]
    res["notes"] = [
        "reference: 100 paths vectorised in one chunk" + (" over 2 s (quick)" if q else ""),
        "solve_ivp: " + ("1 path over 1 s per trigger (quick)" if q else "3 paths (ET: 2) over 10 s per trigger"),
        "fast: best of %d; C vs fast: best of %d alternating rounds; the machine may be shared, see load_average"
        % (1 if q else 3, res["c_reference"]["rounds"]),
    ]
    res["targets"] = targets(res)
    a.out.write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {a.out}")
    from table import render
    print(render(res))


def targets(res):
    """The issues' targets with the achieved numbers (None where not measured)."""
    f1, f2 = res["fast"]["1"], res["fast"]["2"]
    st = [k for k, v in f1.items() if isinstance(v, dict) and k.startswith("ST")]
    et = [k for k, v in f1.items() if isinstance(v, dict) and k == "ET"]
    sp = res["speedup_1_thread"]
    mem = {m["paths"]: m for m in res.get("memory", [])}
    big = mem.get(1_000_000)
    c = res["compile"]
    cref = res.get("c_reference") or {}
    rows = [
        ("C time / fast time per core, ST-markov (issue 8)", cref.get("ratio_c_over_fast"), ">=", 3.0),
        ("per core <= 90 ns/sample-step (worst trigger, 1 thread)",
         max(v["ns_per_sample_step"] for v in f1.values() if isinstance(v, dict)), "<=", 90.0),
        (">= 100x solve_ivp for ST (worst ST)", min(sp[k]["vs_solve_ivp"] for k in st), ">=", 100.0),
        (">= 1000x solve_ivp for ET", min(sp[k]["vs_solve_ivp"] for k in et) if et else None, ">=", 1000.0),
        ("fig:states 4 triggers x 100 runs warm < 2 s (2 threads)", f2["all_triggers_wall_s"], "<", 2.0),
        ("1e6 ST paths < 5 min on 2 cores (s)", big["wall_s"] if big else None, "<", 300.0),
        ("1e6 ST paths < 2 GB (MiB)", big["peak_rss_MiB"] if big else None, "<", 2048.0),
    ]
    if big is None and mem:
        n = max(mem)
        h = mem[n]["horizon_s"]
        rows.append((f"1e6 ST paths < 5 min, EXTRAPOLATED linearly from {n:.0e} measured paths"
                     + (f" over {h:g} s to 10 s" if h != 10.0 else "") + " (s)",
                     mem[n]["wall_s"] * 1_000_000 / n * 10.0 / h, "<", 300.0))
    rows += [
        ("cold compile <= 20 s (import + 3 trigger kinds, issue 8)", c["cold_import_and_compile_s"], "<=", 20.0),
        ("cached start-up of vnsim run <= 1.5 s (issue 8)", c.get("vnsim_run_cached_startup_s"), "<=", 1.5),
    ]
    out = []
    for name, got, op, goal in rows:
        ok = None if got is None else {"<=": got <= goal, ">=": got >= goal, "<": got < goal}[op]
        out.append({"target": name, "achieved": got, "goal": f"{op} {goal:g}", "met": ok})
    return out


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parent))
    main()
