"""Channel interface and the rules shared by every channel (docs/semantics.md#channel).

A channel maps the vehicle's channel state ``(L, α)`` and uniform draws to the
reception ``X_j ∈ {0, 1}`` of each of the ``R̄`` packets of one transmission.
``R_k`` then follows from the ``received`` rule:

* ``"prefix"`` (default): the number of leading packets received — a
  refinement packet is useless without the ones before it;
* ``"count"``: the paper's Example 2, ``R_k = Σ X_j``.

Rules for implementing a new channel
------------------------------------
The math is written once, as plain functions on floats for one path, collected in
the class attribute ``math`` (:class:`ChannelMath`); both engines bind and call them
as written (:mod:`vnsim.kernel.binding`), with the channel's constants ``cp =
channel.params()`` (:data:`C_POWER` … and the subclass's extras from :data:`C_EXTRA`):

* ``init(L, α, u, cp) -> g``: the channel's own state at ``t = 0`` from one uniform
  ``u`` (memoryless channels return ``True``);
* ``packets(L, α, L_prev, α_prev, gap, g, u, cp, X) -> g``: receptions ``X[j]`` of the
  ``R̄`` packets of one transmission from the uniforms ``u[0]`` (the gap) and
  ``u[1..R̄]`` (the packets), and the state after the last packet;
* ``law(L, α, cp, out)``: the exact law ``out[r] = P(R = r)`` at a state (the exact
  ``G`` and the SD-EBB check).

:func:`deliver` adds what every channel shares: the antenna, deep fades and the
``received`` rule. Nothing may evaluate anything undefined outside the antenna range
``|α| < π/2`` (no NaN). The array methods of :class:`Channel` wrap these functions.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Callable, ClassVar, NamedTuple

import numpy as np

from vnsim.kernel.roles import channel_init, channel_packets, channel_law

HALF_PI = float(np.pi / 2)
#: the most packets ``R̄`` a transmission carries: compiled channel math may keep work arrays of this
#: length on the stack (:func:`vnsim.channel.gilbert_elliott.count_law`), so a channel refuses more
MAX_PACKETS = 30


def in_antenna_range(alpha):
    """Directional antenna of the leader: coverage ``|α| < π/2``."""
    return np.abs(alpha) < HALF_PI


def received(X, blocked, count):
    """``R_k`` of one transmission from its per-packet receptions ``X`` (``R̄`` flags): nothing when
    ``blocked`` (antenna, deep fade); ``count``: every packet that arrived, else the leading ones."""
    R = 0
    prefix = True
    for j in range(X.shape[0]):
        got = X[j] and not blocked
        prefix = prefix and got
        if got if count else prefix:
            R += 1
    return R


def received_packets(X, rule: str):
    """``R_k`` from per-packet receptions ``X`` ``(…, R̄)`` under ``rule`` (``"prefix"`` or ``"count"``):
    :func:`received` on each transmission."""
    X = np.asarray(X, dtype=bool)
    rows = X.reshape(-1, X.shape[-1])
    return np.array([received(r, False, rule == "count") for r in rows], np.int64).reshape(X.shape[:-1])


#: indices into ``Channel.params()``
C_POWER, C_PACKETS, C_COUNT, C_SLOT, C_DIRECTIONAL, C_EXTRA = range(6)


class ChannelMath(NamedTuple):
    """A channel's math for one path (module docstring)."""

    init: Callable
    packets: Callable
    law: Callable


def fading(t, fades):
    """Whether ``t`` (one path) lies in a deep fade; ``fades`` is an array of ``(start, duration)`` rows."""
    for f in range(fades.shape[0]):
        if t >= fades[f, 0] and t < fades[f, 0] + fades[f, 1]:
            return True
    return False


def deliver(t, L, alpha, L_prev, alpha_prev, gap, g, u, cp, fades, X):
    """``R_k`` of one transmission at ``t`` and the channel state after it (docs/semantics.md#channel).

    The channel's ``packets`` (the role ``channel_packets``) gives the receptions;
    then the antenna (directional channels: nothing outside ``|α| < π/2``), deep
    fades, and the ``received`` rule: ``"prefix"`` counts leading packets,
    ``"count"`` all of them (Example 2).
    """
    g = channel_packets(L, alpha, L_prev, alpha_prev, gap, g, u, cp, X)
    blocked = fading(t, fades) or (cp[C_DIRECTIONAL] != 0.0 and not in_antenna_range(alpha))
    return received(X, blocked, cp[C_COUNT] != 0.0), g


