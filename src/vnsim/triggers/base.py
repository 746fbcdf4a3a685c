"""What every event generator provides (docs/semantics.md#triggers).

Rules for implementing a new trigger
------------------------------------
A trigger is a frozen dataclass with a ``name``, a ``kind`` tag, its constants as a
float array ``tp = trigger.params()``, and its math in the class attribute ``math``
(:class:`TriggerMath`), plain functions that both engines bind and call as written
(:mod:`vnsim.kernel.binding`):

* ``schedule(t, L, α, tp, cp, law) -> (t_next, outside)``: at a transmission at ``t``
  (one path), the next transmission time and whether ``x(t_k)`` lies outside the
  region where the law holds (booked as time outside ``Ω_x``). It may call the role
  ``channel_law(L, α, cp, law)`` (the scenario's channel, :mod:`vnsim.channel.base`)
  with the work array ``law``; ``t_next = inf`` means "only on the grid";
* ``fires(e, x̄, tp) -> bool``: the grid test, on component-major values (``e[c]`` a
  float or an array over paths; element-wise operations only). The engines call it
  only when the class says ``checks_grid = True``.
"""

from __future__ import annotations

from typing import Callable, NamedTuple


class TriggerMath(NamedTuple):
    """A trigger's math (module docstring)."""

    schedule: Callable
    fires: Callable


def never_fires(e, xbar, tp):
    """``TriggerMath.fires`` of triggers that do not check the grid."""
    return False
