"""The controller of ``vnsim live``: decoder, predictor and control message, one UDP node.

:class:`Controller` predicts ``x̂`` (:func:`vnsim.live.protocol.decoder_step`, compiled and
loaded before the node reports ready), decodes the received prefix at each end-of-slots
marker, and sends the ACK (``R_k``) and the control message (``x̂(t_k^+)``, ``U(t_k^+)``)
back through the channel. A marker of a transmission already answered (the vehicle resent
it) is answered again from the record.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from vnsim.live import packets as pk
from vnsim.live import protocol
from vnsim.live.node import KEEP_RECORDS, Node

class Controller(Node):
    """The decoder and control law (module docstring)."""

    role = "controller"

    def __init__(self, scn, trigger, path, channel, vehicle=None):
        # the vehicle's address: for its heartbeats only (its messages come through the channel)
        super().__init__(scn, trigger, path, {"channel": channel, **({"vehicle": vehicle} if vehicle else {})})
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
