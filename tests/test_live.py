"""vnsim live (issue 13): the packet format, the receive filter, lockstep = the simulator, bad traffic, shutdown."""

from __future__ import annotations

import json
import os
import random
import socket
import struct
import subprocess
import sys
import threading
import time
import zlib

import numpy as np
import pytest

from vnsim.live import packets as pk

# --- the packet format --------------------------------------------------------------------------


def test_round_trip_and_header_layout():
    d = pk.encode(pk.Type.DATA, flags=pk.F_RESEND, j=3, Rbar=4, link=7, seq=2**32 - 1, k=123456, send_ns=2**63 + 5,
                  payload=pk.data_payload(0.125, 42, [1, 0, 1]))
    assert d[:2] == b"VN" and d[2] == pk.VERSION and d[3] == pk.Type.DATA
    assert len(d) == 28 + 12 + 1 + 4
    assert struct.unpack_from("<I", d, len(d) - 4)[0] == zlib.crc32(d[:-4])
    m = pk.decode(d, n_tx=3)
    assert (m.type, m.flags, m.j, m.Rbar, m.link, m.seq, m.k, m.send_ns) == \
        (pk.Type.DATA, 1, 3, 4, 7, 2**32 - 1, 123456, 2**63 + 5)
    assert pk.read_data(m.payload, 3) == (0.125, 42, [1, 0, 1])
    c = pk.decode(pk.encode(pk.Type.CONTROL, payload=pk.control_payload([0.5], 1e-9)), n_tx=1)
    assert pk.read_control(c.payload, 1) == ([0.5], 1e-9)


@pytest.mark.parametrize("mutate, reason", [
    (lambda d: d[:10], "length"),
    (lambda d: d + b"x", "length"),
    (lambda d: d[:30] + bytes([d[30] ^ 1]) + d[31:], "crc"),
    (lambda d: _recrc(b"XX" + d[2:-4]), "magic"),
    (lambda d: _recrc(d[:2] + b"\x02" + d[3:-4]), "version"),
    (lambda d: _recrc(d[:3] + b"\x09" + d[4:-4]), "type"),
    (lambda d: _recrc(d[:3] + b"\x02" + d[4:-4]), "payload"),  # an ack header with a data payload
])
def test_malformed_named(mutate, reason):
    d = pk.encode(pk.Type.DATA, j=1, Rbar=4, payload=pk.data_payload(0.0, 0, [1]))
    with pytest.raises(pk.Malformed) as exc:
        pk.decode(mutate(d), n_tx=1)
    assert exc.value.reason == reason


def _recrc(body: bytes) -> bytes:
    return body + struct.pack("<I", zlib.crc32(body))


# --- lockstep equals the simulator --------------------------------------------------------------


def _load(name, seconds):
    from vnsim import api

    return api.load_scenario(name, overrides={"scenario.horizon": seconds})


def _same_as_reference(res, scn, trigger_name, path=0):
    from vnsim.engine import reference

    trig = next(t for t in scn.triggers if t.name == trigger_name)
    ref = reference.run_chunk(scn, trig, [path])
    got = res["stats"]
    tx_ref = ref.samples[0]["tx"] if ref.samples else None
    tx_live = np.array(res["vehicle"]["tx"], float).reshape(-1, 4)
    assert got.transmissions == ref.transmissions and got.transmissions == len(tx_live)
    np.testing.assert_array_equal(got.R_counts, ref.R_counts)
    assert got.saturations == ref.saturations and got.failed_runs == ref.failed_runs
    if tx_ref is not None:
        np.testing.assert_array_equal(tx_live[:, :2], tx_ref[:, :2])  # t_k and R_k, exactly
        np.testing.assert_array_equal(tx_live, tx_ref)
        st_ref = ref.samples[0]["state"]
        st_live = got.samples[0]["state"]
        np.testing.assert_allclose(st_live, st_ref, rtol=1e-12, atol=0)
    np.testing.assert_allclose(got.final_min, ref.final_min, rtol=1e-12)
    a, b = got.tracking_error()[0], ref.tracking_error()[0]
    np.testing.assert_allclose(a, b, rtol=1e-12)
    assert res["live"]["desync"] == 0 and res["live"]["fate_mismatch"] == 0
    from vnsim.results import scheme_summary

    sa, sb = scheme_summary(got), scheme_summary(ref)
    for k in ("transmissions_per_run", "interval", "R_distribution", "received_mean", "final", "saturations"):
        assert sa[k] == sb[k], k


def _run(tmp_path, name, trig, seconds, **kw):
    from vnsim.live.launcher import run_live

    return run_live(name, trig, tmp_path / f"{trig}-out", seconds=seconds, lockstep=True, **kw)


@pytest.mark.slow  # ~8 s: three node processes start (imports), 1 s of lockstep
def test_lockstep_equals_vnsim_run(tmp_path):
    scn = _load("paper/states", 1.0)
    res = _run(tmp_path, "paper/states", "ST-markov", 1.0)
    _same_as_reference(res, scn, "ST-markov")
    doc = json.loads((tmp_path / "ST-markov-out" / "summary.json").read_text())
    assert doc["engine"] == "live" and list(doc["schemes"]) == ["ST-markov"]
    assert (tmp_path / "ST-markov-out" / "live.png").stat().st_size > 1000
    live = json.loads((tmp_path / "ST-markov-out" / "live.json").read_text())
    assert live["transmissions"] == res["stats"].transmissions and live["latency_ms"]["controller"]["data"]["n"] > 0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper/states", "paper/deep-fade"])
@pytest.mark.parametrize("trig", ["ST-sdebb", "ST-markov", "ET", "periodic-40ms"])
def test_lockstep_every_trigger(tmp_path, name, trig):
    seconds = 3.8 if name == "paper/deep-fade" else 1.0  # through the fade at [3.0, 3.6) s
    res = _run(tmp_path, name, trig, seconds)
    _same_as_reference(res, _load(name, seconds), trig)


@pytest.mark.slow
def test_lockstep_other_path_and_alphad(tmp_path):
    res = _run(tmp_path, "paper/alphad-40", "ET", 1.5, path=3)
    _same_as_reference(res, _load("paper/alphad-40", 1.5), "ET", path=3)
