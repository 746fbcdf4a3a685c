"""Periodic (time-triggered) reference."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from vnsim.triggers.base import TriggerMath, fires_arrays, schedule_arrays, never_fires


def periodic_schedule(t, L, alpha, tp, cp, law):
    """``TriggerMath.schedule``: ``t + period``."""
    return t + tp[0], False


@dataclass(frozen=True)
class Periodic:
    """Transmit every ``period`` seconds, starting at ``t = 0``."""

    name: str
    period: float
    kind: str = "periodic"
    math: ClassVar[TriggerMath] = TriggerMath(schedule=periodic_schedule, fires=never_fires)
    checks_grid: ClassVar[bool] = False

    def params(self) -> np.ndarray:
        return np.array([self.period], dtype=np.float64)

    def schedule(self, channel, t, L, alpha):
        """Next transmission times and whether each ``x(t_k)`` lies outside ``Ω_x`` (arrays; the math above)."""
        return schedule_arrays(self, channel, t, L, alpha)

    def fires(self, e, xbar):
        """``(P, n)`` arrays → flags ``(P,)`` (the math above)."""
        return fires_arrays(self, e, xbar)
