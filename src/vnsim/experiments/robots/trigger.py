"""The robots' self-triggered scheme: eq. (TI) of :class:`~vnsim.triggers.self_triggered.SelfTriggered`,
its next time rounded *up* to the sampling grid (:class:`GridSelfTriggered`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from vnsim.channel.sdebb import SDEBB
from vnsim.triggers.base import TriggerMath, never_fires
from vnsim.triggers.self_triggered import SelfTriggered, self_schedule

#: Times closer than this (s) to a sample count as on it.
GRID_EPS = 1e-9

#: Index of the sampling period in :meth:`GridSelfTriggered.params`: the slot after :class:`SelfTriggered`'s
#: parameters, generated from their count (any ``SelfTriggered`` has the same layout; ``test_robots`` checks it).
T_GRID = SelfTriggered(name="", G="markov", L_e=1.0, rho=1.0, c=0.0, T_floor=1.0, sdebb=SDEBB()).params().size


def grid_self_schedule(t, L, alpha, tp, cp, law):
    """``TriggerMath.schedule`` of the robots' ST: eq. (TI), rounded *up* to the grid ``tp[T_GRID]``.

    Never earlier than the law allows, and at least one sample ahead: the robots act
    on the sampling grid only.
    """
    t_raw, outside = self_schedule(t, L, alpha, tp, cp, law)
    if not t_raw < np.inf:  # (TI) gives no next time (c = 0 and G = 0): none on the grid either
        return t_raw, outside
    h = tp[T_GRID]
    steps = max(1.0, np.ceil((t_raw - t) / h - GRID_EPS))
    return t + steps * h, outside


@dataclass(frozen=True)
class GridSelfTriggered:
    """The robots' ST: :class:`SelfTriggered`'s (TI) with its times rounded up to the ``sample`` grid."""

    st: SelfTriggered
    sample: float
    kind: str = "self"
    math: ClassVar[TriggerMath] = TriggerMath(schedule=grid_self_schedule, fires=never_fires)
    checks_grid: ClassVar[bool] = False

    @property
    def name(self) -> str:
        return self.st.name

    def params(self) -> np.ndarray:
        """:class:`SelfTriggered`'s parameters (its own indices), then the sampling period at :data:`T_GRID`."""
        return np.append(self.st.params(), self.sample)
