"""The three programs of ``vnsim live``: vehicle, channel emulator, controller (asyncio UDP).

Every node owns one UDP socket (an :mod:`asyncio` datagram endpoint) and a :class:`Node`
receive filter: a datagram that fails :func:`vnsim.live.packets.decode` (length, CRC,
magic, version, type, payload), names another link, repeats a sequence number already
seen from its sender (duplicate), belongs to a transmission already closed (stale) or to
one not open yet (out of order) is counted and dropped; a handler that raises is counted
too (``errors``). No datagram stops a node.

* :class:`Channel` decides each data packet with the scenario's channel block
  (:func:`vnsim.live.protocol.packet_fates`: the same ``deliver``, the same draws
  ``(seed, path, STREAM_CHANNEL, k (R̄+1) + q)``), forwards the packets that survive to
  the controller and, after the R̄-th slot, the end-of-transmission marker (data ``j = 0``);
  it forwards acknowledgements and control messages to the vehicle without loss. Optional
  extra latency and jitter (``--latency-ms``, ``--jitter-ms``) delay forwarded datagrams.
* :class:`Controller` predicts ``x̂``, decodes the received prefix at each marker, and
  sends the ACK (``R_k``) and the control message (``x̂(t_k^+)``, ``U(t_k^+)``).
* :func:`run_vehicle` runs the reference engine's loop for one path
  (:func:`vnsim.engine.reference.run_chunk`) with the transmission's channel step bound to a
  round trip over the network: the encoder sends the R̄ packets and waits for ACK and control;
  the vehicle then integrates with the controller's estimate. ``lockstep``: a step is taken
  only when every message due at it has been handled; real time: grid step ``i`` ends at
  wall time ``start + (i + 1) dt F`` (a step that ends later is a deadline miss). A
  transmission whose answer does not come within :data:`RESEND_S` is sent again (flag
  RESEND), answered from the nodes' records, so the result does not depend on it.
"""

from __future__ import annotations

import asyncio
import collections
import json
import pickle
import random
import signal
import socket
import threading
import time
from types import SimpleNamespace

import numpy as np

from vnsim.live import packets as pk
from vnsim.live import protocol

#: seconds before a transmission is sent again; and before the vehicle gives up
RESEND_S = 0.25
GIVE_UP_S = 30.0
#: sequence numbers remembered per sender (duplicates)
SEQ_WINDOW = 8192
#: records of closed transmissions kept for answering resends
KEEP_RECORDS = 64
#: receive buffer asked of the kernel (the fuzz test fires bursts)
RCVBUF = 1 << 22


def _origin(msg: pk.Message) -> str:
    if msg.type is pk.Type.DATA:
        return "channel" if msg.j == 0 else "vehicle"
    return "vehicle" if msg.type is pk.Type.GEOMETRY else "controller"


class Node(asyncio.DatagramProtocol):
    """Receive filter, counters and latency records shared by the three roles."""

    role = "node"

    def __init__(self, scn, trigger, path: int):
        self.scn, self.trigger, self.path = scn, trigger, int(path)
        self.link = self.path & 0xFFFF
        self.n_tx = int(scn.model.n_tx)
        self.packets = int(scn.quantizer.packets)
        self.transport = None
        self.seq = 0
        self.count = collections.Counter()  # "<what>:<type>" → datagrams
        self.latency_ns = collections.defaultdict(list)  # type name → one-way latencies
        self._seen = collections.defaultdict(lambda: (collections.deque(), set()))

    # --- sending -------------------------------------------------------------------------------
    def message(self, type_, **kw) -> bytes:
        self.seq = (self.seq + 1) & 0xFFFFFFFF
        return pk.encode(type_, link=self.link, Rbar=self.packets, seq=self.seq, send_ns=time.monotonic_ns(), **kw)

    def send(self, data: bytes, addr, what="sent"):
        self.transport.sendto(data, addr)
        self.count[f"{what}:{pk.Type(data[3]).name.lower()}"] += 1

    # --- receiving -----------------------------------------------------------------------------
    def connection_made(self, transport):
        self.transport = transport

    def error_received(self, exc):  # ICMP port unreachable after a peer stopped: not ours to die of
        self.count["socket_errors"] += 1

    def datagram_received(self, data, addr):
        now = time.monotonic_ns()
        try:
            self.count["received"] += 1
            try:
                msg = pk.decode(data, self.n_tx)
            except pk.Malformed as exc:
                self.count[f"malformed:{exc.reason}"] += 1
                return
            if msg.link != self.link or msg.Rbar != self.packets:
                self.count["dropped:wrong_link"] += 1
                return
            dq, seen = self._seen[_origin(msg)]
            if msg.seq in seen:
                self.count["dropped:duplicate"] += 1
                return
            seen.add(msg.seq)
            dq.append(msg.seq)
            if len(dq) > SEQ_WINDOW:
                seen.discard(dq.popleft())
            lat = now - msg.send_ns
            if 0 <= lat < 60_000_000_000:
                self.latency_ns[msg.type.name.lower()].append(lat)
            self.count[f"accepted:{msg.type.name.lower()}"] += 1
            self.handle(msg, data, addr)
        except Exception:  # noqa: BLE001 — bad traffic never stops a node; counted
            self.count["errors"] += 1

    def handle(self, msg, data, addr):  # pragma: no cover - overridden
        raise NotImplementedError

    def stats(self) -> dict:
        return {"role": self.role, "counts": dict(self.count),
                "latency_ns": {k: list(v) for k, v in self.latency_ns.items()}}


