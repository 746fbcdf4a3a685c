"""Periodic (time-triggered) reference."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from vnsim.triggers.base import Trigger, TriggerMath, never_fires


def periodic_schedule(t, L, alpha, tp, cp, law):
    """``TriggerMath.schedule``: ``t + period``."""
    return t + tp[0], False


@dataclass(frozen=True)
class Periodic(Trigger):
    """Transmit every ``period`` seconds, starting at ``t = 0``."""

    name: str
    period: float
    kind: str = "periodic"
    math: ClassVar[TriggerMath] = TriggerMath(schedule=periodic_schedule, fires=never_fires)

    def params(self) -> np.ndarray:
        return np.array([self.period], dtype=np.float64)
