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
  only when the class says ``checks_grid = True``;
* ``decide(e, x̄, tp, cfg, t, x, mp, l, lk, ob) -> bool`` (optional): the grid test of a trigger
  that reads more than ``e`` and ``x̄``: the time ``t``, the true state ``x`` (``mp`` the model's
  constants, ``l`` the link), the link state ``lk`` (``lk[LK_*]``, :mod:`vnsim.triggers.observation`:
  box, last transmission, ACK history; no import of the engine) and a work value ``ob`` for
  :func:`vnsim.engine.semantics.observe`. The engines call :func:`decide_of` of the class, which is
  ``fires`` with the extra arguments dropped where a class gives no ``decide``.

A shipped trigger subclasses :class:`Trigger`, which carries what every trigger repeats (the
array forms of ``schedule`` and ``fires``, ``checks_grid``); a plugin's may too (nothing requires it).
"""

from __future__ import annotations

from typing import Callable, ClassVar, NamedTuple

import numpy as np


class TriggerMath(NamedTuple):
    """A trigger's math (module docstring)."""

    schedule: Callable
    fires: Callable
    decide: Callable | None = None


class Trigger:
    """What every trigger shares (module docstring): a subclass is a frozen dataclass with a ``name``, a
    ``kind``, its constants :meth:`params` and its class attribute ``math`` (:class:`TriggerMath`).

    ``checks_grid`` (class attribute, default False): whether the engines call the grid test. The array
    forms :meth:`schedule` and :meth:`fires` run the class's own math as the reference engine binds it.
    """

    __slots__ = ()
    math: ClassVar[TriggerMath]
    checks_grid: ClassVar[bool] = False

    def params(self) -> np.ndarray:
        """The trigger's constants ``tp``, the float array its math reads."""
        raise NotImplementedError(f"{type(self).__name__}.params")

    def schedule(self, channel, t, L, alpha):
        """Next transmission times and whether each ``x(t_k)`` lies outside ``Ω_x``, for arrays ``t, L, α``
        (:func:`schedule_arrays`: the class's ``math.schedule``); ``channel`` the scenario's channel (its law)."""
        return schedule_arrays(self, channel, t, L, alpha)

    def fires(self, e, xbar):
        """The grid test of ``(P, n)`` arrays ``e`` and ``x̄`` (one row per path): flags ``(P,)``
        (:func:`fires_arrays`: the class's ``math.fires``)."""
        return fires_arrays(self, e, xbar)


def never_fires(e, xbar, tp):
    """``TriggerMath.fires`` of triggers that do not check the grid."""
    return False


_ADAPTERS: dict = {}


def decide_of(cls):
    """The grid test of trigger class ``cls`` with the full signature of ``TriggerMath.decide``.

    A class without ``decide`` gets a generated adapter that calls its ``fires`` (one per class,
    attributed to this file so that numba's cache finds a source for it, as
    :func:`vnsim.kernel.binding.dispatch` does).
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


_BOUND: dict = {}


def _bound(which, trigger, channel=None):
    """``trigger.math.schedule`` (with ``channel``'s law) or ``.fires``, bound as the reference engine binds them."""
    from vnsim.kernel.binding import LIBM, bind

    key = (which, type(trigger), type(channel))
    if key not in _BOUND:
        m = type(trigger).math
        law = {} if channel is None else {"channel_law": type(channel).math.law}
        _BOUND[key] = bind(m.schedule, LIBM, law) if which == "schedule" else bind(m.fires, LIBM, {})
    return _BOUND[key]


def schedule_arrays(trigger, channel, t, L, alpha):
    """``trigger.math.schedule`` at each transmission of arrays ``t, L, α`` (broadcast): the next
    transmission times and whether each ``x(t_k)`` lies outside ``Ω_x``. What a trigger's
    ``schedule`` method returns (one copy of the math: the engines' own); ``channel`` may be None
    for a trigger whose schedule reads no channel."""
    schedule = _bound("schedule", trigger, channel)
    t, L, alpha = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (t, L, alpha)))
    tp = trigger.params()
    cp, law = (np.zeros(0), np.zeros(1)) if channel is None else (channel.params(), np.zeros(channel.packets + 1))
    t_next, outside = np.empty(t.shape), np.empty(t.shape, dtype=bool)
    for i in np.ndindex(t.shape):
        t_next[i], outside[i] = schedule(float(t[i]), float(L[i]), float(alpha[i]), tp, cp, law)
    return t_next, outside


def fires_arrays(trigger, e, xbar):
    """``trigger.math.fires`` of ``(P, n)`` arrays ``e`` and ``x̄`` (one row per path): flags ``(P,)``.
    What a trigger's ``fires`` method returns."""
    fires = _bound("fires", trigger)
    e = np.asarray(e, dtype=float)
    flags = fires(e.T, np.asarray(xbar, dtype=float).T, trigger.params())
    return np.broadcast_to(np.asarray(flags, dtype=bool), e.shape[:1]).copy()
