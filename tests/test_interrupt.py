"""Ctrl-C stops cleanly and keeps what finished, marked partial — deterministically, after the first chunk.

The interrupt comes from an ``on_chunk`` hook (``vnsim.simulate``), so the test does not
depend on timing: in the library the hook raises ``KeyboardInterrupt``; for ``vnsim run``
a child process sends itself a real SIGINT from the hook.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import vnsim

ROOT = Path(__file__).resolve().parents[1]
CHUNK = 2


def _short(tmp_path) -> Path:
    text = (ROOT / "scenarios/paper/states.toml").read_text()
    assert "horizon = 10.0" in text
    p = tmp_path / "short.toml"
    p.write_text(text.replace("horizon = 10.0", "horizon = 0.2"))
    return p


def test_keyboard_interrupt_in_the_hook_keeps_the_first_chunk():
    scn = vnsim.load_scenario("paper/states", runs=6, overrides={"scenario.horizon": 0.2})
    seen = []

    def hook(name, so_far, part):
        seen.append((name, so_far.runs, part.runs))
        raise KeyboardInterrupt

    res = vnsim.simulate(scn, engine="reference", chunk=CHUNK, on_chunk=hook)
    assert seen == [("ST-sdebb", CHUNK, CHUNK)]  # stopped at once
    assert res.partial is True and list(res) == ["ST-sdebb"]  # schemes not started are absent
    assert res["ST-sdebb"].stats.runs == CHUNK and res["ST-sdebb"].stats.partial
    doc = res.summary()
    assert doc["partial"] is True and doc["schemes"]["ST-sdebb"]["runs"] == CHUNK


def test_no_interrupt_runs_everything():
    scn = vnsim.load_scenario("paper/states", runs=3, overrides={"scenario.horizon": 0.1})
    calls = []
    res = vnsim.simulate(scn, engine="reference", chunk=CHUNK, on_chunk=lambda n, s, p: calls.append((n, p.runs)))
    assert res.partial is False and list(res) == [t.name for t in scn.triggers]
    assert calls == [(t.name, r) for t in scn.triggers for r in (CHUNK, 3 - CHUNK)]
    assert all(r.stats.runs == 3 and not r.stats.partial for r in res.values())


#: the child: ``vnsim run`` whose simulate sends SIGINT to its own process after the first chunk
CHILD = """
import os, signal, sys
import vnsim.cli as cli

real = cli.simulate

def simulate(*args, **kw):
    def hook(name, so_far, part):
        os.kill(os.getpid(), signal.SIGINT)
    return real(*args, **kw, on_chunk=hook)

cli.simulate = simulate
sys.argv = ["vnsim", *sys.argv[1:]]
cli.app()
"""


@pytest.mark.slow  # a child process: ~2-5 s of imports
@pytest.mark.skipif(os.name != "posix", reason="SIGINT delivery")
def test_sigint_during_vnsim_run_writes_partial_results(tmp_path):
    out = tmp_path / "out"
    cmd = [sys.executable, "-c", CHILD, "run", str(_short(tmp_path)), "--out", str(out),
           "--engine", "reference", "--chunk", str(CHUNK), "--runs", "6"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 130, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    doc = json.loads((out / "summary.json").read_text())
    assert doc["partial"] is True
    assert list(doc["schemes"]) == ["ST-sdebb"]  # interrupted in the first scheme
    assert doc["schemes"]["ST-sdebb"]["runs"] == CHUNK  # exactly the chunk that finished
    assert doc["schemes"]["ST-sdebb"]["partial"] is True


def test_a_stop_request_ends_with_its_graceful_stop():
    """A signal received inside ``graceful_stop`` stops its work loop (``check`` raises) and is still
    reported afterwards (the exit status), but a later loop outside any ``graceful_stop`` (a library
    call, the next test) is not stopped by it."""
    import signal

    from vnsim import interrupts

    with interrupts.graceful_stop():
        interrupts.finished_something()
        os.kill(os.getpid(), signal.SIGTERM)  # recorded, not raised: something finished
        with pytest.raises(KeyboardInterrupt):
            interrupts.check()
    assert interrupts.requested() == signal.SIGTERM and interrupts.exit_status() == 143
    interrupts.check()  # outside: no stop
    with interrupts.graceful_stop():  # a new one starts clean
        assert interrupts.requested() is None
        interrupts.check()
