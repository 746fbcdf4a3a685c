"""Every input bounded, every error named: the outside audit's input cases, one test each.

Cases that would block or grow without end on the code before are run in a child process
under a timeout, so that a regression fails instead of hanging the suite.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from helpers import small_scenario_toml
from vnsim import cli
from vnsim.config import ConfigError, read_toml
from vnsim.safeio import NotRegular, TooLarge, read_capped

HERE = Path(__file__).resolve().parent
runner = CliRunner()


class _Only:
    """A CLI result whose output is only the given lines (the sweep's plan line left out)."""

    def __init__(self, res, lines):
        self.exit_code, self.output = res.exit_code, "\n".join(lines)


def one_line_exit_2(res, *words):
    assert res.exit_code == 2, res.output
    text = res.output.strip()
    assert len(text.splitlines()) == 1 and "Traceback" not in text, text
    for w in words:
        assert w in text, text


def vnsim_child(*args, timeout=60):
    """``vnsim ARGS`` in a child process (a regression blocks or grows there, under ``timeout``)."""
    return subprocess.run([sys.executable, "-m", "vnsim", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=str(HERE.parent))


# --- file types and byte caps ---------------------------------------------------------------------

def test_read_capped_reads_a_regular_file_and_refuses_the_rest(tmp_path):
    f = tmp_path / "f"
    f.write_bytes(b"x" * 100)
    assert read_capped(f, 100) == b"x" * 100
    with pytest.raises(TooLarge, match="more than 99 bytes"):
        read_capped(f, 99)
    with pytest.raises(NotRegular, match="a character device"):
        read_capped("/dev/zero", 1 << 20)  # refused before reading a byte
    with pytest.raises(NotRegular, match="a directory"):
        read_capped(tmp_path, 10)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    t0 = time.monotonic()
    with pytest.raises(NotRegular, match="a FIFO"):
        read_capped(fifo, 10)  # opened without blocking: no writer is needed to refuse it
    assert time.monotonic() - t0 < 1
    sock = tmp_path / "sock"
    s = socket.socket(socket.AF_UNIX)
    s.bind(str(sock))
    try:
        with pytest.raises(OSError):  # a socket file cannot even be opened; it is refused unread
            read_capped(sock, 10)
    finally:
        s.close()


@pytest.mark.parametrize("what", ["device", "fifo", "socket", "directory"])
def test_scenario_file_that_is_not_a_regular_file_is_one_line(what, tmp_path):
    """The audit: ``vnsim run /dev/zero`` grew at ~120 MB/s until MemoryError; a FIFO blocked forever."""
    path = {"device": Path("/dev/zero"), "fifo": tmp_path / "fifo", "socket": tmp_path / "sock",
            "directory": tmp_path / "dir"}[what]
    s = None
    if what == "fifo":
        os.mkfifo(path)
    elif what == "socket":
        s = socket.socket(socket.AF_UNIX)
        s.bind(str(path))
    elif what == "directory":
        path.mkdir()
    try:
        with pytest.raises(ConfigError, match="not a regular file"):
            read_toml(path)
        res = runner.invoke(cli.app, ["run", str(path), "--out", str(tmp_path / "out")])
        one_line_exit_2(res, "not a regular file")
        assert not (tmp_path / "out").exists()
    finally:
        if s is not None:
            s.close()


@pytest.mark.slow  # two vnsim processes (start-up)
def test_run_dev_zero_and_a_fifo_in_a_process_end_at_once(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for path in ("/dev/zero", fifo):
        t0 = time.monotonic()
        p = vnsim_child("run", path, "--out", tmp_path / "out", timeout=60)
        assert p.returncode == 2 and "not a regular file" in p.stderr and "Traceback" not in p.stderr, p.stderr
        assert time.monotonic() - t0 < 30


def _sweep(tmp_path):
    import test_sweep as ts

    return ts.make(tmp_path), ts


@pytest.mark.parametrize("what", ["fifo", "device"])
def test_sweep_file_that_is_not_a_regular_file_is_one_line(what, tmp_path):
    path = Path("/dev/zero") if what == "device" else tmp_path / "fifo"
    if what == "fifo":
        os.mkfifo(path)
    res = runner.invoke(cli.app, ["sweep", str(path), "--out", str(tmp_path / "out")])
    one_line_exit_2(res, "not a regular file")


@pytest.mark.parametrize("what", ["fifo", "directory"])
def test_odd_entry_in_a_fragments_place_is_one_line_naming_it(what, tmp_path, monkeypatch):
    """The audit: a FIFO in ``fragments/`` hung a sweep; a directory there made every rerun fail with
    advice ("rerun the same command") that never helped."""
    from vnsim import sweep as sw

    f, ts = _sweep(tmp_path)
    out = tmp_path / "out"
    monkeypatch.setattr(sw.driver, "LocalExecutor", lambda n: sw.SerialExecutor())
    assert runner.invoke(cli.app, ["sweep", str(f), "--out", str(out), "--engine", "reference"]).exit_code == 0
    frag = sorted((out / "fragments").glob("*.npz"))[0]
    frag.unlink()
    os.mkfifo(frag) if what == "fifo" else frag.mkdir()
    before = (out / "sweep.json").read_bytes()
    res = runner.invoke(cli.app, ["sweep", str(f), "--out", str(out), "--engine", "reference"])
    errors = [ln for ln in res.output.splitlines() if not ln.startswith("sweep ")]  # after the plan's line
    one_line_exit_2(_Only(res, errors), frag.name, "a FIFO" if what == "fifo" else "a directory", "remove it",
                    "rm -r" if what == "directory" else "rm ")
    assert (out / "sweep.json").read_bytes() == before  # refused before anything was touched
    (frag.unlink() if what == "fifo" else frag.rmdir())
    res = runner.invoke(cli.app, ["sweep", str(f), "--out", str(out), "--engine", "reference"])
    assert res.exit_code == 0, res.output  # the advice works: that task is computed again


def test_odd_entry_in_reproduces_fragment_cache_is_one_error_not_a_hang(tmp_path):
    """``vnsim reproduce`` reuses blocks through the same fragment store: a FIFO there is named, not read."""
    import tomllib

    import vnsim
    from vnsim.resultdir import OutDirError
    from vnsim.sweep.cache import scenario_key, simulate_cached
    from vnsim.sweep.store import fragment_path

    scn = vnsim.load_scenario(tomllib.loads(small_scenario_toml(runs=2, horizon=0.2)))
    cache = tmp_path / "cache"
    (cache / "fragments").mkdir(parents=True)
    key = scenario_key(scn, scn.triggers[0], 0, 2, "reference")
    os.mkfifo(fragment_path(cache, key))
    with pytest.raises(OutDirError, match=r"is a FIFO \(named pipe\) where a task's fragment belongs"):
        simulate_cached(scn, "reference", cache)


# --- unknown keys, --set nesting -------------------------------------------------------------------

@pytest.mark.parametrize("n", [2000, 50000])
def test_many_unknown_keys_are_refused_fast_in_a_short_line(n, tmp_path):
    """The audit: 2 000 unknown keys took 11.6 s and printed one 79 814-character line; 50 000 (458 KB)
    were not refused in 120 s."""
    base = small_scenario_toml()
    extra = "\n".join(f"k{i} = {i}" for i in range(n))
    p = tmp_path / "keys.toml"
    p.write_text(base.replace("[scenario]\n", "[scenario]\n" + extra + "\n"))
    t0 = time.perf_counter()
    res = runner.invoke(cli.app, ["run", str(p), "--out", str(tmp_path / "out")])
    took = time.perf_counter() - t0
    one_line_exit_2(res, "scenario.k0: unknown key (line 3)", f"and {n - 5} more problems ({n - 5} unknown keys)")
    assert len(res.output) < 600, len(res.output)
    assert took < 20, took  # about 1 s here; the bound is for a busy machine


def test_bounded_keeps_a_few_problems_counts_the_rest_and_is_idempotent():
    from pydantic import BaseModel, ConfigDict, ValidationError

    from vnsim.config.hints import MAX_PROBLEMS, bounded

    class Strict(BaseModel):
        model_config = ConfigDict(extra="forbid")
        a: int = 0

    with pytest.raises(ValidationError) as info:
        Strict.model_validate({"a": "x", **{f"k{i}": i for i in range(1000)}})
    b = bounded(info.value)
    errs = b.errors()
    assert len(errs) == MAX_PROBLEMS + 1
    assert errs[-1]["msg"].endswith("and 996 more problems (996 unknown keys)")
    assert bounded(b) is b  # a second call changes nothing


def test_set_nested_900_deep_is_one_line(tmp_path):
    """The audit: ``--set`` with 900 nested brackets gave a RecursionError traceback."""
    scn = tmp_path / "s.toml"
    scn.write_text(small_scenario_toml())
    for value in ("[" * 900 + "]" * 900, "{a = " * 900 + "1" + "}" * 900):
        res = runner.invoke(cli.app, ["run", str(scn), "--out", str(tmp_path / "o"), "--set", f"scenario.name={value}"])
        one_line_exit_2(res, "--set scenario.name", "nested deeper than")
    # brackets inside a string are text, not nesting
    assert cli._nesting('"[[[[" [1, [2]]') == 2


# --- dask scheduler ----------------------------------------------------------------------------------

@pytest.mark.slow  # imports dask (seconds)
@pytest.mark.parametrize("address", ["not an address", "tcp://127.0.0.1:9"])
def test_unreachable_dask_scheduler_is_one_line_within_seconds(address, tmp_path):
    """The audit: ``--executor dask --scheduler "not an address"`` gave an 87-line traceback after 64 s."""
    pytest.importorskip("dask.distributed")
    f, _ = _sweep(tmp_path)
    t0 = time.monotonic()
    p = vnsim_child("sweep", f, "--out", tmp_path / "out", "--engine", "reference", "--executor", "dask",
                    "--scheduler", address, timeout=120)
    took = time.monotonic() - t0
    errors = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    assert len(errors) == 1 and "no dask scheduler answered within 3 s" in errors[0], errors
    assert took < 40, took  # 3 s (6 s for a name dask cannot parse) plus the start-up


# --- ci_target and max_runs: ConfigError -------------------------------------------------------------

@pytest.fixture(scope="module")
def scn():
    import tomllib

    import vnsim

    return vnsim.load_scenario(tomllib.loads(small_scenario_toml(runs=4)))


@pytest.mark.parametrize("targets, words", [
    ({"nope": 0.1}, "unknown metric 'nope'"),
    ({"tracking_error.alpha_deg": -1}, "must be a number > 0"),
    ({"tracking_error.zeta": 0.1}, "unknown output 'zeta'"),
    ({}, "give at least one"),
])
def test_ci_target_errors_are_config_errors(targets, words, scn):
    """The audit: ``ci_target`` and ``max_runs`` errors were a plain ``ValueError``, not the documented ``ConfigError``."""
    import vnsim

    with pytest.raises(ConfigError, match=words):
        vnsim.simulate(scn, engine="reference", ci_target=targets)


def test_ci_target_cli_items_are_config_errors():
    from vnsim.ci_target import parse_cli

    for item, words in (("nothing", "expected METRIC=HALFWIDTH"), ("a=b", "must be a number")):
        with pytest.raises(ConfigError, match=words):
            parse_cli([item])
