"""G, Ω_x, T(x), the Zeno bound and the check of the SD-EBB bound against a channel (docs/semantics.md#theory)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vnsim.channel.base import Channel, expected_resolution
from vnsim.channel.sdebb import SDEBB
from vnsim.triggers.self_triggered import SelfTriggered, transmission_interval


def exact_G(channel: Channel, L, alpha):
    """Exact ``E[2^{−R}]`` of ``channel`` at state ``(L, α)``, chain at stationarity (docs/semantics.md#triggers)."""
    return expected_resolution(channel.distribution(L, alpha))


def in_omega(trigger: SelfTriggered, channel: Channel, L, alpha):
    """Membership in ``Ω_x = {x : ρ G(x) < 1}`` for the trigger's ``G``."""
    return trigger.rho * trigger.G_value(channel, L, alpha) < 1.0


def interval_at(trigger: SelfTriggered, channel: Channel, L, alpha):
    """The map ``x ↦ T(x)`` actually used by the scheduler (floor and fallback included)."""
    t_next, _ = trigger.schedule(channel, np.zeros(np.shape(L)), np.asarray(L, float), np.asarray(alpha, float))
    return t_next


def zeno_bound(trigger: SelfTriggered, channel: Channel, L_grid, alpha_grid):
    """``Δ = min T(x)`` of the (TI) formula over the part of a grid inside ``Ω_x``.

    Returns ``(Δ, fraction of grid points inside Ω_x)``; ``Δ = nan`` if none is.
    """
    L, A = np.meshgrid(np.asarray(L_grid, float), np.asarray(alpha_grid, float), indexing="ij")
    G = trigger.G_value(channel, L, A)
    inside = trigger.rho * G < 1.0
    T = transmission_interval(G, trigger.L_e, trigger.rho, trigger.c)
    delta = float(T[inside].min()) if inside.any() else float("nan")
    return delta, float(inside.mean())


def calibrate_c(G0: float, L_e: float, rho: float, T_target: float) -> float:
    """Margin ``c`` that makes the (TI) interval equal ``T_target`` at a state with ``G = G0`` (docs/decisions.md#calibrated-c).

    Solving ``T = (1/L_e) ln(1 + (1 − ρG)/(ρG + c))`` for ``c`` gives
    ``c = (1 − ρG) / (e^{L_e T} − 1) − ρG``.

    Raises
    ------
    ValueError if the state is outside Ω_x or no ``c >= 0`` reaches ``T_target``.
    """
    if rho * G0 >= 1.0:
        raise ValueError(f"state is outside Omega_x (rho*G = {rho * G0:.4g} >= 1): no interval to calibrate")
    with np.errstate(over="ignore"):  # e^{L_e T} beyond the float range: c → −ρG < 0, refused below
        c = (1.0 - rho * G0) / np.expm1(L_e * T_target) - rho * G0
    if c < 0:
        T_max = np.log1p((1.0 - rho * G0) / (rho * G0)) / L_e if G0 > 0 else np.inf
        raise ValueError(f"T = {T_target} s needs c < 0; the largest interval at this state is {T_max:.4g} s (c = 0)")
    return float(c)


@dataclass(frozen=True)
class SDEBBCheck:
    """Comparison of the SD-EBB functions with a channel's exact law of ``R`` at some states.

    Attributes
    ----------
    G_sdebb : Lemma 1's ``G`` from ``h, γ``
    G_exact : exact ``E[2^{−R}]`` of the channel
    bound_holds : ``G_exact <= G_sdebb`` (Lemma 1's conclusion) per state
    ebb_holds : ``Pr{R <= h − σ} <= e^{−γσ}`` for every σ on a grid of ``[0, h]`` per state
    worst_sigma_violation : ``max_σ (Pr{R <= h − σ} − e^{−γσ})`` (positive = violated)
    """

    L: np.ndarray
    alpha: np.ndarray
    G_sdebb: np.ndarray
    G_exact: np.ndarray
    bound_holds: np.ndarray
    ebb_holds: np.ndarray
    worst_sigma_violation: np.ndarray

    @property
    def holds(self) -> bool:
        return bool(np.all(self.bound_holds) and np.all(self.ebb_holds))


def check_sdebb(sdebb: SDEBB, channel: Channel, L, alpha, n_sigma: int = 201) -> SDEBBCheck:
    """Check the SD-EBB bound (ineq:EBB) and Lemma 1 against ``channel`` at states ``(L, α)``."""
    L = np.atleast_1d(np.asarray(L, float))
    alpha = np.atleast_1d(np.asarray(alpha, float))
    L, alpha = np.broadcast_arrays(L, alpha)
    law = channel.distribution(L, alpha)
    cdf = np.cumsum(law, axis=-1)  # Pr{R <= r}
    h = sdebb.h(L, alpha)
    gam = sdebb.gamma(L, alpha)
    frac = np.linspace(0.0, 1.0, n_sigma)
    sigma = h[..., None] * frac  # σ ∈ [0, h]
    thr = np.floor(h[..., None] - sigma + 1e-12)  # R <= h − σ  ⇔  R <= ⌊h − σ⌋
    idx = np.clip(thr, -1, law.shape[-1] - 1).astype(int)
    lhs = np.where(idx >= 0, np.take_along_axis(cdf, np.maximum(idx, 0), axis=-1), 0.0)
    rhs = np.exp(-gam[..., None] * sigma)
    viol = (lhs - rhs).max(axis=-1)
    G_s = sdebb.G(L, alpha)
    G_e = expected_resolution(law)
    return SDEBBCheck(L, alpha, G_s, G_e, G_e <= G_s + 1e-15, viol <= 1e-12, viol)
