"""The three programs of ``vnsim live``: vehicle, channel emulator, controller (UDP).

Every node owns one UDP socket and a :class:`Node` receive filter: a datagram that fails
:func:`vnsim.live.packets.decode` (length, CRC, magic, version, type, payload), names
another link, does not come from the address of the node its type comes from (wrong
sender: a well-formed message from anywhere else), repeats a sequence number already seen
from its sender (duplicate), belongs to a transmission already closed (stale) or to one
not open yet (out of order) is counted and dropped; a handler that raises is counted too
(``errors``). No datagram stops a node.

* :class:`Channel` decides each data packet with the scenario's channel block
  (:func:`vnsim.live.protocol.packet_fates`: the same ``deliver``, the same draws
  ``(seed, path, STREAM_CHANNEL, k (R̄+1) + q)``), forwards the packets that survive to
  the controller and, after the R̄-th slot, the end-of-transmission marker (data ``j = 0``);
  it forwards acknowledgements and control messages to the vehicle without loss. Optional
  extra latency and jitter (``--latency-ms``, ``--jitter-ms``) delay forwarded datagrams.
* :class:`Controller` predicts ``x̂``, decodes the received prefix at each marker, and
  sends the ACK (``R_k``) and the control message (``x̂(t_k^+)``, ``U(t_k^+)``).
* the vehicle (:mod:`vnsim.live.vehicle`) runs the fast engine's loop for one path with
  the transmission's channel step over the network and the wall clock at each grid point.

Each node is one thread with one loop, :meth:`Node.poll`: :func:`select.select` on its
socket (microsecond timeouts, no spinning), every queued datagram read at each wake-up,
the channel's delayed forwards on a timer heap. Not :mod:`asyncio`: on the 2-core VM this
was measured on, a relay chain of the same shape (5 datagrams out, 2 back through a middle
node) took 0.3–0.55 ms per round trip with asyncio datagram endpoints (one loop iteration
and a 256 KiB receive buffer per datagram) and 0.17–0.2 ms with this loop, and a
transmission's round trip has to fit in one 1 ms step. The channel and the controller run
their per-transmission steps compiled (:mod:`vnsim.live.compiled`; loaded before they
report ready, so the first transmission does not wait for a compile).
"""

from __future__ import annotations

import collections
import gc
import heapq
import itertools
import json
import os
import pickle
import random
import select
import signal
import socket
import time
from types import SimpleNamespace

import numpy as np

from vnsim.live import packets as pk
from vnsim.live import protocol

#: sequence numbers remembered per sender (duplicates)
SEQ_WINDOW = 8192
#: records of closed transmissions kept for answering resends
KEEP_RECORDS = 64
#: receive buffer asked of the kernel (the fuzz test fires bursts)
RCVBUF = 1 << 22


#: counter names of the message types, by type byte
_NAMES = {int(t): t.name.lower() for t in pk.Type}


def _origin(msg: pk.Message) -> str:
    if msg.type is pk.Type.DATA:
        return "channel" if msg.j == 0 else "vehicle"
    return "vehicle" if msg.type is pk.Type.GEOMETRY else "controller"


def resolve(addr):
    """``(host, port)`` as ``recvfrom`` gives the sender: the IPv4 address and the port."""
    host, port = addr
    return socket.gethostbyname(host), int(port)


def largest_message(n_tx: int) -> int:
    """Bytes of the longest valid message for ``n_tx`` components (a longer datagram is malformed)."""
    payload = max(8 * (n_tx + 1), 28, 12 + pk.bits_bytes(n_tx))
    return pk.HEADER.size + payload + pk.CRC.size


