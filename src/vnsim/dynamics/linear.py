"""A linear plant ``dx/dt = A x + B u + w`` with ``u = −K x̂`` — the smallest user model.

It exists to show (and test) that a model can be added without touching the
engine. The whole state is transmitted. With the same input applied to plant
and predictor, ``e = x − x̂`` obeys ``de/dt = A e + w``, so the certified
bound is ``L_e = ‖A‖_∞`` (induced infinity norm), ``L_x = 0``, ``L_w = 1``.

The channel sees ``L = distance0 + |x|_∞`` and ``α = 0``: a vehicle that
drifts from its set-point moves away from its partner (a documented toy choice).

The initial box is centred at ``x̂(0) = 0``; its default half-width is the base
rule :meth:`VehicleModel.default_U0`, ``max(2 |x0|_∞, 1)``, so it contains ``x0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vnsim.dynamics.base import ErrorBound, ModelMath, VehicleModel


# params() layout: [A (n×n, row-major), BK (n×n), A − BK (n×n), distance0]
def _matvec(Mflat, off, n, i, v):
    """Row ``i`` of the n×n matrix stored at ``Mflat[off:]`` times ``v``, summed in index order.

    A fixed order, not BLAS: its kernels depend on the number of rows, and a path's
    result must not depend on its batch (docs/semantics.md#one-path).
    """
    s = Mflat[off + i * n] * v[0]
    for j in range(1, n):
        s = s + Mflat[off + i * n + j] * v[j]
    return s


def linear_rhs(x, xh, w, p, out):
    """``ModelMath.rhs``: ``dx/dt = A x − B K x̂ + w``."""
    n = x.shape[0]
    for i in range(n):
        out[i] = _matvec(p, 0, n, i, x) - _matvec(p, n * n, n, i, xh) + w[i]


def linear_predictor(x, xh, p, out):
    """``ModelMath.predictor``: ``dx̂/dt = (A − B K) x̂``."""
    n = x.shape[0]
    for i in range(n):
        out[i] = _matvec(p, 2 * n * n, n, i, xh)


def linear_identity(x, p, out):
    """``ModelMath.measured`` and ``outputs``: the whole state."""
    for i in range(x.shape[0]):
        out[i] = x[i]


def linear_channel_state(x, p):
    """``ModelMath.channel_state``: ``L = distance0 + |x|_∞``, ``α = 0`` (module docstring)."""
    n = x.shape[0]
    m = np.abs(x[0])
    for i in range(1, n):
        m = np.maximum(m, np.abs(x[i]))
    return p[3 * n * n] + m, np.where(m == m, 0.0, 0.0)


@dataclass(frozen=True)
class Linear(VehicleModel):
    """Linear model; ``A`` (n×n), ``B`` (n×m), ``K`` (m×n), ``x0`` (n) as nested tuples."""

    A: tuple = ((0.0, 1.0), (-1.0, -1.0))
    B: tuple = ((0.0,), (1.0,))
    K: tuple = ((1.0, 1.0),)
    x0: tuple = (1.0, 0.0)
    M: float = 0.0
    distance0: float = 4.0
    math = ModelMath(rhs=linear_rhs, predictor=linear_predictor, measured=linear_identity,
                     outputs=linear_identity, channel_state=linear_channel_state)

    def __post_init__(self):
        n = len(self.x0)
        A, B, K = np.asarray(self.A, float), np.asarray(self.B, float), np.asarray(self.K, float)
        if A.shape != (n, n) or B.shape[0] != n or K.shape != (B.shape[1], n):
            raise ValueError(f"linear model: shapes A{A.shape}, B{B.shape}, K{K.shape} do not fit x0 of length {n}")

    @property
    def n_dist(self) -> int:
        return len(self.x0)

    @property
    def state_names(self):
        return tuple(f"x{i + 1}" for i in range(len(self.x0)))

    @property
    def state_units(self):
        return ("",) * len(self.x0)

    @property
    def tx_names(self):
        return self.state_names

    @property
    def tx_units(self):
        return self.state_units

    @property
    def output_names(self):
        return self.state_names

    @property
    def output_units(self):
        return self.state_units

    @property
    def n_tx(self) -> int:
        return len(self.x0)

    def initial_state(self):
        return np.asarray(self.x0, float)

    def initial_estimate(self):
        return np.zeros(len(self.x0))

    def params(self):
        A, B, K = np.asarray(self.A, float), np.asarray(self.B, float), np.asarray(self.K, float)
        BK = B @ K
        return np.concatenate([A.ravel(), BK.ravel(), (A - BK).ravel(), [self.distance0]])

    @property
    def setpoint(self):
        return np.zeros(len(self.x0))

    def error_bound(self):
        L_e = float(np.abs(np.asarray(self.A)).sum(axis=1).max())
        return ErrorBound(L_e=max(L_e, 1e-12), L_x=0.0, L_w=1.0, w1=1.0, w2=1.0, M=self.M)
