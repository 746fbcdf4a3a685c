"""vnsim live (issue 13): the packet format, the receive filter, lockstep = the simulator, bad traffic, shutdown."""

from __future__ import annotations

import json
import os
import socket
import struct
import subprocess
import sys
import time
import zlib

import numpy as np
import pytest

from vnsim.live import packets as pk

# one worker runs every live test: their node processes compile the live kernels (a cold cache), once
pytestmark = pytest.mark.xdist_group("live")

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
    (lambda d: _recrc(d[:2] + b"\x01" + d[3:-4]), "version"),  # version 1: no heartbeat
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
        np.testing.assert_array_equal(tx_live, tx_ref[:, :4])  # (t, R, U_before, saturated); then the link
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


# --- the receive filter: bad traffic is counted and dropped ---------------------------------------


class _Capture:
    def __init__(self):
        self.sent = []

    def sendto(self, data, addr):
        self.sent.append(pk.decode(data, 1))


CHANNEL = ("127.0.0.1", 9)


def _controller():
    from vnsim.live.controller import Controller

    scn = _load("paper/states", 1.0)
    node = Controller(scn, scn.triggers[1], 0, CHANNEL)
    node.attach(_Capture())
    return node


def _data(k, j, seq, bits=(1,), link=0, t=0.0):
    payload = pk.data_payload(t, 0, list(bits) if j else None)
    return pk.encode(pk.Type.DATA, j=j, Rbar=4, link=link, seq=seq, k=k, payload=payload)


def test_controller_filter_counts_and_drops():
    node = _controller()
    first = _data(0, 1, 1)
    for d in (first, first, _data(0, 2, 2, (0,)), _data(5, 1, 3), _data(0, 1, 4, link=9), b"junk", first[:-1] + b"\0"):
        node.datagram_received(d, CHANNEL)
    node.datagram_received(_data(0, 3, 6), ("127.0.0.1", 10))  # well formed, but not from the channel
    node.datagram_received(_data(0, 0, 1), CHANNEL)  # the channel's marker (its own sequence numbers)
    c = node.count
    assert c["dropped:duplicate"] == 1 and c["dropped:out_of_order"] == 1 and c["dropped:wrong_link"] == 1
    assert c["dropped:wrong_sender"] == 1
    assert c["malformed:length"] == 1 and c["malformed:crc"] == 1 and c["errors"] == 0
    ack, control = node.transport.sent
    assert ack.type is pk.Type.ACK and pk.read_ack(ack.payload) == 2  # packets 1 and 2 arrived
    xh, U = pk.read_control(control.payload, 1)
    assert U == pytest.approx(np.pi / 2 / 4)
    node.datagram_received(_data(0, 3, 5), CHANNEL)  # after the marker: stale
    assert node.count["dropped:stale"] == 1
    node.datagram_received(_data(0, 0, 2), CHANNEL)  # the marker again (a resend): answered from the record
    assert len(node.transport.sent) == 4 and pk.read_ack(node.transport.sent[2].payload) == 2


def test_decode_equals_box_update_with_the_true_value():
    from vnsim.codec.quantizer import BoxQuantizer, box_update, quantizer_params
    from vnsim.live import protocol
    from vnsim.live.compiled import compiled

    scn = _load("paper/states", 1.0)
    decode = compiled(protocol.decode_measurement, scn, scn.triggers[0], "node")  # what the controller runs
    qp, bounds = quantizer_params(BoxQuantizer()), np.array([[-np.inf, np.inf]])
    rng = np.random.default_rng(3)
    for _ in range(2000):
        xh0, U = rng.normal(), 10.0 ** rng.uniform(-9, 1)
        y = xh0 + U * rng.uniform(-1.2, 1.2)  # some outside the box (saturation)
        R = int(rng.integers(0, 5))
        bits = protocol.encode_measurement([y], [xh0], U, 4)
        a, b = np.array([xh0]), np.array([xh0])
        Ua, _ = box_update(np.array([y]), a, U, R, qp, bounds)
        Ub = decode(b, U, R, bits, qp, bounds, np.zeros(1))
        assert a[0] == b[0] and Ua == Ub


