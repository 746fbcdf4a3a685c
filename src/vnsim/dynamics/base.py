"""The vehicle-model interface (SPEC 3.1).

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
Nothing in the engine depends on a particular model.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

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

    @abc.abstractmethod
    def rhs(self, x: np.ndarray, xhat: np.ndarray, w: np.ndarray) -> np.ndarray:
        """True closed-loop ``dx/dt`` with the controller using ``x̂``."""

    @abc.abstractmethod
    def predictor(self, x: np.ndarray, xhat: np.ndarray) -> np.ndarray:
        """Nominal predictor ``dx̂/dt`` (eq:controller)."""

    @abc.abstractmethod
    def measured(self, x: np.ndarray) -> np.ndarray:
        """Transmitted quantity ``y(x)``, shape ``(P, n_tx)``."""

    @abc.abstractmethod
    def outputs(self, x: np.ndarray) -> np.ndarray:
        """Reported outputs, shape ``(P, len(output_names))``."""

    @property
    @abc.abstractmethod
    def setpoint(self) -> np.ndarray:
        """Desired outputs ``x^d``, shape ``(len(output_names),)``."""

    @abc.abstractmethod
    def error_bound(self) -> ErrorBound:
        """Certified error-growth constants (Assumption 2)."""

    @abc.abstractmethod
    def channel_state(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(L, alpha)`` seen by the channel, each shape ``(P,)``."""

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
        """States where the model is undefined (besides non-finite values)."""
        return np.zeros(x.shape[0], dtype=bool)

    def tracking_error(self, x: np.ndarray) -> np.ndarray:
        """``x̄ = outputs - setpoint``, shape ``(P, n_out)``."""
        return self.outputs(x) - self.setpoint
