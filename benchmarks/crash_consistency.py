"""Crash consistency of result-set commits : kill -9 at random instants, then read.

A child process commits result sets into one directory again and again (``--force``) and is
sent SIGKILL after a random delay. Then, in this order:

1. the directory is looked at *before* anything touches it: a mixed set is one whose result
   files (or record) carry more than one run id;
2. a *reader* opens it, before any writer runs: ``vnsim.load_result`` (``--kind vnsim``, real
   result sets) or :func:`vnsim.resultdir.read_set` (``--kind tiny``, the small sets of
   tests/commit_child.py); it must return one complete set (every file matching its SHA-256),
   the one committed last or the one before, and leave nothing unlisted in the directory;
3. with ``--recovery-kills``, that reader is itself a child process killed at a random step of
   its recovery (the test hook ``VNSIM_TEST_KILL_AT_RECOVERY_STEP``), and a second reader
   must then return one complete set, with nothing of the old set lost;
4. a writer takes the lock (as the next ``vnsim run`` would) and the directory must hold one
   valid set (:func:`vnsim.resultdir.read_record`).

    python benchmarks/crash_consistency.py --kills 200                        # tiny sets
    python benchmarks/crash_consistency.py --kills 200 --recovery-kills
    python benchmarks/crash_consistency.py --kind vnsim --kills 60            # load_result

``--src DIR`` runs the children and the reader against another checkout's ``src`` (the
"before" numbers: a worktree of an older commit). Prints one JSON line and writes it to
``benchmarks/crash_consistency[_KIND].json`` (``--out``).
"""

from __future__ import annotations

import argparse
import hashlib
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

#: a reader in a child process: prints the run id and tag it read, or the error (one line)
READER = """
import json, sys
out, kind = sys.argv[1], sys.argv[2]
try:
    if kind == "vnsim":
        import vnsim
        from vnsim.resultdir import read_record
        vnsim.load_result(out)
        rec = read_record(out)
    else:
        try:
            from vnsim.resultdir import read_set
            rec = read_set(out, ("a.json", "b.json", "c.json", "d.json"))[0]
        except ImportError:  # an older vnsim: its reader is read_record
            from vnsim.resultdir import read_record
            rec = read_record(out)
    print(json.dumps({"ok": True, "run_id": rec["run_id"], "tag": rec.get("tag")}))
except Exception as exc:
    print(json.dumps({"ok": False, "error": f"{type(exc).__name__}: {str(exc)[:200]}"}))
"""

#: the writer of ``--kind vnsim``: a small real result set saved again and again
VNSIM_CHILD = """
import sys, tomllib
import vnsim
out, template = sys.argv[1], sys.argv[2]
res = vnsim.simulate(vnsim.load_scenario(tomllib.loads(open(template).read())), engine="reference")
print("ready", flush=True)
while True:
    res.save(out, force=True)
"""

TINY_NAMES = ("a.json", "b.json", "c.json", "d.json")
VNSIM_NAMES = ("summary.json", "manifest.json", "samples.parquet", "transmissions.parquet", "envelopes.parquet",
               "stability.parquet", "stats.npz")


def run_ids(out: Path, names) -> set:
    """The run ids of the files now in ``out`` (JSON files and the record): more than one is a mixed set."""
    ids = set()
    for n in (*names, "_complete.json"):
        if n.endswith(".json"):
            try:
                ids.add(json.loads((out / n).read_text())["run_id"])
            except (FileNotFoundError, ValueError, KeyError):
                pass
    return ids


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def check_dir(out: Path, names) -> tuple[str | None, str]:
    """``(run id, "")`` if ``out`` holds one complete set with nothing of its kind unlisted, else ``(None, why)``."""
    try:
        rec = json.loads((out / "_complete.json").read_text())
    except (OSError, ValueError) as exc:
        return None, f"no record ({exc})"
    for n, meta in rec["files"].items():
        if not (out / n).is_file() or sha256(out / n) != meta["sha256"]:
            return None, f"{n} missing or not matching"
    extra = [n for n in names if (out / n).exists() and n not in rec["files"]]
    if extra:
        return None, f"unlisted {extra}"
    return rec["run_id"], ""


