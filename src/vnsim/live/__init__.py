"""``vnsim live``: the vehicle, the channel emulator and the controller as separate programs over UDP.

:mod:`~vnsim.live.packets` (the wire format), :mod:`~vnsim.live.protocol` (docs/semantics.md#one-path's
transmission split across the nodes, by calling the block functions),
:mod:`~vnsim.live.nodes` (the receive filter, the socket loop, the channel and the
controller), :mod:`~vnsim.live.vehicle` (the fast engine's loop with the network and the
clock in it), :mod:`~vnsim.live.compiled` (numba, cached), :mod:`~vnsim.live.launcher`
(start the nodes as OS processes on the loopback, collect, write ``DIR``). The README's
"Live mode" section is the user's reference.
"""
