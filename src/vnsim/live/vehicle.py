"""The vehicle: the fast engine's loop for one path, with the network and the wall clock in it.

:func:`run_vehicle` runs path ``--path`` with :func:`vnsim.engine.fast.run_chunk` on a
kernel of its own (:func:`vehicle_kernel`): the fast engine's one-path loop of docs/semantics.md#one-path (RK4 to the
grid point or to the transmission due inside the step, the transmission, the failure
rules, the accumulators, the grid test), compiled with two roles swapped:

* ``link_transmission`` is :func:`networked_transmission`: the encoder cuts the cell index
  of ``y(t_k)`` in the box ``x̂ ± U(t_k)`` into the R̄ packets
  (:func:`~vnsim.live.protocol.cell_bits`) and the vehicle sends them
  with the geometry to the channel, then waits for the ACK and the control message
  (:meth:`Vehicle.transmit`, called from the compiled loop through ``numba.objmode``).
  Then the simulator's own :func:`~vnsim.engine.semantics.link_transmission` runs with
  the channel step bound to :func:`vnsim.live.protocol.reported` (``R_k`` as the ACK
  reported it): the box, the encoder's jump, the trigger and the booking are the
  simulator's code. The controller's ``(x̂, U)`` must equal the encoder's (``desync``
  counts where not) and replaces it: the control law uses the controller's estimate;
* ``grid_check`` is :func:`clocked_grid_check`: at every grid point :meth:`Vehicle.clock`
  runs first (the wall clock, the published geometry, the socket), then the failure rules.

So a grid step costs one compiled step (a few µs) and, at a transmission, the round trip.
The node is one thread: it reads its socket while it waits, for an answer or for the next
deadline (:meth:`~vnsim.live.node.Node.poll`: :func:`select.select`, which sleeps to the
microsecond without spinning; the only other thread is the heartbeat's, :mod:`vnsim.live.heartbeat`,
which takes the GIL for a few microseconds about seven times a second). From the loop's first
call into Python on, the vehicle watches its peers' heartbeats: a lost peer stops the loop
(:class:`~vnsim.live.heartbeat.PeerLost`), long before :data:`GIVE_UP_S`, which is left for
peers that are alive but do not answer.
``lockstep``: no clock; a step is taken only when every message due at it has been handled.
Real time: grid step ``i`` (``i = 1, 2, …``) must end at wall time ``start + i dt F``, with
``start`` set when step 1 ends (after the set-up and the compile); a step that ends later
is a deadline miss, and the schedule moves on from there (a miss is counted once). A
transmission whose answer does not come within :data:`RESEND_S` is sent again (flag
RESEND) and answered from the nodes' records, so the result does not depend on it.
"""

from __future__ import annotations

import gc
import time

import numba
import numpy as np

from vnsim.engine.semantics import LK_K, LK_TLAST, LK_U, box_half_width
from vnsim.engine.semantics import grid_check as spec_grid_check
from vnsim.engine.semantics import link_transmission as spec_link_transmission
from vnsim.live import packets as pk
from vnsim.live import protocol
from vnsim.live.heartbeat import FIRST_S
from vnsim.live.node import Node, no_gc
from vnsim.live.protocol import cell_bits
from vnsim.kernel.roles import model_channel_state, model_link_state, model_measured

#: seconds before a transmission is sent again; and before the vehicle gives up
RESEND_S = 0.25
GIVE_UP_S = 30.0


class LoopStopped(RuntimeError):
    """The vehicle's node stopped the compiled loop (its error is :attr:`Vehicle.error`)."""