def reader(out: Path, kind: str, env, kill_at=None) -> dict | None:
    e = dict(env)
    e.pop("VNSIM_TEST_KILL_AT_RECOVERY_STEP", None)
    if kill_at is not None:
        e["VNSIM_TEST_KILL_AT_RECOVERY_STEP"] = str(kill_at)
    p = subprocess.run([sys.executable, "-c", READER, str(out), kind], env=e, capture_output=True, text=True,
                       timeout=120)
    if p.returncode == 137:
        return None
    lines = p.stdout.strip().splitlines()
    return json.loads(lines[-1]) if lines else {"ok": False, "error": p.stderr.strip()[-200:]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kills", type=int, default=200)
    ap.add_argument("--kind", choices=("tiny", "vnsim"), default="tiny")
    ap.add_argument("--recovery-kills", action="store_true",
                    help="kill the first reader at a random step of its recovery, then read again")
    ap.add_argument("--max-delay-ms", type=float, default=None, help="default: 60 (tiny), 600 (vnsim)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--src", default=str(ROOT / "src"), help="the vnsim sources the children import")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    delay = a.max_delay_ms if a.max_delay_ms is not None else (60.0 if a.kind == "tiny" else 600.0)
    out_json = a.out or str(Path(__file__).with_name(
        "crash_consistency.json" if a.kind == "tiny" else "crash_consistency_vnsim.json"))
    rng = random.Random(a.seed)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([a.src, str(ROOT / "tests")])}
    env.pop("VNSIM_TEST_KILL_AT_COMMIT_STEP", None)
    names = TINY_NAMES if a.kind == "tiny" else VNSIM_NAMES
    tmp = Path(tempfile.mkdtemp(prefix="vnsim-crash-"))
    out = tmp / "out"
    template = tmp / "tiny.toml"
    if a.kind == "vnsim":
        sys.path.insert(0, str(ROOT / "tests"))
        from helpers import small_scenario_toml

        template.write_text(small_scenario_toml(name="crash", horizon=0.3, runs=4, sample_paths=2))
    n = {"mixed_before_recovery": 0, "read_ok_before_any_writer": 0, "read_refused_before_any_writer": 0,
         "read_wrong_set": 0, "dir_not_one_set_after_read": 0, "recovery_killed": 0,
         "invalid_after_writer_recovery": 0, "killed_while_staging_or_committing": 0,
         "killed_inside_the_rename_journal": 0}
    refusals: dict = {}
    t0 = time.perf_counter()
    try:
        for i in range(a.kills):
            if a.kind == "tiny":
                files = "a.json,b.json,c.json" if i % 2 else "a.json,b.json,d.json"
                cmd = [sys.executable, str(ROOT / "tests" / "commit_child.py"), str(out), f"k{i}-", files, "loop"]
            else:
                cmd = [sys.executable, "-c", VNSIM_CHILD, str(out), str(template)]
            p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, text=True)
            assert p.stdout.readline().strip() == "ready"
            time.sleep(rng.uniform(0, delay) / 1000)
            p.send_signal(signal.SIGKILL)
            p.wait()
            p.stdout.close()
            if not out.is_dir():
                continue
            if len(run_ids(out, names)) > 1:
                n["mixed_before_recovery"] += 1
            entries = [q.name for q in out.iterdir()]
            n["killed_while_staging_or_committing"] += any(e.startswith(".vnsim-staging-") for e in entries)
            n["killed_inside_the_rename_journal"] += any(e.startswith(".vnsim-old-") for e in entries)
            if a.recovery_kills and any(e.startswith(".vnsim-old-") for e in entries):
                if reader(out, a.kind, env, kill_at=rng.randint(1, 8)) is None:
                    n["recovery_killed"] += 1
            got = reader(out, a.kind, env)
            if got["ok"]:
                n["read_ok_before_any_writer"] += 1
            else:
                n["read_refused_before_any_writer"] += 1
                key = got["error"].split(":")[0] + ": " + got["error"].split(": ", 2)[-1][:70]
                refusals[key] = refusals.get(key, 0) + 1
            rid, why = check_dir(out, names)
            if got["ok"] and got["run_id"] != rid:
                n["read_wrong_set"] += 1
            if rid is None and got["ok"]:
                n["dir_not_one_set_after_read"] += 1
            # a writer, as the next vnsim run: it takes the lock and finishes the journal
            subprocess.run([sys.executable, "-c", "import sys\nfrom vnsim.resultdir import ResultDir\n"
                            "ResultDir(sys.argv[1], sys.argv[2].split(','), force=True).__enter__().close()",
                            str(out), ",".join(names)], env=env, check=True, timeout=120)
            rid_after, _ = check_dir(out, names)
            if rid_after is None:  # no complete set left: the old one was lost (and no new one committed)
                n["invalid_after_writer_recovery"] += 1
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    doc = {"kills": a.kills, "kind": a.kind, "recovery_kills": a.recovery_kills, **n,
           "refusals": refusals, "seed": a.seed, "max_delay_ms": delay, "src": a.src,
           "wall_s": round(time.perf_counter() - t0, 1)}
    print(json.dumps(doc))
    Path(out_json).write_text(json.dumps(doc, indent=1) + "\n")
    bad = (n["mixed_before_recovery"] or n["read_refused_before_any_writer"] or n["read_wrong_set"]
           or n["dir_not_one_set_after_read"] or n["invalid_after_writer_recovery"])
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
