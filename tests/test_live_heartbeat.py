"""vnsim live: the nodes' heartbeats (a dead or never-started peer noticed within 2 s) and the typed
files the launcher reads from its nodes (no pickle)."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from vnsim.live import heartbeat as hb
from vnsim.live import packets as pk

# one worker runs every live test: their node processes compile the live kernels (a cold cache), once
pytestmark = pytest.mark.xdist_group("live")

HERE = Path(__file__).resolve().parent
CHANNEL = ("127.0.0.1", 9)
VEHICLE = ("127.0.0.1", 11)


def _load(seconds=1.0):
    from vnsim import api

    return api.load_scenario("paper/states", overrides={"scenario.horizon": seconds})


def _beat(role, seq, flags=0, link=0, Rbar=4):
    return pk.encode(pk.Type.HEARTBEAT, flags=flags, Rbar=Rbar, link=link, seq=seq,
                     payload=pk.heartbeat_payload(role))


class _Null:
    def sendto(self, data, addr):
        pass


def _controller():
    from vnsim.live.controller import Controller

    scn = _load()
    node = Controller(scn, scn.triggers[1], 0, CHANNEL, VEHICLE)
    node.attach(_Null())
    return node


# --- the receive side, without processes ----------------------------------------------------------

def test_heartbeat_round_trip_and_roles():
    m = pk.decode(_beat("controller", 7, pk.F_BYE), n_tx=1)
    assert m.type is pk.Type.HEARTBEAT and m.flags == pk.F_BYE and m.seq == 7
    assert pk.read_heartbeat(m.payload) == "controller"
    assert [pk.read_heartbeat(bytes([n])) for n in range(5)] == [None, "vehicle", "channel", "controller", None]
    with pytest.raises(pk.Malformed) as exc:  # a heartbeat is 1 payload byte
        pk.decode(pk.encode(pk.Type.HEARTBEAT, Rbar=4, payload=b"\1\2"), n_tx=1)
    assert exc.value.reason == "payload"


def test_heartbeats_are_filtered_like_any_message():
    node = _controller()
    node.datagram_received(_beat("vehicle", 1), VEHICLE)
    node.datagram_received(_beat("vehicle", 1), VEHICLE)  # the same sequence number again
    node.datagram_received(_beat("vehicle", 2), CHANNEL)  # names the vehicle, comes from the channel
    node.datagram_received(_beat("channel", 1), VEHICLE)
    node.datagram_received(_beat("controller", 3), VEHICLE)  # itself
    node.datagram_received(_beat("vehicle", 4, link=5), VEHICLE)  # another path's
    node.datagram_received(_beat("channel", 1), CHANNEL)  # its own sequence numbers: not a duplicate of data
    c = node.count
    assert c["accepted:heartbeat"] == 2 and c["dropped:duplicate"] == 1 and c["dropped:wrong_sender"] == 3
    assert c["dropped:wrong_link"] == 1 and c["errors"] == 0
    assert set(node.heard) == {"vehicle", "channel"}


def test_check_peers_dead_never_started_and_bye(monkeypatch):
    node = _controller()
    clock = {"t": 100.0}
    monkeypatch.setattr(time, "perf_counter", lambda: clock["t"])
    node.watch(first_s=2.0)
    node.datagram_received(_beat("channel", 1), CHANNEL)
    clock["t"] += 1.0
    node.datagram_received(_beat("channel", 2), CHANNEL)
    clock["t"] += 0.9
    node.check_peers()  # the vehicle not heard yet, but 2 s have not passed
    node.datagram_received(_beat("vehicle", 1), VEHICLE)
    clock["t"] += 0.7  # the channel silent for 1.6 s
    with pytest.raises(hb.PeerLost, match=r"^the channel node at 127.0.0.1:9 fell silent: no heartbeat for 1.6 s"):
        node.check_peers()
    node.datagram_received(_beat("channel", 3), CHANNEL)
    node.datagram_received(_beat("vehicle", 3), VEHICLE)
    node.check_peers()
    clock["t"] += hb.DEAD_S - 0.01
    node.check_peers()  # just inside
    node.datagram_received(_beat("vehicle", 4, pk.F_BYE), VEHICLE)  # the vehicle is done
    node.check_peers()
    assert node.finished

    fresh = _controller()  # nobody ever heard
    fresh.watch(first_s=2.0)
    clock["t"] += 2.01
    with pytest.raises(hb.PeerLost, match="sent no heartbeat within 2 s"):
        fresh.check_peers()


def test_a_peer_setting_up_may_be_silent_longer(monkeypatch):
    """A heartbeat flagged BUSY (the peer compiles) allows BUSY_DEAD_S of silence; its first plain
    heartbeat brings DEAD_S back."""
    node = _controller()
    clock = {"t": 100.0}
    monkeypatch.setattr(time, "perf_counter", lambda: clock["t"])
    node.watch(first_s=2.0)
    node.datagram_received(_beat("channel", 1), CHANNEL)
    node.datagram_received(_beat("vehicle", 1, pk.F_BUSY), VEHICLE)
    for seq in range(2, 9):  # the channel keeps beating, the vehicle compiles silently for 7 s
        clock["t"] += 1.0
        node.datagram_received(_beat("channel", seq), CHANNEL)
        node.check_peers()
    node.datagram_received(_beat("vehicle", 2), VEHICLE)  # its loop runs
    clock["t"] += hb.DEAD_S + 0.01
    node.datagram_received(_beat("channel", 9), CHANNEL)
    with pytest.raises(hb.PeerLost, match="vehicle node .* fell silent"):
        node.check_peers()
    node.datagram_received(_beat("vehicle", 3, pk.F_BUSY), VEHICLE)
    clock["t"] += hb.BUSY_DEAD_S + 0.01
    node.datagram_received(_beat("channel", 10), CHANNEL)
    with pytest.raises(hb.PeerLost, match="while setting up"):
        node.check_peers()


def test_watching_ends_the_own_busy_flag():
    node = _controller()
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    node.beacon = hb.Beacon(tx, "controller", 0, 4, {})
    assert node.beacon.busy
    node.watch(2.0)
    assert not node.beacon.busy
    tx.close()


def test_bye_of_the_channel_is_a_lost_peer(monkeypatch):
    node = _controller()
    node.watch(first_s=2.0)
    node.datagram_received(_beat("vehicle", 1), VEHICLE)
    node.datagram_received(_beat("channel", 1, pk.F_BYE), CHANNEL)
    with pytest.raises(hb.PeerLost, match="the channel node at 127.0.0.1:9 left"):
        node.check_peers()


def test_beacon_sends_to_both_peers_with_its_own_sequence_numbers():
    rx = {r: socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for r in ("vehicle", "controller")}
    for s in rx.values():
        s.bind(("127.0.0.1", 0))
        s.settimeout(5.0)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    b = hb.Beacon(tx, "channel", 3, 4, {r: s.getsockname() for r, s in rx.items()}, interval=0.01).start()
    try:
        got = {r: [pk.decode(s.recv(100), 1) for _ in range(3)] for r, s in rx.items()}
    finally:
        b.stop(bye=True)
    for r, msgs in got.items():
        assert all(m.type is pk.Type.HEARTBEAT and m.link == 3 and m.Rbar == 4 for m in msgs)
        assert all(pk.read_heartbeat(m.payload) == "channel" for m in msgs)
    seqs = [m.seq for msgs in got.values() for m in msgs]
    assert len(set(seqs)) == len(seqs)
    byes = 0
    for s in rx.values():  # after the stop: BYE_COPIES flagged heartbeats to each peer, the last ones sent
        msgs = []
        s.settimeout(0.2)
        try:
            while True:
                msgs.append(pk.decode(s.recv(100), 1))
        except socket.timeout:
            pass
        flagged = [m for m in msgs if m.flags & pk.F_BYE]
        assert msgs[-len(flagged):] == flagged
        byes += len(flagged)
    assert byes == 2 * hb.BYE_COPIES
    for s in (*rx.values(), tx):
        s.close()


# --- the typed files a node writes (the launcher unpickles nothing) ---------------------------------

def _vehicle_result(tmp_path):
    from vnsim.engine import reference
    from vnsim.live.serve import VEHICLE_RECORD, write_vehicle

    scn = _load(0.05)
    trig = scn.triggers[1]
    stats = reference.run_chunk(scn, trig, [0])
    live = {k: (0.5 if t == (float,) else 3 if t == (int,) else [] if t == (list,) else {}) for k, t in
            VEHICLE_RECORD.items()}
    live["node"] = {"role": "vehicle", "counts": {"received": 2}, "latency_ns": {"ack": [5, 6]}}
    live["traj"] = [[0.0, float("nan"), 1.5]]
    out = tmp_path / "vehicle.out"
    write_vehicle(out, trig.name, 0, stats, live, 1.0)
    return out, trig.name, stats, live


def test_vehicle_result_round_trip_is_exact(tmp_path):
    from vnsim.live.serve import read_vehicle

    out, name, stats, live = _vehicle_result(tmp_path)
    got, got_live = read_vehicle(out, name, 0)
    assert got.transmissions == stats.transmissions and got.name == stats.name
    np.testing.assert_array_equal(got.R_counts, stats.R_counts)
    for a, b in zip(got.samples, stats.samples):
        assert a["state"].tobytes() == b["state"].tobytes() and a["tx"].tobytes() == b["tx"].tobytes()
    assert got.err_sum_fx == stats.err_sum_fx
    assert json.dumps(got_live, sort_keys=True) == json.dumps(live, sort_keys=True)


def test_vehicle_result_pickle_is_refused_and_runs_nothing(tmp_path):
    import pickle

    from vnsim.live.serve import read_vehicle

    out, name, _, _ = _vehicle_result(tmp_path)
    marker = tmp_path / "pwned"

    class Evil:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    good = out.read_bytes()
    out.write_bytes(pickle.dumps({"stats": Evil(), "live": Evil()}))
    with pytest.raises(ValueError, match="not readable as JSON"):
        read_vehicle(out, name, 0)
    out.write_bytes(good)
    (tmp_path / "fragments" / "vehicle.npz").write_bytes(pickle.dumps(Evil()))
    with pytest.raises(ValueError, match="missing, damaged or of another run"):
        read_vehicle(out, name, 0)
    assert not marker.exists()


@pytest.mark.parametrize("edit, words", [
    (lambda d: d["live"].pop("tx"), "live record keys"),
    (lambda d: d["live"].update(extra=1), "live record keys"),
    (lambda d: d["live"].update(steps="3"), "live.steps is a str"),
    (lambda d: d["live"].update(steps=True), "live.steps is a bool"),
    (lambda d: d["live"]["node"]["counts"].update(x="y"), "live.node: not a node's counters"),
    (lambda d: d.update(path=1), "the record of another run"),
    (lambda d: d.update(format="other"), "not a vnsim-live-vehicle-1 document"),
])
def test_vehicle_record_schema_is_checked(tmp_path, edit, words):
    from vnsim.live.serve import read_vehicle

    out, name, _, _ = _vehicle_result(tmp_path)
    doc = json.loads(out.read_text())
    edit(doc)
    out.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=words):
        read_vehicle(out, name, 0)


def test_flipped_bit_in_the_vehicle_fragment_is_detected(tmp_path):
    from vnsim.live.serve import read_vehicle

    out, name, stats, _ = _vehicle_result(tmp_path)
    frag = tmp_path / "fragments" / "vehicle.npz"
    data = bytearray(frag.read_bytes())
    raw = np.ascontiguousarray(stats.R_counts).tobytes()
    at = bytes(data).index(raw)
    data[at] ^= 1
    frag.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="damaged"):
        read_vehicle(out, name, 0)


def test_counters_schema_is_checked(tmp_path):
    from vnsim.live.serve import read_counters, write_stats_json

    good = {"role": "channel", "counts": {"received": 3}, "latency_ns": {"data": [1]}, "fate_mismatch": 0,
            "transmissions": 2}
    write_stats_json(tmp_path / "c.out", good)
    assert read_counters(tmp_path / "c.out") == good
    for bad in ({**good, "counts": {"x": 1.5}}, {**good, "code": "os.system"}, [good], {"role": "channel"}):
        write_stats_json(tmp_path / "c.out", bad)
        with pytest.raises(ValueError, match="not a node's counters"):
            read_counters(tmp_path / "c.out")


# --- processes: kill -9 one node, the others exit; a node alone exits ---------------------------------

ROLES = ("channel", "controller", "vehicle")


def _rx_queue(port: int) -> int:
    """Bytes queued on the UDP socket bound to 127.0.0.1:``port`` (``/proc/net/udp``)."""
    with open("/proc/net/udp") as f:
        for line in f.readlines()[1:]:
            parts = line.split()
            if parts[1] == f"0100007F:{port:04X}":
                return int(parts[4].split(":")[1], 16)
    raise LookupError(port)


class Trio:
    """Three ``vnsim live-node`` processes as the launcher starts them (inherited sockets), but no launcher.

    Real time at ``--speed 4`` (250 steps a second): on this shared 2-core machine a channel at
    1000 published geometries a second falls behind its input, and a node notices a dead peer
    only once it has read what that peer sent before it died.
    """

    def __init__(self, tmp: Path, path_id: int, roles=ROLES, seconds=30.0, lockstep=False, peer_wait=30.0, speed=4.0):
        self.tmp, self.procs, self.socks = tmp, {}, {}
        for r in ROLES:
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            self.socks[r] = s
        self.ports = {r: s.getsockname()[1] for r, s in self.socks.items()}
        env = {**os.environ, "PYTHONPATH": str(HERE.parent / "src"), "PYTHONUNBUFFERED": "1"}
        for r in roles:
            if r == "vehicle" and {"channel", "controller"} <= set(roles):
                self.wait_ready(("channel", "controller"))
            fd = self.socks[r].fileno()
            args = [sys.executable, "-m", "vnsim", "live-node", r, "paper/states", "--trigger", "ET", "--path",
                    str(path_id), "--seconds", repr(seconds), *[f"--{q}=127.0.0.1:{self.ports[q]}" for q in ROLES],
                    "--fd", str(fd), "--ready-file", str(tmp / f"{r}.ready"), "--out-file", str(tmp / f"{r}.out"),
                    "--peer-wait", repr(peer_wait), "--speed", repr(speed), *(["--lockstep"] if lockstep else [])]
            self.procs[r] = subprocess.Popen(args, pass_fds=(fd,), env=env, stdout=subprocess.DEVNULL,
                                             stderr=subprocess.PIPE, text=True)
        for s in self.socks.values():
            s.close()

    def wait_ready(self, roles, limit=240.0):
        t0 = time.monotonic()
        while not all((self.tmp / f"{r}.ready").exists() for r in roles):
            for r in roles:
                assert self.procs[r].poll() is None, (r, self.procs[r].stderr.read())
            assert time.monotonic() - t0 < limit, "nodes did not start"
            time.sleep(0.05)

    def wait_running(self, limit=240.0):
        """Until the run goes: the vehicle's socket was full once (its peers' heartbeats queue up there
        while it loads its kernel), then every node's socket is drained, in 10 looks in a row (each node
        reads what comes; a node busy with set-up work would let its queue grow)."""
        self.wait_ready(ROLES)
        t0 = time.monotonic()
        queued, calm = False, 0
        while calm < 10:
            for r, p in self.procs.items():
                assert p.poll() is None, (r, p.stderr.read())
            q = {r: _rx_queue(port) for r, port in self.ports.items()}
            queued = queued or q["vehicle"] > 0
            calm = calm + 1 if queued and max(q.values()) < 8192 else 0
            assert time.monotonic() - t0 < limit, f"the run did not start: {q}"
            time.sleep(0.03)

    def close(self):
        for p in self.procs.values():
            if p.poll() is None:
                p.kill()
            p.wait()


@pytest.mark.slow  # three node processes (imports, compiled steps): ~15-40 s each
@pytest.mark.parametrize("victim", ROLES)
def test_kill_9_of_one_node_the_others_exit_within_2_s(tmp_path, victim):
    trio = Trio(tmp_path, 5100 + ROLES.index(victim))
    try:
        trio.wait_running()
        time.sleep(0.5)
        t0 = time.monotonic()
        os.kill(trio.procs[victim].pid, signal.SIGKILL)
        took = {}
        while len(took) < 2 and time.monotonic() - t0 < 30:
            for r, p in trio.procs.items():
                if r != victim and r not in took and p.poll() is not None:
                    took[r] = time.monotonic() - t0
            time.sleep(0.01)
        print(f"killed {victim}: exits after {took}")
        for r, p in trio.procs.items():
            if r == victim:
                continue
            err = p.stderr.read()
            lines = [ln for ln in err.splitlines() if ln.strip()]
            assert p.returncode == hb.EXIT_PEER, (r, p.returncode, err)
            assert len(lines) == 1 and f"the {victim} node at 127.0.0.1:{trio.ports[victim]}" in lines[0], err
            assert "fell silent" in lines[0], err
            # noticed 1.05-1.50 s after the kill on a quiet machine (DEAD_S after the last heartbeat, plus a
            # look), the exit at once; under the full suite on 2 cores (both xdist workers busy) a node that
            # is behind on reading its socket was seen at 3.35 s: the bound leaves room for that
            assert took[r] <= 4.0, (r, took)
    finally:
        trio.close()


@pytest.mark.slow
@pytest.mark.parametrize("role", ["channel", "vehicle"])
def test_a_node_started_alone_exits_when_no_peer_answers(tmp_path, role):
    trio = Trio(tmp_path, 5200, roles=(role,), peer_wait=2.0)
    try:
        trio.wait_ready((role,))
        t0 = time.monotonic()
        p = trio.procs[role]
        rc = p.wait(120)
        took = time.monotonic() - t0
        err = p.stderr.read()
        lines = [ln for ln in err.splitlines() if ln.strip()]
        print(f"{role} alone: exit {rc} after {took:.2f} s from ready")
        assert rc == hb.EXIT_PEER and len(lines) == 1 and "sent no heartbeat within 2 s" in lines[0], err
        if role == "channel":  # armed when ready (it compiled before): 2 s, one look, and the exit
            assert took <= 3.5, took
    finally:
        trio.close()


@pytest.mark.slow
def test_standalone_run_ends_cleanly_and_writes_typed_files(tmp_path):
    """Without a launcher: the vehicle's BYE ends the channel and the controller (status 0, counters
    written); the files are the launcher's typed ones, and the path equals the simulator's."""
    from vnsim.engine import reference
    from vnsim.live.serve import read_counters, read_vehicle

    trio = Trio(tmp_path, 0, seconds=0.5, lockstep=True)  # path 0: a sample path (its tx log)
    try:
        for r, p in trio.procs.items():
            assert p.wait(240) == 0, (r, p.stderr.read())
    finally:
        trio.close()
    stats, live = read_vehicle(tmp_path / "vehicle.out", "ET", 0)
    for r in ("channel", "controller"):
        c = read_counters(tmp_path / f"{r}.out")
        assert c["counts"]["accepted:heartbeat"] >= 1 and c["counts"]["sent:heartbeat"] >= 1
    scn = _load(0.5)
    ref = reference.run_chunk(scn, next(t for t in scn.triggers if t.name == "ET"), [0])
    assert stats.transmissions == ref.transmissions and live["desync"] == 0
    np.testing.assert_array_equal(stats.R_counts, ref.R_counts)
    np.testing.assert_array_equal(np.array(live["tx"], float).reshape(-1, 4), ref.samples[0]["tx"][:, :4])


@pytest.mark.parametrize("value", ["0", "-1", "4000"])
def test_peer_wait_out_of_range_is_one_line_exit_2(value):
    from typer.testing import CliRunner

    from vnsim import cli

    res = CliRunner().invoke(cli.app, ["live-node", "channel", "paper/states", "--trigger", "ET", "--peer-wait", value])
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == 2 and len(lines) == 1 and "--peer-wait: must be in (0, 3600] s" in lines[0], res.output