# --- what the compiled loop runs in place of the engine's steps ------------------------------------
def networked_transmission(cfg, inp, l, t, x, xh, links, keys, acc, j, y, u, X, law):
    """:func:`~vnsim.engine.semantics.link_transmission` with the channel's step over the network."""
    L, a = model_link_state(x, inp.mp, l)
    model_measured(x, inp.mp, y)
    lo, hi = inp.link_off[l], inp.link_off[l + 1]
    U_k = box_half_width(links[l, LK_U], t - links[l, LK_TLAST], cfg)
    bits = np.empty((cfg.packets, hi - lo), np.uint8)
    sat = cell_bits(y[lo:hi], xh[lo:hi], U_k, cfg.packets, bits)
    k = int(links[l, LK_K])
    answer = np.empty(hi - lo + 1)  # the controller's x̂(t_k^+), U(t_k^+)
    with numba.objmode(R="int64"):
        R = Hooks.transmit(k, l, t, L, a, bits, U_k, sat, answer)
    if R < 0:
        raise LoopStopped("the vehicle's node stopped the loop")
    for q in range(X.shape[0]):  # the receptions the ACK reports: its prefix R_k (protocol.reported)
        X[q] = q < R
    R_k, U_before, saturated = spec_link_transmission(cfg, inp, l, t, x, xh, links, keys, acc, j, y, u, X, law)
    # the encoder's (x̂, U) after the jump must be the decoder's; the node's record (R_k, U(t_k), saturated)
    # the simulator's
    desync = links[l, LK_U] != answer[hi - lo] or R_k != R or U_before != U_k or saturated != sat
    for c in range(hi - lo):
        desync = desync or xh[lo + c] != answer[c]
        xh[lo + c] = answer[c]
    if desync:  # never in a correct run: only then a second call into Python
        with numba.objmode():
            Hooks.desync()
    return R_k, U_before, saturated


def clocked_grid_check(x, xh, mp, lost, dt, lost_link_s):
    """The wall clock at a grid point (:meth:`Vehicle.clock`), then the failure rules."""
    L, a = model_channel_state(x, mp)
    with numba.objmode(go="int64"):
        go = Hooks.clock(L, a, x, xh)
    if go == 0:
        raise LoopStopped("the vehicle's node stopped the loop")
    return spec_grid_check(x, xh, mp, lost, dt, lost_link_s)


class Hooks:
    """Where the compiled loop calls into Python: the :class:`Vehicle` that runs (one per process).

    A class, not a function, so that binding the loop (:func:`vnsim.kernel.binding.bind`)
    leaves it alone, and the cached code finds it by name.
    """

    vehicle = None

    @staticmethod
    def transmit(k, l, t, L, a, bits, U_k, saturated, answer):
        return Hooks.vehicle.transmit(k, l, t, L, a, bits, U_k, saturated, answer)

    @staticmethod
    def desync():
        Hooks.vehicle.desync += 1

    @staticmethod
    def clock(L, a, x, xh):
        return Hooks.vehicle.clock(L, a, x, xh)


def engine_loop(scn, trigger):
    """The function :func:`vnsim.engine.fast.kernel` compiles (the engine's loop over paths),
    which the vehicle compiles with its own two roles (:data:`vnsim.engine.loops.KERNEL_LOOP`)."""
    from vnsim.engine import loops

    return loops.KERNEL_LOOP


def vehicle_kernel(scn, trigger):
    """The fast engine's kernel with the two steps above (compiled once, cached on disk by
    :mod:`vnsim.live.compiled`); :func:`run_vehicle` gives it to ``fast.run_chunk`` in place of its own."""
    from vnsim.live.compiled import compiled

    from vnsim.engine import fast

    # the kernel's own roles (trigger kinds dispatched at run time, the lane sizes), then the two steps above
    # the three hooks the kernel layer declares (vnsim.kernel.roles.HOOKS; bind refuses any other name)
    extra = {**fast.kernel_roles(scn, trigger), "link_transmission": networked_transmission,
             "grid_check": clocked_grid_check, "deliver": protocol.reported}
    variant = "vehicle_" + "_".join(str(v) for v in fast.lane_roles(scn, trigger).values())
    # one kernel for every trigger kind it dispatches over (as the fast engine's)
    classes = (type(scn.model),) + fast.channel_classes(scn.channel) + fast.trigger_classes(trigger)
    return compiled(engine_loop(scn, trigger), scn, trigger, variant, extra, top={}, classes=classes)