class Channel(Node):
    """The channel emulator (module docstring)."""

    role = "channel"

    def __init__(self, scn, trigger, path, vehicle, controller, latency_ms=0.0, jitter_ms=0.0, jitter_seed=0):
        super().__init__(scn, trigger, path)
        from vnsim.engine import rng
        from vnsim.engine.semantics import inputs

        self.vehicle, self.controller = vehicle, controller
        self.F = protocol.bound(scn, trigger)
        inp = inputs(scn, trigger)
        self.cp, self.fades = inp.cp, inp.fades
        with np.errstate(over="ignore"):
            self.key = int(rng.key(int(scn.seed), self.path, rng.STREAM_CHANNEL))
            self.u_init = float(rng.uniform(int(scn.seed), self.path, rng.STREAM_INIT, 0))
        self._uniform = rng.uniform_keyed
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
            asyncio.get_running_loop().call_later(d, self.send, data, addr, what)
        else:
            self.send(data, addr, what)
        return d

    def decide(self, k, t, L, a, i):
        if k == 0:
            self.g = bool(self.F.channel_init(L, a, self.u_init, self.cp))
            self.L_prev, self.a_prev, self.t_last = L, a, 0.0
        gap = t - self.t_last
        base = k * (self.packets + 1)
        with np.errstate(over="ignore"):
            for q in range(self.packets + 1):
                self.u[q] = self._uniform(self.key, base + q)
        fates, R, g = protocol.packet_fates(self.F, self.cp, self.fades, t, L, a, self.L_prev, self.a_prev, gap,
                                            self.g, self.u, self.X)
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
        super().__init__(scn, trigger, path)
        from vnsim.engine.semantics import config, inputs

        self.channel = channel
        self.F = protocol.bound(scn, trigger)
        self.cfg, self.inp = config(scn, trigger), inputs(scn, trigger)
        self.xh = self.inp.xh0[:, None].copy()
        self.x = self.inp.x0[:, None].copy()
        self.w = np.zeros((self.cfg.n_dist, 1))
        self.U, self.t_last, self.i_last = self.cfg.U0, 0.0, 0
        self.k_next = 0
        self.arrived: dict = {}
        self.records: dict = {}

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
        # the marker: the R̄ slots of transmission k are over; decode the prefix that arrived
        protocol.predict(self.F, self.xh, self.x, self.w, self.t_last, self.i_last, t, i, self.cfg.dt, self.inp.mp)
        U_k = self.F.box_half_width(self.U, t - self.t_last, self.cfg)
        R = protocol.received_prefix(self.arrived, self.packets)
        xh = self.xh[:, 0].copy()
        self.U = protocol.decode(self.F, xh, U_k, R, [self.arrived[j] for j in range(1, R + 1)], self.inp.qp,
                                 self.inp.bounds)
        self.xh[:, 0] = xh
        self.t_last, self.i_last = t, i
        rec = SimpleNamespace(R=R, xh=xh.tolist(), U=self.U)
        self.records[msg.k] = rec
        self.records.pop(msg.k - KEEP_RECORDS, None)
        self.k_next = msg.k + 1
        self.arrived = {}
        self.answer(msg.k, rec)

    def stats(self):
        return {**super().stats(), "transmissions": self.k_next}


