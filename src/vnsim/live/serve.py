"""One node of ``vnsim live`` as a program (``vnsim live-node ROLE``): its socket, signals and loop.

:func:`main_node` opens (or inherits, ``--fd``) the node's UDP socket and runs the role:
the vehicle's path (:func:`vnsim.live.vehicle.run_vehicle`), or the channel emulator or
the controller in :func:`serve` until SIGTERM or SIGINT, which then write their counters.
"""

from __future__ import annotations

import json
import os
import pickle
import signal
import socket

from vnsim.live.channel_node import ChannelNode
from vnsim.live.controller import Controller
from vnsim.live.node import RCVBUF, Node, no_gc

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


def serve(node: Node, sock: socket.socket, stats_path=None, ready_path=None):
    """Run ``node`` until SIGTERM or SIGINT; then write its counters to ``stats_path`` (JSON)."""

    def stop(signum, frame):
        raise _Stop

    old = {sig: signal.signal(sig, stop) for sig in (signal.SIGTERM, signal.SIGINT)}
    node.attach(sock)
    no_gc()
    try:
        if ready_path:
            with open(ready_path, "w") as f:
                f.write("ready\n")
        while True:
            node.poll()
    except _Stop:
        pass
    finally:
        gc.enable()
        for sig, h in old.items():
            signal.signal(sig, h)
        sock.close()
    if stats_path:
        with open(stats_path, "w") as f:
            json.dump(node.stats(), f)


def main_node(role, scn, trigger, path, bind, fd, peers, out_path=None, ready_path=None, lockstep=True, speed=1.0,
              latency_ms=0.0, jitter_ms=0.0, rt_priority=0):
    """One node as a program (``vnsim live-node``); ``peers`` maps role → ``(host, port)``.

    ``rt_priority`` > 0: the node runs with SCHED_FIFO at that priority (Linux; root or
    CAP_SYS_NICE): a woken node then runs at once instead of sharing a CPU with what else runs
    there. The nodes sleep but for the microseconds a step or a datagram takes, and the kernel
    keeps 5 % of each second for other tasks (``sched_rt_runtime_us``).
    """
    sock = open_socket(bind, fd)
    if rt_priority:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(rt_priority)))
    if role == "vehicle":
        from vnsim.live.vehicle import run_vehicle

        if ready_path:
            with open(ready_path, "w") as f:
                f.write("ready\n")
        stats, live = run_vehicle(scn, trigger, path, sock, peers["channel"], lockstep, speed)
        if out_path:
            with open(out_path, "wb") as f:
                pickle.dump({"stats": stats, "live": live}, f)
        return stats, live
    if role == "channel":
        node = ChannelNode(scn, trigger, path, peers["vehicle"], peers["controller"], latency_ms, jitter_ms,
                       jitter_seed=int(scn.seed))
    elif role == "controller":
        node = Controller(scn, trigger, path, peers["channel"])
    else:
        raise ValueError(f"role: unknown value {role!r}; allowed: 'vehicle', 'channel', 'controller'")
    serve(node, sock, out_path, ready_path)
    return None
