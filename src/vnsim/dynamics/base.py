"""The vehicle-model interface (docs/semantics.md#vehicle-dynamics).

A model is a frozen dataclass that the engine only calls through the methods
below. All methods are vectorised over a leading *path* axis: ``x`` has shape
``(P, n_state)``, ``xhat`` ``(P, n_tx)``, ``w`` ``(P, n_dist)``.

Rules for implementing a new model
----------------------------------
1. ``rhs`` is the *true* closed loop: plant plus controller using the estimate.
2. ``predictor`` is the nominal predictor ``dx̂/dt = f(x̂ + x^d, κ(x̂), 0)``
   (eq:controller) that encoder and decoder both run; it may use components
   that both sides measure exactly.
3. ``measured`` returns the transmitted quantity ``y`` (what the encoder
   quantizes); ``xhat`` estimates it.
4. ``error_bound`` returns the certified constants of Assumption 2 such that
   ``d|y - ŷ|/dt <= L_e |y - ŷ| + L_x |x̄| + L_w |w|`` (infinity norm). The
   quantizer box grows with these constants, so they must be honest: a test
   checks that the box never saturates.
5. ``outputs`` are the named quantities the metrics report (tracking error,
   envelopes); ``setpoint`` are their desired values. Units ``"rad"`` are shown
   in degrees at the user-facing edge.
6. ``channel_state`` gives ``(L, alpha)`` that the channel sees.
7. ``broken`` flags states where the model is undefined (e.g. ``L <= 0``).
8. ``default_U0`` is the initial box half-width ``U(0)`` a scenario file gets
   when it gives no ``[quantizer] U0``; the box ``x̂(0) ± U0`` must contain
   ``y(x(0))``. The base rule (twice the initial estimation error) suits any
   model; override it where the model has a natural range (α–L: the antenna).
9. Links (optional; one by default). A model whose path carries several links (a
   platoon: link ℓ from vehicle ℓ to vehicle ℓ + 1) says so with :attr:`n_links`,
   :meth:`link_tx` (the transmitted components of each link: ``y[off[ℓ]:off[ℓ+1]]``),
   :meth:`link_xbar` (the outputs whose tracking error the event trigger of link ℓ
   reads) and ``ModelMath.link_state(x, p, ℓ) -> (L, α)`` (the channel state of link
   ℓ). Each link has its own box, channel chain, schedule and counters; the engine
   knows nothing else about the links.
The math (rules 1–7) is written once, in plain functions collected in the class
attribute ``math`` (:class:`ModelMath`), on *component-major* values: ``x[c]`` is
component ``c`` — a float in the compiled engine (one path), an array over paths in
the reference engine — and results are written into ``out[c]``. So the functions use
only element-wise operations (``np.where``, not ``if``, on values), loops over
components, and the model's constants from ``p = model.params()`` (a float array).
Both engines bind and call these functions as written (:mod:`vnsim.kernel.binding`); the
array methods below (``rhs``, ``outputs``, …, shape ``(P, n)``) wrap them for other
callers.
Nothing in the engine depends on a particular model.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Callable, ClassVar, NamedTuple

import numpy as np


@dataclass(frozen=True)
class ErrorBound:
    """Constants of Assumption 2 (ineq: W(e)): ``W(e) = |e|`` scaled by ``w1 <= W/|e| <= w2``."""

    L_e: float
    L_x: float = 0.0
    L_w: float = 1.0
    w1: float = 1.0
    w2: float = 1.0
    M: float = 0.0
    """Disturbance bound ``|w|_inf <= M`` used by the box growth (Prop. 2)."""


def never_broken(x, p):
    """Rule 7 for models defined everywhere: only non-finite states (caught by the engine) fail."""
    return x[0] != x[0]


class ModelMath(NamedTuple):
    """The model's math (rules 1–7) as plain component-major functions (module docstring).

    ``rhs(x, xh, w, p, out)``, ``predictor(x, xh, p, out)``, ``measured(x, p, out)``,
    ``outputs(x, p, out)`` write into ``out``; ``channel_state(x, p)`` returns ``(L, α)``;
    ``broken(x, p)`` returns a flag (or a positive number that :meth:`VehicleModel.failure_reason`
    reads, e.g. the vehicle that collided; 0 where the model is defined); ``link_state(x, p, l)``
    returns ``(L, α)`` of link ``l`` (rule 9; None: the one link's, ``channel_state``);
    ``on_reception(x, p, l, R, U)`` is told, after every transmission on link ``l``, the packets
    ``R`` it delivered and the box half-width ``U(t_k^+)``, and may write them into states the
    receiver keeps (a platoon's fallback; None: nothing).
    """

    rhs: Callable
    predictor: Callable
    measured: Callable
    outputs: Callable
    channel_state: Callable
    broken: Callable = never_broken
    link_state: Callable | None = None
    on_reception: Callable | None = None


class VehicleModel(abc.ABC):
    """Base class of vehicle models; see the module docstring for the rules."""

    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    output_names: tuple[str, ...]
    output_units: tuple[str, ...]
    tx_names: tuple[str, ...]
    """Names of the transmitted quantities (``measured``), e.g. ``("alpha",)``."""
    tx_units: tuple[str, ...]
    n_dist: int = 2

    @property
    def n_state(self) -> int:
        return len(self.state_names)

    @property
    @abc.abstractmethod
    def n_tx(self) -> int:
        """Number of transmitted components (n bits per packet)."""

    @abc.abstractmethod
    def initial_state(self) -> np.ndarray:
        """``x(0)``, shape ``(n_state,)``."""

    @abc.abstractmethod
    def initial_estimate(self) -> np.ndarray:
        """``x̂(0^-)`` of the transmitted components, shape ``(n_tx,)``."""

    math: ClassVar[ModelMath]

    @abc.abstractmethod
    def params(self) -> np.ndarray:
        """The constants the functions of ``math`` read, as a float array ``p``."""

    def _call(self, fn, n_out, *arrays):
        out = np.empty((n_out, arrays[0].shape[0]))
        fn(*(np.asarray(a, float).T for a in arrays), self.params(), out)
        return out.T

    def rhs(self, x: np.ndarray, xhat: np.ndarray, w: np.ndarray) -> np.ndarray:
        """True closed-loop ``dx/dt`` with the controller using ``x̂``, shape ``(P, n_state)``."""
        return self._call(self.math.rhs, self.n_state, x, xhat, w)

    def predictor(self, x: np.ndarray, xhat: np.ndarray) -> np.ndarray:
        """Nominal predictor ``dx̂/dt`` (eq:controller), shape ``(P, n_tx)``."""
        return self._call(self.math.predictor, self.n_tx, x, xhat)

    def measured(self, x: np.ndarray) -> np.ndarray:
        """Transmitted quantity ``y(x)``, shape ``(P, n_tx)``."""
        return self._call(self.math.measured, self.n_tx, x)

    def outputs(self, x: np.ndarray) -> np.ndarray:
        """Reported outputs, shape ``(P, len(output_names))``."""
        return self._call(self.math.outputs, len(self.output_names), x)

    @property
    @abc.abstractmethod
    def setpoint(self) -> np.ndarray:
        """Desired outputs ``x^d``, shape ``(len(output_names),)``."""

    @abc.abstractmethod
    def error_bound(self) -> ErrorBound:
        """Certified error-growth constants (Assumption 2)."""

    def channel_state(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(L, alpha)`` seen by the channel, each shape ``(P,)``."""
        L, a = self.math.channel_state(np.asarray(x, float).T, self.params())
        return np.broadcast_to(L, x.shape[:1]).astype(float), np.broadcast_to(a, x.shape[:1]).astype(float)

    def initial_error(self) -> float:
        """``|y(x(0)) − x̂(0^-)|_∞``: the half-width the initial box needs at least."""
        y0 = self.measured(self.initial_state()[None, :])[0]
        return float(np.max(np.abs(y0 - self.initial_estimate()), initial=0.0))

    def default_U0(self) -> float:
        """Initial box half-width ``U(0)`` when the scenario gives none (rule 8).

        Twice :meth:`initial_error`, so ``y(x(0))`` lies in the inner half of the
        box, not on its edge where round-off could flag a saturation (the margin
        costs one bit of the first transmission); at least 1 state unit, so a
        start at the estimate still gets a box; at most the largest float.
        """
        return float(min(max(2.0 * self.initial_error(), 1.0), np.finfo(float).max))

    def broken(self, x: np.ndarray) -> np.ndarray:
        """States where the model is undefined (besides non-finite values), shape ``(P,)``."""
        return np.broadcast_to(self.math.broken(np.asarray(x, float).T, self.params()), x.shape[:1]).copy()

    def tx_bounds(self) -> np.ndarray:
        """Range ``[lo, hi]`` of each transmitted component that a reception proves, ``(n_tx, 2)``.

        ``±inf`` (the default) where a reception says nothing; the α–L models give the
        antenna range of α. Used by ``[quantizer] bound = "antenna"`` (docs/decisions.md#antenna-bound).
        """
        return np.tile([-np.inf, np.inf], (self.n_tx, 1))

    #: the transmitted quantity always lies in :meth:`tx_bounds` (physically, e.g. a saturated command),
    #: which both ends know without a packet: ``box_update`` then cuts the box to that range at every
    #: transmission, reception or not (``qp[Q_BOUND] = 2``; the antenna bound cuts at receptions only,
    #: docs/decisions.md#antenna-bound)
    tx_always_bounded: ClassVar[bool] = False

    @property
    def n_links(self) -> int:
        """Links per path (rule 9); 1 for the leader–follower models."""
        return 1

    def link_tx(self) -> np.ndarray:
        """Offsets ``off`` (``n_links + 1``): link ``ℓ`` carries transmitted components ``off[ℓ]:off[ℓ+1]``."""
        return np.array([0, self.n_tx], dtype=np.int64)

    def link_xbar(self) -> np.ndarray:
        """Output indices ``(n_links, n_sel)`` whose tracking error the grid test of each link reads."""
        return np.arange(len(self.output_names), dtype=np.int64)[None, :]

    def link_names(self) -> tuple[str, ...]:
        """A name per link (column ``U_<name>`` of the sample paths when there are several)."""
        return tuple(str(l) for l in range(self.n_links))

    def failure_reason(self, reason: str, detail: float) -> str:
        """The reason a result gives for a failure: the engine's ``reason`` and ``broken``'s value ``detail``."""
        return reason

    def tracking_error(self, x: np.ndarray) -> np.ndarray:
        """``x̄ = outputs - setpoint``, shape ``(P, n_out)``."""
        return self.outputs(x) - self.setpoint
