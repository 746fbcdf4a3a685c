"""Dynamic box quantizer with prioritized packets (eq: quantizer-1..3, Prop. 2; docs/semantics.md#quantizer).

Encoder and decoder hold the same ``(x̂, U)``. At ``t_k`` the box is centred at
the predicted ``x̂(t_k^-)`` with half-width ``U(t_k)`` in every transmitted
component; it is split into ``2^R̄`` equal cells per component and the cell
index is sent most significant bit first: packet ``j`` carries bit ``j`` of
every component. The first ``R`` packets identify the cell at resolution
``2^R``; its centre is the new estimate and ``U(t_k^+) = max(2^{−R} U, U_min)``.

All functions are pure and vectorised over a leading path axis.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np


@dataclass(frozen=True)
class BoxQuantizer:
    """Parameters of the box quantizer.

    Parameters
    ----------
    packets : R̄, packets per transmission (bits per component)
    U0 : initial half-width ``U(0)`` (state unit; default π/2, the α–L antenna half-range;
        scenario files default to the model's :meth:`~vnsim.dynamics.VehicleModel.default_U0`)
    U_min : floor on ``U`` so round-off alone cannot cause saturation (docs/semantics.md#quantizer)
    on_saturation : ``"count"`` (count saturations and clamp to the nearest cell, the
        paper's quantizer) or ``"zoom-out"`` (grow the box by ``zoom_factor`` until the
        state is inside, as the dynamic quantizers of Brockett and Liberzon)
    zoom_factor : growth of ``U`` per zoom-out step, ``> 1``
    bound : ``"none"`` (the paper's quantizer, default) or ``"antenna"``: at every
        reception (``R_k >= 1``) both ends intersect the α box ``α̂ ± U`` with the
        antenna range ``(−π/2, π/2)`` before the refinement (docs/decisions.md#antenna-bound). A state
        outside the box it was sent in is a saturation with or without the bound.

    Notes
    -----
    Why ``bound = "antenna"`` is sound. With a directional channel a packet is
    received only while ``|α| < π/2``, so a reception (``R_k >= 1``, which the
    encoder learns from the ACK) tells both ends that ``α(t_k)`` lies in
    ``(−π/2, π/2)``. Both hold the same ``(α̂, U)`` and see the same ``R_k``, so
    both compute the same intersection of ``α̂ ± U`` with that range: encoder
    and decoder stay in step. If ``α`` was in the box, it is in the
    intersection too, so the state stays in the box (no saturation is added),
    and the ``2^R`` cells are cut from a box no wider than the antenna range:
    after a long silence, when ``e^{L_e τ}`` has grown ``U`` far beyond π/2,
    one coarse reception can no longer move α̂ outside the range (without the
    bound it can: a 3 s silence was seen to leave α̂ = −42,806°). With
    ``R_k = 0`` nothing is learnt and nothing is intersected. The argument
    needs the antenna: on a non-directional channel (``Ideal``) a reception
    says nothing about α, so the bound is refused there.
    """

    packets: int = 4
    U0: float = float(np.pi / 2)
    U_min: float = 1e-9
    on_saturation: str = "count"
    zoom_factor: float = 2.0
    bound: str = "none"

    def __post_init__(self):
        if self.bound not in ("none", "antenna"):
            raise ValueError(f"bound: unknown value {self.bound!r}; allowed: 'none', 'antenna'")
        if self.on_saturation not in ("count", "zoom-out"):
            raise ValueError(f"on_saturation: unknown value {self.on_saturation!r}; allowed: 'count', 'zoom-out'")
        if not self.zoom_factor > 1.0:
            raise ValueError(f"zoom_factor: must be > 1, got {self.zoom_factor}")


#: indices into :func:`quantizer_params`
Q_PACKETS, Q_UMIN, Q_ZOOM, Q_BOUND = range(4)
#: zoom-out steps allowed at one transmission (a factor of 2**2000 exceeds every float)
MAX_ZOOM_STEPS = 2000


def quantizer_params(q: BoxQuantizer) -> np.ndarray:
    """The constants ``qp`` that :func:`box_update` reads (``zoom = 0``: count saturations only).

    ``qp[Q_BOUND]``: 0 no cut, 1 the antenna cut at receptions; the engines set 2 (cut at every
    transmission) for a model with ``tx_always_bounded`` (:func:`vnsim.engine.semantics.inputs`).
    """
    return np.array([q.packets, q.U_min, q.zoom_factor if q.on_saturation == "zoom-out" else 0.0,
                     1.0 if q.bound == "antenna" else 0.0], dtype=np.float64)


def box_update(y, xh, U, R, qp, bounds):
    """Encoder and decoder jump at ``t_k`` for one path (eq: quantizer-1..3, Prop. 2).

    The box is ``xh ± U`` in every transmitted component. In order:

    0. saturation is judged on the box as it arrived (``y`` outside ``xh ± U`` in some
       component, or not finite), before the cut of step 1, so that no cut can hide one:
       a box that misses the range entirely is a saturation even though the range it is
       reset to holds ``y``;
    1. the cut, ``qp[Q_BOUND]``: ``1`` (``bound = "antenna"``) at ``R >= 1`` only, ``2`` (a
       model whose transmitted values always lie in ``bounds``, ``tx_always_bounded``) at
       every transmission. With ``R >= 1`` both ends know that ``y`` lies in
       ``bounds[c] = [lo, hi]``, so the box becomes the smallest common box around its
       intersection with that range (the range itself if the intersection is empty).
       With ``R = 0`` (mode 2 only) the decoder received nothing and must not move
       ``x̂``, so only ``U`` changes: to the smallest half-width centred at ``x̂`` that
       holds the intersection (never more than ``U`` when ``x̂`` lies in the range, as a
       decoded estimate does; the whole range when the box missed it). Sound (both ends compute it from what both hold, and the
       state, which lies in the range, is in the cut box iff it was in the box);
    2. the saturation flag also rises if ``y`` is outside the cut box (possible only if
       ``y`` is outside ``bounds``, which the cut's premise excludes). With
       ``zoom-out`` and ``R >= 1`` the box grows by the zoom factor until ``y`` is inside;
       the number of steps reaches the decoder with the first packet (our protocol
       assumption, as in Brockett & Liberzon's zoom-out); with ``R = 0`` nothing changes;
    3. ``R >= 1``: the cell of ``y`` at resolution ``2^R`` (the first ``R`` bits, MSB
       first, of its index among ``2^R̄`` cells) becomes the new centre and
       ``U⁺ = max(2^{−R} U, U_min)``.

    ``xh`` is updated in place; returns ``(U⁺, saturated)``.
    """
    packets = int(qp[Q_PACKETS])
    n = xh.shape[0]
    # saturation is judged on the box the encoder sent in, before any cut: a state outside it
    # is a saturation whatever the cut does next (a box that misses the range entirely is reset
    # to the range below, and y may lie inside that; the miss is still counted)
    saturated = False
    for c in range(n):
        s = (y[c] - xh[c] + U) / (2.0 * U)
        if not (s >= 0.0 and s <= 1.0):
            saturated = True
    if (R > 0 and qp[Q_BOUND] != 0.0) or qp[Q_BOUND] == 2.0:
        half = 0.0
        for c in range(n):
            lo = max(xh[c] - U, bounds[c, 0])
            hi = min(xh[c] + U, bounds[c, 1])
            if not lo <= hi:  # the box missed the range: all that is known is the range
                lo, hi = bounds[c, 0], bounds[c, 1]
            if R > 0:  # both ends know R >= 1: recentre on the intersection
                xh[c] = 0.5 * (lo + hi)
                half = max(half, 0.5 * (hi - lo))
            else:  # nothing arrived: x̂ must stay; the smallest box centred at x̂ that holds [lo, hi]
                half = max(half, max(xh[c] - lo, hi - xh[c]))
        U = half
    for c in range(n):  # the cut box (the state may still be outside it: not in the range)
        s = (y[c] - xh[c] + U) / (2.0 * U)
        if not (s >= 0.0 and s <= 1.0):
            saturated = True
    if saturated and R > 0 and qp[Q_ZOOM] > 0.0:
        for _ in range(MAX_ZOOM_STEPS):
            inside = True
            for c in range(n):
                if not abs(y[c] - xh[c]) <= U:
                    inside = False
            if inside or not U < np.inf:
                break
            U = U * qp[Q_ZOOM]
    if R == 0:
        return U, saturated
    n_cells = 2 ** packets
    width = 2.0 * U * 2.0 ** -R  # cell width at resolution 2^R
    for c in range(n):
        s = (y[c] - xh[c] + U) / (2.0 * U)
        f = np.floor(s * n_cells) if np.isfinite(s) else 0.0
        idx = int(min(max(f, 0.0), n_cells - 1.0))
        coarse = idx >> (packets - R)
        xh[c] = xh[c] - U + width * (coarse + 0.5)
    return max(U * 2.0 ** -R, qp[Q_UMIN]), saturated


def cell_index(y, center, U, packets):
    """Cell index (0 .. 2^R̄ − 1) of ``y`` in the box ``center ± U`` and a saturation flag.

    Parameters
    ----------
    y, center : arrays ``(P, n)``; U : array ``(P,)``; packets : R̄

    Returns
    -------
    idx : int64 array ``(P, n)``
    saturated : bool array ``(P,)``, true when ``y`` lies outside the box in
        some component. The index is then clamped to the nearest cell — the
        encoder's best answer — and the caller counts the event.
    """
    U = np.asarray(U)[..., None]
    n_cells = 1 << packets
    s = (y - center + U) / (2.0 * U)
    saturated = np.any((s < 0.0) | (s > 1.0) | ~np.isfinite(s), axis=-1)
    idx = np.floor(np.where(np.isfinite(s), s, 0.0) * n_cells)
    idx = np.clip(idx, 0, n_cells - 1).astype(np.int64)
    return idx, saturated


def packet_bits(idx, packets):
    """Bits of the cell index, MSB first: ``bits[..., j, c]`` is packet ``j+1``'s bit of component ``c``."""
    shifts = np.arange(packets - 1, -1, -1)
    return ((idx[..., None, :] >> shifts[:, None]) & 1).astype(np.uint8)


def decode_bits(bits, center, U):
    """Centre of the cell given by the received leading bits (eq: x_q).

    Parameters
    ----------
    bits : uint8 array ``(P, R, n)`` of the first ``R`` packets (R may be 0)
    center, U : box before the update

    Returns
    -------
    new centre ``(P, n)``; with ``R = 0`` it is ``center`` itself.
    """
    R = bits.shape[-2]
    weights = 2.0 ** -np.arange(1, R + 1)
    frac = np.tensordot(bits.astype(np.float64), weights, axes=([-2], [0])) if R else 0.0
    U = np.asarray(U)[..., None]
    return center - U + 2.0 * U * (frac + 0.5 * 2.0 ** -R)


class Update(NamedTuple):
    """Result of one quantizer jump."""

    xhat: np.ndarray
    U: np.ndarray
    saturated: np.ndarray


def refine(y, xhat, U, R, q: BoxQuantizer, bounds=None) -> Update:
    """Decoder jump at ``t_k`` (eq: quantizer-1, eq: quantizer-2) given ``R_k`` usable packets.

    Equivalent to ``decode_bits(packet_bits(idx)[:, :R])`` for every path, but
    with per-path ``R`` and without materialising the bits (shift of the index).

    Parameters
    ----------
    y : true transmitted values ``(P, n)``; xhat : predicted ``x̂(t_k^-)`` ``(P, n)``
    U : ``U(t_k)`` ``(P,)``; R : packets usable per path ``(P,)``, 0..R̄

    It is :func:`box_update` (the one copy of the jump, which the engines run) applied path
    by path, with the quantizer's policies; ``bounds`` (``(n, 2)``) are the ranges a
    reception proves, used when ``q.bound == "antenna"`` (default: none).
    """
    y, xhat = np.atleast_2d(np.asarray(y, float)), np.atleast_2d(np.asarray(xhat, float))
    P, n = xhat.shape
    U, R = np.broadcast_to(np.asarray(U, float), (P,)), np.broadcast_to(np.asarray(R, np.int64), (P,))
    bounds = np.tile([-np.inf, np.inf], (n, 1)) if bounds is None else np.asarray(bounds, float)
    qp = quantizer_params(q)
    new_xhat, new_U, saturated = xhat.copy(), np.zeros(P), np.zeros(P, bool)
    for j in range(P):
        new_U[j], saturated[j] = box_update(y[j], new_xhat[j], float(U[j]), int(R[j]), qp, bounds)
    return Update(new_xhat, new_U, saturated)


def grow(U_plus, tau, L_e, L_w, M):
    """Half-width between transmissions, Prop. 2: ``U(t_k+τ) = e^{L_e τ} U^+ + (e^{L_e τ} − 1) L_w M / L_e``.

    At ``L_e = 0`` (no error growth) the second term takes its limit ``τ L_w M``.
    """
    g = np.exp(L_e * tau)
    if L_e == 0.0:
        return g * U_plus + tau * (L_w * M)
    return g * U_plus + (g - 1.0) * (L_w * M / L_e)
