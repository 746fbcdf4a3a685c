"""``vnsim live``: the vehicle, the channel emulator and the controller as separate programs over UDP.

:mod:`~vnsim.live.packets` (the wire format), :mod:`~vnsim.live.protocol` (docs/semantics.md#one-path's
transmission split across the nodes, by calling the block functions),
:mod:`~vnsim.live.node` (what the nodes share: the receive filter, the counters, the socket
loop), :mod:`~vnsim.live.heartbeat` (each node watches its peers), the three roles
:mod:`~vnsim.live.channel_node`, :mod:`~vnsim.live.controller` and :mod:`~vnsim.live.vehicle`
(the fast engine's loop with the network and the clock in it), :mod:`~vnsim.live.serve` (one
node as a program), :mod:`~vnsim.live.compiled` (numba, cached), :mod:`~vnsim.live.launcher`
(start the nodes as OS processes on the loopback, collect, write ``DIR``). The README's
"Live mode" section is the user's reference.
"""
