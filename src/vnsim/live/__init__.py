"""``vnsim live``: the vehicle, the channel emulator and the controller as separate programs over UDP.

:mod:`~vnsim.live.packets` (the wire format), :mod:`~vnsim.live.protocol` (SPEC 4's
transmission split across the nodes, by calling the block functions),
:mod:`~vnsim.live.nodes` (the three asyncio nodes), :mod:`~vnsim.live.launcher` (start them
as OS processes on the loopback, collect, write ``DIR``). The README's "Live mode" section
is the user's reference.
"""
