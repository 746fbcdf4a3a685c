"""Each live node watches its two peers: a heartbeat datagram, and an exit when a peer falls silent.

Every node sends a small heartbeat datagram (:data:`vnsim.live.packets.Type.HEARTBEAT`,
its role in the payload) every :data:`HEARTBEAT_S` seconds straight to each of the other
two nodes, the vehicle and the controller included, which otherwise hear each other only
through the channel: so a dead node is noticed by both others at once, not by one and
then, after that one's exit, by the last. The sending is a daemon thread
(:class:`Beacon`) started as soon as the node's socket exists, before anything is
compiled, so a node that compiles for tens of seconds is still seen alive.

The receiving side is the node's own loop (:meth:`vnsim.live.node.Node.watch`): a
heartbeat passes the receive filter like any message (the link, the sender's address for
the role it names, duplicates) and stamps the time its role was last heard; every
:data:`CHECK_S` s the loop looks, and raises :class:`PeerLost` for a peer

* heard before and silent for more than :data:`DEAD_S` s (dead, killed, its host gone), or
* heard before, flagged BUSY (still setting up: loading or compiling its steps), and silent
  for more than :data:`BUSY_DEAD_S` s (a compile may hold the GIL, and with it the heartbeat
  thread, for a good part of a second), or
* never heard within ``first_s`` s of the loop's start (``vnsim live-node --peer-wait``,
  default :data:`FIRST_S`; not started, or started for another path or scenario, whose
  heartbeats the filter drops as another link).

A node that lost a peer writes one line naming it and exits with status :data:`EXIT_PEER`
at once (``os._exit``: nothing of the run is left to save; the channel and the controller
have written their counters first). So a dead peer is noticed 1.05–1.25 s after it died
(``DEAD_S`` minus up to one heartbeat interval, plus up to one check interval); a peer is
declared dead only after 8 heartbeats in a row did not come, which on a loaded machine
leaves room for a node that is not scheduled for a while. The vehicle that finished its path
says so with heartbeats flagged BYE; the channel and the controller then end as after
SIGTERM (status 0, counters written) instead of reporting it lost.

The heartbeats carry no simulation data and change no state a result is computed from:
the path is the same with them (the lockstep equality tests run with them). They appear
in ``live.json`` only as counts (``sent:heartbeat``, ``accepted:heartbeat``).
"""

from __future__ import annotations

import threading
import time

from vnsim.live import packets as pk

#: seconds between two heartbeats to each peer
HEARTBEAT_S = 0.15
#: seconds of silence after which a peer heard before counts as dead
DEAD_S = 1.2
#: the same for a peer whose last heartbeat said BUSY (setting up: a compile holds the GIL for up to
#: ~0.6 s at a time on this shared machine, and a loaded machine may not run the process for a while)
BUSY_DEAD_S = 10.0
#: seconds between two looks at the peers
CHECK_S = 0.05
#: seconds a node waits for a peer's first heartbeat once its loop runs (``--peer-wait``)
FIRST_S = 2.0
#: exit status of a node that lost a peer
EXIT_PEER = 3
#: BYE heartbeats sent at the end (UDP: one may be lost; the peers stop at the first)
BYE_COPIES = 3


class PeerLost(RuntimeError):
    """A peer node is dead, left, or never started (the message is the node's one line)."""

    def __init__(self, role: str, addr, what: str):
        super().__init__(f"the {role} node at {addr[0]}:{addr[1]} {what}")
        self.role = role


class Beacon:
    """The thread that sends this node's heartbeats to its peers.

    Parameters
    ----------
    sock : the node's UDP socket (``sendto`` from a second thread is safe; the main thread's
        counters are not touched: this thread counts in :attr:`sent`)
    role : this node's role
    link, packets : the link id and R̄ of the run (the receive filter checks both)
    peers : role → ``(ip, port)`` of the other nodes
    interval : seconds between two heartbeats
    """

    def __init__(self, sock, role: str, link: int, packets: int, peers: dict, interval: float = HEARTBEAT_S):
        self.sock, self.role, self.link, self.packets = sock, role, int(link) & 0xFFFF, int(packets)
        self.peers = {r: a for r, a in peers.items() if r != role}
        self.interval = float(interval)
        self.sent = 0
        self.send_errors = 0
        self.busy = True  # until the node's loop runs (Node.watch): heartbeats flagged BUSY
        self._seq = 0  # its own sequence numbers: the receiver keeps heartbeats apart from other messages
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name=f"vnsim-heartbeat-{role}", daemon=True)

    def start(self) -> "Beacon":
        self._thread.start()
        return self

    def _beat(self, flags: int = 0) -> None:
        payload = pk.heartbeat_payload(self.role)
        for addr in self.peers.values():
            self._seq = (self._seq + 1) & 0xFFFFFFFF
            data = pk.encode(pk.Type.HEARTBEAT, flags=flags | (pk.F_BUSY if self.busy else 0), Rbar=self.packets, link=self.link, seq=self._seq,
                             send_ns=time.monotonic_ns(), payload=payload)
            try:
                self.sock.sendto(data, addr)
                self.sent += 1
            except OSError:  # a full buffer, or ICMP unreachable from a peer not (yet) there
                self.send_errors += 1

    def _loop(self) -> None:
        while True:
            try:
                self._beat()
            except Exception:  # noqa: BLE001 - the socket closed at exit: the thread just ends
                return
            if self._stop.wait(self.interval):
                return

    def stop(self, bye: bool = False) -> None:
        """Stop the heartbeats; ``bye``: tell the peers this node is done (:data:`BYE_COPIES` times)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        if bye:
            for _ in range(BYE_COPIES):
                self._beat(pk.F_BYE)
