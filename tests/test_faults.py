"""The fault audit of issue 18, kept as tests: every case that failed it, each named here.

A case number (``case 1`` …) is the issue's list of misses. Tests that start processes are
in the slow tier.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from vnsim.resultdir import KILL_ENV, OLD_PREFIX, RECORD, OutDirError, ResultDir, read_record

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from commit_child import NAMES, commit  # noqa: E402

OLD_FILES = ["a.json", "b.json", "c.json"]
NEW_FILES = ["a.json", "b.json", "d.json"]


def run_ids(out: Path) -> set:
    """The run ids of the result files (and record) now in ``out``: more than one is a mixed set."""
    ids = set()
    for n in (*NAMES, RECORD):
        q = out / n
        if q.is_file():
            ids.add(json.loads(q.read_text())["run_id"])
    return ids


def child(out, tag, files, kill_at=None):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE.parent / "src"), str(HERE)])}
    env.pop(KILL_ENV, None)
    if kill_at is not None:
        env[KILL_ENV] = str(kill_at)
    return subprocess.run([sys.executable, str(HERE / "commit_child.py"), str(out), tag, ",".join(files)],
                          env=env, capture_output=True, text=True, timeout=60)


def test_case1_kill_at_every_commit_step_never_leaves_a_mixed_set(tmp_path):
    """Case 1: kill -9 at each step of a --force commit: DIR never holds files of two runs, and the
    next run into DIR restores the old set (killed before the commit point) or keeps the new one."""
    out = tmp_path / "out"
    steps = 0
    outcomes = []
    for k in range(1, 50):
        if out.exists():
            import shutil

            shutil.rmtree(out)
        old = commit(out, "old", OLD_FILES)
        r = child(out, "new", NEW_FILES, kill_at=k)
        if r.returncode == 0:  # k is past the last step
            break
        assert r.returncode == 137, r.stderr
        steps = k
        assert len(run_ids(out)) <= 1, (k, sorted(os.listdir(out)))
        with ResultDir(out, NAMES, force=True):  # the next run: finishes the journal under the lock
            pass
        assert not list(out.glob(OLD_PREFIX + "*")) and not list(out.glob(".vnsim-staging-*"))
        doc = read_record(out)
        outcomes.append(doc["tag"])
        if doc["tag"] == "old":
            assert doc["run_id"] == old["run_id"] and sorted(doc["files"]) == OLD_FILES
            assert not (out / "d.json").exists()
        else:
            assert doc["tag"] == "new" and sorted(doc["files"]) == NEW_FILES and not (out / "c.json").exists()
    # record, mkdir journal, 4 old files out, 3 new in, record in, journal removed: 10 steps
    assert steps >= 9
    assert outcomes[0] == "old" and outcomes[-1] == "new"
    assert outcomes == sorted(outcomes, key=lambda t: t == "new")  # old until the commit point, then new


def test_case1_kill_during_first_commit_leaves_nothing_or_everything(tmp_path):
    out = tmp_path / "first"
    assert child(out, "new", NEW_FILES, kill_at=1).returncode == 137
    assert not out.exists()
    assert child(out, "new", NEW_FILES, kill_at=2).returncode == 137
    assert read_record(out)["tag"] == "new"


def test_commit_error_rolls_back_to_the_old_set(tmp_path, monkeypatch):
    """An OSError between the renames (a disk error) restores the old set at once."""
    out = tmp_path / "out"
    old = commit(out, "old", OLD_FILES)
    real = os.replace
    calls = []

    def flaky(a, b):
        calls.append(b)
        if Path(b).name == "d.json":
            raise OSError(5, "Input/output error")
        return real(a, b)

    monkeypatch.setattr(os, "replace", flaky)
    with pytest.raises(OSError):
        commit(out, "new", NEW_FILES)
    monkeypatch.setattr(os, "replace", real)
    assert read_record(out)["run_id"] == old["run_id"]
    assert sorted(p.name for p in out.iterdir()) == sorted([*OLD_FILES, RECORD])


def test_case2_existing_results_checked_after_the_lock(tmp_path):
    """Case 2: run B is set up (its path checked) while DIR is empty; run A commits; then B takes
    the lock: B must be refused, not replace A's results without --force."""
    out = tmp_path / "conc3"
    b = ResultDir(out, NAMES)  # B checked the path before A wrote
    commit(out, "A", OLD_FILES)
    with pytest.raises(OutDirError, match="already holds results"):
        b.open()
    assert read_record(out)["tag"] == "A"
    assert not list(tmp_path.glob(".*vnsim-lock"))  # B's lock released


