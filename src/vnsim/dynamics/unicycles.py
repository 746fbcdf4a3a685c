"""Two unicycles, leader and follower, with the α–L control law (eq:km, eq:control).

Geometry (derived so that eq:alpha-L holds exactly): ``F`` is the follower's
front point, ``d`` ahead of its centre; ``β`` is the direction of the line of
sight from ``F`` to the leader's centre; then

``L = |P1 − F|``, ``α = θ1 − β`` (0 when the follower is straight behind the
leader, in the middle of the leader's rear antenna lobe), ``φ = β − θ2``.

The follower knows the leader's speed ``v1`` exactly and uses ``ω̂1 = g_ω(α̂)``
for the leader's turn rate: this is the feed-forward under which eq:control
yields exactly eq:closed-loop (including its ``g_ω(α) − g_ω(α̂)`` term).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vnsim.dynamics.alpha_l import (P_ALPHAD, P_D, P_KALPHA, P_KL, P_KV, P_KW, P_LD, AlphaLFormation,
                                     alpha_l_predictor)
from vnsim.dynamics.base import ModelMath
from vnsim.kernel.trig import sincos


def wrap_angle(a):
    """Wrap an angle to ``(−π, π]``."""
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def relative_pose(px1, py1, th1, px2, py2, th2, d):
    """``(L, α, φ)`` of the α–L formation from the two poses (see module docstring)."""
    fx = px2 + d * np.cos(th2)
    fy = py2 + d * np.sin(th2)
    dx = px1 - fx
    dy = py1 - fy
    # sqrt of the sum of squares, not np.hypot: numba's hypot is not the C library's (last bit),
    # and both engines must give the same bits; sqrt is correctly rounded everywhere
    L = np.sqrt(dx * dx + dy * dy)
    beta = np.arctan2(dy, dx)
    return L, wrap_angle(th1 - beta), wrap_angle(beta - th2)


def follower_control(L, phi, alpha_hat, v1, w1_hat, Ld, alphad, K_L, K_alpha, d):
    """Feedback-linearising follower law, eq:control.

    Returns
    -------
    (v2, ω2) : follower speed (m/s) and turn rate (rad/s).
    """
    return follower_law(L, np.sin(phi), np.cos(phi), alpha_hat, np.sin(alpha_hat), np.cos(alpha_hat), v1, w1_hat,
                        Ld, alphad, K_L, K_alpha, d)


def follower_law(L, s_phi, c_phi, alpha_hat, s_ah, c_ah, v1, w1_hat, Ld, alphad, K_L, K_alpha, d):
    """:func:`follower_control` from the sines and cosines of ``φ`` and ``α̂``.

    The model's right-hand side takes them from one :func:`~vnsim.kernel.trig.sincos` per angle
    (the same bits as ``sin`` and ``cos``; the compiled engine inlines each call, and inlining
    a sine and a cosine of each angle at each use made the kernel take twice as long to compile).
    """
    q1 = K_L * (Ld - L) - c_ah * v1
    q2 = K_alpha * (alphad - alpha_hat) + s_ah / L * v1 - w1_hat
    v2 = -c_phi * q1 - L * s_phi * q2
    w2 = -s_phi / d * q1 + L / d * c_phi * q2
    return v2, w2


def unicycle(v, w, th):
    """Unicycle kinematics eq:km: ``(ṗx, ṗy, θ̇)``."""
    s, c = sincos(th)
    return v * c, v * s, w


def _pose(x, p):
    return relative_pose(x[0], x[1], x[2], x[3], x[4], x[5], p[P_D])


def unicycles_rhs(x, xh, w, p, out):
    """``ModelMath.rhs``: leader ``v1 = kv L + n1``, ``ω1 = kw α + n2``; follower eq:control with α̂."""
    L, alpha, phi = _pose(x, p)
    ah = xh[0]
    v1 = p[P_KV] * L + w[0]
    w1 = p[P_KW] * alpha + w[1]
    s_phi, c_phi = sincos(phi)
    s_ah, c_ah = sincos(ah)
    v2, w2 = follower_law(L, s_phi, c_phi, ah, s_ah, c_ah, v1, p[P_KW] * ah, p[P_LD], p[P_ALPHAD], p[P_KL],
                          p[P_KALPHA], p[P_D])
    out[0], out[1], out[2] = unicycle(v1, w1, x[2])
    out[3], out[4], out[5] = unicycle(v2, w2, x[5])


def unicycles_measured(x, p, out):
    """``ModelMath.measured``: the bearing α of the poses."""
    L, alpha, phi = _pose(x, p)
    out[0] = alpha


def unicycles_outputs(x, p, out):
    """``ModelMath.outputs``: ``(L, α)`` of the poses."""
    L, alpha, phi = _pose(x, p)
    out[0] = L
    out[1] = alpha


def unicycles_channel_state(x, p):
    """``ModelMath.channel_state``: ``(L, α)`` of the poses."""
    L, alpha, phi = _pose(x, p)
    return L, alpha


def unicycles_broken(x, p):
    """``ModelMath.broken``: undefined at ``L <= 0``."""
    L, alpha, phi = _pose(x, p)
    return L <= 0.0


@dataclass(frozen=True)
class TwoUnicycles(AlphaLFormation):
    """Leader and follower poses ``(p_x1, p_y1, θ1, p_x2, p_y2, θ2)``.

    The leader moves with ``v1 = kv L + n1``, ``ω1 = kw α + n2`` as in the paper;
    it starts at the origin heading along +x, the follower heading at its
    line of sight (``φ(0) = 0``) at distance ``L0`` and bearing ``α0``.
    Parameters as :class:`vnsim.dynamics.alpha_l.AlphaLFormation`, plus ``d`` (m),
    the follower's centre-to-front distance (Pioneer 3-DX: 0.21 m).
    """

    d: float = 0.21

    state_names = ("px1", "py1", "theta1", "px2", "py2", "theta2")
    state_units = ("m", "m", "rad", "m", "m", "rad")
    math = ModelMath(rhs=unicycles_rhs, predictor=alpha_l_predictor, measured=unicycles_measured,
                     outputs=unicycles_outputs, channel_state=unicycles_channel_state, broken=unicycles_broken)

    def initial_state(self):
        beta = 0.0 - self.alpha0
        fx, fy = -self.L0 * np.cos(beta), -self.L0 * np.sin(beta)
        th2 = beta
        return np.array([0.0, 0.0, 0.0, fx - self.d * np.cos(th2), fy - self.d * np.sin(th2), th2])
