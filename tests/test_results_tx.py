"""Result directories are transactions (issue 9, SPEC 10): every case of the hostile-user audit.

Each test states the input, the exit status and what is on disk afterwards. The set of
files is valid exactly when ``_complete.json`` exists and every file matches it
(:func:`vnsim.resultdir.read_record`).
"""

from __future__ import annotations

import errno
import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import small_scenario_toml
from typer.testing import CliRunner

from vnsim import cli, interrupts
from vnsim.engine import ChunkSizer, run_in_chunks
from vnsim.engine.reference import run_chunk
from vnsim.resultdir import RECORD, OutDirBusy, OutDirError, ResultDir, read_record
from vnsim.results import RESULT_FILES

runner = CliRunner()

TINY = small_scenario_toml(name="tiny", horizon=0.3, runs=6, sample_paths=2)


@pytest.fixture
def tiny(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    return p


def vnsim_run(scn, out, *extra):
    return runner.invoke(cli.app, ["run", str(scn), "--out", str(out), "--engine", "reference", *extra])


def listing(d: Path) -> dict:
    """Every entry under ``d`` (hidden ones included) with its bytes, for before/after comparisons."""
    return {str(q.relative_to(d)): (q.read_bytes() if q.is_file() else None) for q in sorted(d.rglob("*"))}


def stray(d: Path) -> list[str]:
    """Staging directories, temporary files and lock files left anywhere under ``d``."""
    return sorted(q.name for q in d.rglob("*") if ".staging-" in q.name or ".vnsim-staging" in q.name
                  or ".tmp" in q.name or q.name.endswith(".vnsim-lock"))


def run_script(script: str, *argv, preexec=None, timeout=120):
    """``vnsim`` in a subprocess after ``script`` (a patch) has run; returns the CompletedProcess."""
    code = script + "\nimport sys\nfrom vnsim.__main__ import main\nsys.argv = ['vnsim', *sys.argv[1:]]\nsys.exit(main())\n"
    return subprocess.run([sys.executable, "-c", code, *map(str, argv)], capture_output=True, text=True,
                          timeout=timeout, preexec_fn=preexec)


def assert_valid_set(out: Path, status="complete") -> dict:
    rec = read_record(out)
    assert rec["status"] == status
    assert set(rec["files"]) == set(RESULT_FILES)
    assert json.loads((out / "summary.json").read_text())["run_id"] == rec["run_id"]
    assert json.loads((out / "manifest.json").read_text())["run_id"] == rec["run_id"]
    import pyarrow.parquet as pq

    for n in RESULT_FILES:
        if n.endswith(".parquet"):
            assert pq.read_schema(out / n).metadata[b"vnsim_run_id"].decode() == rec["run_id"], n
    return rec


# --- a run into a directory that holds results ---------------------------------------------------

def test_existing_results_refused_then_replaced_with_force(tiny, tmp_path):
    out = tmp_path / "out"
    assert vnsim_run(tiny, out).exit_code == 0
    first = assert_valid_set(out)
    before = listing(out)
    res = vnsim_run(tiny, out)
    assert res.exit_code == 2
    assert "already holds results" in res.output and "summary.json" in res.output and "--force" in res.output
    assert listing(out) == before  # untouched
    res = vnsim_run(tiny, out, "--force", "--runs", "3")
    assert res.exit_code == 0, res.output
    second = assert_valid_set(out)
    assert second["run_id"] != first["run_id"]
    assert json.loads((out / "summary.json").read_text())["schemes"]["ST"]["runs"] == 3
    assert stray(tmp_path) == []


def test_other_files_in_out_are_kept(tiny, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    res = vnsim_run(tiny, out)
    assert res.exit_code == 0, res.output
    assert (out / "notes.txt").read_text() == "mine"
    assert_valid_set(out)


def test_library_save_refuses_existing_results(tmp_path):
    import vnsim
    from vnsim.api import simulate

    res = simulate(vnsim.load_scenario({**__import__("tomllib").loads(TINY)}, runs=2), engine="reference")
    res.save(tmp_path / "o")
    with pytest.raises(OutDirError, match="already holds results"):
        res.save(tmp_path / "o")
    doc = res.save(tmp_path / "o", force=True)
    assert read_record(tmp_path / "o")["run_id"] == doc["run_id"]


# --- two runs into one directory at once ----------------------------------------------------------

def test_second_concurrent_run_refused_by_the_lock(tiny, tmp_path):
    out = tmp_path / "out"
    with ResultDir(out, RESULT_FILES):  # another writer holds the directory
        res = vnsim_run(tiny, out)
        assert res.exit_code == 2
        assert f"another vnsim process (pid {os.getpid()})" in res.output
        with pytest.raises(OutDirBusy):
            ResultDir(out, RESULT_FILES).open()
    assert not out.exists()  # the holder wrote nothing and left nothing
    assert stray(tmp_path) == []
    assert vnsim_run(tiny, out).exit_code == 0


@pytest.mark.slow
def test_two_processes_at_once_give_one_result(tiny, tmp_path):
    """Started together: one writes, the other is refused (lock, or results already there)."""
    out = tmp_path / "out"
    text = TINY.replace("horizon = 0.3", "horizon = 1.0").replace("runs = 6", "runs = 40")
    tiny.write_text(text)
    cmd = [sys.executable, "-m", "vnsim", "run", str(tiny), "--out", str(out), "--engine", "reference"]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=120) for p in procs]
    codes = sorted(p.returncode for p in procs)
    assert codes == [0, 2], outs
    err = next(e for p, (o, e) in zip(procs, outs) if p.returncode == 2)
    assert "another vnsim process" in err or "already holds results" in err
    rec = assert_valid_set(out)
    assert rec["runs_done"] == {"ST": 40, "ET": 40}


