"""SPEC 4's transmission split across three programs, by calling the block functions.

:func:`vnsim.engine.semantics.transmission` runs the whole sequence at ``t_k`` in one
place. Over a network its steps live on different hosts:

* the **vehicle** (encoder, event generator) calls ``semantics.transmission`` itself,
  with the role ``deliver`` bound to a network round trip (:mod:`vnsim.live.nodes`): the
  box, the encoder's jump after the ACK, the trigger and the booking are the simulator's
  own code. Before it, :func:`encode` cuts the cell index of ``y(x(t_k))`` into the R̄
  packets (:func:`~vnsim.codec.quantizer.cell_index`, :func:`~vnsim.codec.quantizer.packet_bits`);
* the **channel** decides each packet's fate with :func:`packet_fates`, which calls the
  channel block through :func:`~vnsim.channel.base.deliver` with the simulator's draws;
* the **controller** (decoder) predicts ``x̂(t_k^-)`` with :func:`predict` (RK4 of the
  predictor on the simulator's step sequence) and jumps with :func:`decode`, which turns
  the received prefix of bits into a value of the received cell
  (:func:`~vnsim.codec.quantizer.decode_bits`) and calls
  :func:`~vnsim.codec.quantizer.box_update` with it: the same refinement, to the bit.

Nothing here re-implements block math; what is new is the split itself (which node reads
what) and :func:`predict`'s rule for the step sequence (the engine's, see there).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from vnsim.channel.base import C_COUNT, C_DIRECTIONAL, deliver, fading, in_antenna_range
from vnsim.codec.quantizer import box_update, cell_index, decode_bits, grow, packet_bits
from vnsim.engine import _bind, semantics


class Unsupported(ValueError):
    """A scenario setting the live nodes cannot run (one line naming the key)."""


def check_supported(scn) -> None:
    """Refuse what the packet protocol does not carry (raises :class:`Unsupported`).

    ``received = "count"`` decodes ``R = Σ X_j`` leading bits the decoder may not have; the
    antenna bound and zoom-out change the box before the cells are cut, which the encoder
    would have to announce in the packets (protocol version 2).
    """
    if int(getattr(scn.model, "n_links", 1)) != 1:
        raise Unsupported(f"[vehicle] model: vnsim live runs one link per path (this model has {scn.model.n_links})")
    if scn.channel.params()[C_COUNT] != 0.0:
        raise Unsupported('[channel] received: vnsim live supports "prefix" only (got "count")')
    if scn.quantizer.bound != "none":
        raise Unsupported(f'[quantizer] bound: vnsim live supports "none" only (got {scn.quantizer.bound!r})')
    if scn.quantizer.on_saturation != "count":
        raise Unsupported('[quantizer] on_saturation: vnsim live supports "count" only '
                          f'(got {scn.quantizer.on_saturation!r})')


def bound(scn, trigger) -> SimpleNamespace:
    """The functions the nodes call, bound to the scenario's blocks with :data:`~vnsim.engine._bind.LIBM`
    (the reference engine's NumPy, so every node computes the reference engine's bits)."""
    roles = semantics.roles(scn.model, scn.channel, trigger)
    memo: dict = {}

    def b(fn, extra=None):
        return _bind.bind(fn, _bind.LIBM, {**roles, **(extra or {})}, _memo=memo if extra is None else {})

    return SimpleNamespace(
        roles=roles, rk4_step=b(semantics.rk4_step), box_half_width=b(getattr(semantics, "box_half_width", _grow)),
        box_update=b(box_update), measured=b(roles["model_measured"]),
        channel_state=b(roles["model_channel_state"]), channel_init=b(roles["channel_init"]),
        deliver=b(deliver), bind=b)


def _grow(U_plus, tau, cfg):
    """``U(t_k + τ)`` where :mod:`vnsim.engine.semantics` has no ``box_half_width`` (before the robots'
    noise margin): Prop. 2, :func:`~vnsim.codec.quantizer.grow`."""
    return grow(U_plus, tau, cfg.L_e, cfg.L_w, cfg.M)


def encode(y, xh, U_k, packets):
    """Bits of the R̄ packets for ``y`` in the box ``x̂ ± U_k``: ``bits[j, c]`` is packet ``j+1``'s
    bit of component ``c``, most significant first (SPEC 3.2)."""
    idx, _ = cell_index(np.asarray(y, float)[None, :], np.asarray(xh, float)[None, :], np.array([U_k]), packets)
    return packet_bits(idx, packets)[0]


def received_prefix(arrived: dict, packets: int) -> int:
    """``R_k`` under ``received = "prefix"``: leading packets ``1, 2, …`` that arrived."""
    R = 0
    while R < packets and (R + 1) in arrived:
        R += 1
    return R


def decode(F, xh, U_k, R, bits, qp, bounds):
    """The decoder's jump from the first ``R`` packets' bits (``bits[j][c]``), in place on ``xh``.

    The received cell at resolution ``2^R`` is all the decoder knows of ``y``; its centre
    (:func:`~vnsim.codec.quantizer.decode_bits`) lies in the same cell, so
    :func:`~vnsim.codec.quantizer.box_update` given it refines exactly as given ``y``
    (it reads only the cell's index). Returns ``U(t_k^+)``.
    """
    if R > 0:
        b = np.asarray(bits[:R], dtype=np.uint8)[None, :, :]
        y = decode_bits(b, np.asarray(xh, float)[None, :], np.array([U_k]))[0]
    else:
        y = np.asarray(xh, float).copy()
    U_new, _ = F.box_update(y, xh, U_k, R, qp, bounds)
    return U_new


def packet_fates(F, cp, fades, t, L, a, L_prev, a_prev, gap, g, u, X):
    """The channel's decision for the R̄ packets of one transmission: ``(fates, R, g')``.

    :func:`~vnsim.channel.base.deliver` (the channel block's ``packets``, the antenna, deep
    fades, the ``received`` rule) gives ``R_k`` and fills ``X``; a packet travels when it is
    received and nothing blocks the transmission (the antenna, a deep fade: the test of
    ``deliver``, made with the same functions). The caller checks that the prefix of the
    fates is ``R``.
    """
    R, g_new = F.deliver(t, L, a, L_prev, a_prev, gap, g, u, cp, fades, X)
    blocked = fading(t, fades) or (cp[C_DIRECTIONAL] != 0.0 and not in_antenna_range(a))
    fates = [bool(X[q]) and not blocked for q in range(X.shape[0])]
    return fates, int(R), bool(g_new)


def predict(F, xh, x, w, t_from, i_from, t_to, i_to, dt, mp):
    """``x̂`` from ``t_from`` (in grid step ``i_from``) to ``t_to`` (in grid step ``i_to``), in place.

    RK4 of the predictor on the steps the simulator takes (:mod:`vnsim.engine.reference`):
    to the end of each grid step ``(i + 1) dt`` unless already there, each grid step then
    starting from ``i dt``, and a partial step to ``t_to``. The predictors of the package's
    models read ``x̂`` only (SPEC 3.1: ``dx̂/dt = f(x̂ + x^d, κ(x̂), 0)``), so ``x`` (a copy of
    the last state the vehicle published, shape ``(n, 1)``) does not change the result; a
    model whose predictor reads measured components would need them in the geometry message.
    ``xh`` has shape ``(n_tx, 1)``.
    """
    ws = tuple(np.empty_like(x) for _ in range(4)) + tuple(np.empty_like(xh) for _ in range(4)) \
        + (np.empty_like(x), np.empty_like(xh))

    def step(h):
        xs = x.copy()
        F.rk4_step(xs, xh, w, np.array([h]), mp, ws)

    tau, i = t_from, i_from
    while i < i_to:
        t1 = (i + 1) * dt
        if t1 > tau:
            step(t1 - tau)
        i += 1
        tau = i * dt
    if t_to > tau:
        step(t_to - tau)
