"""α–L leader–follower formation (paper sec. "Leader-Follower α-L Formation Control").

The math lives in :func:`closed_loop` and :func:`alpha_predictor`, pure
functions on floats or arrays, so the compiled engine calls the same code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vnsim.dynamics.base import ErrorBound, VehicleModel


def closed_loop(L, alpha, alpha_hat, n1, n2, Ld, alphad, K_L, K_alpha, kv, kw):
    """Right-hand side of eq:closed-loop with ``g_v(L) = kv L``, ``g_ω(α) = kw α``.

    The paper's ``w_1`` in the α equation is a typo for ``n1`` (SPEC 3.1).

    Returns
    -------
    (dL/dt, dα/dt)
    """
    v1 = kv * L + n1
    dL = K_L * (Ld - L) + v1 * (np.cos(alpha) - np.cos(alpha_hat))
    dalpha = (
        v1 / L * (np.sin(alpha_hat) - np.sin(alpha))
        + K_alpha * (alphad - alpha_hat)
        + kw * alpha
        + n2
        - kw * alpha_hat
    )
    return dL, dalpha


def alpha_predictor(alpha_hat, alphad, K_alpha):
    """Nominal predictor of the bearing angle, eq:pre_alpha."""
    return K_alpha * (alphad - alpha_hat)


def certified_L_e(kv: float, kw: float, M: float, L_min: float) -> float:
    """Error-growth constant of ``e = α − α̂`` derived from the gains (SPEC 3.1).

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

    def predictor(self, x, xhat):
        return alpha_predictor(xhat, self.alphad, self.K_alpha)

    @property
    def setpoint(self):
        return np.array([self.Ld, self.alphad])

    def error_bound(self):
        return ErrorBound(L_e=certified_L_e(self.kv, self.kw, self.M, self.L_min),
                          L_x=0.0, L_w=1.0, w1=1.0, w2=1.0, M=self.M)

    def measured(self, x):
        return self.outputs(x)[:, 1:2]

    def channel_state(self, x):
        out = self.outputs(x)
        return out[:, 0], out[:, 1]

    def broken(self, x):
        return self.outputs(x)[:, 0] <= 0.0


@dataclass(frozen=True)
class AlphaL(AlphaLFormation):
    """Reduced α–L model, state ``(L, α)`` (eq:closed-loop); parameters as :class:`AlphaLFormation`."""

    state_names = ("L", "alpha")
    state_units = ("m", "rad")

    def initial_state(self):
        return np.array([self.L0, self.alpha0])

    def rhs(self, x, xhat, w):
        dL, da = closed_loop(
            x[:, 0], x[:, 1], xhat[:, 0], w[:, 0], w[:, 1],
            self.Ld, self.alphad, self.K_L, self.K_alpha, self.kv, self.kw,
        )
        return np.stack((dL, da), axis=1)

    def outputs(self, x):
        return x
