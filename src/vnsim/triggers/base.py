"""What every event generator provides (docs/semantics.md#triggers).

Rules for implementing a new trigger
------------------------------------
A trigger is a frozen dataclass with a ``name``, a ``kind`` tag, its constants as a
float array ``tp = trigger.params()``, and its math in the class attribute ``math``
(:class:`TriggerMath`), plain functions that both engines bind and call as written
(:mod:`vnsim.engine._bind`):

* ``schedule(t, L, α, tp, cp, law) -> (t_next, outside)``: at a transmission at ``t``
  (one path), the next transmission time and whether ``x(t_k)`` lies outside the
  region where the law holds (booked as time outside ``Ω_x``). It may call the role
  ``channel_law(L, α, cp, law)`` (the scenario's channel, :mod:`vnsim.channel.base`)
  with the work array ``law``; ``t_next = inf`` means "only on the grid";
* ``fires(e, x̄, tp) -> bool``: the grid test, on component-major values (``e[c]`` a
  float or an array over paths; element-wise operations only). The engines call it
  only when the class says ``checks_grid = True``;
* ``decide(e, x̄, tp, cfg, t, x, mp, l, lk, ob) -> bool`` (optional): the grid test of a trigger
  that reads more than ``e`` and ``x̄``: the time ``t``, the true state ``x`` (``mp`` the model's
  constants, ``l`` the link), the link state ``lk`` (``lk[LK_*]``, :mod:`vnsim.engine.semantics`:
  box, last transmission, ACK history) and a work value ``ob`` for
  :func:`vnsim.engine.semantics.observe`. The engines call :func:`decide_of` of the class, which is
  ``fires`` with the extra arguments dropped where a class gives no ``decide``.
"""

from __future__ import annotations

from typing import Callable, NamedTuple


class TriggerMath(NamedTuple):
    """A trigger's math (module docstring)."""

    schedule: Callable
    fires: Callable
    decide: Callable | None = None


def never_fires(e, xbar, tp):
    """``TriggerMath.fires`` of triggers that do not check the grid."""
    return False


_ADAPTERS: dict = {}


def decide_of(cls):
    """The grid test of trigger class ``cls`` with the full signature of ``TriggerMath.decide``.

    A class without ``decide`` gets a generated adapter that calls its ``fires`` (one per class,
    attributed to this file so that numba's cache finds a source for it, as
    :func:`vnsim.engine._bind.dispatch` does).
    """
    m = cls.math
    if m.decide is not None:
        return m.decide
    if m.fires not in _ADAPTERS:
        src = ("def decide(e, xbar, tp, cfg, t, x, mp, l, lk, ob):\n"
               "    return _fires(e, xbar, tp)\n")
        g = {"_fires": m.fires, "__name__": __name__}
        exec(compile(src, __file__, "exec"), g)
        fn = g["decide"]
        fn.__qualname__ = "decide__" + m.fires.__qualname__.replace(".", "_")
        fn.__module__ = __name__
        _ADAPTERS[m.fires] = fn
    return _ADAPTERS[m.fires]
