"""Where a path-step of the fast engine goes: each lane loop alone, the transmissions, the rest.

Run ``python benchmarks/profile_kernel.py`` (1–3 minutes after the kernels are compiled;
writes ``benchmarks/profile.json``, which ``table.py`` renders under the README's table). A
sampling profiler sees nothing inside numba's compiled code (no symbols), so this measures
the parts one by one, on one core (CPU time, best of ``--rounds``), for fig:states:

* each lane loop (``lanes_noise``, ``lanes_rk4``, ``lanes_grid``, ``lanes_fires``) bound and
  compiled exactly as the kernel binds it (``fast.kernel_roles``, ``fast.jits``), called on a
  group of ``fast.LANES`` lanes in a compiled loop: ns per lane-step;
* the cost of one transmission (partial step, transmission sequence, booking, log): the
  kernel's time with a periodic trigger at two periods, the difference over the difference of
  the transmission counts;
* the trigger's schedule alone (ST's (TI) with G from the channel law), per call, times the
  transmissions per path-step (a periodic transmission does not pay it);
* the whole kernel per path-step for ST-markov and ET (``fast.run_chunk`` on one block), and
  the transmissions per path-step of each, so that the rest (the scalar per-lane loops of
  ``_simulate_group``: due transmissions, envelope, booking of the norm) is what is left.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

import vnsim  # noqa: E402
from vnsim.engine import fast, loops, semantics  # noqa: E402
from vnsim.kernel import binding  # noqa: E402
from vnsim.triggers import Periodic  # noqa: E402

HERE = Path(__file__).resolve().parent


def _caller(fn, n_args):
    """A compiled loop that calls the lane loop ``fn`` (no CPython wrapper) ``reps`` times."""
    names = ", ".join(f"a{i}" for i in range(n_args))
    g = {"fn": fn}
    exec(f"def call(reps, {names}):\n    for r in range(reps):\n        fn({names})", g)
    return njit(g["call"])


def bound_lane_loops(scn, tag="profile"):
    """``(name, lane loop, its arguments, lane work)`` of each lane loop of fig:states' ST-markov (noise, RK4,
    grid) and ET (its grid test), bound and compiled as the kernel binds them (not cached), on a group of
    ``fast.LANES`` lanes at ``x(0)``. What this profile and ``bench.bound_here`` measure."""
    W = fast.LANES
    for tr in scn.triggers:
        if tr.name not in ("ST-markov", "ET"):
            continue
        roles = fast.kernel_roles(scn, tr)
        jits = {k: v for k, v in fast.jits(False).items() if k != "top"}
        cfg, inp = semantics.config(scn, tr), fast.kernel_inputs(semantics.inputs(scn, tr), tr, scn.channel)
        wk = loops._lane_work(cfg, W)
        wk.X[:] = inp.x0[:, None]
        wk.alive[:] = True
        wk.mask[:] = True
        wk.H[:] = cfg.dt
        wk.knoise[:] = np.arange(W, dtype=np.uint64) * np.uint64(7919) + np.uint64(1)
        calls = {
            "lanes_noise": (wk.Wn, wk.knoise, 5, cfg.M, 0, W),
            "lanes_rk4": (wk.X, wk.XH, wk.Wn, wk.H, inp.mp, wk.mask, 0, W),
            "lanes_grid": (wk.X, wk.XH, inp.mp, wk.lost, wk.code, wk.detail, wk.alive, cfg.dt, cfg.lost_link_s,
                           inp.setpoint, inp.weights, wk.XBAR, wk.XB, wk.OUT, wk.NORM, wk.EI, wk.ES, wk.EM, 0, W),
        }
        if tr.name == "ET":
            calls = {"lanes_fires": (wk.X, wk.XH, wk.XB, wk.links, cfg, inp, 0, 0.5, wk.alive, wk.fire, 0, W)}
        for name, args in calls.items():
            yield name, binding.bind(getattr(loops, name), binding.SCALAR, roles, tag=tag, **jits), args, wk


def lane_loops(scn, rounds):
    """ns per lane-step of each lane loop, bound as the kernel binds it."""
    W = fast.LANES
    out = {}
    for name, lane, args, wk in bound_lane_loops(scn):
        call = _caller(lane, len(args))
        x0 = wk.X.copy()
        call(1, *args)
        reps = 20000
        best = np.inf
        for _ in range(rounds):
            wk.X[:] = x0  # the same states each round (RK4 steps move them)
            t0 = time.process_time()
            call(reps, *args)
            best = min(best, time.process_time() - t0)
        out[name] = best / reps / W * 1e9
    return out


def schedule_time(scn, trig, rounds):
    """ns of one call of the trigger's schedule (its (TI) and G for ST) as the kernel binds it, at the
    paper's initial channel state: a transmission of ST costs this on top of a periodic one's."""
    roles = fast.kernel_roles(scn, trig)
    jits = {k: v for k, v in fast.jits(False).items() if k != "top"}
    inp = fast.kernel_inputs(semantics.inputs(scn, trig), trig, scn.channel)
    sched = binding.bind(roles["trigger_schedule"], binding.SCALAR, roles, tag="profile", **jits)
    L0, a0 = 15.0, 0.1  # near the paper's x(0) (L = 15 m, α small)

    @njit
    def loop(reps, tp, cp, law):
        s = 0.0
        for r in range(reps):
            tn, o = sched(0.1 * r, L0 + 1e-6 * r, a0, tp, cp, law)
            s += tn
        return s

    law = np.zeros(scn.channel.packets + 1)
    loop(10, inp.tp, inp.cp, law)
    reps, best = 100000, np.inf
    for _ in range(rounds):
        t0 = time.process_time()
        loop(reps, inp.tp, inp.cp, law)
        best = min(best, time.process_time() - t0)
    return best / reps * 1e9


def kernel_time(scn, trig, paths, rounds):
    fast.run_chunk(scn, trig, np.arange(min(paths, 16)), n_blocks=1)
    best = np.inf
    for _ in range(rounds):
        t0 = time.process_time()
        s = fast.run_chunk(scn, trig, np.arange(paths), n_blocks=1)
        best = min(best, time.process_time() - t0)
    return best / paths / scn.n_steps * 1e9, s.transmissions / paths / scn.n_steps


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--paths", type=int, default=256)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", type=Path, default=HERE / "profile.json")
    a = ap.parse_args(argv)
    scn = vnsim.load_scenario("paper/states", runs=a.paths)
    loops = lane_loops(scn, a.rounds)
    short = dataclasses.replace(scn, horizon=2.0)
    slow_ns, slow_tx = kernel_time(short, Periodic("P-1s", 1.0), a.paths, a.rounds)
    fast_ns, fast_tx = kernel_time(short, Periodic("P-10.5ms", 0.0105), a.paths, a.rounds)
    per_tx = (fast_ns - slow_ns) / (fast_tx - slow_tx)
    trig = {t.name: t for t in scn.triggers}
    rows = {}
    for name in ("ST-markov", "ET"):
        total, tx = kernel_time(scn, trig[name], a.paths, a.rounds)
        parts = {"lanes_noise": loops["lanes_noise"], "lanes_rk4": loops["lanes_rk4"],
                 "lanes_grid": loops["lanes_grid"], "transmissions": per_tx * tx,
                 "schedule ((TI), G)": schedule_time(scn, trig[name], a.rounds) * tx}
        if name == "ET":
            parts["lanes_fires"] = loops["lanes_fires"]
        parts["rest (scalar per-lane loops, calls)"] = total - sum(parts.values())
        rows[name] = {"total_ns_per_path_step": total, "transmissions_per_path_step": tx,
                      "parts_ns_per_path_step": parts}
    res = {"ns_per_lane_step": loops, "ns_per_transmission": per_tx, "schemes": rows, "paths": a.paths,
           "lanes": fast.LANES, "load_average": os.getloadavg(), "cpu": os.cpu_count()}
    a.out.write_text(json.dumps(res, indent=1) + "\n")
    for name, r in rows.items():
        print(f"{name}: {r['total_ns_per_path_step']:.1f} ns/path-step = " + ", ".join(
            f"{k} {v:.1f}" for k, v in r["parts_ns_per_path_step"].items()))
    print(f"one transmission: {per_tx:.0f} ns")
    return 0


if __name__ == "__main__":
    sys.exit(main())