# --- case 4: fragments are typed and checksummed ------------------------------------------------

def _small_sweep(tmp_path):
    import test_sweep as ts

    return ts.make(tmp_path), ts


def _r_counts_member(path: Path) -> str:
    """The npz member holding ``stats.R_counts`` (from the fragment's schema)."""
    import numpy as np

    with np.load(path, allow_pickle=False) as z:
        schema = json.loads(z["schema"].tobytes())
    return f"a{schema['stats']['f']['R_counts']['$a']}"


def test_case4_flipped_bit_in_a_fragment_is_detected_and_recomputed(tmp_path):
    import numpy as np
    import pandas as pd

    from vnsim.experiments import sweep as sw

    f, ts = _small_sweep(tmp_path)
    spec = sw.read_sweep(f, engine="reference")
    out = tmp_path / "out"
    assert sw.run_sweep(spec, out, executor="serial").status == "complete"
    ref = pd.read_parquet(out / "results.parquet")
    frag = sorted((out / "fragments").glob("*.npz"))[0]
    member = _r_counts_member(frag)
    with np.load(frag, allow_pickle=False) as z:
        raw = z[member].tobytes()
    data = bytearray(frag.read_bytes())
    at = data.index(raw)  # the array's bytes, stored raw in the uncompressed zip
    data[at] ^= 0x01  # one bit of R_counts[0]
    frag.write_bytes(bytes(data))
    again = sw.run_sweep(spec, out, executor="serial")
    assert (again.reused, again.computed, again.status) == (len(spec.tasks) - 1, 1, "complete")
    pd.testing.assert_frame_equal(pd.read_parquet(out / "results.parquet"), ref)


def test_case4_consistent_zip_with_changed_content_fails_the_sha256(tmp_path):
    """A fragment rewritten with a valid zip (CRCs right) but one count changed: only the digest sees it."""
    import numpy as np

    from vnsim.experiments import sweep as sw

    f, ts = _small_sweep(tmp_path)
    spec = sw.read_sweep(f, engine="reference")
    out = tmp_path / "out"
    sw.run_sweep(spec, out, executor="serial")
    frag = sorted((out / "fragments").glob("*.npz"))[0]
    member = _r_counts_member(frag)
    with np.load(frag, allow_pickle=False) as z:
        members = {k: z[k] for k in z.files}
    members[member] = members[member].copy()
    members[member].flat[0] += 1
    np.savez(frag, **members)
    key = frag.stem
    assert sw.read_fragment(out, spec.tasks[key]) is None
    with pytest.raises(ValueError, match="SHA-256"):
        sw.load_fragment(frag)


def test_case4_loading_a_sweep_directory_executes_no_code(tmp_path):
    """A pickle (or an npz with an object array) in place of a fragment runs nothing: it is refused."""
    import pickle

    import numpy as np

    from vnsim.experiments import sweep as sw

    f, ts = _small_sweep(tmp_path)
    spec = sw.read_sweep(f, engine="reference")
    out = tmp_path / "out"
    sw.run_sweep(spec, out, executor="serial")
    marker = tmp_path / "pwned"

    class Evil:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    frags = sorted((out / "fragments").glob("*.npz"))
    frags[0].write_bytes(pickle.dumps(Evil()))
    np.savez(frags[1], schema=np.array([Evil()], dtype=object))
    res = sw.run_sweep(spec, out, executor="serial")
    assert (res.reused, res.computed) == (len(spec.tasks) - 2, 2)
    sw.load_sweep(out)
    assert not marker.exists()


# --- case 3: children die with their parent -----------------------------------------------------