# --- the vehicle ------------------------------------------------------------------------------
class Vehicle(Node):
    """The vehicle's endpoint: sends transmissions and collects their answers (asyncio side)."""

    role = "vehicle"

    def __init__(self, scn, trigger, path, channel):
        super().__init__(scn, trigger, path)
        self.channel = channel
        self.k_wait = None
        self.k_done = -1
        self.answer: dict = {}
        self.event = None

    def handle(self, msg, data, addr):
        if msg.type not in (pk.Type.ACK, pk.Type.CONTROL):
            self.count["dropped:unexpected_type"] += 1
            return
        if self.k_wait is None or msg.k != self.k_wait:
            self.count["dropped:stale" if msg.k <= self.k_done else "dropped:out_of_order"] += 1
            return
        key = msg.type.name.lower()
        if key in self.answer:
            self.count["dropped:duplicate"] += 1
            return
        self.answer[key] = (pk.read_ack(msg.payload) if msg.type is pk.Type.ACK
                            else pk.read_control(msg.payload, self.n_tx))
        if len(self.answer) == 2:
            self.event.set()

    async def exchange(self, k, t, L, a, i, bits):
        """Send transmission ``k`` and wait for its ACK and control message (resending on timeout)."""
        self.k_wait, self.answer, self.event = k, {}, asyncio.Event()
        t0 = time.monotonic()
        flags = 0
        while True:
            self.send(self.message(pk.Type.GEOMETRY, k=k, flags=flags, payload=pk.geometry_payload(t, L, a, i)),
                      self.channel)
            for j in range(1, self.packets + 1):
                self.send(self.message(pk.Type.DATA, k=k, j=j, flags=flags,
                                       payload=pk.data_payload(t, i, bits[j - 1])), self.channel)
            try:
                await asyncio.wait_for(self.event.wait(), RESEND_S)
                break
            except asyncio.TimeoutError:
                if time.monotonic() - t0 > GIVE_UP_S:
                    raise RuntimeError(f"no answer to transmission {k} in {GIVE_UP_S:.0f} s") from None
                flags = pk.F_RESEND
                self.count["resends"] += 1
        self.k_done, self.k_wait = k, None
        return self.answer["ack"], self.answer["control"], time.monotonic() - t0

    def publish(self, t, L, a, i):
        self.send(self.message(pk.Type.GEOMETRY, k=self.k_done + 1, flags=pk.F_PUBLISH,
                               payload=pk.geometry_payload(t, L, a, i)), self.channel)


