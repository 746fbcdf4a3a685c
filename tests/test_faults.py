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


def _leftovers(tmp_path: Path) -> set:
    """What is under ``tmp_path`` besides ``out`` and its result files (names relative to ``tmp_path``)."""
    out = tmp_path / "out"
    left = {q.name for q in tmp_path.iterdir() if q.name != "out"}
    if out.is_dir():
        left |= {f"out/{q.name}" for q in out.iterdir() if q.name not in (*NAMES, RECORD)}
    return left


#: what the README's "What survives kill -9" names for a run into OUT (here ``out``), as patterns
SURVIVORS = {r"\.out\.vnsim-lock": "`.OUT.vnsim-lock`", r"\.out\.staging-[\w-]+": "`.OUT.staging-RUNID`",
             r"out/\.vnsim-staging-[\w-]+": "`OUT/.vnsim-staging-RUNID`", r"out/\.vnsim-old-[\w-]+": "`OUT/.vnsim-old-RUNID`",
             r"out/\.[\w.]+\.tmp\d+": "`OUT/.NAME.tmpPID`"}


def test_case12_what_survives_kill_9_is_what_the_readme_lists_and_the_next_run_removes_it(tmp_path):
    """Case 12: the README's list of what outlives a ``kill -9`` is literally true: after a kill at every
    step of a first commit and of a ``--force`` commit, nothing else is left, and the next run into
    the same directory leaves nothing at all."""
    import re
    import shutil

    readme = (HERE.parent / "docs" / "outputs.md").read_text()  # the README's result-directory section moved there
    section = readme[readme.index("**What survives `kill -9`**"):]
    section = section[:section.index("\n- **")]
    for text in SURVIVORS.values():
        assert text in section, text
    seen = set()
    out = tmp_path / "out"
    for first in (True, False):
        for k in range(1, 50):
            shutil.rmtree(out, ignore_errors=True)
            if not first:
                commit(out, "old", OLD_FILES)
            r = child(out, "new", NEW_FILES, kill_at=k)
            if r.returncode == 0:
                break
            assert r.returncode == 137, r.stderr
            for name in _leftovers(tmp_path):
                hits = [pat for pat in SURVIVORS if re.fullmatch(pat, name)]
                assert hits, (first, k, name)  # a survivor the README does not name
                seen.update(hits)
            with ResultDir(out, NAMES, force=True):  # the next run, which holds the lock
                pass
            assert _leftovers(tmp_path) == set(), (first, k)
    assert len(seen) >= 4, seen  # the lock file, both staging directories and the journal were seen


# --- case 4: fragments are typed and checksummed ------------------------------------------------

def _small_sweep(tmp_path):
    import test_sweep as ts

    return ts.make(tmp_path), ts


def _r_counts_member(path: Path) -> str:
    """The npz member holding ``stats.R_counts`` (from the fragment's schema: the statistics codec's tagged
    tree, ``vnsim.stats_codec``, where an array is ``{"__array__": i}`` stored as member ``a<i>``)."""
    import numpy as np

    with np.load(path, allow_pickle=False) as z:
        schema = json.loads(z["schema"].tobytes())
    return f"a{schema['stats']['R_counts']['__array__']}"


def test_case4_flipped_bit_in_a_fragment_is_detected_and_recomputed(tmp_path):
    import numpy as np
    import pandas as pd

    from vnsim import sweep as sw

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

    from vnsim import sweep as sw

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

    from vnsim import sweep as sw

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
from vnsim import sweep as sw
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
    pids = _node_pids(str(path_id))
    assert len(pids) == 3
    # the vehicle's ready file (named on its command line): the launcher is past its start-up watch
    # then (a node that dies before it is reported as failing to start), and the run goes
    cmd = [open(f"/proc/{q}/cmdline", "rb").read().split(b"\0") for q in pids]
    vehicle = next(c for c in cmd if b"vehicle" in c[:6])
    ready = Path(vehicle[vehicle.index(b"--ready-file") + 1].decode())
    while not ready.exists() and time.monotonic() - t0 < 90:
        time.sleep(0.05)
    assert ready.exists()
    time.sleep(1.0)
    return p, pids


@pytest.mark.slow  # three node processes (imports, compiled steps)
@pytest.mark.xdist_group("live")  # with tests/test_live.py: the live kernels compile once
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
@pytest.mark.xdist_group("live")  # with tests/test_live.py: the live kernels compile once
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