# --- the node --------------------------------------------------------------------------------------
class Vehicle(Node):
    """The vehicle's endpoint, one thread: sends transmissions, collects their answers, keeps the clock."""

    role = "vehicle"

    def __init__(self, scn, trigger, path, sock, channel, lockstep=True, speed=1.0, controller=None,
                 first_s=FIRST_S):
        # the controller's address: for its heartbeats only (its messages come through the channel)
        super().__init__(scn, trigger, path, {"channel": channel, **({"controller": controller} if controller else {})})
        self.first_s = float(first_s)
        self.attach(sock)
        self.channel = channel
        self.lockstep, self.dt, self.step_s = bool(lockstep), float(scn.dt), float(scn.dt) * float(speed)
        self.k_wait, self.k_done, self.answer = None, -1, {}
        self.grid, self.start, self.misses, self.late_s, self.rtt_s, self.setup_rtt_s = 0, None, 0, [], [], []
        self.tx, self.traj, self.desync, self.error, self.first_hook = [], [], 0, None, None
        self.miss_steps, self.tx_steps = [], []  # grid steps that missed their deadline; that transmitted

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
        if key == "ack":
            R = pk.read_ack(msg.payload)
            if R > self.packets:
                self.count["dropped:bad_index"] += 1
                return
            self.answer[key] = R
        else:
            self.answer[key] = pk.read_control(msg.payload, self.n_tx)

    def exchange(self, k, t, L, a, i, bits):
        """Send transmission ``k`` and wait for its ACK and control message (resending on timeout)."""
        self.k_wait, self.answer = k, {}
        t0 = time.perf_counter()
        flags = 0
        while True:
            out = [self.message(pk.Type.GEOMETRY, k=k, flags=flags, payload=pk.geometry_payload(t, L, a, i))]
            out += [self.message(pk.Type.DATA, k=k, j=j, flags=flags, payload=pk.data_payload(t, i, bits[j - 1]))
                    for j in range(1, self.packets + 1)]
            for data in out:  # back to back: the channel, woken by the first, finds the others queued
                self.send(data, self.channel)
            until = time.perf_counter() + RESEND_S
            while len(self.answer) < 2 and (rest := until - time.perf_counter()) > 0.0:
                self.poll(rest)
            if len(self.answer) == 2:
                break
            if time.perf_counter() - t0 > GIVE_UP_S:
                raise RuntimeError(f"no answer to transmission {k} in {GIVE_UP_S:.0f} s")
            flags = pk.F_RESEND
            self.count["resends"] += 1
        self.k_done, self.k_wait = k, None
        return self.answer["ack"], self.answer["control"], time.perf_counter() - t0

    def publish(self, t, L, a, i):
        self.send(self.message(pk.Type.GEOMETRY, k=self.k_done + 1, flags=pk.F_PUBLISH,
                               payload=pk.geometry_payload(t, L, a, i)), self.channel)

    # --- the hooks of the compiled loop (an exception stops the loop; run_vehicle raises it) ----
    def transmit(self, k, l, t, L, a, bits, U_k, saturated, answer):
        """Transmission ``k`` at ``t``: the R̄ packets (``bits[j]``: packet ``j+1``'s) out, ``R_k``
        back (and the controller's ``x̂(t_k^+)``, ``U(t_k^+)`` into ``answer``); -1 stops the loop.
        The transmission is logged here (``t, R_k, U(t_k), saturated``); the loop checks the log
        against the simulator's step (``desync``)."""
        try:
            if self.first_hook is None:
                self.first_hook = time.perf_counter()
                self.watch(self.first_s)  # the loop runs (compiled, loaded): from now on the peers are watched
            R, (xh_c, U_c), rtt = self.exchange(int(k), float(t), float(L), float(a), self.grid, bits.tolist())
            answer[:-1] = xh_c
            answer[-1] = U_c
            # real time: the transmissions at t = 0 come before the clock starts (and with the first
            # calls of everything: ~0.1 s); they are kept apart from the run's round trips
            (self.rtt_s if self.lockstep or self.start is not None else self.setup_rtt_s).append(rtt)
            self.tx.append((float(t), int(R), float(U_k), bool(saturated)))
            self.tx_steps.append(self.grid + 1)  # in the step that ends at the next grid point
            return int(R)
        except BaseException as exc:  # noqa: BLE001 — Ctrl-C included: the loop stops, run_vehicle raises
            self.error = exc
            return -1

    def clock(self, L, a, x, xh):
        """Grid point ``i`` (counted here): the trajectory, the geometry, the deadline; 0 stops the loop."""
        try:
            self.watch(self.first_s)  # (once)
            self.grid += 1
            t = self.grid * self.dt
            self.traj.append((t, *x.tolist(), *xh.tolist()))
            if self.lockstep:
                self.poll(0.0)
                return 1
            self.publish(t, float(L), float(a), self.grid)
            now = time.perf_counter()
            if self.start is None:  # the run's clock starts with its first step (after the set-up)
                self.start = now - self.step_s
            deadline = self.start + self.grid * self.step_s
            if now > deadline:
                self.misses += 1
                self.late_s.append(now - deadline)
                self.miss_steps.append(self.grid)
                self.start += now - deadline  # the schedule moves on from here: a miss is counted once
                self.poll(0.0)
            else:
                self.wait_until(deadline)
            return 1
        except BaseException as exc:  # noqa: BLE001
            self.error = exc
            return 0


