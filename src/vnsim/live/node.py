"""What the three nodes of ``vnsim live`` share: the receive filter, the counters and the socket loop.

Every node owns one UDP socket and a :class:`Node` receive filter: a datagram that fails
:func:`vnsim.live.packets.decode` (length, CRC, magic, version, type, payload), names
another link, does not come from the address of the node its type comes from (wrong
sender: a well-formed message from anywhere else), repeats a sequence number already seen
from its sender (duplicate), belongs to a transmission already closed (stale) or to one
not open yet (out of order) is counted and dropped; a handler that raises is counted too
(``errors``). No datagram stops a node.

Each node is one thread with one loop, :meth:`Node.poll`: :func:`select.select` on its
socket (microsecond timeouts, no spinning), every queued datagram read at each wake-up,
delayed work (the channel's delayed forwards) on a timer heap. Not :mod:`asyncio`: on the
2-core VM this was measured on, a relay chain of the same shape (5 datagrams out, 2 back
through a middle node) took 0.3–0.55 ms per round trip with asyncio datagram endpoints (one
loop iteration and a 256 KiB receive buffer per datagram) and 0.17–0.2 ms with this loop,
and a transmission's round trip has to fit in one 1 ms step.

The roles: :class:`~vnsim.live.channel_node.ChannelNode`,
:class:`~vnsim.live.controller.Controller`, :class:`~vnsim.live.vehicle.Vehicle`;
:mod:`vnsim.live.serve` runs one as a program.
"""

from __future__ import annotations

import collections
import gc
import heapq
import itertools
import select
import socket
import time

from vnsim.live import packets as pk
from vnsim.live.heartbeat import BUSY_DEAD_S, CHECK_S, DEAD_S, PeerLost

#: sequence numbers remembered per sender (duplicates)
SEQ_WINDOW = 8192
#: records of closed transmissions kept for answering resends
KEEP_RECORDS = 64
#: receive buffer asked of the kernel (the fuzz test fires bursts)
RCVBUF = 1 << 22


#: counter names of the message types, by type byte
_NAMES = {int(t): t.name.lower() for t in pk.Type}


def origin(msg: pk.Message) -> str:
    """The node a message comes from (data and geometry: the vehicle; the marker, ``j = 0``: the
    channel; ack and control: the controller); a heartbeat names its sender in its payload."""
    if msg.type is pk.Type.HEARTBEAT:
        return pk.read_heartbeat(msg.payload) or "?"
    if msg.type is pk.Type.DATA:
        return "channel" if msg.j == 0 else "vehicle"
    return "vehicle" if msg.type is pk.Type.GEOMETRY else "controller"


def resolve_address(addr):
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
        self.peers = {role: resolve_address(addr) for role, addr in (peers or {}).items()}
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
        self.beacon = None  # this node's heartbeat sender (vnsim.live.heartbeat.Beacon), for its counts
        self.heard: dict = {}  # role → time.perf_counter() of its last heartbeat
        self.left: set = set()  # roles whose BYE came
        self.busy: set = set()  # roles whose last heartbeat said BUSY
        self.watching = None  # (since, first_s) once watch() ran
        self.finished = False  # the vehicle left after its path: the channel and controller end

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

    # --- the peers' heartbeats (vnsim.live.heartbeat) ------------------------------------------
    def watch(self, first_s: float):
        """From now on, check every :data:`~vnsim.live.heartbeat.CHECK_S` s (from :meth:`poll`) that each
        peer was heard within :data:`~vnsim.live.heartbeat.DEAD_S` s, and at all within ``first_s``
        s of this call; :class:`~vnsim.live.heartbeat.PeerLost` is raised out of :meth:`poll` if not."""
        if self.watching is None:
            if self.beacon is not None:
                self.beacon.busy = False  # the loop runs: this node's heartbeats no longer say BUSY
            self.watching = (time.perf_counter(), float(first_s))
            self.later(CHECK_S, self.check_peers)

    def check_peers(self):
        """The look at the peers (a timer of :meth:`watch`; raises ``PeerLost``)."""
        now = time.perf_counter()
        since, first_s = self.watching
        for role, addr in self.peers.items():
            if role in self.left:
                if role == "vehicle":  # its path is done: so is the run
                    self.finished = True
                    return
                raise PeerLost(role, addr, "left")
            last = self.heard.get(role)
            if last is None and now - since > first_s:
                raise PeerLost(role, addr, f"sent no heartbeat within {first_s:g} s (not started, or not "
                                           f"for this path and scenario)")
            limit = BUSY_DEAD_S if role in self.busy else DEAD_S
            if last is not None and now - last > limit:
                raise PeerLost(role, addr, f"fell silent: no heartbeat for {now - last:.1f} s (dead or cut off"
                                           f"{', while setting up' if role in self.busy else ''})")
        self.later(CHECK_S, self.check_peers)

    def heartbeat_received(self, msg, addr):
        role = pk.read_heartbeat(msg.payload)
        if role is None or role == self.role or self.peers.get(role) != addr:
            self.count["dropped:wrong_sender"] += 1
            return
        if not self.fresh("heartbeat:" + role, msg.seq):
            return
        self.heard[role] = time.perf_counter()
        (self.busy.add if msg.flags & pk.F_BUSY else self.busy.discard)(role)
        if msg.flags & pk.F_BYE:
            self.left.add(role)
        self.count["accepted:heartbeat"] += 1

    def fresh(self, sender: str, seq: int) -> bool:
        """Whether ``seq`` is new from ``sender`` (the last :data:`SEQ_WINDOW` are remembered); a
        repeat is counted as a duplicate."""
        dq, seen = self._seen[sender]
        if seq in seen:
            self.count["dropped:duplicate"] += 1
            return False
        seen.add(seq)
        dq.append(seq)
        if len(dq) > SEQ_WINDOW:
            seen.discard(dq.popleft())
        return True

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
            if msg.type is pk.Type.HEARTBEAT:  # straight from the peer it names, not through the channel
                self.heartbeat_received(msg, addr)
                return
            if self.peers.get(self.hop(msg)) != addr:
                count["dropped:wrong_sender"] += 1
                return
            if not self.fresh(origin(msg), msg.seq):
                return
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
        counts = dict(self.count)
        if self.beacon is not None:
            counts["sent:heartbeat"] = self.beacon.sent
            if self.beacon.send_errors:
                counts["heartbeat_send_errors"] = self.beacon.send_errors
        return {"role": self.role, "counts": counts,
                "latency_ns": {k: list(v) for k, v in self.latency_ns.items()}}


def no_gc():
    """No cyclic garbage collection while a node runs (a full collection of the imported modules'
    objects takes milliseconds; what a node allocates per datagram has no cycles and is freed by
    reference counting); what was there is collected once and frozen first."""
    gc.collect()
    gc.freeze()
    gc.disable()
