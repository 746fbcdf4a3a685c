"""Readers recover: a reader of a result directory does what the next writer would.

Kills are made deterministic with the commit's and the recovery's test hooks
(``VNSIM_TEST_KILL_AT_COMMIT_STEP``, ``VNSIM_TEST_KILL_AT_RECOVERY_STEP``) in a forked child,
so a kill at every step costs milliseconds. After each kill the reader (no writer has run)
must return the old set (killed before the commit point) or the new one (after it), every
file matching its SHA-256, nothing of the set's kind unlisted, and nothing of the old set lost.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
import sys
import warnings
from pathlib import Path

import pytest

import vnsim.resultdir as rd
from vnsim.resultdir import (KILL_ENV, OLD_PREFIX, RECORD, RECOVERY_KILL_ENV, CommitInProgress, DirLock,
                             RecoveryWarning, ResultDir, ResultSetError, read_set)

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from commit_child import NAMES, commit  # noqa: E402

OLD_FILES = ["a.json", "b.json", "c.json"]
NEW_FILES = ["a.json", "b.json", "d.json"]


def forked(fn, env: dict) -> int:
    """Run ``fn()`` in a forked child with ``env`` set and the step counters reset; its exit status."""
    pid = os.fork()
    if pid == 0:  # the child: never returns into pytest
        code = 0
        try:
            os.environ.pop(KILL_ENV, None)
            os.environ.pop(RECOVERY_KILL_ENV, None)
            os.environ.update(env)
            rd._steps = rd._rsteps = 0
            fn()
        except BaseException:
            code = 1
        os._exit(code)
    return os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])


def sha(q: Path) -> str:
    return hashlib.sha256(q.read_bytes()).hexdigest()


def one_set(out: Path, names=NAMES) -> dict:
    """The record of ``out`` after checking, independently of vnsim, that ``out`` holds one complete set:
    every listed file matching its SHA-256 and no file of the kind that the record does not list."""
    rec = json.loads((out / RECORD).read_text())
    for n, meta in rec["files"].items():
        assert sha(out / n) == meta["sha256"], n
    assert [n for n in names if (out / n).exists() and n not in rec["files"]] == []
    return rec


def snapshot(out: Path) -> dict:
    return {q.name: q.read_bytes() for q in out.iterdir() if q.is_file()}


def kill_commit(out, k, tag="new", files=NEW_FILES) -> int:
    return forked(lambda: commit(out, tag, files), {KILL_ENV: str(k)})


def commit_steps(tmp_path) -> int:
    """The number of steps of a --force commit of NEW_FILES over OLD_FILES (the hook's count)."""
    out = tmp_path / "count"
    commit(out, "old", OLD_FILES)
    for k in range(1, 60):
        if kill_commit(out, k) == 0:
            shutil.rmtree(out)
            return k - 1
        shutil.rmtree(out)
        commit(out, "old", OLD_FILES)
    raise AssertionError("the commit never ended")


def test_reader_after_a_kill_at_every_commit_step_gets_the_old_or_the_new_set(tmp_path):
    """Before this issue, ``read_record`` right after a kill in (a)-(c) said "not a complete result set"."""
    out = tmp_path / "out"
    n = commit_steps(tmp_path)
    assert n >= 10
    seen = []
    for k in range(1, n + 1):
        shutil.rmtree(out, ignore_errors=True)
        old = commit(out, "old", OLD_FILES)
        old_bytes = snapshot(out)
        assert kill_commit(out, k) == 137
        rec, data = read_set(out, NAMES, load=("a.json", "b.json"))  # no writer ran since the kill
        assert rec == one_set(out)
        assert not list(out.glob(OLD_PREFIX + "*"))  # the reader finished the journal
        seen.append(rec["tag"])
        if rec["tag"] == "old":
            assert rec["run_id"] == old["run_id"] and snapshot(out) == old_bytes  # nothing of it lost
        else:
            assert sorted(rec["files"]) == NEW_FILES
        assert data == {m: (out / m).read_bytes() for m in ("a.json", "b.json")}
    assert seen[0] == "old" and seen[-1] == "new"
    assert seen == sorted(seen, key=lambda t: t == "new")  # old until the commit point, then new


def test_audit_two_kills_the_second_during_the_rollback_loses_nothing(tmp_path):
    """The audit's "data loss after two kills": ``run --force`` killed with every new file in place
    (just before the commit point), then the next process killed during its rollback after the
    m-th rename back. Before this issue, the next recovery deleted the old files already renamed
    back under names the new set shares (the audit lost the old ``manifest.json``). The second
    kill patches ``os.replace``, so this test runs on the code before the recovery hook too."""
    out = tmp_path / "out"
    k = commit_steps(tmp_path) - 2  # the last step before the record's rename (the commit point)

    def recovery_killed_at(m):
        real, calls = os.replace, [0]

        def counting(a, b):
            calls[0] += 1
            if calls[0] == m:
                os._exit(137)
            return real(a, b)

        os.replace = counting
        ResultDir(out, NAMES, force=True).__enter__().close()

    for m in range(1, 5):
        shutil.rmtree(out, ignore_errors=True)
        old = commit(out, "old", OLD_FILES)
        old_bytes = snapshot(out)
        assert kill_commit(out, k) == 137 and not (out / RECORD).exists()
        assert forked(lambda: recovery_killed_at(m), {}) == 137
        with ResultDir(out, NAMES, force=True):  # the next run
            pass
        assert snapshot(out) == old_bytes, m  # the old set whole: nothing deleted
        assert json.loads((out / RECORD).read_text())["run_id"] == old["run_id"]


@pytest.mark.slow  # 3 x about 6 s: a commit and two recoveries for each (k, j)
@pytest.mark.parametrize("first, second", [("reader", "reader"), ("writer", "reader"), ("reader", "writer")])
def test_a_kill_at_every_recovery_step_after_a_kill_at_every_commit_step(first, second, tmp_path):
    """Recovery survives its own crash: the commit is killed at step k, the recovery (by a reader or
    a writer) at its step j, then the next reader or writer must give the old set back whole (k
    before the commit point) or the new one. Before this issue, a rollback killed after it had
    restored a file that both sets name (``manifest.json`` in the audit) deleted it the next time."""
    out = tmp_path / "out"
    n = commit_steps(tmp_path)
    recover = {"reader": lambda: read_set(out, NAMES),
               "writer": lambda: ResultDir(out, NAMES, force=True).__enter__().close()}
    cases = killed = 0
    for k in range(1, n + 1):
        for j in range(1, 40):
            shutil.rmtree(out, ignore_errors=True)
            old = commit(out, "old", OLD_FILES)
            old_bytes = snapshot(out)
            assert kill_commit(out, k) == 137
            journal = bool(list(out.glob(OLD_PREFIX + "*")))
            code = forked(recover[first], {RECOVERY_KILL_ENV: str(j)})
            cases += 1
            if code == 0:
                break  # j is past the recovery's last step
            assert code == 137 and journal
            killed += 1
            recover[second]()
            rec = one_set(out)
            assert not list(out.glob(OLD_PREFIX + "*"))
            if rec["tag"] == "old":
                assert rec["run_id"] == old["run_id"]
                # every old file back, byte for byte (the writer also removes staging leftovers)
                assert {q: b for q, b in snapshot(out).items()} == old_bytes, (k, j)
            assert read_set(out, NAMES)[0]["run_id"] == rec["run_id"]
    assert killed >= 20, (cases, killed)


def test_the_old_set_is_read_while_a_writer_computes_and_a_live_commit_is_waited_for(tmp_path):
    out = tmp_path / "out"
    old = commit(out, "old", OLD_FILES)
    with ResultDir(out, NAMES, force=True) as tx:  # a live writer: it holds the lock and stages
        d = tx.stage()
        for n in NEW_FILES:
            (d / n).write_text(json.dumps({"run_id": tx.run_id}))
        assert read_set(out, NAMES, wait=0)[0]["run_id"] == old["run_id"]  # no wait: staging leaves DIR alone
        # the writer's commit in flight (its record moved into the journal), as between steps a and c
        trash = out / f"{OLD_PREFIX}{tx.run_id}"
        trash.mkdir()
        os.replace(out / RECORD, trash / RECORD)
        with pytest.raises(CommitInProgress, match=rf"commit into it is in progress \(vnsim process {os.getpid()}\)"):
            read_set(out, NAMES, wait=0.2)
        assert trash.is_dir()  # a reader never touches a live writer's journal
        rd._finish_journal(out, trash)
        tx.commit({"status": "complete", "tag": "new"})
        assert read_set(out, NAMES, wait=0)[0]["tag"] == "new"


def test_a_reader_recovering_makes_a_writer_wait_not_fail(tmp_path):
    out = tmp_path / "out"
    commit(out, "old", OLD_FILES)
    lock = DirLock(out, "x")
    lock.open(role="reader")
    import threading

    threading.Timer(0.3, lock.close).start()
    with ResultDir(out, NAMES, force=True):  # waits for the reader's lock, then takes it
        pass
    lock = DirLock(out, "x")
    lock.open(role="writer")
    try:
        with pytest.raises(rd.OutDirBusy, match="is writing there"):
            ResultDir(out, NAMES, force=True).open()  # a writer's lock: refused at once, as before
    finally:
        lock.close()


def test_read_only_directory_reconstructs_the_set_with_a_warning(tmp_path, monkeypatch):
    """Where recovery cannot be written (here: the lock cannot be taken, as on a read-only mount),
    the reader returns the set the recovery would leave, warns, and changes nothing."""
    out = tmp_path / "out"

    def read_only(self, *a, **k):
        raise rd.OutDirError(f"{self.label}: cannot write there: Read-only file system")

    n = commit_steps(tmp_path)
    outcomes = set()
    for k in range(1, n + 1):
        shutil.rmtree(out, ignore_errors=True)
        old = commit(out, "old", OLD_FILES)
        old_bytes = snapshot(out)
        assert kill_commit(out, k) == 137
        if not list(out.glob(OLD_PREFIX + "*")):
            continue
        before = {str(q.relative_to(out)): q.read_bytes() if q.is_file() else None for q in out.rglob("*")}
        with monkeypatch.context() as m:
            m.setattr(DirLock, "open", read_only)
            with pytest.warns(RecoveryWarning, match="could not be finished here"):
                rec, data = read_set(out, NAMES, load=("a.json", "b.json"))
        after = {str(q.relative_to(out)): q.read_bytes() if q.is_file() else None for q in out.rglob("*")}
        assert after == before  # nothing written
        outcomes.add(rec["tag"])
        if rec["tag"] == "old":
            assert rec["run_id"] == old["run_id"] and data["a.json"] == old_bytes["a.json"]
        else:
            assert json.loads(data["a.json"])["tag"] == "new"
    assert outcomes == {"old", "new"}


# --- load_result on real result sets -------------------------------------------------------------

@pytest.fixture(scope="module")
def two_sets(tmp_path_factory):
    """Two real result sets (``vnsim run``'s files) of different runs: A (the old) and B (the new)."""
    import tomllib

    import vnsim
    from helpers import small_scenario_toml

    base = tmp_path_factory.mktemp("sets")
    scn = vnsim.load_scenario(tomllib.loads(small_scenario_toml(name="rr", horizon=0.2, runs=3, sample_paths=1)))
    res = vnsim.simulate(scn, engine="reference")
    res.save(base / "A")
    res.save(base / "B")
    return base / "A", base / "B"


def commit_real(out: Path, new: Path):
    """Commit the files of the set ``new`` into ``out`` as ``vnsim run --force`` would (no pyarrow
    in a forked child: the files are copied into the staging directory under ``new``'s run id)."""
    from vnsim.results import RESULT_FILES, SUMMARY_PNG

    rec = json.loads((new / RECORD).read_text())
    tx = ResultDir(out, RESULT_FILES, force=True, derived=(SUMMARY_PNG,))
    tx.run_id = rec["run_id"]
    with tx:
        for n in rec["files"]:
            shutil.copy(new / n, tx.stage() / n)
        tx.commit({k: rec[k] for k in ("status", "partial", "runs_requested", "runs_done")})


def test_load_result_after_a_kill_at_every_step_of_a_real_commit(two_sets, tmp_path):
    """``vnsim.load_result`` (and ``vnsim plot``'s reading) right after a kill of ``run --force``
    at each step: the old result or the new one, never "not a complete result set"; the old
    run's figure goes with the old set (never left beside the new one)."""
    import vnsim
    from vnsim.results import RESULT_FILES

    a, b = two_sets
    ids = {json.loads((s / RECORD).read_text())["run_id"]: s.name for s in (a, b)}
    out = tmp_path / "out"
    got = []
    for k in range(1, 40):
        shutil.rmtree(out, ignore_errors=True)
        shutil.copytree(a, out)
        (out / "summary.png").write_bytes(b"the figure of A")
        code = forked(lambda: commit_real(out, b), {KILL_ENV: str(k)})
        res = vnsim.load_result(out)
        rec = one_set(out, RESULT_FILES)
        which = ids[rec["run_id"]]
        got.append(which)
        assert res.summary()["schemes"]["ST"]["runs"] == 3
        if which == "A":
            assert (out / "summary.png").read_bytes() == b"the figure of A"
        else:
            assert not (out / "summary.png").exists()
        if code == 0:
            break
        assert code == 137
    assert len(got) >= 19 and got[0] == "A" and got[-1] == "B"
    assert got == sorted(got)


# --- corrupt records and statistics: one documented error naming the file ------------------------

def _rehash(out: Path, name: str):
    rec = json.loads((out / RECORD).read_text())
    rec["files"][name] = {"bytes": (out / name).stat().st_size, "sha256": sha(out / name)}
    (out / RECORD).write_text(json.dumps(rec))


def _stats_with(src: Path, dst: Path, edit):
    """Rewrite ``stats.npz`` of ``dst`` with its header edited by ``edit(doc)``."""
    import numpy as np

    with np.load(src / "stats.npz", allow_pickle=False) as z:
        members = {k: z[k] for k in z.files}
    doc = json.loads(members["header"].tobytes())
    edit(doc)
    members["header"] = np.frombuffer(json.dumps(doc).encode(), np.uint8)
    with open(dst / "stats.npz", "wb") as fh:
        np.savez(fh, **members)
    _rehash(dst, "stats.npz")


CORRUPT = {
    "record a list": (lambda o: (o / RECORD).write_text("[1, 2]"), "_complete.json", "a JSON list"),
    "files a list": (lambda o: (o / RECORD).write_text(json.dumps(
        {**json.loads((o / RECORD).read_text()), "files": ["summary.json"]})), "_complete.json", "'files' is a list"),
    "record not JSON": (lambda o: (o / RECORD).write_bytes(b"\xff{"), "_complete.json", "not valid JSON"),
    "file names a path": (lambda o: (o / RECORD).write_text(json.dumps(
        {**json.loads((o / RECORD).read_text()), "files": {"../x": {"bytes": 1, "sha256": "0" * 64}}})),
        "_complete.json", "names '../x'"),
    "stats.npz not a zip, re-hashed": (lambda o: ((o / "stats.npz").write_bytes(b"PK\x03\x04 not a zip"),
                                                  _rehash(o, "stats.npz")), "stats.npz", "not a readable archive"),
    "stats without runs, re-hashed": (lambda o: _stats_with(o, o, lambda d: [s.pop("runs") for s in
                                                                             d["schemes"].values()]),
                                      "stats.npz", "lacks the fields ['runs']"),
    "stats runs a string, re-hashed": (lambda o: _stats_with(o, o, lambda d: [s.update(runs="3") for s in
                                                                              d["schemes"].values()]),
                                       "stats.npz", "field 'runs'"),
    "stats array out of range": (lambda o: _stats_with(o, o, lambda d: [s.update(interval_hist={"__array__": 999})
                                                                        for s in d["schemes"].values()]),
                                 "stats.npz", "refers to array 999"),
    "manifest a list, re-hashed": (lambda o: ((o / "manifest.json").write_text("[]"), _rehash(o, "manifest.json")),
                                   "manifest.json", "a JSON list"),
    "manifest without runs_requested": (lambda o: ((o / "manifest.json").write_text(json.dumps(
        {k: v for k, v in json.loads((o / "manifest.json").read_text()).items() if k != "runs_requested"})),
        _rehash(o, "manifest.json")), "manifest.json", "'runs_requested' is None"),
}


@pytest.mark.parametrize("case", sorted(CORRUPT))
def test_corrupt_record_or_statistics_is_one_error_naming_the_file(case, two_sets, tmp_path):
    import vnsim

    make, name, words = CORRUPT[case]
    out = tmp_path / "out"
    shutil.copytree(two_sets[0], out)
    make(out)
    with pytest.raises(ResultSetError) as info:
        vnsim.load_result(out)
    msg = str(info.value)
    assert name in msg and words in msg and len(msg.splitlines()) == 1, msg


@pytest.mark.parametrize("arg, words", [(None, "must be a path"), (3, "must be a path"), ("", "not a directory name"),
                                        ("/nonexistent/vnsim-x", "no such directory")])
def test_load_result_of_no_directory_is_one_error(arg, words):
    import vnsim

    with pytest.raises(ResultSetError, match=words):
        vnsim.load_result(arg)


def test_load_result_of_a_file_is_one_error(tmp_path):
    import vnsim

    (tmp_path / "f").write_text("x")
    with pytest.raises(ResultSetError, match="not a directory"):
        vnsim.load_result(tmp_path / "f")


# --- vnsim plot and run --plot: the figure is written under the lock --------------------------------

def _cli(*args):
    from typer.testing import CliRunner

    from vnsim import cli

    return CliRunner().invoke(cli.app, [str(a) for a in args])


def test_plot_refuses_while_a_writer_holds_the_directory(two_sets, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(two_sets[0], out)
    lock = DirLock(out, "w")
    lock.open()
    try:
        res = _cli("plot", out)
    finally:
        lock.close()
    assert res.exit_code == 2 and "is writing there" in res.output and "Traceback" not in res.output
    assert len(res.output.strip().splitlines()) == 1
    assert not (out / "summary.png").exists()


@pytest.mark.parametrize("err", [errno.ENOSPC, errno.EROFS, errno.EACCES])
def test_plot_write_failure_is_one_line_and_leaves_the_set(err, two_sets, tmp_path, monkeypatch):
    import matplotlib.figure

    out = tmp_path / "out"
    shutil.copytree(two_sets[0], out)
    before = snapshot(out)

    def fail(self, path, *a, **k):
        Path(path).write_bytes(b"half a png")
        raise OSError(err, os.strerror(err), str(path))

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", fail)
    res = _cli("plot", out)
    assert res.exit_code == 1, res.output
    assert "Traceback" not in res.output and len(res.output.strip().splitlines()) == 1
    assert os.strerror(err) in res.output and "unchanged" in res.output
    assert snapshot(out) == before  # no figure, no temporary file
    assert [q.name for q in tmp_path.iterdir()] == ["out"]  # and the lock file is gone


def test_plot_finishes_an_interrupted_commit_first(two_sets, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(two_sets[0], out)
    for k in range(1, 40):  # a kill inside the journal (before the commit point)
        shutil.rmtree(out)
        shutil.copytree(two_sets[0], out)
        assert forked(lambda: commit_real(out, two_sets[1]), {KILL_ENV: str(k)}) == 137
        if list(out.glob(OLD_PREFIX + "*")) and not (out / RECORD).exists():
            break
    res = _cli("plot", out)
    assert res.exit_code == 0, res.output
    assert (out / "summary.png").is_file() and not list(out.glob(OLD_PREFIX + "*"))
    assert one_set(out, ())["run_id"] == json.loads((two_sets[0] / RECORD).read_text())["run_id"]


def test_run_plot_draws_before_releasing_the_lock_and_force_removes_the_old_figure(tmp_path, monkeypatch):
    import vnsim.results as r
    from helpers import small_scenario_toml

    scn = tmp_path / "s.toml"
    scn.write_text(small_scenario_toml(name="p", horizon=0.2, runs=2, sample_paths=1))
    out = tmp_path / "out"
    held = []
    orig = r.write_summary_png

    def spy(o, res, *a, **k):
        probe = DirLock(Path(o), "probe")
        try:
            probe.open(wait_for_readers=0)
            probe.close()
            held.append(False)
        except rd.OutDirBusy:
            held.append(True)
        return orig(o, res, *a, **k)

    monkeypatch.setattr(r, "write_summary_png", spy)
    res = _cli("run", scn, "--out", out, "--engine", "reference", "--plot")
    assert res.exit_code == 0, res.output
    assert held == [True] and (out / "summary.png").is_file()
    res = _cli("run", scn, "--out", out, "--engine", "reference", "--force", "--no-plot")  # no figure of the old set
    assert res.exit_code == 0, res.output
    assert not (out / "summary.png").exists()


def test_summary_png_a_directory_is_refused_before_any_work_not_a_false_message(tmp_path):
    """The audit: with ``D/summary.png`` a directory, ``run --force`` committed the new set and then
    said "nothing was changed there". Now it is refused before the run, and the set is kept."""
    from helpers import small_scenario_toml

    scn = tmp_path / "s.toml"
    scn.write_text(small_scenario_toml(name="p", horizon=0.2, runs=2, sample_paths=1))
    out = tmp_path / "out"
    assert _cli("run", scn, "--out", out, "--engine", "reference", "--no-plot").exit_code == 0
    (out / "summary.png").mkdir()
    before = snapshot(out)
    res = _cli("run", scn, "--out", out, "--engine", "reference", "--force")
    assert res.exit_code == 2, res.output
    assert "summary.png is a directory" in res.output and "nothing was changed" not in res.output
    assert len(res.output.strip().splitlines()) == 1
    assert snapshot(out) == before


# --- random kills (slow tier) ---------------------------------------------------------------------

@pytest.mark.slow  # about a minute: 200 writer processes and their readers
def test_200_random_kills_then_read_before_any_writer(tmp_path):
    sys.path.insert(0, str(HERE.parent / "benchmarks"))
    import crash_consistency

    doc_path = tmp_path / "cc.json"
    assert crash_consistency.main(["--kills", "200", "--recovery-kills", "--seed", "31", "--out", str(doc_path)]) == 0
    doc = json.loads(doc_path.read_text())
    assert doc["read_ok_before_any_writer"] == 200 - (doc["kills"] - doc["read_ok_before_any_writer"]
                                                      - doc["read_refused_before_any_writer"])
    assert doc["read_refused_before_any_writer"] == 0 and doc["invalid_after_writer_recovery"] == 0
    assert doc["killed_inside_the_rename_journal"] >= 40 and doc["recovery_killed"] >= 10


@pytest.mark.slow  # two vnsim runs in a child process while this one reads in a loop
def test_load_result_in_a_loop_during_force_runs_is_never_refused(tmp_path):
    """The audit: of 57 430 ``load_result`` calls during 8 ``--force`` runs, 56 585 said "not a complete
    result set". Every load during a run must return the old set or the new one. The runs' renames
    are slowed (50 ms each, as on a slow or remote disk), so the commit takes about a second: the
    old code refused the loads of that second."""
    import subprocess

    import vnsim
    from helpers import small_scenario_toml

    scn = tmp_path / "s.toml"
    scn.write_text(small_scenario_toml(name="loop", horizon=1.0, runs=60, sample_paths=2))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "vnsim", "run", str(scn), "--out", str(out), "--engine", "reference"]
    subprocess.run(cmd, check=True, capture_output=True, timeout=300)
    slow = ("import os, sys, time\n_r = os.replace\n"
            "os.replace = lambda a, b: (time.sleep(0.05), _r(a, b))[1]\n"
            "from vnsim.__main__ import main\nsys.argv = ['vnsim', *sys.argv[1:]]\nsys.exit(main())\n")
    seen, errors = set(), []
    for _ in range(2):
        p = subprocess.Popen([sys.executable, "-c", slow, *cmd[3:], "--force"], stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
        while p.poll() is None:
            try:
                vnsim.load_result(out)
            except ResultSetError as exc:
                errors.append(str(exc)[:120])
            try:  # which set it was, about then (the record may be mid-rename: then skip)
                seen.add(json.loads((out / RECORD).read_text())["run_id"])
            except FileNotFoundError:
                pass
        assert p.returncode == 0
    assert errors == []
    assert len(seen) >= 2  # the loop saw the old set and a new one