class Node:
    """Receive filter, counters, latency records and the socket loop shared by the three roles."""

    role = "node"

    def __init__(self, scn, trigger, path: int, peers=None):
        self.scn, self.trigger, self.path = scn, trigger, int(path)
        # the peers' addresses (role → (ip, port)): a message is taken only from the node it comes from
        self.peers = {role: resolve(addr) for role, addr in (peers or {}).items()}
        self.link = self.path & 0xFFFF
        self.n_tx = int(scn.model.n_tx)
        self.packets = int(scn.quantizer.packets)
        # read one byte more than any valid message: a longer datagram arrives cut, and is malformed
        self.max_size = largest_message(self.n_tx) + 1
        self.transport = None
        self.seq = 0
        self.count = collections.Counter()  # "<what>:<type>" → datagrams
        self.latency_ns = collections.defaultdict(list)  # type name → one-way latencies
        self._seen = collections.defaultdict(lambda: (collections.deque(), set()))
        self._timers: list = []  # (when, order, function, args): a heap
        self._outbox = None  # sends held back while poll handles a batch
        self._order = itertools.count()

    def attach(self, transport):
        """Send and receive through ``transport`` (the node's socket; in tests anything with ``sendto``)."""
        self.transport = transport

    # --- sending -------------------------------------------------------------------------------
    def message(self, type_, **kw) -> bytes:
        self.seq = (self.seq + 1) & 0xFFFFFFFF
        return pk.encode(type_, link=self.link, Rbar=self.packets, seq=self.seq, send_ns=time.monotonic_ns(), **kw)

    def send(self, data: bytes, addr, what="sent"):
        """Send ``data`` to ``addr`` (counted as ``what``); while :meth:`poll` handles a batch of
        datagrams, at the end of the batch."""
        if self._outbox is not None:
            self._outbox.append((data, addr, what))
        else:
            self._sendto(data, addr, what)

    def _sendto(self, data: bytes, addr, what):
        try:
            self.transport.sendto(data, addr)
        except (BlockingIOError, InterruptedError):  # a full send buffer: the resend covers it
            self.count["send_dropped"] += 1
            return
        except OSError:  # e.g. ICMP port unreachable after a peer stopped: not ours to die of
            self.count["socket_errors"] += 1
            return
        self.count[what + ":" + _NAMES.get(data[3], "?")] += 1

    def later(self, delay: float, fn, *args):
        """Call ``fn(*args)`` ``delay`` s from now (from :meth:`poll`)."""
        heapq.heappush(self._timers, (time.perf_counter() + delay, next(self._order), fn, args))

    # --- the loop ------------------------------------------------------------------------------
    def poll(self, timeout=None):
        """Wait up to ``timeout`` s (``None``: until something comes) for datagrams; handle every one
        that is there, then the timers that are due."""
        now = time.perf_counter()
        if self._timers:
            wait = max(self._timers[0][0] - now, 0.0)
            timeout = wait if timeout is None else min(timeout, wait)
        ready = select.select([self.transport], [], [], None if timeout is None else max(timeout, 0.0))[0]
        # what the batch sends goes out together after it: a receiver woken by the first datagram
        # finds the others queued (one wake-up per batch; on the VM measured here a wake-up costs
        # ~0.1 ms of the sender's sendto and as much again until the receiver runs)
        self._outbox = [] if ready else None
        try:
            while ready:
                try:
                    data, addr = self.transport.recvfrom(self.max_size)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    self.count["socket_errors"] += 1
                    break
                self.datagram_received(data, addr)
        finally:
            out, self._outbox = self._outbox, None
            for data, addr, what in out or ():
                self._sendto(data, addr, what)
        now = time.perf_counter()
        while self._timers and self._timers[0][0] <= now:
            _, _, fn, args = heapq.heappop(self._timers)
            fn(*args)

    def wait_until(self, deadline: float):
        """Handle what comes until ``deadline`` (``time.perf_counter``): the node sleeps in between."""
        while (rest := deadline - time.perf_counter()) > 0.0:
            self.poll(rest)

    # --- receiving -----------------------------------------------------------------------------
    def datagram_received(self, data, addr):
        now = time.monotonic_ns()
        count = self.count
        try:
            count["received"] += 1
            try:
                msg = pk.decode(data, self.n_tx)
            except pk.Malformed as exc:
                count["malformed:" + exc.reason] += 1
                return
            if msg.link != self.link or msg.Rbar != self.packets:
                count["dropped:wrong_link"] += 1
                return
            if self.peers.get(self.hop(msg)) != addr:
                count["dropped:wrong_sender"] += 1
                return
            dq, seen = self._seen[_origin(msg)]
            if msg.seq in seen:
                count["dropped:duplicate"] += 1
                return
            seen.add(msg.seq)
            dq.append(msg.seq)
            if len(dq) > SEQ_WINDOW:
                seen.discard(dq.popleft())
            name = _NAMES[msg.type]
            lat = now - msg.send_ns
            if 0 <= lat < 60_000_000_000:
                self.latency_ns[name].append(lat)
            count["accepted:" + name] += 1
            self.handle(msg, data, addr)
        except Exception:  # noqa: BLE001 — bad traffic never stops a node; counted
            self.count["errors"] += 1

    def hop(self, msg) -> str:
        """The node that sends ``msg`` to this one: the channel (the vehicle and the controller
        hear from nobody else)."""
        return "channel"

    def handle(self, msg, data, addr):  # pragma: no cover - overridden
        raise NotImplementedError

    def stats(self) -> dict:
        return {"role": self.role, "counts": dict(self.count),
                "latency_ns": {k: list(v) for k, v in self.latency_ns.items()}}


