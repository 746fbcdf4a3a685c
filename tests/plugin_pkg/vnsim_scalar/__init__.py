"""A vnsim plugin written outside the package: one model, one channel, one trigger (docs/architecture.md).

* model ``scalar``: ``dx/dt = a x − k x̂ + w``, predictor ``dx̂/dt = (a − k) x̂``, transmitting ``x``;
* channel ``bernoulli-v1``: each packet received with a fixed probability ``success``, whatever the
  state (``bernoulli``, i.e. version 0, is not registered: a file must name ``bernoulli-v1``);
* trigger ``threshold``: transmit on the grid when ``|e|_∞ > eta`` (an absolute threshold).

Each block writes its math once, as plain functions that follow the rules of its base module
(:mod:`vnsim.dynamics.base`, :mod:`vnsim.channel.base`, :mod:`vnsim.triggers.base`), so both
engines run it; ``vnsim.check_model`` (``check_channel``, ``check_trigger``) checks that. Each has
a schema (its TOML table) whose ``build`` makes the block. :func:`register` is the entry point
(``[project.entry-points."vnsim.blocks"]`` in ``pyproject.toml``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, ClassVar, Literal

import numpy as np
from pydantic import Field

import vnsim
from vnsim.channel.base import C_COUNT, C_EXTRA, Channel, ChannelMath, prefix_law
from vnsim.config import ChannelKeys, Finite, NonNeg, Pos, Strict
from vnsim.dynamics.base import ErrorBound, ModelMath, VehicleModel
from vnsim.triggers.base import TriggerMath
from vnsim.triggers.observation import LK_TLAST


# --- the model ------------------------------------------------------------------------------------------
# component-major: x[0] is a float (fast engine, one path) or an array over paths (reference engine),
# so only element-wise operations on values; p = Scalar.params() = (a, k)
def scalar_rhs(x, xh, w, p, out):
    out[0] = p[0] * x[0] - p[1] * xh[0] + w[0]


def scalar_predictor(x, xh, p, out):
    out[0] = (p[0] - p[1]) * xh[0]


def scalar_identity(x, p, out):
    out[0] = x[0]


def scalar_channel_state(x, p):
    """``(L, α)``: a distance that grows with ``|x|``, the antenna straight ahead."""
    return 4.0 + np.abs(x[0]), 0.0 * x[0]


@dataclass(frozen=True)
class Scalar(VehicleModel):
    """A scalar plant under state feedback over the network: ``dx/dt = a x − k x̂ + w``."""

    a: float = 0.5
    k: float = 2.0
    x0: float = 1.0
    M: float = 0.0
    state_names = ("x",)
    state_units = ("m",)
    output_names = ("x",)
    output_units = ("m",)
    tx_names = ("x",)
    tx_units = ("m",)
    n_dist = 1
    math = ModelMath(rhs=scalar_rhs, predictor=scalar_predictor, measured=scalar_identity,
                     outputs=scalar_identity, channel_state=scalar_channel_state)

    @property
    def n_tx(self):
        return 1

    def params(self):
        return np.array([self.a, self.k], dtype=np.float64)

    def initial_state(self):
        return np.array([self.x0])

    def initial_estimate(self):
        return np.zeros(1)

    @property
    def setpoint(self):
        return np.zeros(1)

    def error_bound(self):
        return ErrorBound(L_e=abs(self.a), M=self.M)  # de/dt = a e + w between transmissions


class ScalarSchema(Strict):
    """``[vehicle] model = "scalar"``."""

    model: Literal["scalar"]
    a: Finite = 0.5
    k: Finite = 2.0
    x0: Finite = 1.0
    disturbance: NonNeg = 0.0

    def build(self):
        return Scalar(a=self.a, k=self.k, x0=self.x0, M=self.disturbance)


# --- the channel ----------------------------------------------------------------------------------------
# one path: floats, so plain `if` and loops are fine; cp = Bernoulli.params() (C_EXTRA: success)
def bernoulli_init(L, alpha, u, cp):
    return True  # memoryless: no channel state


def bernoulli_packets(L, alpha, L_prev, alpha_prev, gap, g, u, cp, X):
    for j in range(X.shape[0]):
        X[j] = u[j + 1] < cp[C_EXTRA]
    return g


def bernoulli_law(L, alpha, cp, out):
    """``P(R = r)``: binomial for ``received = "count"``, geometric prefix for ``"prefix"``."""
    packets = out.shape[0] - 1
    q = cp[C_EXTRA]
    if cp[C_COUNT] != 0.0:
        comb = 1.0
        for r in range(packets + 1):
            out[r] = comb * np.power(q, float(r)) * np.power(1.0 - q, float(packets - r))
            comb = comb * (packets - r) / (r + 1)
    else:
        prefix_law(q, q, packets, out)


@dataclass(frozen=True)
class Bernoulli(Channel):
    """Packets i.i.d., each received with probability ``success`` whatever the state."""

    success: float = 0.9
    math = ChannelMath(init=bernoulli_init, packets=bernoulli_packets, law=bernoulli_law)

    def _extra_params(self):
        return (self.success,)


class BernoulliSchema(ChannelKeys):
    """``[channel] model = "bernoulli-v1"``."""

    model: Literal["bernoulli-v1"]
    success: Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)] = 0.9

    def build(self):
        return Bernoulli(**self.channel_kwargs(), success=self.success)


# --- the trigger ----------------------------------------------------------------------------------------
def threshold_schedule(t, L, alpha, tp, cp, law):
    """Only the grid test transmits."""
    return np.inf, False


def threshold_fires(e, xbar, tp):
    """``|e|_∞ > eta`` (component-major: element-wise only; NaN never fires)."""
    m = np.abs(e[0])
    for c in range(1, len(e)):
        m = np.maximum(m, np.abs(e[c]))
    return m > tp[0]


def threshold_decide(e, xbar, tp, cfg, t, x, mp, l, lk, ob):
    """:func:`threshold_fires` once ``dwell = tp[1]`` seconds have passed since the link's last transmission:
    read from the link state ``lk`` by its slot (:mod:`vnsim.triggers.observation`; no import of the engine)."""
    return threshold_fires(e, xbar, tp) & (t - lk[LK_TLAST] >= tp[1])


@dataclass(frozen=True)
class Threshold:
    """Transmit when the estimation error leaves the box ``|e|_∞ <= eta`` (checked on the grid), and at
    least ``dwell`` seconds after the link's last transmission (0: at any grid point)."""

    name: str
    eta: float = 0.01
    dwell: float = 0.0
    kind: str = "threshold"
    math: ClassVar[TriggerMath] = TriggerMath(schedule=threshold_schedule, fires=threshold_fires,
                                              decide=threshold_decide)
    checks_grid: ClassVar[bool] = True

    def params(self):
        return np.array([self.eta, self.dwell], dtype=np.float64)


class ThresholdSchema(Strict):
    """``[[trigger]] kind = "threshold"``."""

    name: str
    kind: Literal["threshold"]
    eta: Pos = 0.01
    dwell: NonNeg = 0.0

    def build(self, model, sdebb, dt):
        return Threshold(name=self.name, eta=self.eta, dwell=self.dwell)


def register():
    """The entry point: register the three kinds (called once, when vnsim first reads its registry)."""
    vnsim.register_model("scalar", ScalarSchema, Scalar)
    vnsim.register_channel("bernoulli-v1", BernoulliSchema, Bernoulli)
    vnsim.register_trigger("threshold", ThresholdSchema, Threshold)
