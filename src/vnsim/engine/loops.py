"""The compiled engine's loops: one group of paths in SIMD lockstep over the horizon (what numba compiles).

These are the functions :mod:`vnsim.engine.variants` binds to a scenario's blocks and compiles, and the only
part of the compiled engine in the kernels' cache stamp (:data:`vnsim.kernel.cache.KERNEL_SOURCES`): the
host side (:mod:`vnsim.engine.fast`) can change without recompiling. Plain Python with no Python object
inside the loops (arrays, floats, named tuples of them), so a CUDA engine can compile the same functions.

Lanes
-----
A block of paths runs in groups of ``W`` paths (:func:`group_lanes`, at most :data:`LANES`) in lockstep, structure of
arrays (:class:`LaneWork`: component ``c`` of lane ``ℓ`` is ``X[c, ℓ]``). Per grid step, in
the order of docs/semantics.md#one-path:

1. the disturbance of every lane (:func:`lanes_noise`);
2. lane by lane, the transmissions due inside the step: the lane alone is integrated to
   ``t_k`` by a partial RK4 step and the transmission sequence runs for it (scalar code;
   a self-triggered path transmits every few tens of steps);
3. one RK4 step of every lane to the grid point (:func:`lanes_rk4`);
4. the failure rules, the outputs, the tracking error and the stability norm of every lane
   (:func:`lanes_grid`); then lane by lane the failures, the envelope and the booking;
5. the grid test of every lane (:func:`lanes_fires`, event-triggered schemes) and, lane by
   lane, the transmissions it fires.

The ``lanes_*`` functions are *lane loops* (:func:`vnsim.kernel.lanes.lane_loop`): a loop
over lanes whose body copies one lane into stack arrays of compile-time length
(:func:`~vnsim.kernel.lanes.stack_empty`; the model's sizes are constants of the variant,
:func:`~vnsim.engine.variants.lane_roles`), calls the block math as written, and writes the lane back through a
``select`` where it is masked (failed, finished or padding lanes). :func:`vnsim.kernel.binding.bind`
compiles them without numba's runtime and inlines everything they call, so LLVM sees one
straight-line body of ``+ − × ÷``, explicit fused multiply-adds (:mod:`vnsim.kernel.fma`), comparisons
and selects (the elementary functions are branch-free) and vectorises it across lanes. No fast-math and
no FMA *contraction* anywhere (an explicit fma rounds once, on every machine):
a vector lane does the IEEE operations of the scalar code, in the same order, so neither
``W``, the grouping of paths nor the threads change a bit (tests check it).

A GPU engine
------------
The lane loops are already what a CUDA kernel needs: no Python object, no allocation (the
runtime is off), fixed-size per-lane state, and straight-line block math. A ``numba-cuda``
engine would compile the same bound functions with ``cuda.jit(device=True)`` and run one
path per thread (a lane loop's body with ``ℓ`` the thread index). What it needs besides:
(1) the scalar transmission sequence per thread, with its work arrays (``u``, ``law``,
``Xp``) in local memory (``count_law`` keeps its work array on the stack already);
(2) the per-path accumulators in global memory (``acc[j, …]``, already one row per path)
and the envelope as per-block partial minima/maxima reduced afterwards in path order (a
reduction in another order may flip the sign of a zero); (3) the stack arrays as
``cuda.local.array`` of the same constant sizes; (4) the counter-based draws
(:mod:`vnsim.engine.rng`, pure uint64 arithmetic) as they are; (5) divergence at
transmissions kept rare by the same structure (one partial step, then rejoin). IEEE
``+ − × ÷``, ``sqrt`` and ``fma`` are correctly rounded on the GPU too, so with FMA contraction
disabled (``fastmath=False``, and ``--fmad=false`` for NVVM) it would give the same bits.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from vnsim.codec.quantizer import grow
from vnsim.engine.rng import STREAM_INIT, STREAM_NOISE, key_scalar, link_stream, uniform_keyed
from vnsim.engine.semantics import (LK_N, LK_TLAST, LK_TNEXT, LK_U, TIME_EPS, disturbance, first_due, grid_point,
                                    link_fires, link_transmission, rk4_step, start_link_l, start_point)
from vnsim.kernel.lanes import lane_loop, needs_runtime, runtime_free, select, stack_empty
from vnsim.kernel.roles import (model_measured, model_outputs, model_channel_state, N_STATE, N_TX, N_DIST,
                               N_OUT, N_XBAR, N_OBS)
from vnsim.metrics.booking import book_norm, book_norm_at


def simd_doubles() -> int:
    """Doubles per SIMD register that LLVM vectorises the lane loops for on this CPU: 8 with AVX-512
    (LLVM uses zmm registers for the Zen 4/5 and the server Intel targets here), else 4 (AVX2; on
    narrower SIMD a window of 4 is two passes). A partial step runs a window of this many lanes:
    a narrower window than the vector loop's runs numba's scalar remainder loop instead, several
    times slower (a transmission on an AVX-512 machine cost 1.2 µs with a window of 4, 0.75 µs with
    8). Results never depend on it; the compiled kernel holds the value (numba's cache is per CPU)."""
    if numba.config.CPU_NAME:  # an explicit target (e.g. NUMBA_CPU_NAME=generic): no wider than AVX2
        return 4
    from llvmlite import binding as llvm

    return 8 if llvm.get_host_cpu_features().get("avx512f") else 4


#: doubles per SIMD register the lane loops are vectorised for (:func:`simd_doubles`); a partial step
#: runs this many lanes
VECTOR = simd_doubles()


class AccArrays(NamedTuple):
    """The arrays of :class:`~vnsim.metrics.PathAccumulators` that the kernel fills, by the same names."""

    transmissions: np.ndarray
    n_intervals: np.ndarray
    interval_sum: np.ndarray
    interval_min: np.ndarray
    interval_hist: np.ndarray
    R_counts: np.ndarray
    saturations: np.ndarray
    time_outside_omega: np.ndarray
    abs_error_integral: np.ndarray
    sq_error_integral: np.ndarray
    abs_error_max: np.ndarray
    rate_counts: np.ndarray
    stab_at: np.ndarray
    stab_sup: np.ndarray
    link_transmissions: np.ndarray
    link_n_intervals: np.ndarray
    link_interval_sum: np.ndarray
    link_interval_min: np.ndarray
    link_interval_hist: np.ndarray
    link_R_counts: np.ndarray
    link_saturations: np.ndarray


class LaneWork(NamedTuple):
    """The state of one group of ``W`` lanes (paths in lockstep), structure of arrays: ``X[c, ℓ]``."""

    X: np.ndarray  # (n_state, W) true state
    XH: np.ndarray  # (n_tx, W) estimate x̂
    Wn: np.ndarray  # (n_dist, W) disturbance of the step
    H: np.ndarray  # (W,) length of the step's (last) RK4 step
    tau: np.ndarray  # (W,) time the lane has been integrated to within the step
    tmin: np.ndarray  # (W,) earliest scheduled transmission over the lane's links
    alive: np.ndarray  # (W,) bool: a path that has not failed (padding lanes are never alive)
    mask: np.ndarray  # (W,) bool: lanes the step integrates
    fire: np.ndarray  # (W,) bool: lanes whose grid test fired
    one: np.ndarray  # (W,) bool: all False but the lane of a partial step
    code: np.ndarray  # (W,) int64 failure code at the grid point
    lost: np.ndarray  # (W,) time spent outside the antenna range
    detail: np.ndarray  # (W,) model_broken's value
    XBAR: np.ndarray  # (n_out, W) |outputs − set-point| at the last grid point
    XB: np.ndarray  # (n_out, W) outputs − set-point at the grid point
    OUT: np.ndarray  # (n_out, W) outputs at the grid point (envelopes)
    NORM: np.ndarray  # (W,) stability norm at the grid point
    EI: np.ndarray  # (n_out, W) ∫|x̄| dt
    ES: np.ndarray  # (n_out, W) ∫x̄² dt
    EM: np.ndarray  # (n_out, W) max |x̄|
    links: np.ndarray  # (W, K, LK_N) link states
    keys: np.ndarray  # (W, K) uint64 channel-stream keys
    knoise: np.ndarray  # (W,) uint64 noise-stream keys
    nlog: np.ndarray  # (W,) int64 transmissions logged (sample paths)
    x1: np.ndarray  # one lane's x, x̂, outputs and the transmission's work arrays
    xh1: np.ndarray
    out1: np.ndarray
    y: np.ndarray
    u: np.ndarray
    Xp: np.ndarray
    law: np.ndarray


def _log(txlog, srow, n_log, t, R, U_k, sat, l):
    """Append a transmission of link ``l`` to a sample path's log (rows past its capacity are only counted)."""
    if srow >= 0 and n_log < txlog.shape[1]:
        txlog[srow, n_log, 0] = t
        txlog[srow, n_log, 1] = R
        txlog[srow, n_log, 2] = U_k
        txlog[srow, n_log, 3] = 1.0 if sat else 0.0
        txlog[srow, n_log, 4] = l
    return n_log + 1


def _snapshot(cfg, traj, srow, i, t, wk, ln):
    """Row ``i`` of a sample path's trajectory: ``x``, ``x̂`` and each link's ``U(t)``."""
    if srow >= 0:
        n, m = wk.X.shape[0], wk.XH.shape[0]
        for c in range(n):
            traj[srow, i, c] = wk.X[c, ln]
        for c in range(m):
            traj[srow, i, n + c] = wk.XH[c, ln]
        for l in range(wk.links.shape[1]):
            traj[srow, i, n + m + l] = grow(wk.links[ln, l, LK_U], t - wk.links[ln, l, LK_TLAST], cfg.L_e, cfg.L_w,
                                            cfg.M)


# --- lane loops: straight-line block math over the lanes of a group, vectorised by LLVM ----------
# N_STATE, N_TX, N_DIST, N_OUT are compile-time constants of the variant (roles, see lane_roles)
@lane_loop
def lanes_rk4(X, XH, Wn, H, mp, mask, lo, hi):
    """One RK4 step of length ``H[ℓ]`` (:func:`~vnsim.engine.semantics.rk4_step`) of lanes ``lo..hi−1`` where ``mask``."""
    for i in range(lo, hi):
        ln = np.uint64(i)  # unsigned: no wrap-around test on the index, so the loop vectorises
        x = stack_empty(N_STATE)
        xh = stack_empty(N_TX)
        w = stack_empty(N_DIST)
        ws = (stack_empty(N_STATE), stack_empty(N_STATE), stack_empty(N_STATE), stack_empty(N_STATE),
              stack_empty(N_TX), stack_empty(N_TX), stack_empty(N_TX), stack_empty(N_TX),
              stack_empty(N_STATE), stack_empty(N_TX))
        for c in range(N_STATE):
            x[c] = X[c, ln]
        for c in range(N_TX):
            xh[c] = XH[c, ln]
        for c in range(N_DIST):
            w[c] = Wn[c, ln]
        rk4_step(x, xh, w, H[ln], mp, ws)
        a = mask[ln]
        for c in range(N_STATE):
            X[c, ln] = select(a, x[c], X[c, ln])
        for c in range(N_TX):
            XH[c, ln] = select(a, xh[c], XH[c, ln])


@lane_loop
def lanes_grid(X, XH, mp, lost, code, detail, alive, dt, lost_link_s, sp, weights, XBAR, XB, OUT, NORM, EI, ES, EM,
               lo, hi):
    """The grid point of lanes ``lo..hi−1`` (:func:`~vnsim.engine.semantics.grid_point`: failure rules,
    outputs, the tracking error and the stability norm, for lanes ``alive``)."""
    for i in range(lo, hi):
        ln = np.uint64(i)
        x = stack_empty(N_STATE)
        xh = stack_empty(N_TX)
        out = stack_empty(N_OUT)
        xbar = stack_empty(N_OUT)
        xb = stack_empty(N_OUT)
        ei = stack_empty(N_OUT)
        es = stack_empty(N_OUT)
        em = stack_empty(N_OUT)
        wt = stack_empty(N_OUT)  # the norm's weights at a constant length: its loop unrolls
        for c in range(N_STATE):
            x[c] = X[c, ln]
        for c in range(N_TX):
            xh[c] = XH[c, ln]
        for c in range(N_OUT):
            xbar[c] = XBAR[c, ln]
            ei[c] = EI[c, ln]
            es[c] = ES[c, ln]
            em[c] = EM[c, ln]
            wt[c] = weights[c]
        k, lost_new, d, norm = grid_point(x, xh, mp, alive[ln], lost[ln], dt, lost_link_s, sp, wt, xbar, ei, es, em,
                                          xb, out)
        lost[ln] = lost_new
        code[ln] = k
        detail[ln] = d
        NORM[ln] = norm
        for c in range(N_OUT):
            XBAR[c, ln] = xbar[c]
            EI[c, ln] = ei[c]
            ES[c, ln] = es[c]
            EM[c, ln] = em[c]
            XB[c, ln] = xb[c]
            OUT[c, ln] = out[c]


@lane_loop
def lanes_fires(X, XH, XB, links, cfg, inp, l, t, alive, fire, lo, hi):
    """The grid test of link ``l`` at ``t`` (:func:`~vnsim.engine.semantics.link_fires`) in lanes ``lo..hi−1``
    that are alive."""
    for i in range(lo, hi):
        ln = np.uint64(i)
        x = stack_empty(N_STATE)
        xh = stack_empty(N_TX)
        y = stack_empty(N_TX)
        e = stack_empty(N_TX)
        xb = stack_empty(N_OUT)
        xs = stack_empty(N_XBAR)
        lk = stack_empty(LK_N)
        ob = stack_empty(N_OBS)
        for c in range(N_STATE):
            x[c] = X[c, ln]
        for c in range(N_TX):
            xh[c] = XH[c, ln]
        for c in range(N_OUT):
            xb[c] = XB[c, ln]
        for c in range(LK_N):
            lk[c] = links[ln, l, c]
        model_measured(x, inp.mp, y)
        f = link_fires(cfg, inp, l, t, x, y, xh, xb, lk, e, xs, ob)
        fire[ln] = alive[ln] & f


@lane_loop
def lanes_noise(Wn, knoise, step, M, lo, hi):
    """The disturbance of grid step ``step`` (:func:`~vnsim.engine.semantics.disturbance`) in lanes ``lo..hi−1``."""
    for i in range(lo, hi):
        ln = np.uint64(i)
        for c in range(N_DIST):
            Wn[c, ln] = disturbance(knoise[ln], step, c, M, N_DIST)


# --- one group of lanes over the horizon ---------------------------------------------------------
@runtime_free
def _transmit(cfg, inp, X, XH, links, keys, tmin, nlog, x1, xh1, y, u, Xp, law, ln, l, t, acc, j, srow, txlog):
    """The transmission of link ``l`` of lane ``ln`` at ``t`` (docs/semantics.md#one-path), on the lane's state; logged.

    Takes the lane arrays one by one, not the whole :class:`LaneWork`: numba passes a tuple of
    arrays by value, field by field, and this runs at every transmission."""
    for c in range(x1.shape[0]):
        x1[c] = X[c, ln]
    for c in range(xh1.shape[0]):
        xh1[c] = XH[c, ln]
    R, U_k, sat = link_transmission(cfg, inp, l, t, x1, xh1, links[ln], keys[ln], acc, j, y, u, Xp, law)
    for c in range(x1.shape[0]):  # on_reception may write states the receiver keeps
        X[c, ln] = x1[c]
    for c in range(xh1.shape[0]):
        XH[c, ln] = xh1[c]
    tm = links[ln, 0, LK_TNEXT]
    for k in range(1, links.shape[1]):
        tm = min(tm, links[ln, k, LK_TNEXT])
    tmin[ln] = tm
    nlog[ln] = _log(txlog, srow, nlog[ln], t, R, U_k, sat, l)


def _start_group(cfg, inp, paths, j0, nl, acc, env_min, env_max, srows, traj, txlog, wk):
    """Lanes ``0..nl−1`` take paths ``paths[j0 : j0 + nl]`` at ``t = 0``: state, links, outputs, first transmissions."""
    W, K, sp = wk.H.shape[0], wk.links.shape[1], inp.setpoint
    for ln in range(W):
        live = ln < nl
        wk.alive[ln] = live
        wk.tmin[ln] = np.inf
        wk.lost[ln] = 0.0
        wk.nlog[ln] = 0
        for c in range(wk.X.shape[0]):
            wk.X[c, ln] = inp.x0[c]
        for c in range(wk.XH.shape[0]):
            wk.XH[c, ln] = inp.xh0[c]
        for c in range(wk.Wn.shape[0]):
            wk.Wn[c, ln] = 0.0
        for c in range(wk.EI.shape[0]):
            wk.EI[c, ln] = 0.0
            wk.ES[c, ln] = 0.0
        if not live:
            for c in range(wk.EM.shape[0]):
                wk.XBAR[c, ln] = 0.0
                wk.EM[c, ln] = 0.0
            continue
        j, path = j0 + ln, paths[j0 + ln]
        wk.knoise[ln] = key_scalar(cfg.seed, path, STREAM_NOISE)
        key_init = key_scalar(cfg.seed, path, STREAM_INIT)
        for l in range(K):  # link l: its own channel stream and initial counter (see vnsim.engine.rng)
            wk.keys[ln, l] = key_scalar(cfg.seed, path, link_stream(l))
            start_link_l(cfg, inp, l, inp.x0, uniform_keyed(key_init, l), wk.links[ln, l])
        norm = start_point(inp.x0, inp.mp, sp, inp.weights, wk.out1, wk.XBAR[:, ln], wk.EM[:, ln], wk.XB[:, ln])
        for c in range(wk.out1.shape[0]):
            env_min[0, c] = min(env_min[0, c], wk.out1[c])
            env_max[0, c] = max(env_max[0, c], wk.out1[c])
        book_norm(acc.stab_at, acc.stab_sup, j, 0, norm, cfg.stab_m)
        for l in range(K):  # every link transmits at t = 0, in link order
            _transmit(cfg, inp, wk.X, wk.XH, wk.links, wk.keys, wk.tmin, wk.nlog, wk.x1, wk.xh1, wk.y, wk.u, wk.Xp, wk.law, ln, l, 0.0, acc, j, srows[j], txlog)
        _snapshot(cfg, traj, srows[j], ln - ln, 0.0, wk, ln)  # a run-time 0: one compiled _snapshot (see lane0)


@runtime_free
def _simulate_group(cfg, inp, paths, j0, nl, acc, env_min, env_max, srows, traj, txlog, ntx, fail_code, fail_time,
                    fail_detail, final, alpha_end, wk):
    """Paths ``paths[j0 : j0 + nl]`` (rows ``j0..``) in the lanes of ``wk`` over the horizon (docs/semantics.md#one-path).

    Per grid step: the disturbance; lane by lane, the transmissions due inside the step,
    each reached by a partial RK4 step of that lane alone (rare: a self-triggered path
    transmits every few tens of steps); then one RK4 step of every lane to the grid
    point (the lanes in lockstep); the failure rules, outputs, tracking error and norm of
    every lane; the envelope, booking and failures lane by lane; the grid test.
    """
    N, dt, T_end, K, W = cfg.n_steps, cfg.dt, cfg.horizon, cfg.n_links, wk.H.shape[0]
    # the first lane as a run-time value: numba specialises a call on a literal argument, and a literal 0
    # here beside the partial step's window compiled the RK4 lane loop twice (3 s of a 20 s cold compile)
    lane0 = nl - nl
    _start_group(cfg, inp, paths, j0, nl, acc, env_min, env_max, srows, traj, txlog, wk)
    noisy = cfg.M != 0.0 and cfg.n_dist > 0
    n_sample = 0  # rows j0.. below this may be sample paths
    for ln in range(nl):
        if srows[j0 + ln] >= 0:
            n_sample = j0 + nl
    for i in range(N):
        t0, t1 = i * dt, (i + 1) * dt
        if noisy:
            lanes_noise(wk.Wn, wk.knoise, i, cfg.M, 0, W)
        for ln in range(W):
            wk.tau[ln] = t0
            if wk.alive[ln] and wk.tmin[ln] < t1 + TIME_EPS:
                j = j0 + ln
                while True:  # transmissions due inside the step, reached exactly
                    first, t_next, due = first_due(wk.links[ln, :, LK_TNEXT], t1, T_end)
                    if not due:
                        break
                    if t_next > wk.tau[ln]:
                        # the lane alone, in an aligned window of VECTOR lanes: one pass of the SIMD loop
                        # (the scalar remainder loop costs several times more), the others masked
                        wk.H[ln] = t_next - wk.tau[ln]
                        wk.one[ln] = True
                        lo = (ln // VECTOR) * VECTOR
                        lanes_rk4(wk.X, wk.XH, wk.Wn, wk.H, inp.mp, wk.one, lo, min(lo + VECTOR, W))
                        wk.one[ln] = False
                    wk.tau[ln] = t_next
                    _transmit(cfg, inp, wk.X, wk.XH, wk.links, wk.keys, wk.tmin, wk.nlog, wk.x1, wk.xh1, wk.y, wk.u, wk.Xp, wk.law, ln, first, t_next, acc, j, srows[j], txlog)
        for ln in range(W):
            wk.H[ln] = t1 - wk.tau[ln]
            wk.mask[ln] = wk.alive[ln] and t1 > wk.tau[ln]
        lanes_rk4(wk.X, wk.XH, wk.Wn, wk.H, inp.mp, wk.mask, lane0, W)
        # grid point i + 1
        lanes_grid(wk.X, wk.XH, inp.mp, wk.lost, wk.code, wk.detail, wk.alive, dt, cfg.lost_link_s, inp.setpoint,
                   inp.weights, wk.XBAR, wk.XB, wk.OUT, wk.NORM, wk.EI, wk.ES, wk.EM, 0, W)
        at = (i + 1) // cfg.stab_m if (i + 1) % cfg.stab_m == 0 else -1  # book_norm's columns, once a step
        sup = i // cfg.stab_m
        for ln in range(W):
            if not wk.alive[ln]:
                continue
            j = j0 + ln
            if wk.code[ln] != 0:  # the path stops; a sample path keeps the state that failed, NaN after it
                fail_code[j] = wk.code[ln]
                fail_time[j] = t1
                fail_detail[j] = wk.detail[ln]
                wk.alive[ln] = False
                if srows[j] >= 0:
                    _snapshot(cfg, traj, srows[j], i + 1, t1, wk, ln)
                continue
            for c in range(wk.OUT.shape[0]):
                env_min[i + 1, c] = min(env_min[i + 1, c], wk.OUT[c, ln])
                env_max[i + 1, c] = max(env_max[i + 1, c], wk.OUT[c, ln])
            book_norm_at(acc.stab_at, acc.stab_sup, j, at, sup, wk.NORM[ln])
        if cfg.checks_grid and i + 1 < N:
            for l in range(K):  # link order; a link's test reads only its own components of x̂
                lanes_fires(wk.X, wk.XH, wk.XB, wk.links, cfg, inp, l, t1, wk.alive, wk.fire, 0, W)
                for ln in range(W):
                    if wk.fire[ln]:
                        j = j0 + ln
                        _transmit(cfg, inp, wk.X, wk.XH, wk.links, wk.keys, wk.tmin, wk.nlog, wk.x1, wk.xh1, wk.y, wk.u, wk.Xp, wk.law, ln, l, t1, acc, j, srows[j], txlog)
        if j0 < n_sample:  # only the first paths keep trajectories (calls pass the whole LaneWork: not per lane-step)
            for ln in range(W):
                if wk.alive[ln] and srows[j0 + ln] >= 0:
                    _snapshot(cfg, traj, srows[j0 + ln], i + 1, t1, wk, ln)
    for ln in range(nl):
        j = j0 + ln
        for c in range(wk.x1.shape[0]):
            v = wk.X[c, ln]
            wk.x1[c] = v if np.isfinite(v) else 0.0
        model_outputs(wk.x1, inp.mp, wk.out1)
        for c in range(wk.out1.shape[0]):
            final[j, c] = wk.out1[c]
            acc.abs_error_integral[j, c] = wk.EI[c, ln]
            acc.sq_error_integral[j, c] = wk.ES[c, ln]
            acc.abs_error_max[j, c] = wk.EM[c, ln]
        L, a = model_channel_state(wk.x1, inp.mp)
        alpha_end[j] = a
        if srows[j] >= 0:
            ntx[srows[j]] = wk.nlog[ln]


@needs_runtime
def _lane_work(cfg, W):
    """A :class:`LaneWork` for ``W`` lanes (allocated once per block of paths)."""
    n, m, o, K, R1 = cfg.n_state, cfg.n_tx, cfg.n_out, cfg.n_links, cfg.packets + 1
    return LaneWork(np.zeros((n, W)), np.zeros((m, W)), np.zeros((max(cfg.n_dist, 1), W)), np.zeros(W),
                    np.zeros(W), np.zeros(W), np.zeros(W, np.bool_), np.zeros(W, np.bool_), np.zeros(W, np.bool_),
                    np.zeros(W, np.bool_),
                    np.zeros(W, np.int64), np.zeros(W), np.zeros(W), np.zeros((o, W)), np.zeros((o, W)),
                    np.zeros((o, W)), np.zeros(W), np.zeros((o, W)), np.zeros((o, W)), np.zeros((o, W)),
                    np.zeros((W, K, LK_N)), np.zeros((W, K), np.uint64), np.zeros(W, np.uint64),
                    np.zeros(W, np.int64), np.zeros(n), np.zeros(m), np.zeros(o), np.zeros(m), np.zeros(R1),
                    np.zeros(cfg.packets, np.bool_), np.zeros(R1))


def _run_blocks(cfg, inp, paths, starts, b0, b1, lanes, acc, env_min, env_max, srows, traj, txlog, ntx, fail_code,
                fail_time, fail_detail, final, alpha_end):
    """Blocks ``b0..b1−1`` of paths (block ``b``: ``paths[starts[b]:starts[b+1]]``, own envelope), each in groups
    of ``lanes`` paths in lockstep. Compiled without the GIL: :func:`_drive` runs blocks on threads."""
    for b in range(b0, b1):
        wk = _lane_work(cfg, lanes)
        for j0 in range(starts[b], starts[b + 1], lanes):
            nl = min(lanes, starts[b + 1] - j0)
            _simulate_group(cfg, inp, paths, j0, nl, acc, env_min[b], env_max[b], srows, traj, txlog, ntx,
                            fail_code, fail_time, fail_detail, final, alpha_end, wk)


#: the function :func:`kernel` compiles for each variant (``vnsim live``'s vehicle compiles it with
#: two roles of its own: :mod:`vnsim.live.vehicle`)
KERNEL_LOOP = _run_blocks