# --- cases 6, 7, 8: bounded input -------------------------------------------------------------

def _cli(*args):
    from typer.testing import CliRunner

    from vnsim import cli

    return CliRunner().invoke(cli.app, [str(a) for a in args])


def _one_line_exit_2(res, words):
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and words in lines[0], res.output


def _deep(kind: str, depth: int) -> str:
    return "[" * depth + "0.1" + "]" * depth if kind == "array" else "{a = " * depth + "1" + "}" * depth


@pytest.mark.parametrize("kind", ["array", "inline table"])
@pytest.mark.parametrize("depth", [40, 900, 5000])
def test_case6_deep_nesting_one_line_exit_2(kind, depth, tmp_path):
    from helpers import small_scenario_toml

    scn = tmp_path / "deep.toml"
    scn.write_text(small_scenario_toml(name="tiny", horizon=0.2, runs=2) + f"\n[extra]\nx = {_deep(kind, depth)}\n")
    _one_line_exit_2(_cli("run", scn, "--out", tmp_path / "out"), "nested deeper than 32 levels")
    f, ts = _small_sweep(tmp_path / "sw")
    f.write_text(f.read_text().replace("values = [0, 30]", f"values = [0, {_deep(kind, depth)}]"))
    _one_line_exit_2(_cli("sweep", f, "--out", tmp_path / "out2"), "nested deeper than 32 levels")
    assert not (tmp_path / "out").exists() and not (tmp_path / "out2").exists()


def test_case6_deep_dict_to_the_api_is_a_config_error():
    import vnsim

    d = {}
    node = d
    for _ in range(5000):
        node["a"] = {}
        node = node["a"]
    with pytest.raises(vnsim.ConfigError, match="nested deeper than 32"):
        vnsim.load_scenario(d)
    with pytest.raises(vnsim.ConfigError, match="nested deeper than 32"):
        vnsim.load_scenario("paper/states", overrides={"vehicle.alphad_deg": d})


def test_case7_huge_sweep_refused_at_once_with_one_line(tmp_path):
    import time

    f, ts = _small_sweep(tmp_path)
    big = ", ".join(str(i) for i in range(1000))
    f.write_text(f.read_text().replace("values = [0, 30]", "values = [0, 30]\n[[axis]]\nkey = \"vehicle.L0\"\n"
                                       f"values = [{big}]").replace("values = [0.1, 0.2]", f"values = [{big}]"))
    t0 = time.perf_counter()
    _one_line_exit_2(_cli("sweep", f, "--out", tmp_path / "out"), "2000000 points (2 x 1000 x 1000)")
    assert time.perf_counter() - t0 < 5.0


def test_case7_long_arrays_refused(tmp_path):
    from helpers import small_scenario_toml

    base = small_scenario_toml(name="tiny", horizon=0.2, runs=2)
    scn = tmp_path / "tau.toml"
    scn.write_text(base + "\n[stability]\ntau = [" + ", ".join(["0.1"] * 100_000) + "]\n")
    _one_line_exit_2(_cli("run", scn, "--out", tmp_path / "o"), "100000 entries; at most 10000")
    scn.write_text(base + "\n[stability]\ntau = [" + ", ".join(["0.1"] * 2000) + "]\n")
    _one_line_exit_2(_cli("run", scn, "--out", tmp_path / "o"), "stability.tau")
    f, ts = _small_sweep(tmp_path / "sw")
    f.write_text(f.read_text().replace("values = [0.1, 0.2]", "values = [" + ", ".join(
        str(0.01 + i * 1e-6) for i in range(10_001)) + "]"))
    _one_line_exit_2(_cli("sweep", f, "--out", tmp_path / "o2"), "10001 entries; at most 10000")


def test_case7_file_size_limit(tmp_path):
    from helpers import small_scenario_toml

    scn = tmp_path / "big.toml"
    scn.write_text(small_scenario_toml(name="tiny", horizon=0.2, runs=2) + "\n" + "#" * (1 << 20) + "\n")
    _one_line_exit_2(_cli("run", scn, "--out", tmp_path / "o"), "at most 1048576 bytes")


def test_case7_sweep_task_limit(tmp_path):
    f, ts = _small_sweep(tmp_path)
    f.write_text(f.read_text().replace("runs = 4", "runs = 1000000").replace("block = 2", "block = 1"))
    _one_line_exit_2(_cli("sweep", f, "--out", tmp_path / "o"), "more than 100000 tasks")