def prefix_law(p_first, p_next, packets, out):
    """Law of the prefix length when packet 1 arrives w.p. ``p_first`` and each next one,
    given its predecessor arrived, w.p. ``p_next``: ``P(R ≥ j) = p_first p_next^{j−1}``.

    ``p_next^{j−1}`` is a running product (``j − 1 <= R̄ − 1`` roundings, each ``<= 2^{-53}`` relative), not
    a ``power`` per packet: the law is computed at every self-triggered transmission (its ``G``)."""
    prev = 1.0
    pw = 1.0
    for j in range(1, packets + 1):
        ge = p_first * pw
        out[j - 1] = prev - ge
        prev = ge
        pw = pw * p_next
    out[packets] = prev


def nothing_law(out):
    """The law of ``R`` where nothing can arrive: ``P(R = 0) = 1``."""
    for r in range(out.shape[0]):
        out[r] = 0.0
    out[0] = 1.0


def resolution(law):
    """``E[2^{−R}]`` of one law ``law[r] = P(R = r)``, summed in index order (exact powers of 2)."""
    total = law[0]
    for r in range(1, law.shape[0]):
        total = total + law[r] * 2.0 ** -r
    return total


def in_fade(t, fades):
    """Whether times ``t`` (an array) lie in one of the deep-fade intervals ``[start, start + duration)``:
    :func:`fading` at each."""
    t = np.asarray(t, dtype=float)
    f = np.asarray(fades, dtype=float).reshape(-1, 2)
    return np.array([fading(v, f) for v in t.ravel().tolist()], bool).reshape(t.shape)


def expected_resolution(dist):
    """``E[2^{−R}]`` from laws ``P(R = r)``, ``r = 0..R̄`` along the last axis: :func:`resolution` on each.

    The same sum in the same (index) order, not ``dist @ w``: BLAS picks kernels by batch size, and a
    path's result must not depend on its batch (docs/semantics.md#one-path).
    """
    return resolution(np.moveaxis(np.asarray(dist, float), -1, 0))


