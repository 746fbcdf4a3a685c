"""Event-triggered baseline of Wang & Lemmon (the paper's comparison, docs/semantics.md#triggers)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from vnsim.metrics import weighted_norm
from vnsim.triggers.base import Trigger, TriggerMath


def inf_norm(v):
    """``|v|_∞`` of a component-major value (``v[c]`` a float or an array over paths; NaN propagates)."""
    m = np.abs(v[0])
    for c in range(1, len(v)):
        m = np.maximum(m, np.abs(v[c]))
    return m


def event_condition(e, xbar, sigma):
    """Transmit when ``|e| > σ |x̄|`` (infinity norms; decision 8.6).

    Parameters
    ----------
    e : estimation error of the transmitted components, component-major (``e[c]``)
    xbar : tracking error, component-major; for α–L ``[L − L_d, α − α_d]``
    sigma : threshold (paper 0.1591)
    """
    return inf_norm(e) > sigma * inf_norm(xbar)


def event_schedule(t, L, alpha, tp, cp, law):
    """``TriggerMath.schedule``: only the grid test transmits."""
    return np.inf, False


def event_fires(e, xbar, tp):
    """``TriggerMath.fires``: :func:`event_condition` with ``σ = tp[0]``; with weights (``tp[1:]``, one per
    component of ``x̄``) the threshold reads the weighted norm ``max_c w_c |x̄_c|`` instead."""
    if tp.shape[0] > 1:  # a constant of the trigger, not a value of the state
        return inf_norm(e) > tp[0] * weighted_norm(xbar, tp[1:])
    return event_condition(e, xbar, tp[0])


@dataclass(frozen=True)
class EventTriggered(Trigger):
    """Checked on the ``dt`` grid; at most one transmission per grid point, so ``T_min = dt``.

    ``weights`` (optional, off by default = the paper's rule): one weight ``>= 0`` (not all 0) per
    component of ``x̄`` (the model's outputs; a platoon link's ``link_xbar``), so that the threshold
    is ``σ max_c w_c |x̄_c|``. The paper's ``|x̄|_∞`` adds metres and radians as if they were one
    unit: for α–L at x(0) the 11 m distance error dominates it, and σ barely moves the rate
    ``weights = [0, 1]`` compares the α error with the α deviation only, both in rad.
    """

    name: str
    sigma: float = 0.1591
    kind: str = "event"
    weights: tuple | None = None
    math: ClassVar[TriggerMath] = TriggerMath(schedule=event_schedule, fires=event_fires)
    checks_grid: ClassVar[bool] = True

    def __post_init__(self):
        if self.weights is not None:
            w = tuple(float(v) for v in self.weights)
            if not w or min(w) < 0 or max(w) <= 0 or not all(np.isfinite(w)):
                raise ValueError(f"weights: must be finite, >= 0 and not all 0 (got {list(w)})")
            object.__setattr__(self, "weights", w)

    def params(self) -> np.ndarray:
        return np.array([self.sigma, *(self.weights or ())], dtype=np.float64)