def run_vehicle(scn, trigger, path, sock, channel, lockstep=True, speed=1.0):
    """Run one path as the vehicle; return ``(SchemeStats, live record)`` (module docstring)."""
    from vnsim.engine import reference, semantics
    from vnsim.engine.semantics import LK_TLAST, LK_U

    F = protocol.bound(scn, trigger)
    cfg, inp = semantics.config(scn, trigger), semantics.inputs(scn, trigger)
    node = Vehicle(scn, trigger, path, channel)
    loop = asyncio.new_event_loop()
    ready = threading.Event()

    def serve():
        asyncio.set_event_loop(loop)
        loop.run_until_complete(loop.create_datagram_endpoint(lambda: node, sock=sock))
        ready.set()
        loop.run_forever()

    thread = threading.Thread(target=serve, daemon=True, name="vehicle-udp")
    thread.start()
    ready.wait()
    st = SimpleNamespace(grid=0, pending=None, desync=0, misses=0, late_s=[], rtt_s=[], tx=[], traj=[],
                         start=None, step_s=cfg.dt * speed)

    def net_deliver(t, L, alpha, L_prev, alpha_prev, gap, g, u, cp, fades, X):
        # the channel step of semantics.transmission: a round trip over the network
        p = _PENDING[0]
        fut = asyncio.run_coroutine_threadsafe(node.exchange(p.k, float(t), float(L), float(alpha), p.i, p.bits), loop)
        R, control, rtt = fut.result()
        p.control = control
        st.rtt_s.append(rtt)
        return R, g

    # engines with links per path (issue 12) call link_transmission(cfg, inp, l, t, x, xh, links, keys, …)
    per_link = hasattr(semantics, "link_transmission")
    tx_bound = F.bind(semantics.link_transmission if per_link else semantics.transmission, {"deliver": net_deliver})
    orig = reference.bound_functions(scn, trigger)

    def transmission(*args):
        if per_link:
            cfg_, inp_, l, t, x, xh, links = args[:7]
            link = links[l]
        else:
            cfg_, inp_, t, x, xh, link = args[:6]
        y = args[-4]
        k = int(link[semantics.LK_K])
        U_k = F.box_half_width(link[LK_U], t - link[LK_TLAST], cfg_)
        F.measured(x, inp_.mp, y)
        _PENDING[0] = SimpleNamespace(k=k, i=st.grid, bits=protocol.encode(y, xh, U_k, cfg_.packets), control=None)
        R, U_before, sat = tx_bound(*args)
        xh_c, U_c = _PENDING[0].control
        if list(map(float, xh)) != xh_c or float(link[LK_U]) != U_c:
            st.desync += 1  # encoder and decoder must hold the same (x̂, U)
        xh[:] = xh_c  # the plant's control law uses the controller's estimate
        st.tx.append((float(t), int(R), float(U_before), bool(sat)))
        return R, U_before, sat

    def grid_check(X, XH, mp, lost, dt, lost_link_s):
        st.grid += 1
        t = st.grid * dt
        st.traj.append((t, *map(float, X[:, 0]), *map(float, XH[:, 0])))
        if not lockstep:
            L, a = F.channel_state(X[:, 0], mp)
            loop.call_soon_threadsafe(node.publish, t, float(L), float(a), st.grid)
            if st.start is None:  # the run starts with its first step (after the set-up)
                st.start = time.perf_counter() - st.step_s
            deadline = st.start + st.grid * st.step_s
            now = time.perf_counter()
            if now > deadline:
                st.misses += 1
                st.late_s.append(now - deadline)
                st.start += now - deadline  # the schedule moves on from here: a miss is counted once
            else:
                time.sleep(deadline - now)
        return orig.grid_check(X, XH, mp, lost, dt, lost_link_s)

    patched = SimpleNamespace(**vars(orig))
    patched.transmission, patched.grid_check = transmission, grid_check
    saved = reference.bound_functions
    reference.bound_functions = lambda scn_, trig_: patched  # this process runs this one path only
    wall0 = time.perf_counter()
    try:
        stats = reference.run_chunk(scn, trigger, [path])
    finally:
        reference.bound_functions = saved
        loop.call_soon_threadsafe(loop.stop)
        thread.join(5.0)
    wall = time.perf_counter() - wall0
    x0 = inp.x0
    live = {"wall_s": wall, "steps": st.grid, "deadline_misses": st.misses, "late_s": st.late_s,
            "round_trip_s": st.rtt_s, "desync": st.desync, "tx": st.tx, "traj": st.traj,
            "state_names": list(scn.model.state_names), "n_state": len(x0), "node": node.stats()}
    return stats, live


_PENDING = [None]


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


def serve(node: Node, sock: socket.socket, stats_path=None, ready_path=None):
    """Run ``node`` until SIGTERM or SIGINT; then write its counters to ``stats_path`` (JSON)."""

    async def main():
        loop = asyncio.get_running_loop()
        stop = asyncio.Event()
        for sig in (signal.SIGTERM, signal.SIGINT):
            loop.add_signal_handler(sig, stop.set)
        transport, _ = await loop.create_datagram_endpoint(lambda: node, sock=sock)
        if ready_path:
            with open(ready_path, "w") as f:
                f.write("ready\n")
        await stop.wait()
        transport.close()

    asyncio.run(main())
    if stats_path:
        with open(stats_path, "w") as f:
            json.dump(node.stats(), f)


def main_node(role, scn, trigger, path, bind, fd, peers, out_path=None, ready_path=None, lockstep=True, speed=1.0,
              latency_ms=0.0, jitter_ms=0.0):
    """One node as a program (``vnsim live-node``); ``peers`` maps role → ``(host, port)``."""
    sock = _socket(bind, fd)
    if role == "vehicle":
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
