"""Ideal channel: every packet arrives (for tests and references).

It ignores the antenna range but not deep fades, so a fade can still be
studied in isolation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vnsim.channel.base import Channel, ChannelMath


def ideal_init(L, alpha, u, cp):
    """``ChannelMath.init``: no state."""
    return True


def ideal_packets(L, alpha, L_prev, alpha_prev, gap, g, u, cp, X):
    """``ChannelMath.packets``: every packet arrives."""
    for j in range(X.shape[0]):
        X[j] = True
    return g


def ideal_law(L, alpha, cp, out):
    """``ChannelMath.law``: ``R = R̄`` surely."""
    for r in range(out.shape[0]):
        out[r] = 0.0
    out[out.shape[0] - 1] = 1.0


@dataclass(frozen=True)
class Ideal(Channel):
    """All ``R̄`` packets received at every transmission."""

    directional = False
    math = ChannelMath(init=ideal_init, packets=ideal_packets, law=ideal_law)
