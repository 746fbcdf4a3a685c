"""One node of ``vnsim live`` as a program (``vnsim live-node ROLE``): its socket, heartbeat, signals, loop.

:func:`main_node` opens (or inherits, ``--fd``) the node's UDP socket, starts its
heartbeats (:class:`~vnsim.live.heartbeat.Beacon`, before anything is compiled) and runs
the role: the vehicle's path (:func:`vnsim.live.vehicle.run_vehicle`), or the channel
emulator or the controller in :func:`serve` until SIGTERM or SIGINT, until the vehicle
says it is done, or until a peer is lost (:class:`~vnsim.live.heartbeat.PeerLost`,
raised to the caller: the command prints it as its one line, exit status 3).

What a node writes is typed, so the launcher reads it without running code from it: the
channel and the controller their counters as JSON (:func:`write_stats_json`), the vehicle its
statistics as a sweep fragment (:func:`vnsim.experiments.sweep.write_fragment`: ``.npz``,
``allow_pickle=False``, SHA-256) and its live record as JSON (:func:`write_vehicle`,
:func:`read_vehicle` checks both).
"""

from __future__ import annotations

import gc
import json
import os
import signal
import socket
from pathlib import Path

from vnsim.atomic import atomic_write
from vnsim.live.channel_node import ChannelNode
from vnsim.live.controller import Controller
from vnsim.live.heartbeat import FIRST_S, Beacon, PeerLost
from vnsim.live.node import RCVBUF, Node, no_gc, resolve_address

def open_socket(bind=None, fd=None) -> socket.socket:
    if fd is not None:
        s = socket.socket(fileno=fd)
    else:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(bind)
    try:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF)
    except OSError:
        pass
    s.setblocking(False)
    return s


class _Stop(BaseException):
    """SIGTERM or SIGINT reached a node (a BaseException: no handler counts it as bad traffic)."""


def write_stats_json(path, doc) -> None:
    """``doc`` as JSON at ``path``, whole or not at all (a temporary name, then a rename), with SIGTERM
    and SIGINT ignored meanwhile: the launcher's SIGTERM after the node ended its loop by itself
    must not cut the file."""
    text = json.dumps(doc)
    atomic_write(Path(path), lambda p: p.write_text(text), hold_signals=True)


def serve(node: Node, sock: socket.socket, stats_path=None, ready_path=None, first_s: float = FIRST_S):
    """Run ``node`` until SIGTERM or SIGINT, or until the vehicle left (:attr:`Node.finished`); then
    write its counters to ``stats_path`` (JSON). A lost peer (:class:`PeerLost`) is raised after the
    counters are written."""

    def stop(signum, frame):
        raise _Stop

    old = {sig: signal.signal(sig, stop) for sig in (signal.SIGTERM, signal.SIGINT)}
    node.attach(sock)
    no_gc()
    lost = None
    try:
        if ready_path:
            with open(ready_path, "w") as f:
                f.write("ready\n")
        node.watch(first_s)
        while not node.finished:
            node.poll()
    except _Stop:
        pass
    except PeerLost as exc:
        lost = exc
    finally:
        gc.enable()
        for sig, h in old.items():
            signal.signal(sig, h)
    if node.beacon is not None:
        node.beacon.stop()
    sock.close()
    if stats_path:
        write_stats_json(stats_path, node.stats())
    if lost is not None:
        raise lost


#: the vehicle's live record (:func:`vnsim.live.vehicle.run_vehicle`): key → the types its value may have
VEHICLE_RECORD = {
    "wall_s": (float,), "setup_s": (float,), "steps": (int,), "deadline_misses": (int,), "late_s": (list,),
    "miss_steps": (list,), "tx_steps": (list,), "round_trip_s": (list,), "setup_round_trip_s": (list,),
    "desync": (int,), "tx": (list,), "traj": (list,), "state_names": (list,), "n_state": (int,), "node": (dict,),
}
VEHICLE_FORMAT = "vnsim-live-vehicle-1"


def _vehicle_task(name: str, trigger_name: str, path: int):
    from vnsim.experiments import sweep

    return sweep.Task(key=name, trigger=trigger_name, start=int(path), stop=int(path) + 1, data={}, engine="live")


def write_vehicle(out_path, trigger_name: str, path: int, stats, live: dict, seconds: float) -> None:
    """The vehicle's result: ``out_path`` (JSON: :data:`VEHICLE_FORMAT`, the live record) and its
    statistics as the fragment ``fragments/<stem>.npz`` beside it (typed, SHA-256)."""
    from vnsim.experiments import sweep

    out_path = Path(out_path)
    task = _vehicle_task(out_path.stem, trigger_name, path)
    (out_path.parent / "fragments").mkdir(exist_ok=True)
    sweep.write_fragment(out_path.parent, task,
                         sweep.TaskResult(task.key, stats, float(seconds), f"{socket.gethostname()}:{os.getpid()}"))
    write_stats_json(out_path, {"format": VEHICLE_FORMAT, "trigger": trigger_name, "path": int(path), "live": live})


