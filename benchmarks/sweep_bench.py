"""Wall time of ``vnsim sweep`` on the local process pool and on a Dask ``LocalCluster``.

The sweep of issue 9 item 2: ``paper/states`` (4 triggers), α_d ∈ {0, 10, …, 50}° ×
ET σ ∈ {0.04, 0.1591, 0.32} (18 points; the ST and periodic tasks do not depend on σ and
are shared, so 6 × 3 × blocks + 18 × blocks tasks). Each executor runs it into a fresh
directory with the same number of worker processes, and the results must be identical.

Reported per executor: wall time (start-up of the pool or cluster included), the sum of
the task times measured inside the workers, and the overhead
``1 − task_s / (workers × wall_s)``: the share of the workers' wall time not spent in
tasks (start-up, scheduling, transfers, waiting for the last task).

``python benchmarks/sweep_bench.py`` runs the issue's size (2000 paths per point, 10 s
horizon, blocks of 500: long); ``--quick`` 200 paths per point, 1 s horizon, blocks of 50.
Writes ``benchmarks/sweep_results.json`` (``--out`` to change). The numba cache is warmed
in this process first, so workers load compiled kernels instead of compiling them.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SWEEP = """
[sweep]
name = "issue-9 alphad x ET sigma"
base = "paper/states"
runs = {runs}
block = {block}
mode = "product"
[[axis]]
key = "vehicle.alphad_deg"
values = [0, 10, 20, 30, 40, 50]
[[axis]]
key = "trigger.ET.sigma"
values = [0.04, 0.1591, 0.32]
[[axis]]
key = "scenario.horizon"
values = [{horizon}]
"""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="200 paths per point, 1 s horizon, blocks of 50")
    ap.add_argument("--runs", type=int, help="paths per point (default 2000, --quick 200)")
    ap.add_argument("--horizon", type=float, help="simulated time (s) (default 10, --quick 1)")
    ap.add_argument("--block", type=int, help="paths per task (default 500, --quick 50)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--engine", default="auto")
    ap.add_argument("--executors", default="local,dask")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "sweep_results.json"))
    args = ap.parse_args(argv)
    runs = args.runs or (200 if args.quick else 2000)
    horizon = args.horizon or (1.0 if args.quick else 10.0)
    block = args.block or (50 if args.quick else 500)

    import pandas as pd

    import vnsim
    from vnsim.experiments import sweep as sw

    t0 = time.perf_counter()
    vnsim.simulate(vnsim.load_scenario("paper/states", runs=16, overrides={"scenario.horizon": 0.1}),
                   engine=args.engine)
    warm_s = time.perf_counter() - t0

    work = Path(tempfile.mkdtemp(prefix="vnsim-sweep-bench-"))
    spec_file = work / "sweep.toml"
    spec_file.write_text(SWEEP.format(runs=runs, block=block, horizon=horizon))
    spec = sw.read_sweep(spec_file, engine=args.engine)
    rows, frames = [], {}
    try:
        for name in args.executors.split(","):
            out = work / name
            t0 = time.perf_counter()
            res = sw.run_sweep(spec, out, executor=name, workers=args.workers)
            wall = time.perf_counter() - t0
            assert res.status == "complete", res
            frames[name] = pd.read_parquet(out / "results.parquet")
            rows.append({"executor": name, "workers": args.workers, "wall_s": wall, "task_s": res.task_s,
                         "tasks": res.tasks, "overhead": 1.0 - res.task_s / (args.workers * wall),
                         "wall_over_task_sum": wall / res.task_s})
            print(f"{name:6s} wall {wall:7.2f} s  tasks {res.task_s:7.2f} s  overhead "
                  f"{rows[-1]['overhead']:.1%}", flush=True)
        names = list(frames)
        identical = all(frames[n].equals(frames[names[0]]) for n in names[1:])
    finally:
        shutil.rmtree(work, ignore_errors=True)
    doc = {
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "command": " ".join([os.path.basename(sys.executable), *sys.argv]),
        "mode": "quick" if args.quick else "full",
        "sweep": {"base": "paper/states", "points": len(spec.points), "triggers": 4, "runs_per_point": runs,
                  "horizon_s": horizon, "block": block, "tasks": len(spec.tasks), "engine": spec.points[0].engine},
        "machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
                    "load_average_at_start": os.getloadavg()},
        "warm_up_s": warm_s,
        "results": rows,
        "identical_results": identical,
        "versions": {k: sw._version(k) for k in ("vnsim", "numba", "dask", "distributed")},
    }
    Path(args.out).write_text(json.dumps(doc, indent=2) + "\n")
    print(f"identical results: {identical}; wrote {args.out}")
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