# --- kill -9 / Ctrl-C during the write step -------------------------------------------------------

KILL_IN_WRITE = """
import os, signal
import vnsim.results as r
_orig, _n = r._write_parquet, [0]
def _write(*a, **k):
    _orig(*a, **k)
    _n[0] += 1
    if _n[0] == 1:
        os.kill(os.getpid(), signal.{sig})
r._write_parquet = _write
"""


@pytest.mark.slow  # a vnsim process of its own (start-up 2-6 s)
def test_sigkill_during_write_leaves_the_earlier_result(tiny, tmp_path):
    out = tmp_path / "out"
    assert vnsim_run(tiny, out).exit_code == 0
    before, rec = listing(out), read_record(out)
    p = run_script(KILL_IN_WRITE.format(sig="SIGKILL"), "run", tiny, "--out", out, "--engine", "reference", "--force")
    assert p.returncode == -signal.SIGKILL
    # the earlier set is intact and valid; the killed writer's staging directory is all it left
    assert {k: v for k, v in listing(out).items() if ".vnsim-staging" not in k} == before
    assert read_record(out) == rec
    assert any(".vnsim-staging" in k for k in listing(out))
    # the next run (holding the lock: the killed writer is gone) removes it
    assert vnsim_run(tiny, out, "--force").exit_code == 0
    assert_valid_set(out)
    assert stray(tmp_path) == []


@pytest.mark.slow  # a vnsim process of its own (start-up 2-6 s)
def test_sigkill_during_first_write_leaves_no_directory(tiny, tmp_path):
    out = tmp_path / "new" / "out"
    p = run_script(KILL_IN_WRITE.format(sig="SIGKILL"), "run", tiny, "--out", out, "--engine", "reference")
    assert p.returncode == -signal.SIGKILL
    assert not out.exists()  # staged next to it, never moved into place
    assert any(".staging-" in n for n in stray(tmp_path))
    assert vnsim_run(tiny, out).exit_code == 0
    assert_valid_set(out)
    assert stray(tmp_path) == []


@pytest.mark.slow  # a vnsim process of its own (start-up 2-6 s)
def test_ctrl_c_during_write_finishes_the_set(tiny, tmp_path):
    """All paths had finished: the signal waits for the (short) write, the set is complete, exit 130."""
    out = tmp_path / "out"
    p = run_script(KILL_IN_WRITE.format(sig="SIGINT"), "run", tiny, "--out", out, "--engine", "reference")
    assert p.returncode == 130, p.stderr
    assert "Traceback" not in p.stderr
    rec = assert_valid_set(out, "complete")
    assert rec["runs_done"] == {"ST": 6, "ET": 6}
    assert stray(tmp_path) == []