def test_case8_sweep_point_over_the_memory_estimate_refused(tmp_path):
    f, ts = _small_sweep(tmp_path)
    f.write_text(f.read_text().replace('key = "vehicle.alphad_deg"\nvalues = [0, 30]',
                                       'key = "scenario.horizon"\nvalues = [0.2, 90000.0]'))
    res = _cli("sweep", f, "--out", tmp_path / "o")
    _one_line_exit_2(res, "scenario.horizon=90000.0")
    assert "needs about" in res.output and "GiB" in res.output
    assert not (tmp_path / "o").exists()


# --- cases 9, 10: the API validates its arguments --------------------------------------------

@pytest.fixture(scope="module")
def scn():
    import vnsim

    return vnsim.load_scenario("paper/states", runs=2, overrides={"scenario.horizon": 0.1})


@pytest.mark.parametrize("chunk", [0, -1, 2.5, True, "3"])
def test_case9_bad_chunk_refused_naming_it(scn, chunk):
    import vnsim

    with pytest.raises(vnsim.ConfigError, match="^chunk: "):
        vnsim.simulate(scn, engine="reference", chunk=chunk)


@pytest.mark.parametrize("call, words", [
    (lambda v: v.load_scenario("paper/states", overrides="vehicle.alphad_deg=3"), "overrides: must be a mapping"),
    (lambda v: v.load_scenario("paper/states", overrides=5), "overrides: must be a mapping"),
    (lambda v: v.load_scenario("paper/states", overrides={1: 2}), "overrides: keys must be strings"),
    (lambda v: v.load_scenario(None), "source: must be"),
    (lambda v: v.load_scenario(123), "source: must be"),
    (lambda v: v.load_scenario(b"paper/states"), "source: must be"),
    (lambda v: v.load_scenario("paper/states", runs=0), "runs: must be in 1..1e+09, got 0"),
    (lambda v: v.load_scenario("paper/states", runs=2.5), "runs: must be a whole number"),
    (lambda v: v.load_scenario("paper/states", runs="3"), "runs: must be a whole number"),
    (lambda v: v.load_scenario("paper/states", overrides={"vehicle..x": 1}), "an empty part in the dotted key"),
    (lambda v: v.simulate("paper/states"), "scn: must be a Scenario"),
    (lambda v: v.simulate(None), "scn: must be a Scenario"),
])
def test_case10_api_misuse_is_a_config_error_naming_the_argument(call, words):
    import vnsim

    with pytest.raises(vnsim.ConfigError) as info:
        call(vnsim)
    assert words in str(info.value)
    assert isinstance(info.value, ValueError)


def test_case10_simulate_other_arguments(scn):
    import vnsim

    with pytest.raises(vnsim.EngineError, match="engine: unknown value 5"):
        vnsim.simulate(scn, engine=5)
    with pytest.raises(vnsim.ConfigError, match="ci_target: must be a mapping"):
        vnsim.simulate(scn, engine="reference", ci_target="tracking_error.alpha_deg=0.1")
    with pytest.raises(vnsim.ConfigError, match="max_runs: must be in"):
        vnsim.simulate(scn, engine="reference", ci_target={"tracking_error.alpha_deg": 1.0}, max_runs=0)


@pytest.mark.parametrize("args, words", [
    (["run", "paper/states", "--out", "OUT", "--runs", "0"], "--runs"),
    (["run", "paper/states", "--out", "OUT", "--chunk", "0"], "--chunk"),
    (["run", "paper/states", "--out", "OUT", "--runs", "x"], "--runs"),
    (["sweep", "SWEEP", "--out", "OUT", "--workers", "0"], "--workers"),
])
def test_case10_out_of_range_cli_options_one_line_exit_2(args, words, tmp_path):
    """Through the real entry point (python -m vnsim): one line, exit 2, no box."""
    f, ts = _small_sweep(tmp_path)
    args = [str(tmp_path / "o") if a == "OUT" else str(f) if a == "SWEEP" else a for a in args]
    r = subprocess.run([sys.executable, "-m", "vnsim", *args], capture_output=True, text=True, timeout=120,
                       env={**os.environ, "PYTHONPATH": str(HERE.parent / "src")})
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in (r.stdout + r.stderr).splitlines() if ln.strip()]
    assert len(lines) == 1 and words in lines[0] and "╭" not in lines[0], r.stderr
    assert not (tmp_path / "o").exists()


