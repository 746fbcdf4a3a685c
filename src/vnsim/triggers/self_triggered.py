"""Self-triggered transmission, eq. (TI) of Theorem 1 (docs/semantics.md#triggers)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from vnsim.channel.base import Channel, resolution
from vnsim.channel.sdebb import SDEBB, G_from_h_gamma, sdebb_gamma, sdebb_h
from vnsim.triggers.base import Trigger, TriggerMath, never_fires
from vnsim.kernel.roles import channel_law

#: indices into ``SelfTriggered.params()``
(T_MARKOV, T_LE, T_RHO, T_C, T_FLOOR, T_SD_POWER, T_SD_PACKETS, T_SD_HGAIN, T_SD_HDECAY,
 T_SD_GGAIN) = range(10)


def transmission_interval(G, L_e, rho, c):
    """Transmission interval of Theorem 1, eq. (TI).

    ``T = (1/L_e) ln(1 + (1 − ρ G) / (ρ G + c))`` with ``ρ = w2/w1`` and
    ``c = L_x χ̄1 / (L_e w1)``. Returns NaN-free ``0`` where ``ρ G >= 1``
    (outside ``Ω_x``, where the formula gives no positive interval).
    With ``c = 0`` and ``G → 0`` the interval tends to ``+inf``, which is returned
    without dividing (no floating-point overflow warning).
    """
    num = 1.0 - rho * G
    den = rho * G + c
    inside = num > 0
    unbounded = den <= num * 1e-300  # num / den would overflow, or den = 0: T = +inf
    arg = num / np.where(unbounded, 1.0, den)
    return np.where(inside, np.where(unbounded, np.inf, np.log1p(arg) / L_e), 0.0)


def G_at(L, alpha, tp, cp, law):
    """``G(x)`` at channel state ``(L, α)`` (one path): exact ``E[2^{−R}]`` or Lemma 1's bound."""
    if tp[T_MARKOV] != 0.0:
        channel_law(L, alpha, cp, law)
        return resolution(law)
    h = sdebb_h(L, alpha, tp[T_SD_POWER], tp[T_SD_PACKETS], tp[T_SD_HGAIN], tp[T_SD_HDECAY])
    return G_from_h_gamma(h, sdebb_gamma(L, alpha, tp[T_SD_POWER], tp[T_SD_GGAIN]))


def self_schedule(t, L, alpha, tp, cp, law):
    """``TriggerMath.schedule``: ``t + T`` with ``T`` of (TI), or ``T_floor`` outside ``Ω_x``.

    Outside ``Ω_x = {ρ G < 1}`` the interval is ``T_floor``; inside it is
    ``max(T_TI, T_floor)`` so no interval is ever below the floor.
    """
    G = G_at(L, alpha, tp, cp, law)
    outside = tp[T_RHO] * G >= 1.0
    T = transmission_interval(G, tp[T_LE], tp[T_RHO], tp[T_C])
    if outside:
        T = tp[T_FLOOR]
    elif T < tp[T_FLOOR]:
        T = tp[T_FLOOR]
    return t + T, outside


@dataclass(frozen=True)
class SelfTriggered(Trigger):
    """Self-triggered scheduler (TI) with ``G`` from the SD-EBB bound or the exact chain.

    Parameters
    ----------
    name : label in results
    G : ``"sdebb"`` (Lemma 1 with the paper's ``h, γ``) or ``"markov"`` (exact
        ``E[2^{−R}]`` of the channel at stationarity — the sound version)
    L_e, rho, c : constants of (TI)
    T_floor : interval used outside ``Ω_x`` and lower bound on every interval (s)
    sdebb : the SD-EBB functions used when ``G = "sdebb"``
    """

    name: str
    G: str
    L_e: float
    rho: float
    c: float
    T_floor: float
    sdebb: SDEBB
    kind: str = "self"
    math: ClassVar[TriggerMath] = TriggerMath(schedule=self_schedule, fires=never_fires)
    checks_grid: ClassVar[bool] = False

    def params(self) -> np.ndarray:
        sd = self.sdebb
        return np.array([1.0 if self.G == "markov" else 0.0, self.L_e, self.rho, self.c, self.T_floor,
                         sd.power, sd.packets, sd.h_gain, sd.h_decay, sd.gamma_gain], dtype=np.float64)

    def G_value(self, channel: Channel, L, alpha):
        """``G(x)`` at the channel states ``(L, α)`` (arrays); 1 outside the antenna range."""
        from vnsim.kernel.binding import LIBM, bind

        # the reference engine's namespace (NumPy and vnsim's elementary functions, in Python): its bits
        fn = bind(G_at, LIBM, {"channel_law": channel.math.law})
        L, alpha = np.broadcast_arrays(np.asarray(L, float), np.asarray(alpha, float))
        tp, cp, law = self.params(), channel.params(), np.zeros(channel.packets + 1)
        out = np.zeros(L.shape)
        for i in np.ndindex(L.shape):
            out[i] = fn(float(L[i]), float(alpha[i]), tp, cp, law)
        return out