def test_compiled_cell_bits_equal_the_quantizers():
    """The vehicle's encoder (compiled) cuts the cell index of cell_index/packet_bits, saturated and
    non-finite values included."""
    from vnsim.codec.quantizer import cell_index
    from vnsim.live import protocol
    from vnsim.live.compiled import compiled

    scn = _load("paper/states", 1.0)
    cell_bits = compiled(protocol.cell_bits, scn, scn.triggers[0], "vehicle")
    rng = np.random.default_rng(5)
    out = np.zeros((4, 3), np.uint8)
    for n in range(3000):
        xh, U = rng.normal(size=3), 10.0 ** rng.uniform(-9, 1)
        y = xh + U * rng.uniform(-1.3, 1.3, size=3)
        if n % 50 == 0:
            y[n % 3] = (np.nan, np.inf, -np.inf)[n // 50 % 3]
        saturated = cell_bits(y, xh, U, 4, out)
        np.testing.assert_array_equal(out, protocol.encode_measurement(y, xh, U, 4))
        assert saturated == cell_index(y[None, :], xh[None, :], np.array([U]), 4)[1][0]


# --- bad traffic during a lockstep run ------------------------------------------------------------


def _fuzz_strategy():
    from hypothesis import strategies as st

    def valid(t, j, k, seq):
        return pk.encode(pk.Type(t), j=j, Rbar=4, seq=seq, k=k,
                         payload=pk.data_payload(0.0, 0, [1]) if t == 1 else b"\0" * {2: 1, 3: 16, 4: 28}[t])

    base = st.builds(valid, st.integers(1, 4), st.integers(0, 4), st.integers(0, 2**32 - 1),
                     st.integers(0, 2**32 - 1))
    flip = st.tuples(base, st.integers(0, 400), st.integers(0, 7)).map(
        lambda a: a[0][:a[1] % len(a[0])] + bytes([a[0][a[1] % len(a[0])] ^ (1 << a[2])]) + a[0][a[1] % len(a[0]) + 1:])
    cut = st.tuples(base, st.integers(0, 60)).map(lambda a: a[0][:a[1]])
    grow = st.tuples(base, st.binary(min_size=1, max_size=8)).map(lambda a: a[0] + a[1])
    resigned = st.tuples(base, st.integers(0, 27), st.integers(0, 255)).map(  # a header field changed, CRC valid
        lambda a: _recrc(a[0][:a[1]] + bytes([a[2]]) + a[0][a[1] + 1:-4]))
    other_link = st.tuples(base, st.integers(1, 0xFFFF)).map(
        lambda a: _recrc(a[0][:8] + struct.pack("<H", a[1]) + a[0][10:-4]))
    return st.one_of(st.binary(max_size=64), flip, cut, grow, resigned, other_link)


@pytest.mark.slow
def test_fuzz_during_lockstep_leaves_the_result_unchanged(tmp_path):
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import strategies as st

    pool = []

    @settings(max_examples=500, deadline=None, phases=[Phase.generate], database=None,
              suppress_health_check=list(HealthCheck))
    @given(st.lists(_fuzz_strategy(), min_size=20, max_size=40))
    def generate(datagrams):
        pool.extend(datagrams)

    while len(pool) < 10_000:  # drawn before the run, fired during it (drawing is slower than the run)
        generate()
    sent = {"n": 0, "during": None}

    def fire(ports):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for i in range(0, len(pool), 25):
            for d in pool[i:i + 25]:
                for port in ports.values():
                    s.sendto(d, ("127.0.0.1", port))
            sent["n"] += len(pool[i:i + 25])
            time.sleep(0.003)  # a burst, then room for the run's own datagrams
        s.close()

    # the compiled vehicle runs 3 s in lockstep in a fraction of the ~1.5 s the firing takes; 40 ms of
    # channel latency each way on ST-markov's ~50 transmissions make the run last ~4 s, so every datagram
    # is fired while it goes (and show that extra latency leaves the result unchanged)
    res = _run(tmp_path, "paper/states", "ST-markov", 3.0, on_started=fire, latency_ms=40.0)
    assert sent["n"] >= 10_000
    _same_as_reference(res, _load("paper/states", 3.0), "ST-markov")
    counts = res["live"]["datagrams"]
    for node in ("vehicle", "channel", "controller"):
        bad = sum(v for k, v in counts[node].items() if k.startswith(("malformed:", "dropped:")))
        assert counts[node].get("errors", 0) == 0
        # the vehicle counts only while it runs: so the run was going while the datagrams came; a few
        # may be lost in the kernel (a full socket buffer), none may crash a node
        assert bad >= 0.5 * sent["n"], (node, bad, sent["n"])


# --- clean shutdown -------------------------------------------------------------------------------


def _node_pids(marker: str):
    pids = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                cmd = open(f"/proc/{d}/cmdline", "rb").read().split(b"\0")
            except OSError:
                continue
            if b"live-node" in cmd and marker.encode() in cmd:
                pids.append(int(d))
    return pids


def _port_free(port):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(("127.0.0.1", port))
        return True
    except OSError:
        return False
    finally:
        s.close()


@pytest.mark.slow
def test_interrupt_stops_every_node_and_frees_the_ports(tmp_path):
    from vnsim.live.launcher import run_live

    seen = {}

    def interrupt(ports):
        seen["ports"], seen["pids"] = ports, _node_pids("4242")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_live("paper/states", "ET", tmp_path / "out", seconds=5.0, lockstep=True, path=4242, on_started=interrupt)
    assert len(seen["pids"]) == 3
    assert _node_pids("4242") == []
    assert all(_port_free(p) for p in seen["ports"].values())
    assert not (tmp_path / "out" / "summary.json").exists()


@pytest.mark.slow
def test_sigterm_to_the_command(tmp_path):
    import signal

    p = subprocess.Popen([sys.executable, "-m", "vnsim", "live", "paper/states", "--trigger", "ET", "--out",
                          str(tmp_path / "o"), "--seconds", "10", "--path", "4343", "--speed", "1"],
                         stderr=subprocess.PIPE)
    t0 = time.monotonic()
    while len(_node_pids("4343")) < 3 and time.monotonic() - t0 < 60:
        time.sleep(0.1)
    time.sleep(0.5)
    assert len(_node_pids("4343")) == 3
    p.send_signal(signal.SIGTERM)
    assert p.wait(30) == 143
    assert _node_pids("4343") == []
    assert not (tmp_path / "o" / "summary.json").exists()
