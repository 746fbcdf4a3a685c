"""Crash consistency of result-set commits (issue 18): kill -9 at random instants, count mixed sets.

A child process (tests/commit_child.py, ``loop``) commits small result sets into one
directory again and again (``--force``; the old and new sets have different files); this
script sends it SIGKILL after a random delay, then looks at the directory *before* any
recovery: a mixed set is one whose result files (or record) carry more than one run id.
Then a new writer takes the lock (which finishes the killed commit's journal) and the
directory must hold one valid set (:func:`vnsim.resultdir.read_record`).

    python benchmarks/crash_consistency.py --kills 200

Prints one JSON line and writes it to ``benchmarks/crash_consistency.json`` (``--out``): kills,
mixed sets seen before recovery, invalid sets after recovery, kills that left a staging
directory (the writer was writing or committing a set) and kills that left the rename journal
(the writer was between the first and the last rename of a ``--force`` commit).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "src"), str(ROOT / "tests")]

from commit_child import NAMES  # noqa: E402

from vnsim.resultdir import RECORD, ResultDir, read_record  # noqa: E402


def run_ids(out: Path) -> set:
    ids = set()
    for n in (*NAMES, RECORD):
        try:
            ids.add(json.loads((out / n).read_text())["run_id"])
        except FileNotFoundError:
            pass
    return ids


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kills", type=int, default=200)
    ap.add_argument("--max-delay-ms", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(Path(__file__).with_name("crash_consistency.json")))
    a = ap.parse_args(argv)
    rng = random.Random(a.seed)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), str(ROOT / "tests")])}
    tmp = Path(tempfile.mkdtemp(prefix="vnsim-crash-"))
    out = tmp / "out"
    mixed = invalid = inside = journal = 0
    t0 = time.perf_counter()
    try:
        for i in range(a.kills):
            files = "a.json,b.json,c.json" if i % 2 else "a.json,b.json,d.json"
            p = subprocess.Popen([sys.executable, str(ROOT / "tests" / "commit_child.py"), str(out), f"k{i}-",
                                  files, "loop"], env=env, stdout=subprocess.PIPE, text=True)
            assert p.stdout.readline().strip() == "ready"
            time.sleep(rng.uniform(0, a.max_delay_ms) / 1000)
            p.send_signal(signal.SIGKILL)
            p.wait()
            p.stdout.close()
            if out.is_dir():
                if len(run_ids(out)) > 1:
                    mixed += 1
                names = [q.name for q in out.iterdir()]
                if any(n.startswith(".vnsim-staging-") for n in names):
                    inside += 1
                if any(n.startswith(".vnsim-old-") for n in names):
                    journal += 1
                with ResultDir(out, NAMES, force=True):
                    pass
                try:
                    read_record(out)
                except ValueError:
                    invalid += 1
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    doc = {"kills": a.kills, "mixed_before_recovery": mixed, "invalid_after_recovery": invalid,
           "killed_while_staging_or_committing": inside,
           "killed_inside_the_rename_journal": journal, "seed": a.seed, "max_delay_ms": a.max_delay_ms,
           "wall_s": round(time.perf_counter() - t0, 1)}
    print(json.dumps(doc))
    Path(a.out).write_text(json.dumps(doc, indent=1) + "\n")
    return 1 if mixed or invalid else 0


if __name__ == "__main__":
    sys.exit(main())
