"""I.i.d. outage channel of Example 2 (eq:probability-reception).

Each packet is received independently with probability
``ϖ(x) = exp(−γ0 N0 L^ν / (p cos α))``: the complement of the outage
probability of a Rayleigh-faded link (``g²`` exponential) with path loss and
antenna gain ``ϑ(x) = cos α / L^ν``. ``threshold`` is ``γ0 N0`` and ``nu`` the
path-loss exponent (paper: ν ∈ [2, 4]); the defaults (0.1, 2) are our choice
and give ϖ ≈ 0.8 at the paper's set-point and ≈ 0.04 at its initial state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vnsim.channel.base import C_COUNT, C_EXTRA, C_POWER, Channel, ChannelMath, in_antenna_range, prefix_law


def reception_probability(L, alpha, power, threshold, nu):
    """``ϖ(x)`` of eq:probability-reception; 0 outside the antenna range (no NaN)."""
    ok = in_antenna_range(alpha)
    cos = np.where(ok, np.cos(alpha), 1.0)
    return np.where(ok, np.exp(-threshold * np.power(np.abs(L), nu) / (power * cos)), 0.0)


def _w(L, alpha, cp):
    return reception_probability(L, alpha, cp[C_POWER], cp[C_EXTRA], cp[C_EXTRA + 1])


def outage_init(L, alpha, u, cp):
    """``ChannelMath.init``: memoryless, no state."""
    return True


def outage_packets(L, alpha, L_prev, alpha_prev, gap, g, u, cp, X):
    """``ChannelMath.packets``: each packet i.i.d. Bernoulli(ϖ(x))."""
    w = _w(L, alpha, cp)
    for j in range(X.shape[0]):
        X[j] = u[j + 1] < w
    return g


def outage_law(L, alpha, cp, out):
    """``ChannelMath.law``: binomial for ``"count"``, geometric prefix for ``"prefix"``."""
    packets = out.shape[0] - 1
    w = _w(L, alpha, cp)
    if cp[C_COUNT] != 0.0:
        comb = 1.0  # C(R̄, r), updated in place (scipy's binom.pmf up to round-off)
        for r in range(packets + 1):
            out[r] = comb * np.power(w, float(r)) * np.power(1.0 - w, float(packets - r))
            comb = comb * (packets - r) / (r + 1)
    else:
        prefix_law(w, w, packets, out)


@dataclass(frozen=True)
class IIDOutage(Channel):
    """Memoryless channel: packets i.i.d. Bernoulli(ϖ(x))."""

    threshold: float = 0.1
    nu: float = 2.0
    math = ChannelMath(init=outage_init, packets=outage_packets, law=outage_law)

    def _extra_params(self):
        return (self.threshold, self.nu)