@dataclass(frozen=True)
class Channel(abc.ABC):
    """Common parameters: power ``p``, packets ``R̄``, rule, slot, deep fades."""

    power: float = 8.0
    packets: int = 4
    received: str = "prefix"
    slot: float | None = 0.001
    fades: tuple[tuple[float, float], ...] = ()
    #: whether the leader's directional antenna limits reception (an ideal reference channel does not)
    directional: ClassVar[bool] = True

    math: ClassVar[ChannelMath]

    def __post_init__(self):
        if not 1 <= int(self.packets) <= MAX_PACKETS:
            raise ValueError(f"packets must be between 1 and {MAX_PACKETS}, got {self.packets}")

    def _extra_params(self) -> tuple:
        """The subclass's constants, stored from ``C_EXTRA`` on."""
        return ()

    def params(self) -> np.ndarray:
        """The constants ``cp`` the functions of ``math`` read."""
        return np.array([self.power, self.packets, 1.0 if self.received == "count" else 0.0,
                         -1.0 if self.slot is None else self.slot, 1.0 if self.directional else 0.0,
                         *self._extra_params()], dtype=np.float64)

    # --- array wrappers for callers outside the engines (theory, tests): compiled loops over states ---
    def init_state(self, L, alpha, u):
        """Channel state at ``t = 0`` (bool array ``(P,)``) from uniforms ``u``."""
        arrs = [np.ascontiguousarray(np.ravel(a), dtype=np.float64)
                for a in np.broadcast_arrays(*(np.asarray(v, float) for v in (L, alpha, u)))]
        out = np.zeros(arrs[0].shape[0], bool)
        _loop(type(self), "init")(*arrs, self.params(), out)
        return out

    def packets_received(self, L, alpha, L_prev, alpha_prev, gap, g, u):
        """Receptions ``X`` ``(P, R̄)`` and the state after the last packet, for arrays of paths."""
        arrs = [np.ascontiguousarray(np.ravel(a), dtype=np.float64)
                for a in np.broadcast_arrays(*(np.asarray(v, float) for v in (L, alpha, L_prev, alpha_prev, gap)))]
        P = arrs[0].shape[0]
        g = np.ascontiguousarray(np.broadcast_to(np.asarray(g, bool), (P,)))
        u = np.ascontiguousarray(np.asarray(u, np.float64).reshape(P, self.packets + 1))
        X, g_out = np.zeros((P, self.packets), bool), np.zeros(P, bool)
        _loop(type(self), "packets")(*arrs, g, u, self.params(), X, g_out)
        return X, g_out

    def deliver(self, t, L, alpha, L_prev, alpha_prev, gap, g, u):
        """``R_k`` (and the channel state after it) for arrays of paths; ``u`` is ``(P, R̄ + 1)``."""
        arrs = [np.ascontiguousarray(np.ravel(a), dtype=np.float64) for a in
                np.broadcast_arrays(*(np.asarray(v, float) for v in (t, L, alpha, L_prev, alpha_prev, gap)))]
        P = arrs[0].shape[0]
        g = np.ascontiguousarray(np.broadcast_to(np.asarray(g, bool), (P,)))
        u = np.ascontiguousarray(np.asarray(u, np.float64).reshape(P, self.packets + 1))
        fades = np.array(self.fades, dtype=np.float64).reshape(-1, 2)
        R, g_out = np.zeros(P, np.int64), np.zeros(P, bool)
        _loop(type(self), "deliver")(*arrs, g, u, self.params(), fades, np.zeros(self.packets, bool), R, g_out)
        return R, g_out

    def distribution(self, L, alpha):
        """Exact law of ``R_k`` at state ``(L, α)``, shape ``(..., R̄ + 1)``."""
        L, alpha = np.broadcast_arrays(np.asarray(L, float), np.asarray(alpha, float))
        out = np.zeros((L.size, self.packets + 1))
        _loop(type(self), "law")(np.ascontiguousarray(L.ravel()), np.ascontiguousarray(alpha.ravel()),
                                 self.params(), out)
        return out.reshape(L.shape + (self.packets + 1,))


def _init_loop(L, alpha, u, cp, out):
    for i in range(L.shape[0]):
        out[i] = channel_init(L[i], alpha[i], u[i], cp)


def _packets_loop(L, alpha, L_prev, alpha_prev, gap, g, u, cp, X, g_out):
    for i in range(L.shape[0]):
        g_out[i] = channel_packets(L[i], alpha[i], L_prev[i], alpha_prev[i], gap[i], g[i], u[i], cp,
                                   X[i])


def _deliver_loop(t, L, alpha, L_prev, alpha_prev, gap, g, u, cp, fades, X, R, g_out):
    for i in range(L.shape[0]):
        R[i], g_out[i] = deliver(t[i], L[i], alpha[i], L_prev[i], alpha_prev[i], gap[i], g[i], u[i], cp, fades, X)


def _law_loop(L, alpha, cp, out):
    for i in range(L.shape[0]):
        channel_law(L[i], alpha[i], cp, out[i])


_LOOPS: dict = {}


def _loop(cls, which):
    """The loop ``which`` over states of channel class ``cls``, compiled once (numba; cached on disk
    for the package's channels, under the stamp of :mod:`vnsim.kernel.cache`)."""
    if (cls, which) not in _LOOPS:
        from numba import njit

        from vnsim.kernel import cache as kcache
        from vnsim.kernel.binding import SCALAR, bind

        cache = kcache.in_package(cls)
        fn = {"init": _init_loop, "packets": _packets_loop, "deliver": _deliver_loop, "law": _law_loop}[which]
        roles = {"channel_init": cls.math.init, "channel_packets": cls.math.packets, "channel_law": cls.math.law}
        _LOOPS[cls, which] = bind(fn, SCALAR, roles,
                                  jit=njit(cache=cache, error_model="numpy"), tag=cls.__name__,
                                  share=("channel-loops", cache))
    return _LOOPS[cls, which]