class Channel(Node):
    """The channel emulator (module docstring)."""

    role = "channel"

    def __init__(self, scn, trigger, path, vehicle, controller, latency_ms=0.0, jitter_ms=0.0, jitter_seed=0):
        super().__init__(scn, trigger, path, {"vehicle": vehicle, "controller": controller})
        from vnsim.engine import rng
        from vnsim.engine.semantics import inputs
        from vnsim.live.compiled import compiled

        self.vehicle, self.controller = vehicle, controller
        self.F = protocol.bound(scn, trigger)
        inp = inputs(scn, trigger)
        self.cp, self.fades = inp.cp, inp.fades
        with np.errstate(over="ignore"):
            self.key = np.uint64(rng.key(int(scn.seed), self.path, rng.link_stream(0)))
            self.u_init = float(rng.uniform(int(scn.seed), self.path, rng.STREAM_INIT, 0))
        self.step = compiled(protocol.channel_step, scn, trigger, "node")
        self.step(self.key, 0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, True, np.zeros(self.packets + 1), self.cp, self.fades,
                  np.zeros(self.packets, bool))  # compiled (or loaded) now, not at the first transmission
        self.k_next = 0
        self.g, self.L_prev, self.a_prev, self.t_last = True, 0.0, 0.0, 0.0
        self.records: dict = {}
        self.u = np.zeros(self.packets + 1)
        self.X = np.zeros(self.packets, bool)
        self.delay_s, self.jitter_s = latency_ms / 1000.0, jitter_ms / 1000.0
        self.rand = random.Random(jitter_seed)
        self.last_geometry = None
        self.mismatch = 0

    def forward(self, data, addr, what="forwarded", extra=0.0):
        d = self.delay_s + (self.rand.uniform(0.0, self.jitter_s) if self.jitter_s else 0.0) + extra
        if d > 0.0:
            self.later(d, self.send, data, addr, what)
        else:
            self.send(data, addr, what)
        return d

    def hop(self, msg) -> str:
        return _origin(msg)  # the vehicle's and the controller's messages come straight from them

    def decide(self, k, t, L, a, i):
        if k == 0:
            self.g = bool(self.F.channel_init(L, a, self.u_init, self.cp))
            self.L_prev, self.a_prev, self.t_last = L, a, 0.0
        gap = t - self.t_last
        fates, R, g = protocol.packet_fates(self.step, self.key, k, t, L, a, self.L_prev, self.a_prev, gap, self.g,
                                            self.u, self.cp, self.fades, self.X)
        if protocol.received_prefix({q + 1 for q, f in enumerate(fates) if f}, self.packets) != R:
            self.mismatch += 1  # the fates must give deliver's R_k (prefix rule)
        self.g, self.L_prev, self.a_prev, self.t_last = g, L, a, t
        self.records[k] = SimpleNamespace(t=t, i=i, fates=fates, R=R, seen=set(), delay=0.0)
        self.records.pop(k - KEEP_RECORDS, None)
        self.k_next = k + 1

    def handle(self, msg, data, addr):
        T = pk.Type
        if msg.type is T.GEOMETRY:
            t, L, a, i = pk.read_geometry(msg.payload)
            if msg.flags & pk.F_PUBLISH:
                self.last_geometry = (t, L, a, i)
                return
            if msg.k == self.k_next:
                self.decide(msg.k, t, L, a, i)
            elif msg.k < self.k_next and msg.k in self.records and msg.flags & pk.F_RESEND:
                self.count["resent:geometry"] += 1
            elif msg.k < self.k_next:
                self.count["dropped:stale"] += 1
            else:
                self.count["dropped:out_of_order"] += 1
        elif msg.type is T.DATA:
            rec = self.records.get(msg.k)
            if msg.j < 1 or msg.j > self.packets:
                self.count["dropped:bad_index"] += 1
                return
            if rec is None:
                self.count["dropped:stale" if msg.k < self.k_next else "dropped:out_of_order"] += 1
                return
            if msg.j in rec.seen and not msg.flags & pk.F_RESEND:
                self.count["dropped:duplicate"] += 1
                return
            rec.seen.add(msg.j)
            if rec.fates[msg.j - 1]:
                rec.delay = max(rec.delay, self.forward(data, self.controller))
            else:
                self.count["lost:data"] += 1
            if len(rec.seen) == self.packets:  # the R̄-th slot is over: tell the receiver
                marker = self.message(T.DATA, j=0, k=msg.k, flags=msg.flags & pk.F_RESEND,
                                      payload=pk.data_payload(rec.t, rec.i))
                self.forward(marker, self.controller, "sent", extra=rec.delay + 1e-6 if rec.delay else 0.0)
        else:  # ACK, CONTROL: from the controller to the vehicle, lossless
            self.forward(data, self.vehicle)

    def stats(self):
        return {**super().stats(), "fate_mismatch": self.mismatch, "transmissions": self.k_next}


