"""Two arguments about the paper computed from the scenario, and the design numbers the claims need.

Nothing here is typed in: every number comes from the scenario's blocks (the
channel's ``R̄``, the SD-EBB ``h, γ``, the model's ``L_x``, the triggers'
``L_e, ρ, c``), so a scenario with other constants gives other numbers. The
verdict rules are in :mod:`vnsim.experiments.reproduce.claims` (``FINDING_RULES``).

A1 (docs/decisions.md#lemma1-floor). ``R ≤ R̄`` packets, so ``E[2^{−R}] ≥ 2^{−R̄}`` for *any*
channel. Lemma 1's ``G_sdebb = e^{−hγ}(1 + hγ)`` can therefore bound
``E[2^{−R}]`` at a state only if ``G_sdebb ≥ 2^{−R̄}`` there. For the paper's
functions ``hγ = h_gain R̄ γ_gain e^{−h_decay r} / r`` falls with
``r = L/(p cos α)`` and ``G`` falls with ``hγ``, so ``G_sdebb`` rises with
``r``: ``G_sdebb < 2^{−R̄}`` exactly where ``r < r*``, ``G_sdebb(r*) = 2^{−R̄}``
(2.825 for the paper's constants).

A2. Theorem 1's margin is ``c = L_x χ̄1 / (L_e w1)``; the α–L model's own
``L_x = 0`` makes ``c = 0`` whatever ``χ̄1`` is, and ``c = 0`` is the longest
interval any ``c ≥ 0`` gives. (TI) at ``c = 0`` from ``x(0)``: 0.225 s with the
exact ``G``, 1.61 s with SD-EBB — not the paper's 0.04 s.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from vnsim.channel.gilbert_elliott import channel_ratio
from vnsim.theory import exact_G, interval_at
from vnsim.triggers import SelfTriggered
from vnsim.triggers.self_triggered import transmission_interval


def floor_radius(sdebb, packets: int) -> float:
    """``r*`` with ``G_sdebb(r*) = 2^{−R̄}``: below it Lemma 1's G is under the floor of every channel.

    ``G_sdebb`` of the paper's functions depends on the state only through ``r``; it is evaluated
    at ``(L, α) = (r p, 0)`` with the block's own ``h``, ``γ``. Raises ``ValueError`` if ``G_sdebb``
    does not cross the floor on ``r ∈ (1e-9, 1e6)``.
    """
    floor = 2.0 ** -packets

    def gap(r):
        return float(sdebb.G(np.array([r * sdebb.power]), np.array([0.0]))[0]) - floor

    lo, hi = 1e-9, 1e6
    if not (gap(lo) < 0 < gap(hi)):
        raise ValueError("G_sdebb does not cross 2^-R̄ on r in (1e-9, 1e6)")
    return float(brentq(gap, lo, hi, xtol=1e-13, rtol=1e-13))


def floor_argument(sdebb, channel, L_grid, alpha_grid_deg, points: dict) -> dict:
    """A1's numbers: ``r*``, the fraction of the ``(L, α)`` grid with ``G_sdebb < 2^{−R̄}``, and named points.

    Parameters
    ----------
    sdebb : :class:`vnsim.channel.SDEBB`; channel : the scenario's channel (its ``packets`` is R̄)
    L_grid (m), alpha_grid_deg (deg) : the SD-EBB-check grid
    points : ``{name: (L m, α deg)}``, e.g. x(0) and the set-point
    """
    R = int(channel.packets)
    floor = 2.0 ** -R
    r_star = floor_radius(sdebb, R)
    LL, AA = np.meshgrid(np.asarray(L_grid, float), np.radians(np.asarray(alpha_grid_deg, float)))
    G = sdebb.G(LL, AA)
    out = {"Rbar": R, "floor": floor, "r_star": r_star, "grid_points": int(G.size),
           "grid_fraction_below": float(np.mean(G < floor)), "points": {}}
    for name, (L, a_deg) in points.items():
        a = math.radians(a_deg)
        out["points"][name] = {
            "L": float(L), "alpha_deg": float(a_deg), "r": float(channel_ratio(L, a, sdebb.power)),
            "G_sdebb": float(sdebb.G(np.array([L]), np.array([a]))[0]),
            "G_exact": float(exact_G(channel, L, a))}
    return out


def c0_argument(scn) -> dict:
    """A2's numbers: ``c`` from the paper's constants and ``T(x(0))`` from (TI) at it, per self-triggered scheme.

    ``c = None`` when the model's ``L_x > 0`` (then ``c`` needs ``χ̄1``, which the paper does not give).
    """
    model, ch = scn.model, scn.channel
    b = model.error_bound()
    x0 = model.initial_state()
    L0, a0 = float(x0[0]), float(x0[1])
    c = 0.0 if b.L_x == 0 else None
    out = {"L_x": float(b.L_x), "c": c, "x0": {"L": L0, "alpha_deg": math.degrees(a0)}, "schemes": {}}
    for t in scn.triggers:
        if not isinstance(t, SelfTriggered):
            continue
        G = float(t.G_value(ch, np.array([L0]), np.array([a0]))[0])
        T = float(transmission_interval(G, t.L_e, t.rho, c)) if c is not None else float("nan")
        out["schemes"][t.name] = {"G": t.G, "G_x0": G, "L_e": float(t.L_e), "rho": float(t.rho), "T_x0": T}
    return out


def design_inputs(scn) -> dict:
    """``{"dt": s, "T_x0": {scheme: s}, "T_floor": {scheme: s}}``: the event-check grid, each ST scheme's
    designed first interval and its floor.

    ``T_x0`` is the scheduler's own ``T(x(0))`` (floor included) with the scenario's calibrated ``c``
    (docs/decisions.md#calibrated-c); C3 and C6 compare the measured ``T_min`` with it.
    """
    x0 = scn.model.initial_state()
    L0, a0 = np.array([float(x0[0])]), np.array([float(x0[1])])
    return {"dt": float(scn.dt),
            "T_x0": {t.name: float(interval_at(t, scn.channel, L0, a0)[0])
                     for t in scn.triggers if isinstance(t, SelfTriggered)},
            "T_floor": {t.name: float(t.T_floor) for t in scn.triggers if isinstance(t, SelfTriggered)}}
