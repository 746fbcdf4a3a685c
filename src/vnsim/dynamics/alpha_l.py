"""α–L leader–follower formation (paper sec. "Leader-Follower α-L Formation Control").

The math lives in :func:`closed_loop` and :func:`alpha_predictor`, pure
functions on floats or arrays, so the compiled engine calls the same code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vnsim.dynamics.base import ErrorBound, ModelMath, VehicleModel
from vnsim.kernel.trig import sincos


def closed_loop(L, alpha, alpha_hat, n1, n2, Ld, alphad, K_L, K_alpha, kv, kw):
    """Right-hand side of eq:closed-loop with ``g_v(L) = kv L``, ``g_ω(α) = kw α``.

    The paper's ``w_1`` in the α equation is a typo for ``n1`` (docs/semantics.md#vehicle-dynamics).

    Returns
    -------
    (dL/dt, dα/dt)
    """
    v1 = kv * L + n1
    s_a, c_a = sincos(alpha)  # one range reduction for sin and cos of each angle (vnsim.kernel.trig)
    s_h, c_h = sincos(alpha_hat)
    dL = K_L * (Ld - L) + v1 * (c_a - c_h)
    dalpha = (
        v1 / L * (s_h - s_a)
        + K_alpha * (alphad - alpha_hat)
        + kw * alpha
        + n2
        - kw * alpha_hat
    )
    return dL, dalpha


def alpha_predictor(alpha_hat, alphad, K_alpha):
    """Nominal predictor of the bearing angle, eq:pre_alpha."""
    return K_alpha * (alphad - alpha_hat)


#: indices into ``AlphaLFormation.params()``
P_LD, P_ALPHAD, P_KL, P_KALPHA, P_KV, P_KW, P_D = range(7)


def alpha_l_rhs(x, xh, w, p, out):
    """``ModelMath.rhs`` of the reduced model: eq:closed-loop on ``x = (L, α)``, ``xh = (α̂,)``."""
    dL, da = closed_loop(x[0], x[1], xh[0], w[0], w[1], p[P_LD], p[P_ALPHAD], p[P_KL], p[P_KALPHA],
                         p[P_KV], p[P_KW])
    out[0] = dL
    out[1] = da


def alpha_l_predictor(x, xh, p, out):
    """``ModelMath.predictor``: eq:pre_alpha (both ends run it)."""
    out[0] = alpha_predictor(xh[0], p[P_ALPHAD], p[P_KALPHA])


def alpha_l_measured(x, p, out):
    """``ModelMath.measured``: only α is transmitted."""
    out[0] = x[1]


def alpha_l_outputs(x, p, out):
    """``ModelMath.outputs``: ``(L, α)``."""
    out[0] = x[0]
    out[1] = x[1]


def alpha_l_channel_state(x, p):
    """``ModelMath.channel_state``: the channel sees ``(L, α)``."""
    return x[0], x[1]


#: The bearing beyond which the reduced model means nothing (rad): ``α`` is an angle of the relative
#: pose, in ``(−π, π]``; eq:closed-loop does not wrap it, and past ±180° its unwrapped value (which the
#: leader's turn law ``ω1 = kw α`` multiplies) is no longer the geometry's bearing.
ALPHA_MAX = float(np.pi)
#: values of :func:`alpha_l_broken`
BROKEN_L, BROKEN_ALPHA = 1.0, 2.0


def alpha_l_broken(x, p):
    """``ModelMath.broken``: undefined at ``L <= 0`` (1) and past the bearing bound ``|α| > ALPHA_MAX`` (2).

    A path that left the antenna range and whose α runs away (an audit saw 10^5 degrees within the
    1 s lost-link grace) stops at the first grid point past ±180°, in both engines (they call this
    through ``grid_check``), with the reason ``"bearing beyond ±180°"``; 0 where defined.
    """
    return np.where(x[0] <= 0.0, BROKEN_L, np.where(np.abs(x[1]) > ALPHA_MAX, BROKEN_ALPHA, 0.0 * x[0]))


def certified_L_e(kv: float, kw: float, M: float, L_min: float) -> float:
    """Error-growth constant of ``e = α − α̂`` derived from the gains (docs/semantics.md#vehicle-dynamics).

    ``de/dt = kw e − (kv L + n1)/L (sin α − sin α̂) + n2`` and
    ``|sin α − sin α̂| <= |e|`` give ``|de/dt| <= (|kw| + |kv| + M/L_min)|e| + |n2|``.
    The ``M / L_min`` term comes from the disturbance ``n1`` in the speed; it is
    only valid while ``L >= L_min``.
    """
    extra = M / L_min if M > 0 else 0.0
    return abs(kw) + abs(kv) + extra


@dataclass(frozen=True)
class AlphaLFormation(VehicleModel):
    """What every model of the α–L formation shares: parameters, set-point, predictor, bound.

    Only α is transmitted (n = 1); the follower's controller uses α̂ and the
    exact L. Subclasses give the plant (reduced ``(L, α)`` or two unicycles).

    Parameters
    ----------
    L0 : initial distance (m)
    alpha0 : initial bearing (rad)
    Ld, alphad : set-point (m, rad)
    K_L, K_alpha : controller gains (1/s)
    kv : leader speed gain, ``v1 = kv L`` (1/s), paper 0.8
    kw : leader turn gain, ``ω1 = kw α`` (1/s), paper 2.2
    M : disturbance bound on ``n1, n2``
    L_min : stated lower bound on L used in the certified bound when ``M > 0`` (m)
    """

    L0: float = 15.0
    alpha0: float = np.deg2rad(-30.0)
    Ld: float = 4.0
    alphad: float = np.deg2rad(20.0)
    K_L: float = 1.0
    K_alpha: float = 1.0
    kv: float = 0.8
    kw: float = 2.2
    M: float = 0.0
    L_min: float = 1.0

    output_names = ("L", "alpha")
    output_units = ("m", "rad")
    tx_names = ("alpha",)
    tx_units = ("rad",)
    n_dist = 2

    @property
    def n_tx(self) -> int:
        return 1

    def initial_estimate(self):
        return np.zeros(1)

    def default_U0(self) -> float:
        """π/2: the antenna half-range, so the initial box holds every α the link allows."""
        return float(np.pi / 2)

    def params(self):
        return np.array([self.Ld, self.alphad, self.K_L, self.K_alpha, self.kv, self.kw,
                         getattr(self, "d", 0.0)], dtype=np.float64)

    def tx_bounds(self):
        """The leader's antenna covers ``|α| < π/2``: a reception proves α lies there."""
        return np.array([[-np.pi / 2, np.pi / 2]])

    @property
    def setpoint(self):
        return np.array([self.Ld, self.alphad])

    def error_bound(self):
        return ErrorBound(L_e=certified_L_e(self.kv, self.kw, self.M, self.L_min),
                          L_x=0.0, L_w=1.0, w1=1.0, w2=1.0, M=self.M)

    def failure_reason(self, reason: str, detail: float) -> str:
        """``"bearing beyond ±180°"`` where :func:`alpha_l_broken` says so; else the engine's reason."""
        if reason == "undefined" and detail == BROKEN_ALPHA:
            return "bearing beyond ±180°"
        return reason



@dataclass(frozen=True)
class AlphaL(AlphaLFormation):
    """Reduced α–L model, state ``(L, α)`` (eq:closed-loop); parameters as :class:`AlphaLFormation`."""

    state_names = ("L", "alpha")
    state_units = ("m", "rad")
    math = ModelMath(rhs=alpha_l_rhs, predictor=alpha_l_predictor, measured=alpha_l_measured,
                     outputs=alpha_l_outputs, channel_state=alpha_l_channel_state, broken=alpha_l_broken)

    def initial_state(self):
        return np.array([self.L0, self.alpha0])
