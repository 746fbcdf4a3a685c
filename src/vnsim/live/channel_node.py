"""The channel emulator of ``vnsim live``: one UDP node between the vehicle and the controller.

:class:`ChannelNode` decides each data packet with the scenario's channel block
(:func:`vnsim.live.protocol.packet_fates`: the same ``deliver``, the same draws
``(seed, path, STREAM_CHANNEL, k (R̄+1) + q)``), forwards the packets that survive to the
controller and, after the R̄-th slot, the end-of-transmission marker (data ``j = 0``); it
forwards acknowledgements and control messages to the vehicle without loss. Optional extra
latency and jitter (``--latency-ms``, ``--jitter-ms``) delay forwarded datagrams (the node's
timer heap). Its per-transmission step runs compiled (:mod:`vnsim.live.compiled`; loaded
before the node reports ready, so the first transmission does not wait for a compile).
"""

from __future__ import annotations

import random
from types import SimpleNamespace

import numpy as np

from vnsim.live import packets as pk
from vnsim.live import protocol
from vnsim.live.node import KEEP_RECORDS, Node, origin

class ChannelNode(Node):
    """The channel emulator (module docstring); named apart from the channel *block*
    (:class:`vnsim.channel.base.Channel`), which it runs."""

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
        # the same for the chain's start (bound to NumPy: its elementary ufuncs compile at the first call, and
        # the node, busy with that at k = 0, would read no datagram for a second or more); pure, so no state
        self.F.channel_init(1.0, 0.0, self.u_init, self.cp)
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
        return origin(msg)  # the vehicle's and the controller's messages come straight from them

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
