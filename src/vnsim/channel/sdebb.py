"""SD-EBB characterisation of the channel (ineq:EBB) and Lemma 1's ``G``.

``Pr{R_k <= h(x) − σ} <= exp(−γ(x) σ)``, ``σ ∈ [0, h(x)]``. The paper's
functions: ``h = 0.8 R̄ e^{−0.25 r}``, ``γ = 8 p cos α / L = 8 / r``, with
``r = L / (p cos α)``. Outside the antenna range ``h = 0`` (nothing is
received), so ``G = 1``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vnsim.channel.gilbert_elliott import channel_ratio


@dataclass(frozen=True)
class SDEBB:
    """Paper's SD-EBB functions ``h``, ``γ`` with their constants.

    Parameters
    ----------
    power : p; packets : R̄
    h_gain : 0.8 (``h = h_gain R̄ e^{−h_decay r}``); h_decay : 0.25
    gamma_gain : 8 (``γ = gamma_gain / r``)
    """

    power: float = 8.0
    packets: int = 4
    h_gain: float = 0.8
    h_decay: float = 0.25
    gamma_gain: float = 8.0

    def h(self, L, alpha):
        """Threshold ``h(x)`` (packets)."""
        return sdebb_h(L, alpha, self.power, self.packets, self.h_gain, self.h_decay)

    def gamma(self, L, alpha):
        """Exponent ``γ(x)`` (1/packet)."""
        return sdebb_gamma(L, alpha, self.power, self.gamma_gain)

    def G(self, L, alpha):
        """Lemma 1: ``G = e^{−hγ}(1 + hγ)``, a bound on ``E[2^{−R}]`` if the SD-EBB bound holds."""
        return G_from_h_gamma(self.h(L, alpha), self.gamma(L, alpha))


def sdebb_h(L, alpha, power, packets, h_gain, h_decay):
    """``h(x) = h_gain R̄ e^{−h_decay r}``; 0 outside the antenna range (nothing is received)."""
    r = channel_ratio(L, alpha, power)
    fin = np.isfinite(r)
    return np.where(fin, h_gain * packets * np.exp(-h_decay * np.where(fin, r, 0.0)), 0.0)


def sdebb_gamma(L, alpha, power, gamma_gain):
    """``γ(x) = gamma_gain / r``; 0 outside the antenna range."""
    r = channel_ratio(L, alpha, power)
    ok = np.isfinite(r) & (r > 0)
    return np.where(ok, gamma_gain / np.where(ok, r, 1.0), 0.0)


def G_from_h_gamma(h, gamma):
    """``G = e^{−hγ} (1 + hγ)`` of Lemma 1 (lem:G)."""
    y = h * gamma
    return np.exp(-y) * (1.0 + y)
