"""Event-triggered baseline of Wang & Lemmon (the paper's comparison, docs/semantics.md#triggers)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from vnsim.triggers.base import TriggerMath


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
    """``TriggerMath.fires``: :func:`event_condition` with ``σ = tp[0]``."""
    return event_condition(e, xbar, tp[0])


@dataclass(frozen=True)
class EventTriggered:
    """Checked on the ``dt`` grid; at most one transmission per grid point, so ``T_min = dt``."""

    name: str
    sigma: float = 0.1591
    kind: str = "event"
    math: ClassVar[TriggerMath] = TriggerMath(schedule=event_schedule, fires=event_fires)
    checks_grid: ClassVar[bool] = True

    def params(self) -> np.ndarray:
        return np.array([self.sigma], dtype=np.float64)

    def schedule(self, channel, t, L, alpha):
        return np.full(np.shape(t), np.inf), np.zeros(np.shape(t), dtype=bool)

    def fires(self, e, xbar):
        """``(P, n)`` arrays → flags ``(P,)``."""
        return event_condition(np.asarray(e).T, np.asarray(xbar).T, self.sigma)