def descendants(pid: int) -> set:
    """Every process below ``pid`` (from /proc: parent links)."""
    parent = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat", "rb") as f:
                    parent[int(d)] = int(f.read().rsplit(b")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                pass
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        kids = [c for c, pp in parent.items() if pp == p]
        out.update(kids)
        todo += kids
    return out


def wait_gone(pids, limit: float) -> float:
    """Seconds until every process of ``pids`` is gone (or a zombie); ``inf`` after ``limit``."""
    import time

    from vnsim.procs import alive

    t0 = time.monotonic()
    while time.monotonic() - t0 < limit:
        if not any(alive(p) for p in pids):
            return time.monotonic() - t0
        time.sleep(0.02)
    return float("inf")


DRIVER = """
import sys
sys.path.insert(0, {tests!r})
import sweep_faults
from vnsim.experiments import sweep as sw
spec = sw.read_sweep({sweep!r}, engine="reference")
sw.run_sweep(spec, {out!r}, executor={executor!r}, workers=2, task_fn=sweep_faults.sleepy_task)
"""


def _kill_driver_and_time_orphans(tmp_path, executor):
    import signal
    import time

    import sweep_faults

    f, ts = _small_sweep(tmp_path)
    marks = tmp_path / "marks"
    marks.mkdir()
    env = {**os.environ, sweep_faults.SLEEP_ENV: str(marks),
           "PYTHONPATH": os.pathsep.join([str(HERE.parent / "src"), str(HERE)])}
    code = DRIVER.format(tests=str(HERE), sweep=str(f), out=str(tmp_path / "out"), executor=executor)
    p = subprocess.Popen([sys.executable, "-c", code], env=env, stderr=subprocess.DEVNULL)
    t0 = time.monotonic()
    while len(list(marks.iterdir())) < 2 and time.monotonic() - t0 < 120 and p.poll() is None:
        time.sleep(0.1)
    assert len(list(marks.iterdir())) == 2, "the workers did not start"
    kids = descendants(p.pid)
    workers = {int(q.name) for q in marks.iterdir()}
    assert workers <= kids
    p.send_signal(signal.SIGKILL)
    p.wait()
    return wait_gone(kids, 10.0), kids


@pytest.mark.slow  # spawns a driver and its workers (imports: ~10 s)
def test_case3_local_pool_workers_die_with_a_killed_driver(tmp_path):
    took, kids = _kill_driver_and_time_orphans(tmp_path, "local")
    assert len(kids) >= 3  # two workers and multiprocessing's resource tracker
    assert took <= 2.0, f"orphans alive {took} s after kill -9 of the driver"


@pytest.mark.slow
def test_case3_dask_workers_die_with_a_killed_driver(tmp_path):
    pytest.importorskip("distributed")
    took, kids = _kill_driver_and_time_orphans(tmp_path, "dask")
    assert took <= 2.0, f"dask worker processes alive {took} s after kill -9 of the driver"


def _live(tmp_path, path_id):
    import time

    from test_live import _node_pids

    p = subprocess.Popen([sys.executable, "-m", "vnsim", "live", "paper/states", "--trigger", "ET", "--out",
                          str(tmp_path / "o"), "--seconds", "30", "--path", str(path_id), "--speed", "1"],
                         stderr=subprocess.PIPE, text=True,
                         env={**os.environ, "PYTHONPATH": str(HERE.parent / "src")})
    t0 = time.monotonic()
    while len(_node_pids(str(path_id))) < 3 and time.monotonic() - t0 < 90:
        time.sleep(0.1)
    time.sleep(1.0)
    pids = _node_pids(str(path_id))
    assert len(pids) == 3
    return p, pids


@pytest.mark.slow  # three node processes (imports, compiled steps)
def test_case3_live_nodes_die_with_a_killed_launcher(tmp_path):
    import signal
    import tempfile

    p, pids = _live(tmp_path, 4646)
    stale = list(Path(tempfile.gettempdir()).glob(f"vnsim-live-{p.pid}-*"))
    assert len(stale) == 1
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert wait_gone(pids, 10.0) <= 2.0
    assert stale[0].exists()  # what survives kill -9 (README) ...
    from vnsim.live.launcher import clean_stale_tmp

    clean_stale_tmp()  # ... and what the next vnsim live removes
    assert not stale[0].exists()


@pytest.mark.slow
def test_case11_dead_channel_noticed_within_2_s(tmp_path):
    """Case 11: kill -9 of the channel: the launcher stops the run and names the node within 2 s."""
    import signal
    import time

    from test_live import _node_pids

    p, pids = _live(tmp_path, 4747)
    chan = [q for q in pids if b"channel" in open(f"/proc/{q}/cmdline", "rb").read().split(b"\0")]
    assert len(chan) == 1
    t0 = time.monotonic()
    os.kill(chan[0], signal.SIGKILL)
    rc = p.wait(30)
    took = time.monotonic() - t0
    err = p.stderr.read()
    assert took <= 2.0 and rc != 0, (took, rc, err)
    assert "channel" in err and len(err.strip().splitlines()) == 1
    assert wait_gone(pids, 5.0) < 5.0 and _node_pids("4747") == []
    assert not (tmp_path / "o" / "summary.json").exists()