def run_vehicle(scn, trigger, path, sock, channel, lockstep=True, speed=1.0, controller=None, beacon=None,
                first_s=FIRST_S):
    """Run one path as the vehicle; return ``(SchemeStats, live record)`` (module docstring).

    ``controller``: its address, whose heartbeats the vehicle watches too; ``beacon``: this
    node's heartbeat sender (for the counts); ``first_s``: the wait for a peer's first heartbeat
    (:mod:`vnsim.live.heartbeat`), counted from the loop's first call into Python. A lost peer
    stops the loop: :class:`~vnsim.live.heartbeat.PeerLost` is raised.
    """
    from vnsim.engine import fast

    node = Vehicle(scn, trigger, path, sock, channel, lockstep, speed, controller, first_s)
    node.beacon = beacon
    compiled_kernel = vehicle_kernel(scn, trigger)
    runs = []

    def once(*args):  # fast.run_chunk runs a kernel again if the sample log overflowed: not over a network
        if runs:
            raise RuntimeError("vnsim live: the transmission log of the path overflowed")
        runs.append(1)
        return compiled_kernel(*args)

    saved = fast.kernel
    fast.kernel = lambda scn_, trig_: once  # this process runs this one path only
    Hooks.vehicle = node
    wall0 = time.perf_counter()
    no_gc()
    try:
        stats = fast.run_chunk(scn, trigger, [path], n_blocks=1, lanes=1)  # one lane: the clock runs once a step
    except LoopStopped:
        raise node.error from None
    finally:
        gc.enable()
        fast.kernel = saved
        Hooks.vehicle = None
    wall = time.perf_counter() - wall0
    setup = (node.first_hook or wall0) - wall0
    live = {"wall_s": wall, "setup_s": setup, "steps": node.grid, "deadline_misses": node.misses,
            "late_s": node.late_s, "miss_steps": node.miss_steps, "tx_steps": node.tx_steps,
            "round_trip_s": node.rtt_s, "setup_round_trip_s": node.setup_rtt_s, "desync": node.desync, "tx": node.tx,
            "traj": node.traj, "state_names": list(scn.model.state_names), "n_state": int(scn.model.n_state),
            "node": node.stats()}
    return stats, live