class Controller(Node):
    """The decoder and control law (module docstring)."""

    role = "controller"

    def __init__(self, scn, trigger, path, channel):
        super().__init__(scn, trigger, path, {"channel": channel})
        from vnsim.engine.semantics import config, inputs
        from vnsim.live.compiled import compiled

        self.channel = channel
        self.cfg, self.inp = config(scn, trigger), inputs(scn, trigger)
        self.xh = self.inp.xh0.copy()
        self.x = self.inp.x0.copy()
        self.w, self.ws = protocol.predict_work(self.cfg)
        self.bits = np.zeros((self.packets, self.n_tx), np.uint8)
        self.y = np.zeros(self.n_tx)
        self.U, self.t_last, self.i_last = self.cfg.U0, 0.0, 0
        self.step = compiled(protocol.decoder_step, scn, trigger, "node")
        self._decoder_step(self.xh.copy(), 0.0, 0, 0)  # compiled (or loaded) now, not at the first transmission
        self.k_next = 0
        self.arrived: dict = {}
        self.records: dict = {}

    def _decoder_step(self, xh, t, i, R):
        return self.step(xh, self.x, self.w, self.ws, float(self.t_last), int(self.i_last), float(t), int(i),
                         self.cfg.dt, self.inp.mp, self.cfg, float(self.U), int(R), self.bits, self.inp.qp,
                         self.inp.bounds, self.y)

    def answer(self, k, rec, flags=0):
        self.send(self.message(pk.Type.ACK, k=k, flags=flags, payload=pk.ack_payload(rec.R)), self.channel)
        self.send(self.message(pk.Type.CONTROL, k=k, flags=flags, payload=pk.control_payload(rec.xh, rec.U)),
                  self.channel)

    def handle(self, msg, data, addr):
        if msg.type is not pk.Type.DATA:
            self.count["dropped:unexpected_type"] += 1
            return
        t, i, bits = pk.read_data(msg.payload, self.n_tx)
        if msg.k < self.k_next:
            if msg.j == 0 and msg.k in self.records:  # the vehicle did not get the answer: again
                self.count["resent:answer"] += 1
                self.answer(msg.k, self.records[msg.k], pk.F_RESEND)
            else:
                self.count["dropped:stale"] += 1
            return
        if msg.k > self.k_next:
            self.count["dropped:out_of_order"] += 1
            return
        if msg.j >= 1:
            if msg.j > self.packets:
                self.count["dropped:bad_index"] += 1
                return
            self.arrived[msg.j] = bits
            return
        # the marker: the R̄ slots of transmission k are over; predict, decode the prefix that arrived
        R = protocol.received_prefix(self.arrived, self.packets)
        for j in range(1, R + 1):
            self.bits[j - 1] = self.arrived[j]
        self.U = float(self._decoder_step(self.xh, t, i, R))
        self.t_last, self.i_last = t, i
        rec = SimpleNamespace(R=R, xh=self.xh.tolist(), U=self.U)
        self.records[msg.k] = rec
        self.records.pop(msg.k - KEEP_RECORDS, None)
        self.k_next = msg.k + 1
        self.arrived = {}
        self.answer(msg.k, rec)

    def stats(self):
        return {**super().stats(), "transmissions": self.k_next}


# --- entry point of one node -------------------------------------------------------------------
def _socket(bind=None, fd=None) -> socket.socket:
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


def no_gc():
    """No cyclic garbage collection while a node runs (a full collection of the imported modules'
    objects takes milliseconds; what a node allocates per datagram has no cycles and is freed by
    reference counting); what was there is collected once and frozen first."""
    gc.collect()
    gc.freeze()
    gc.disable()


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
    sock = _socket(bind, fd)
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
        node = Channel(scn, trigger, path, peers["vehicle"], peers["controller"], latency_ms, jitter_ms,
                       jitter_seed=int(scn.seed))
    elif role == "controller":
        node = Controller(scn, trigger, path, peers["channel"])
    else:
        raise ValueError(f"role: unknown value {role!r}; allowed: 'vehicle', 'channel', 'controller'")
    serve(node, sock, out_path, ready_path)
    return None