def test_stale_tmp_files_of_old_writers_removed(tiny, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / ".samples.parquet.tmp12345").write_bytes(b"half")
    (out / ".summary.json.tmp999").write_text("{")
    assert vnsim_run(tiny, out).exit_code == 0
    assert stray(tmp_path) == []
    assert_valid_set(out)


# --- disk full and other write errors -------------------------------------------------------------

def test_disk_full_one_line_exit_1_earlier_result_intact(tiny, tmp_path, monkeypatch):
    out = tmp_path / "out"
    assert vnsim_run(tiny, out).exit_code == 0
    before = listing(out)
    import vnsim.results as r

    orig = r._write_parquet

    def full(path, *a, **k):
        if path.name == "transmissions.parquet":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return orig(path, *a, **k)

    monkeypatch.setattr(r, "_write_parquet", full)
    res = vnsim_run(tiny, out, "--force")
    assert res.exit_code == 1
    err = res.output.strip()
    assert len(err.splitlines()) == 1, err
    assert "No space left on device" in err and "nothing was changed" in err
    assert "Traceback" not in res.output
    assert listing(out) == before
    assert stray(tmp_path) == []


def _file_size_limit():
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # writes past the limit fail with EFBIG instead
    resource.setrlimit(resource.RLIMIT_FSIZE, (8000, 8000))