def check_counters(doc, where: str) -> dict:
    """``doc`` if it has the shape of :meth:`Node.stats` (role, counts: name → int, latency_ns: type →
    list of ints, and the roles' own integer totals), else ``ValueError`` naming ``where``."""
    ints = (int,)
    ok = (isinstance(doc, dict) and {"role", "counts", "latency_ns"} <= set(doc)
          and set(doc) <= {"role", "counts", "latency_ns", "fate_mismatch", "transmissions"}
          and isinstance(doc["role"], str) and isinstance(doc["counts"], dict) and isinstance(doc["latency_ns"], dict)
          and all(isinstance(k, str) and isinstance(v, ints) for k, v in doc["counts"].items())
          and all(isinstance(k, str) and isinstance(v, list) and all(isinstance(x, ints) for x in v)
                  for k, v in doc["latency_ns"].items())
          and all(isinstance(doc[k], ints) for k in ("fate_mismatch", "transmissions") if k in doc))
    if not ok:
        raise ValueError(f"{where}: not a node's counters")
    return doc


def read_counters(path) -> dict:
    """The counters a channel or controller wrote (:func:`serve`), checked (``ValueError`` if not)."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path.name}: not readable as JSON ({exc})") from None
    return check_counters(doc, path.name)


def read_vehicle(out_path, trigger_name: str, path: int):
    """``(stats, live)`` as :func:`write_vehicle` wrote them; ``ValueError`` naming what is wrong
    (missing, damaged, another run's, a key or a type not of the record)."""
    from vnsim.experiments import sweep

    out_path = Path(out_path)
    try:
        doc = json.loads(out_path.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"{out_path.name}: not readable as JSON ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != VEHICLE_FORMAT:
        raise ValueError(f"{out_path.name}: not a {VEHICLE_FORMAT} document")
    if doc.get("trigger") != trigger_name or doc.get("path") != int(path):
        raise ValueError(f"{out_path.name}: the record of another run")
    live = doc.get("live")
    if not isinstance(live, dict) or set(live) != set(VEHICLE_RECORD):
        got = sorted(live) if isinstance(live, dict) else type(live).__name__
        raise ValueError(f"{out_path.name}: live record keys {got}, expected {sorted(VEHICLE_RECORD)}")
    for key, types in VEHICLE_RECORD.items():
        if not isinstance(live[key], types) or isinstance(live[key], bool):
            raise ValueError(f"{out_path.name}: live.{key} is a {type(live[key]).__name__}")
    check_counters(live["node"], f"{out_path.name}: live.node")
    frag = sweep.read_fragment(out_path.parent, _vehicle_task(out_path.stem, trigger_name, path))
    if frag is None:
        raise ValueError(f"fragments/{out_path.stem}.npz: missing, damaged or of another run")
    return frag["stats"], live


def main_node(role, scn, trigger, path, bind, fd, peers, out_path=None, ready_path=None, lockstep=True, speed=1.0,
              latency_ms=0.0, jitter_ms=0.0, rt_priority=0, first_s: float = FIRST_S):
    """One node as a program (``vnsim live-node``); ``peers`` maps role → ``(host, port)``.

    ``first_s``: seconds to wait for each peer's first heartbeat once the node's loop runs
    (``--peer-wait``). Raises :class:`~vnsim.live.heartbeat.PeerLost` when a peer is lost.

    ``rt_priority`` > 0: the node runs with SCHED_FIFO at that priority (Linux; root or
    CAP_SYS_NICE): a woken node then runs at once instead of sharing a CPU with what else runs
    there. The nodes sleep but for the microseconds a step or a datagram takes, and the kernel
    keeps 5 % of each second for other tasks (``sched_rt_runtime_us``).
    """
    if role not in ("vehicle", "channel", "controller"):
        raise ValueError(f"role: unknown value {role!r}; allowed: 'vehicle', 'channel', 'controller'")
    sock = open_socket(bind, fd)
    if rt_priority:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(rt_priority)))
    beacon = Beacon(sock, role, int(path), int(scn.quantizer.packets),
                    {r: resolve_address(a) for r, a in peers.items() if r != role}).start()  # alive while compiling
    if role == "vehicle":
        from vnsim.live.vehicle import run_vehicle

        if ready_path:
            with open(ready_path, "w") as f:
                f.write("ready\n")
        stats, live = run_vehicle(scn, trigger, path, sock, peers["channel"], lockstep, speed,
                                  controller=peers["controller"], beacon=beacon, first_s=first_s)
        if out_path:
            write_vehicle(out_path, trigger.name, path, stats, live, live["wall_s"])
        beacon.stop(bye=True)  # the channel and the controller end now, not when they miss the heartbeats
        sock.close()
        return stats, live
    if role == "channel":
        node = ChannelNode(scn, trigger, path, peers["vehicle"], peers["controller"], latency_ms, jitter_ms,
                           jitter_seed=int(scn.seed))
    else:
        node = Controller(scn, trigger, path, peers["channel"], peers["vehicle"])
    node.beacon = beacon
    serve(node, sock, out_path, ready_path, first_s)
    return None