# --- case 5: prompt stops, and sweep.json always ends in a final status -----------------------

def test_case5_disk_full_leaves_sweep_json_failed_with_the_reason(tmp_path, monkeypatch):
    import errno

    from vnsim import results
    from vnsim import sweep as sw

    f, ts = _small_sweep(tmp_path)
    spec = sw.read_sweep(f, engine="reference")
    real, calls = results.atomic_write, []

    def full(path, write):
        calls.append(path)
        if len(calls) > 1:  # the 'running' sweep.json fits; nothing after it does
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(path, write)

    monkeypatch.setattr(results, "atomic_write", full)
    with pytest.raises(OSError):
        sw.run_sweep(spec, tmp_path / "out", executor="serial")
    doc = json.loads((tmp_path / "out" / "sweep.json").read_text())
    assert doc["status"] == "failed" and "No space left on device" in doc["reason"]
    assert len(doc["points"]) == len(spec.points)  # still the whole document: a rerun resumes it
    monkeypatch.setattr(results, "atomic_write", real)
    again = sw.run_sweep(spec, tmp_path / "out", executor="serial", resume=True)
    assert again.status == "complete" and again.reused == len(spec.tasks)


def test_case5_ctrl_c_before_the_first_task_ends_interrupted(tmp_path):
    from vnsim import interrupts
    from vnsim import sweep as sw

    f, ts = _small_sweep(tmp_path)
    spec = sw.read_sweep(f, engine="reference")

    def stop_now(task):
        raise KeyboardInterrupt

    with interrupts.graceful_stop():
        res = sw.run_sweep(spec, tmp_path / "out", executor="serial", task_fn=stop_now)
    assert res.status == "interrupted"
    assert json.loads((tmp_path / "out" / "sweep.json").read_text())["status"] == "interrupted"


@pytest.mark.slow  # a vnsim sweep process with two workers
@pytest.mark.parametrize("sig, code", [("SIGTERM", 143), ("SIGINT", 130)])
def test_case5_sweep_stops_within_about_a_second(sig, code, tmp_path):
    import signal
    import time

    import test_sweep as ts

    f = ts.make(tmp_path, ts.BIG.replace("runs = 16", "runs = 400"))
    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "vnsim", "sweep", str(f), "--out", str(out), "--engine", "reference",
                          "--workers", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env={**os.environ, "PYTHONPATH": str(HERE.parent / "src")})
    ts._wait_fragments(out, 2, p, timeout=120)
    t0 = time.perf_counter()
    p.send_signal(getattr(signal, sig))
    _, err = p.communicate(timeout=60)
    took = time.perf_counter() - t0
    assert p.returncode == code, err
    assert took < 1.5, f"stopped {took:.2f} s after {sig}"
    assert json.loads((out / "sweep.json").read_text())["status"] == "interrupted"


# --- fuzz: generated sweep files -------------------------------------------------------------
from hypothesis import HealthCheck, event, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