@pytest.mark.slow  # a vnsim process of its own (start-up 2-6 s)
def test_real_write_error_file_size_limit(tiny, tmp_path):
    """A real failing write (RLIMIT_FSIZE: samples.parquet is larger than 8 kB)."""
    out = tmp_path / "out"
    assert vnsim_run(tiny, out).exit_code == 0
    before = listing(out)
    p = run_script("", "run", tiny, "--out", out, "--engine", "reference", "--force", preexec=_file_size_limit)
    assert p.returncode == 1, p.stdout + p.stderr
    assert "Traceback" not in p.stderr
    errors = [ln for ln in p.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and "writing results to" in errors[0] and "File too large" in errors[0]
    assert listing(out) == before
    assert stray(tmp_path) == []


# --- --out checked before any simulation ---------------------------------------------------------

@pytest.fixture
def no_simulation(monkeypatch):
    def boom(*a, **k):
        raise AssertionError("simulated before checking --out")

    monkeypatch.setattr(cli, "simulate", boom)


@pytest.mark.parametrize("case", ["empty", "blank", "under a file", "deep under a file", "proc", "sys",
                                  "dir named like a result file", "broken symlink"])
def test_bad_out_refused_before_simulating(case, tiny, tmp_path, no_simulation, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("x")
    (tmp_path / "res").mkdir()
    (tmp_path / "res" / "summary.json").mkdir()
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    out, words = {
        "empty": ("", "empty path"),
        "blank": ("  ", "empty path"),
        "under a file": (str(tmp_path / "afile" / "out"), "is a file"),
        "deep under a file": (str(tmp_path / "afile" / "a" / "b"), "is a file"),
        "proc": ("/proc/vnsim-out", "/proc is a virtual file system"),
        "sys": ("/sys/kernel/vnsim", "/sys is a virtual file system"),
        "dir named like a result file": (str(tmp_path / "res"), "summary.json is a directory"),
        "broken symlink": (str(tmp_path / "dangling"), "broken symbolic link"),
    }[case]
    before = listing(tmp_path)
    res = runner.invoke(cli.app, ["run", str(tiny), "--out", out, "--engine", "reference"])
    assert res.exit_code == 2, res.output
    assert words in res.output and "Traceback" not in res.output
    assert len(res.output.strip().splitlines()) == 1
    assert listing(tmp_path) == before  # nothing written anywhere


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_unwritable_out_refused(tiny, tmp_path, no_simulation):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        res = vnsim_run(tiny, ro / "out")
        assert res.exit_code == 2 and "not writable" in res.output
    finally:
        ro.chmod(0o700)


# --- SIGTERM and Ctrl-C during the simulation -----------------------------------------------------

SIGNAL_AFTER_CHUNK = """
import os, signal
import vnsim.api as api, vnsim.cli as cli
_calls = [0]
def hook(name, so_far, part):
    _calls[0] += 1
    if _calls[0] == 2:
        os.kill(os.getpid(), signal.{sig})
cli.simulate = lambda *a, **k: api.simulate(*a, on_chunk=hook, **k)
"""


@pytest.mark.slow  # a vnsim process of its own (start-up 2-6 s)
@pytest.mark.parametrize("sig, code", [("SIGTERM", 143), ("SIGINT", 130)])
def test_signal_writes_finished_paths_marked_partial(sig, code, tiny, tmp_path):
    """The signal comes during the 2nd chunk of 2 paths: both chunks are kept, then it stops."""
    out = tmp_path / "out"
    p = run_script(SIGNAL_AFTER_CHUNK.format(sig=sig), "run", tiny, "--out", out, "--engine", "reference",
                   "--chunk", "2")
    assert p.returncode == code, p.stdout + p.stderr
    assert "Traceback" not in p.stderr
    rec = assert_valid_set(out, "partial")
    assert rec["runs_done"] == {"ST": 4, "ET": 0}
    doc = json.loads((out / "summary.json").read_text())
    assert doc["partial"] is True and doc["schemes"]["ST"]["runs"] == 4 and "ET" not in doc["schemes"]
    man = json.loads((out / "manifest.json").read_text())
    assert man["runs"] == 0 and man["runs_requested"] == 6 and man["runs_done"] == {"ST": 4, "ET": 0}
    assert stray(tmp_path) == []


@pytest.mark.slow  # a vnsim process of its own (start-up 2-6 s)
def test_signal_before_any_path_writes_nothing(tiny, tmp_path):
    """SIGTERM inside the first chunk: nothing finished, so it stops at once; no directory, exit 143."""
    out = tmp_path / "new" / "out"
    script = """
import os, signal
import vnsim.engine.reference as ref
_orig = ref.run_chunk
def first(*a, **k):
    os.kill(os.getpid(), signal.SIGTERM)
    return _orig(*a, **k)
ref.run_chunk = first
"""
    p = run_script(script, "run", tiny, "--out", out, "--engine", "reference")
    assert p.returncode == 143, p.stderr
    assert "nothing written" in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "new").exists()  # the parent it created for the lock is removed too
    assert stray(tmp_path) == []


CHUNK_MARKS = """
import vnsim.api as api, vnsim.cli as cli
def hook(name, so_far, part, _path={marks!r}):
    with open(_path, "a") as f:
        f.write(f"{{name}} {{part.runs}}\\n")
cli.simulate = lambda *a, **k: api.simulate(*a, on_chunk=hook, **k)
"""


@pytest.mark.slow
@pytest.mark.skipif(os.name != "posix", reason="signal delivery")
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupt_answered_within_about_a_second(sig, code, tmp_path):
    """A long run with default (wall-time) chunks: a signal in the middle of a chunk is answered
    within about a second (that chunk and the write), and every finished path is kept."""
    scn = tmp_path / "long.toml"
    scn.write_text(TINY.replace("horizon = 0.3", "horizon = 2.0").replace("runs = 6", "runs = 5000"))
    out, marks = tmp_path / "out", tmp_path / "chunks.txt"
    code_ = CHUNK_MARKS.format(marks=str(marks)) + (
        "\nimport sys\nfrom vnsim.__main__ import main\nsys.argv = ['vnsim', *sys.argv[1:]]\nsys.exit(main())\n")
    proc = subprocess.Popen([sys.executable, "-c", code_, "run", str(scn), "--out", str(out), "--engine", "reference"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t_wait = time.time()
    while not (marks.exists() and len(marks.read_text().splitlines()) >= 3):  # past the first, small chunks
        assert proc.poll() is None and time.time() - t_wait < 90, proc.communicate()
        time.sleep(0.01)
    time.sleep(0.3)  # in the middle of a chunk
    t0 = time.perf_counter()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    answered = time.perf_counter() - t0
    assert proc.returncode == code, err
    chunks = [int(ln.split()[1]) for ln in marks.read_text().splitlines()]
    print(f"answered in {answered:.2f} s; chunks {chunks}")
    # the chunk in progress (about 1 s of wall time) and the write (~1-2 s): 2-3 s on an idle 2-core
    # machine, measured 5.2 s with other jobs sharing the cores; the bound catches a run that would
    # finish its whole scheme (tens of seconds), not a slow machine
    assert answered < 12.0, (answered, chunks)
    rec = read_record(out)
    assert rec["status"] == "partial" and rec["runs_done"]["ST"] == sum(chunks)  # every finished chunk kept


# --- the chunk driver ----------------------------------------------------------------------------

def _scn(runs=7):
    import vnsim

    return vnsim.load_scenario({**__import__("tomllib").loads(TINY)}, runs=runs)


def test_wall_time_chunks_give_the_same_bits_as_fixed_chunks():
    from helpers import differences

    scn = _scn(40)
    for trig in scn.triggers:
        fixed = run_in_chunks(run_chunk, scn, trig, chunk=40)
        sizes = []
        timed = run_in_chunks(run_chunk, scn, trig, on_chunk=lambda so_far, part: sizes.append(part.runs),
                              target_s=0.02)  # a tiny target: chunks of 16 paths, then of a few
        assert len(sizes) > 3 and sizes[:2] == [16, 16] and sum(sizes) == 40
        assert differences(fixed, timed) == []  # every field, sample paths included


def test_paths_block_matches_the_same_paths_in_a_run():
    from helpers import differences

    scn = _scn(6)
    trig = scn.triggers[0]
    whole = run_in_chunks(run_chunk, scn, trig, chunk=6)
    a = run_in_chunks(run_chunk, scn, trig, paths=range(0, 4), chunk=3)
    b = run_in_chunks(run_chunk, scn, trig, paths=range(4, 6))
    assert differences(whole, a.merge(b), skip=("samples",)) == []


def test_chunk_sizer_reaches_the_target_with_a_per_chunk_cost():
    """Simulated engine: 0.3 s per chunk plus 2 ms per path; target 1 s → about 350 paths."""
    s = ChunkSizer(target=1.0, first=16)
    n = s.size
    for _ in range(12):
        n = s.observe(n, 0.3 + 0.002 * n)
    assert 300 <= n <= 400
    # a per-chunk cost above the target: chunks of about twice that cost, never 1 path
    s = ChunkSizer(target=1.0, first=16)
    n = s.size
    for _ in range(12):
        n = s.observe(n, 1.5 + 0.001 * n)
    assert 1200 <= n <= 1800
    # the first chunk (mostly compilation) does not shrink the next one; a fast one grows it 4x at most
    assert ChunkSizer(target=1.0, first=16).observe(16, 10.0) == 16
    assert ChunkSizer(target=1.0, first=16).observe(16, 0.001) == 64
    # noisy timings of chunks of nearly one size do not drift the size up
    s = ChunkSizer(target=1.0, first=16)
    n = s.observe(16, 0.05)
    rng = __import__("random").Random(1)
    for _ in range(40):
        n = s.observe(n, n * 0.004 * rng.uniform(0.7, 1.3))
    assert 150 <= n <= 400


def test_graceful_stop_keeps_finished_chunks():
    scn = _scn(8)
    trig = scn.triggers[0]
    kept = []

    def on_chunk(so_far, part):
        kept.append(so_far.runs)
        if len(kept) == 2:
            os.kill(os.getpid(), signal.SIGTERM)  # arrives "during" the work: recorded, not raised

    with interrupts.graceful_stop():
        with pytest.raises(KeyboardInterrupt):
            run_in_chunks(run_chunk, scn, trig, chunk=2, on_chunk=on_chunk)
        assert interrupts.requested() == signal.SIGTERM
    assert kept == [2, 4]
    assert interrupts.exit_status() == 143
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_record_detects_a_mixed_set(tiny, tmp_path):
    """A file of another run in the directory: the completion record no longer matches."""
    a, b = tmp_path / "a", tmp_path / "b"
    assert vnsim_run(tiny, a).exit_code == 0
    assert vnsim_run(tiny, b, "--runs", "2").exit_code == 0
    (a / "samples.parquet").write_bytes((b / "samples.parquet").read_bytes())
    with pytest.raises(ValueError, match="samples.parquet does not match"):
        read_record(a)
    (a / RECORD).unlink()
    with pytest.raises(ValueError, match="no valid completion record"):
        read_record(a)
