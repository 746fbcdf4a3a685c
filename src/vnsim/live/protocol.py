"""docs/semantics.md#one-path's transmission split across three programs, by calling the block functions.

:func:`vnsim.engine.semantics.transmission` runs the whole sequence at ``t_k`` in one
place. Over a network its steps live on different hosts:

* the **vehicle** (encoder, event generator) runs the fast engine's loop for its path with
  a transmission that sends the packets and waits for the answer, then calls
  ``semantics.link_transmission`` itself with the role ``deliver`` bound to
  :func:`reported` (``R_k`` from the ACK; :mod:`vnsim.live.vehicle`): the box, the
  encoder's jump after the ACK, the trigger and the booking are the simulator's own code.
  :func:`cell_bits` cuts the cell index of ``y(x(t_k))`` into the R̄ packets
  (:func:`~vnsim.codec.quantizer.cell_index`, :func:`~vnsim.codec.quantizer.packet_bits` for
  one path);
* the **channel** decides each packet's fate with :func:`packet_fates`, which calls the
  channel block through :func:`~vnsim.channel.base.deliver` with the simulator's draws
  (:func:`channel_step`);
* the **controller** (decoder) predicts ``x̂(t_k^-)`` with :func:`predict` (RK4 of the
  predictor on the simulator's step sequence) and jumps with :func:`decode_measurement`, which turns
  the received prefix of bits into a value of the received cell
  (:func:`received_centre`, :func:`~vnsim.codec.quantizer.decode_bits` for one path) and calls
  :func:`~vnsim.codec.quantizer.box_update` with it: the same refinement, to the bit.

Nothing here re-implements block math; what is new is the split itself (which node reads
what) and :func:`predict`'s rule for the step sequence (the engine's, see there). The
functions the nodes run per transmission (:func:`cell_bits`, :func:`decoder_step`,
:func:`channel_step`, :func:`reported`) are written for numba and run compiled (:mod:`vnsim.live.compiled`), the
fast engine's way: the reference engine's bits.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from vnsim.channel.base import C_COUNT, C_DIRECTIONAL, deliver, fading, in_antenna_range
from vnsim.codec.quantizer import box_update, cell_index, packet_bits
from vnsim.engine import semantics
from vnsim.kernel import binding
from vnsim.engine.rng import uniform_keyed
from vnsim.engine.semantics import box_half_width, rk4_step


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
    """The functions a node calls once per run in Python, bound to the scenario's blocks with
    :data:`~vnsim.kernel.binding.LIBM` (the reference engine's NumPy: its bits)."""
    roles = semantics.roles(scn.model, scn.channel, trigger)
    return SimpleNamespace(roles=roles, channel_init=binding.bind(roles["channel_init"], binding.LIBM, roles))


def encode_measurement(y, xh, U_k, packets):
    """Bits of the R̄ packets for ``y`` in the box ``x̂ ± U_k``: ``bits[j, c]`` is packet ``j+1``'s
    bit of component ``c``, most significant first (docs/semantics.md#quantizer); the quantizer's functions, in NumPy."""
    idx, _ = cell_index(np.asarray(y, float)[None, :], np.asarray(xh, float)[None, :], np.array([U_k]), packets)
    return packet_bits(idx, packets)[0]


def cell_bits(y, xh, U, packets, bits):
    """:func:`encode_measurement` for compiled code, into ``bits`` (uint8, ``(R̄, n)``): the cell index of
    :func:`~vnsim.codec.quantizer.cell_index` (the same operations; clamped to the nearest cell
    when ``y`` is outside the box, 0 when not finite), its bits MSB first as
    :func:`~vnsim.codec.quantizer.packet_bits` cuts them. Returns ``cell_index``'s saturation
    flag (``y`` outside the box in some component, or not finite)."""
    n_cells = 1 << packets
    saturated = False
    for c in range(y.shape[0]):
        s = (y[c] - xh[c] + U) / (2.0 * U)
        if not (s >= 0.0 and s <= 1.0):
            saturated = True
        f = np.floor((s if np.isfinite(s) else 0.0) * n_cells)
        idx = int(min(max(f, 0.0), n_cells - 1.0))
        for j in range(packets):
            bits[j, c] = (idx >> (packets - 1 - j)) & 1
    return saturated


def received_prefix(arrived: dict, packets: int) -> int:
    """``R_k`` under ``received = "prefix"``: leading packets ``1, 2, …`` that arrived."""
    R = 0
    while R < packets and (R + 1) in arrived:
        R += 1
    return R


def received_centre(bits, R, xh, U, y):
    """The centre of the cell that the first ``R`` packets' bits (``bits[j, c]``) give in the box
    ``x̂ ± U``, into ``y`` (``x̂`` itself for ``R = 0``): :func:`~vnsim.codec.quantizer.decode_bits`
    for one path, written for compiled code (the same operations; the sum of the bits' weights is
    exact in any order)."""
    for c in range(xh.shape[0]):
        if R == 0:
            y[c] = xh[c]
        else:
            frac = 0.0
            for j in range(R):
                frac += bits[j, c] * 2.0 ** -(j + 1)
            y[c] = xh[c] - U + 2.0 * U * (frac + 0.5 * 2.0 ** -R)


def decode_measurement(xh, U_k, R, bits, qp, bounds, y):
    """The decoder's jump from the first ``R`` packets' bits (``bits[j, c]``), in place on ``xh``.

    The received cell at resolution ``2^R`` is all the decoder knows of ``y``; its centre
    (:func:`received_centre`) lies in the same cell, so
    :func:`~vnsim.codec.quantizer.box_update` given it refines exactly as given ``y``
    (it reads only the cell's index). ``y`` is a work array. Returns ``U(t_k^+)``.
    """
    received_centre(bits, R, xh, U_k, y)
    U_new, _ = box_update(y, xh, U_k, R, qp, bounds)
    return U_new


def decoder_step(xh, x, w, ws, t_from, i_from, t_to, i_to, dt, mp, cfg, U_plus, R, bits, qp, bounds, y):
    """The controller when the slots of transmission ``k`` at ``t_to`` are over: :func:`predict`
    ``x̂(t_k^-)`` from the last transmission at ``t_from``, the box ``U(t_k)``
    (:func:`~vnsim.engine.semantics.box_half_width`), :func:`decode_measurement`. Returns ``U(t_k^+)``.
    Written for compiled code (one call per transmission)."""
    predict(xh, x, w, t_from, i_from, t_to, i_to, dt, mp, ws)
    U_k = box_half_width(U_plus, t_to - t_from, cfg)
    return decode_measurement(xh, U_k, R, bits, qp, bounds, y)


def packet_fates(step, key, k, t, L, a, L_prev, a_prev, gap, g, u, cp, fades, X):
    """The channel's decision for the R̄ packets of transmission ``k``: ``(fates, R, g')``.

    ``step`` is :func:`channel_step` compiled (:func:`vnsim.live.compiled.compiled`). The
    caller checks that the prefix of the fates is ``R``.
    """
    R, g_new = step(key, k, t, L, a, L_prev, a_prev, gap, g, u, cp, fades, X)
    return X.tolist(), int(R), bool(g_new)


def predict(xh, x, w, t_from, i_from, t_to, i_to, dt, mp, ws):
    """``x̂`` from ``t_from`` (in grid step ``i_from``) to ``t_to`` (in grid step ``i_to``), in place.

    RK4 of the predictor on the steps the simulator takes (:mod:`vnsim.engine.reference`):
    to the end of each grid step ``(i + 1) dt`` unless already there, each grid step then
    starting from ``i dt``, and a partial step to ``t_to``. The predictors of the package's
    models read ``x̂`` only (docs/semantics.md#vehicle-dynamics: ``dx̂/dt = f(x̂ + x^d, κ(x̂), 0)``), so ``x`` (the
    initial state, shape ``(n,)``; each step integrates a copy) does not change the result; a
    model whose predictor reads measured components would need them in the geometry message.
    ``xh`` has shape ``(n_tx,)``; ``w`` the disturbance (zeros), ``ws`` the ten work arrays of
    :func:`~vnsim.engine.semantics.rk4_step`. Written for compiled code
    (:func:`vnsim.live.compiled.compiled`): the fast engine's ``rk4_step``, the same bits.
    """
    tau, i = t_from, i_from
    while i < i_to:
        t1 = (i + 1) * dt
        if t1 > tau:
            rk4_step(x.copy(), xh, w, t1 - tau, mp, ws)
        i += 1
        tau = i * dt
    if t_to > tau:
        rk4_step(x.copy(), xh, w, t_to - tau, mp, ws)


def predict_work(cfg):
    """``(w, ws)`` for :func:`predict`: the disturbance (zeros) and the work arrays of ``rk4_step``
    (as the fast engine allocates them)."""
    n, m = cfg.n_state, cfg.n_tx
    ws = tuple(np.zeros(n) for _ in range(4)) + tuple(np.zeros(m) for _ in range(4)) + (np.zeros(n), np.zeros(m))
    return np.zeros(max(cfg.n_dist, 1)), ws


def channel_step(key, k, t, L, a, L_prev, a_prev, gap, g, u, cp, fades, X):
    """The channel's part of transmission ``k`` (step 2 of :func:`vnsim.engine.semantics.link_transmission`):
    the draws ``uniform_keyed(key, k (R̄+1) + q)`` into ``u``, then :func:`~vnsim.channel.base.deliver`
    (the channel block's ``packets``, the antenna, deep fades, the ``received`` rule); ``X[q]``
    becomes packet ``q + 1``'s fate. Returns ``(R_k, g')``. Written for compiled code."""
    base = k * (X.shape[0] + 1)
    for q in range(X.shape[0] + 1):
        u[q] = uniform_keyed(key, base + q)
    R, g_new = deliver(t, L, a, L_prev, a_prev, gap, g, u, cp, fades, X)
    # a packet travels when it is received and nothing blocks the transmission (the antenna, a deep
    # fade: deliver's test, made with the same functions)
    blocked = fading(t, fades) or (cp[C_DIRECTIONAL] != 0.0 and not in_antenna_range(a))
    for q in range(X.shape[0]):
        X[q] = X[q] and not blocked
    return R, g_new


def reported(t, L, alpha, L_prev, alpha_prev, gap, g, u, cp, fades, X):
    """The channel's step as the vehicle sees it (its role ``deliver``, :mod:`vnsim.live.vehicle`).

    ``R_k`` is what the ACK reported, which the vehicle puts into ``X`` as its prefix; the
    chain state ``g`` is the channel emulator's, which the vehicle does not hold (it stays).
    """
    R = 0
    while R < X.shape[0] and X[R]:
        R += 1
    return R, g