def _toml_value(v) -> str:
    """A TOML literal of ``v`` (numbers, strings, booleans, arrays, inline tables)."""
    import math

    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):  # JSON's escapes are TOML's, but for lone surrogates and DEL
        return json.dumps(v.encode("utf-8", "replace").decode("utf-8"), ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"


SCALAR = st.one_of(
    st.sampled_from([0, -1, 1, 2, 10**9, 10**10, 2**63 - 1, 0.0, -0.0, 0.1, 0.2, 30.0, 95.0, 1e300, 1e-300,
                     float("inf"), float("nan"), True, "", "x", "auto", "product", "zip", "base.toml",
                     "paper/states", "nope.toml"]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.text(max_size=4),
)
VALUE = st.one_of(SCALAR, st.lists(SCALAR, max_size=3), st.dictionaries(st.sampled_from(["a", "kind"]), SCALAR,
                                                                         max_size=2),
                  st.integers(30, 40).map(lambda d: json.loads("[" * d + "1" + "]" * d)))
AXIS_KEYS = ["vehicle.alphad_deg", "trigger.ET.sigma", "scenario.horizon", "scenario.runs", "scenario.seed",
             "vehicle..x", "nope.x", "trigger.EX.sigma", "trigger.sigma", "channel", "vehicle.alphad"]


VALID_SWEEP = {"sweep": {"base": "base.toml", "runs": 3, "block": 2, "mode": "product"},
               "axis": [{"key": "vehicle.alphad_deg", "values": [0, 30]},
                        {"key": "trigger.ET.sigma", "values": [0.1, 0.2]}]}


@st.composite
def sweep_files(draw):
    """The text of a valid sweep file after 0-3 random mutations (values, keys, axes, unknown keys)."""
    import copy

    doc = copy.deepcopy(VALID_SWEEP)
    for _ in range(draw(st.integers(0, 3))):
        what = draw(st.sampled_from(["sweep value", "sweep delete", "sweep unknown", "axis key", "axis values",
                                     "axis add", "axis drop", "axis unknown", "zip"]))
        sec, axes = doc["sweep"], doc["axis"]
        if what == "sweep value":
            sec[draw(st.sampled_from(sorted(sec) or ["base"]))] = draw(VALUE)
        elif what == "sweep delete" and sec:
            del sec[draw(st.sampled_from(sorted(sec)))]
        elif what == "sweep unknown":
            sec[draw(st.sampled_from(["blocks", "axis", "zz"]))] = draw(VALUE)
        elif what == "axis key" and axes:
            draw(st.sampled_from(axes))["key"] = draw(st.one_of(st.sampled_from(AXIS_KEYS), st.text(max_size=6)))
        elif what == "axis values" and axes:
            draw(st.sampled_from(axes))["values"] = draw(st.one_of(
                st.lists(st.sampled_from([0, 10, 30, 0.1, 0.2, 0.3, 1, 2]), min_size=1, max_size=4),
                st.lists(SCALAR, max_size=4), VALUE))
        elif what == "axis add":
            axes.append({"key": draw(st.sampled_from(AXIS_KEYS)),
                         "values": draw(st.lists(st.sampled_from([0.1, 0.2, 1, 2, 30]), min_size=1, max_size=3))})
        elif what == "axis drop" and axes:
            axes.pop(draw(st.integers(0, len(axes) - 1)))
        elif what == "axis unknown" and axes:
            draw(st.sampled_from(axes))["zz"] = draw(SCALAR)
        elif what == "zip":
            sec["mode"] = "zip"
    text = "[sweep]\n" + "".join(f"{json.dumps(k)} = {_toml_value(v)}\n" for k, v in doc["sweep"].items())
    for ax in doc["axis"]:
        text += "[[axis]]\n" + "".join(f"{json.dumps(k)} = {_toml_value(v)}\n" for k, v in ax.items())
    return text


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    from helpers import small_scenario_toml

    d = tmp_path_factory.mktemp("fuzz")
    (d / "base.toml").write_text(small_scenario_toml(name="tiny", horizon=0.2, runs=3, sample_paths=1))
    return d


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=sweep_files())
def test_every_generated_sweep_file_plans_or_is_refused_in_one_line(text, fuzz_dir):
    from vnsim.config import ConfigError
    from vnsim import sweep as sw

    f = fuzz_dir / "s.toml"
    f.write_text(text)
    try:
        spec = sw.read_sweep(f, engine="reference")
    except ConfigError as exc:
        msg = str(exc)
        assert "\n" not in msg and msg.strip(), msg
        assert msg.startswith((f"{f}: ", f"cannot read sweep file {str(f)!r}")), msg
        event("refused")
        return
    event("planned")
    # what plans is a usable sweep: every point validated, tasks within the limits, keys unique
    assert 1 <= len(spec.points) <= sw.MAX_POINTS and 1 <= len(spec.tasks) <= sw.MAX_TASKS
    for pt, per in zip(spec.points, spec.plan):
        assert set(per) == {t.name for t in pt.scenario().triggers}
        for keys in per.values():
            spans = [(spec.tasks[k].start, spec.tasks[k].stop) for k in keys]
            assert spans[0][0] == 0 and spans[-1][1] == pt.config.scenario.runs
            assert all(a[1] == b[0] for a, b in zip(spans, spans[1:]))


def test_a_nul_character_in_a_sweep_base_is_one_line(tmp_path):
    """Found by the generated sweep files: ``base = "\\u0000"`` made ``os.stat`` raise ValueError."""
    from vnsim import sweep as sw
    from vnsim.config import ConfigError

    f = tmp_path / "s.toml"
    f.write_text('[sweep]\nbase = "\\u0000"\n[[axis]]\nkey = "scenario.runs"\nvalues = [1]\n')
    with pytest.raises(ConfigError) as exc:
        sw.read_sweep(f, engine="reference")
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(f"{f}: sweep.base") and "NUL" in msg
