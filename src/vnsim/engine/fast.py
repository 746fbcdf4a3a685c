"""The fast engine: the steps of the reference simulator compiled with numba, one path at a time.

:func:`run_chunk` gives the same results as :func:`vnsim.engine.reference.run_chunk` on
the same draws: the kernel runs the *same* functions — :mod:`vnsim.engine.semantics`
(:func:`~vnsim.engine.semantics.rk4_step`, :func:`~vnsim.engine.semantics.transmission`,
:func:`~vnsim.engine.semantics.grid_check`) and the block math they call — bound to the
scenario's blocks by :mod:`vnsim.engine._bind` and compiled with :func:`numba.njit`.
What this module decides is only how paths are looped: each numba thread takes blocks
of paths (``prange``) and runs each path over the horizon alone, in the order of SPEC 4
(RK4 to the grid point or to the transmission due inside the step; the transmission;
at the grid point the failure rules, the tracking error, the envelope, the stability
norm and the grid test). The reference engine does the same operations on arrays over
paths, with the C library's ``exp``, ``log``, … (:data:`~vnsim.engine._bind.LIBM`),
so the two agree to the bit (tests check it over the full horizon).

Every model, channel and trigger whose math follows the rules of its base module runs
here; each combination of block classes is one compiled variant (cached on disk by
numba for the package's own blocks). Memory grows with the paths of one chunk, grid
length × blocks (envelopes) and sample paths, never with paths × steps.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import NamedTuple

import numba
import numpy as np
from numba import njit, prange
from numba.core import caching

from vnsim.engine import _bind, run_in_chunks, scheme_meta, semantics
from vnsim.engine.reference import failure_reasons, lost_at_horizon
from vnsim.engine.rng import STREAM_INIT, STREAM_NOISE, key_scalar, link_stream, uniform_keyed
from vnsim.engine.semantics import (LK_LOST, LK_N, LK_TLAST, LK_TNEXT, LK_U, TIME_EPS, grid_check,
                                    link_fires, link_transmission, rk4_step, start_link_l)
from vnsim.metrics import PathAccumulators, SchemeStats, book_norm, stability_setup, weighted_norm
from vnsim.codec.quantizer import grow
from vnsim.scenario import Scenario

_bind.install_numba_overloads()

# --- numba cache that knows the kernel's dependencies ---------------------------------------------
# numba invalidates a cached function when *its own* file changes, not when a function it calls
# (a block's math in another file) changes. For vnsim files the stamp below is the hash of every
# module the kernels compile code from (the blocks, the engine, the metrics), so editing any of
# them recompiles the kernels.
_PACKAGE_DIR = Path(__file__).resolve().parent.parent
_KERNEL_SOURCES = ("engine", "dynamics", "channel", "codec", "triggers", "metrics.py")


def source_stamp(names) -> bytes:
    """The hash of the package's files ``names`` (folders: every ``.py`` below them), in order."""
    h = hashlib.sha256()
    for name in names:
        p = _PACKAGE_DIR / name
        for path in sorted(p.rglob("*.py")) if p.is_dir() else [p]:
            h.update(path.read_bytes())
    return h.digest()


def install_stamped_locators(stamp: bytes, name: str, accept=None) -> None:
    """Put numba cache locators in front that stamp the package's functions with ``stamp``.

    A function of a file of this package (and, with ``accept``, for which ``accept(py_func)``
    is true) is cached under ``stamp`` instead of its own file's time; others go on to the
    next locators. ``name`` names the locator classes (each install goes in front of the
    ones before, so a narrower ``accept`` installed later wins for its functions).
    """
    def locator(base):
        class Locator(base):
            def get_source_stamp(self):
                return stamp

            @classmethod
            def from_function(cls, py_func, py_file):
                if not os.path.abspath(py_file).startswith(str(_PACKAGE_DIR)):
                    return None
                if accept is not None and not accept(py_func):
                    return None
                return super().from_function(py_func, py_file)

        Locator.__name__ = Locator.__qualname__ = name + base.__name__
        return Locator

    caching.CacheImpl._locator_classes = [
        locator(b) for b in (caching.UserProvidedCacheLocator, caching.InTreeCacheLocator,
                             caching.UserWideCacheLocator)] + list(caching.CacheImpl._locator_classes)


_STAMP = source_stamp(_KERNEL_SOURCES)

if not getattr(caching.CacheImpl, "_vnsim_locators", False):
    install_stamped_locators(_STAMP, "Vnsim")
    caching.CacheImpl._vnsim_locators = True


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


def _log(txlog, srow, n_log, t, R, U_k, sat, l):
    """Append a transmission of link ``l`` to a sample path's log (rows past its capacity are only counted)."""
    if srow >= 0 and n_log < txlog.shape[1]:
        txlog[srow, n_log, 0] = t
        txlog[srow, n_log, 1] = R
        txlog[srow, n_log, 2] = U_k
        txlog[srow, n_log, 3] = 1.0 if sat else 0.0
        txlog[srow, n_log, 4] = l
    return n_log + 1


def _snapshot(cfg, traj, srow, i, t, x, xh, links):
    if srow >= 0:
        for c in range(x.shape[0]):
            traj[srow, i, c] = x[c]
        for c in range(xh.shape[0]):
            traj[srow, i, x.shape[0] + c] = xh[c]
        for l in range(links.shape[0]):
            traj[srow, i, x.shape[0] + xh.shape[0] + l] = grow(links[l, LK_U], t - links[l, LK_TLAST], cfg.L_e,
                                                               cfg.L_w, cfg.M)


def _envelope(env_min, env_max, i, out):
    for c in range(out.shape[0]):
        env_min[i, c] = min(env_min[i, c], out[c])
        env_max[i, c] = max(env_max[i, c], out[c])


def _simulate_path(cfg, inp, path, j, acc, env_min, env_max, srow, traj, txlog, ntx, fail_code, fail_time,
                   fail_detail, final, alpha_end, wk):
    """Path ``path`` (row ``j``) over the horizon: the reference engine's loop for one path."""
    x, xh, link, y, u, Xp, law, ws, out, xbar, xb, w, keys, e, xs = wk
    N, dt, T_end, K = cfg.n_steps, cfg.dt, cfg.horizon, cfg.n_links
    sp = inp.setpoint
    for c in range(cfg.n_state):
        x[c] = inp.x0[c]
    for c in range(cfg.n_tx):
        xh[c] = inp.xh0[c]
    key_noise = key_scalar(cfg.seed, path, STREAM_NOISE)
    key_init = key_scalar(cfg.seed, path, STREAM_INIT)
    for l in range(K):  # link l: its own channel stream and initial counter (see vnsim.engine.rng)
        keys[l] = key_scalar(cfg.seed, path, link_stream(l))
        start_link_l(cfg, inp, l, x, uniform_keyed(key_init, l), link[l])
    model_outputs(x, inp.mp, out)  # noqa: F821 (a role, see vnsim.engine._bind)
    for c in range(cfg.n_out):
        xbar[c] = np.abs(out[c] - sp[c])
        acc.abs_error_max[j, c] = xbar[c]
        xb[c] = out[c] - sp[c]
    _envelope(env_min, env_max, 0, out)
    book_norm(acc.stab_at, acc.stab_sup, j, 0, weighted_norm(xb, inp.weights), cfg.stab_m)
    n_log = 0
    for l in range(K):  # every link transmits at t = 0, in link order
        R, U_k, sat = link_transmission(cfg, inp, l, 0.0, x, xh, link, keys, acc, j, y, u, Xp, law)
        n_log = _log(txlog, srow, n_log, 0.0, R, U_k, sat, l)
    _snapshot(cfg, traj, srow, 0, 0.0, x, xh, link)
    for i in range(N):
        t0, t1 = i * dt, (i + 1) * dt
        for c in range(cfg.n_dist):
            w[c] = cfg.M * (2.0 * uniform_keyed(key_noise, i * cfg.n_dist + c) - 1.0) if cfg.M != 0.0 else 0.0
        tau = t0
        # integrate to the grid point, stopping exactly at scheduled transmissions
        while True:
            first = np.int64(0)  # the earliest due link, the first among equals (not a literal: one signature)
            for l in range(1, K):
                if link[l, LK_TNEXT] < link[first, LK_TNEXT]:
                    first = l
            t_next = link[first, LK_TNEXT]
            due = (t_next < t1 + TIME_EPS) and (t_next < T_end - TIME_EPS)
            target = t_next if due else t1
            if target > tau:
                rk4_step(x, xh, w, target - tau, inp.mp, ws)
            tau = target
            if not due:
                break
            R, U_k, sat = link_transmission(cfg, inp, first, t_next, x, xh, link, keys, acc, j, y, u, Xp, law)
            n_log = _log(txlog, srow, n_log, t_next, R, U_k, sat, first)
        # grid point i + 1
        code, lost, detail = grid_check(x, xh, inp.mp, link[0, LK_LOST], dt, cfg.lost_link_s)
        link[0, LK_LOST] = lost
        if code != 0:  # the path stops; a sample path keeps the state that failed, NaN after it
            fail_code[j] = code
            fail_time[j] = t1
            fail_detail[j] = detail
            _snapshot(cfg, traj, srow, i + 1, t1, x, xh, link)
            break
        model_outputs(x, inp.mp, out)  # noqa: F821
        for c in range(cfg.n_out):
            xn = np.abs(out[c] - sp[c])
            acc.abs_error_integral[j, c] += 0.5 * (xbar[c] + xn) * dt  # trapezoid
            acc.sq_error_integral[j, c] += 0.5 * (xbar[c] * xbar[c] + xn * xn) * dt
            acc.abs_error_max[j, c] = max(acc.abs_error_max[j, c], xn)
            xbar[c] = xn
            xb[c] = out[c] - sp[c]
        book_norm(acc.stab_at, acc.stab_sup, j, i + 1, weighted_norm(xb, inp.weights), cfg.stab_m)
        _envelope(env_min, env_max, i + 1, out)
        if cfg.checks_grid and i + 1 < N:
            for l in range(K):  # link order; a link's test reads only its own components of x̂
                model_measured(x, inp.mp, y)  # noqa: F821
                if link_fires(inp, l, y, xh, xb, e, xs):
                    R, U_k, sat = link_transmission(cfg, inp, l, t1, x, xh, link, keys, acc, j, y, u, Xp, law)
                    n_log = _log(txlog, srow, n_log, t1, R, U_k, sat, l)
        _snapshot(cfg, traj, srow, i + 1, t1, x, xh, link)
    for c in range(cfg.n_state):
        if not np.isfinite(x[c]):
            x[c] = 0.0
    model_outputs(x, inp.mp, out)  # noqa: F821
    for c in range(cfg.n_out):
        final[j, c] = out[c]
    L, a = model_channel_state(x, inp.mp)  # noqa: F821
    alpha_end[j] = a
    if srow >= 0:
        ntx[srow] = n_log


def _run_blocks(cfg, inp, paths, starts, acc, env_min, env_max, srows, traj, txlog, ntx, fail_code, fail_time,
                fail_detail, final, alpha_end):
    """Blocks of paths in parallel (block ``b``: ``paths[starts[b]:starts[b+1]]``, own envelope)."""
    for b in prange(starts.shape[0] - 1):
        n, m, R1 = cfg.n_state, cfg.n_tx, cfg.packets + 1
        ws = (np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(m), np.zeros(m), np.zeros(m),
              np.zeros(m), np.zeros(n), np.zeros(m))
        wk = (np.zeros(n), np.zeros(m), np.zeros((cfg.n_links, LK_N)), np.zeros(m), np.zeros(R1),
              np.zeros(cfg.packets, np.bool_), np.zeros(R1), ws, np.zeros(cfg.n_out), np.zeros(cfg.n_out),
              np.zeros(cfg.n_out), np.zeros(max(cfg.n_dist, 1)), np.zeros(cfg.n_links, np.uint64), np.zeros(m),
              np.zeros(cfg.n_xbar))
        for j in range(starts[b], starts[b + 1]):
            _simulate_path(cfg, inp, paths[j], j, acc, env_min[b], env_max[b], srows[j], traj, txlog, ntx,
                           fail_code, fail_time, fail_detail, final, alpha_end, wk)


#: the function :func:`kernel` compiles for each variant (``vnsim live``'s vehicle compiles it with
#: two roles of its own: :mod:`vnsim.live.vehicle`)
KERNEL_LOOP = _run_blocks

_VARIANTS: dict = {}


def _cacheable(*classes) -> bool:
    """Only the package's own blocks are cached on disk: the stamp knows their sources, not a user's."""
    return all(c.__module__.startswith("vnsim.") for c in classes)


def kernel(scn: Scenario, trigger):
    """The compiled kernel for the block classes of ``scn`` and ``trigger`` (built on first use)."""
    classes = (type(scn.model), type(scn.channel), type(trigger))
    if classes not in _VARIANTS:
        cache = _cacheable(*classes)
        tag = "_".join(c.__name__ for c in classes)
        _VARIANTS[classes] = _bind.bind(
            KERNEL_LOOP, _bind.SCALAR, semantics.roles(scn.model, scn.channel, trigger), tag=tag,
            share=("fast", cache),
            jit=njit(cache=cache, error_model="numpy", no_cpython_wrapper=True, no_cfunc_wrapper=True),
            top=njit(cache=cache, parallel=True, error_model="numpy"))
    return _VARIANTS[classes]


def supports(scn: Scenario, trigger) -> bool:
    """Whether this engine runs the scheme: every block whose math follows its base module's rules."""
    return all(hasattr(type(b), "math") for b in (scn.model, scn.channel, trigger))


def _run(scn, trigger, cfg, inp, paths, cap, n_blocks):
    P, N = len(paths), cfg.n_steps
    stab = stability_setup(scn)
    acc = PathAccumulators(P, cfg.n_out, cfg.packets, N + 1, cfg.n_rate, n_stab=stab.n_pts, n_links=cfg.n_links)
    arrays = AccArrays(*(getattr(acc, name) for name in AccArrays._fields))
    n_blocks = max(1, min(n_blocks, P))
    starts = np.round(np.linspace(0, P, n_blocks + 1)).astype(np.int64)
    env_min = np.full((n_blocks, N + 1, cfg.n_out), np.inf)
    env_max = np.full((n_blocks, N + 1, cfg.n_out), -np.inf)
    sample = np.flatnonzero(paths < scn.sample_paths)
    srows = np.full(P, -1, np.int64)
    srows[sample] = np.arange(len(sample))
    traj = np.full((len(sample), N + 1, cfg.n_state + cfg.n_tx + cfg.n_links), np.nan)
    txlog = np.zeros((len(sample), cap, 5))  # t, R, U_before, saturated, link
    ntx = np.zeros(len(sample), np.int64)
    fail_code = np.zeros(P, np.int64)
    fail_time = np.full(P, np.nan)
    fail_detail = np.zeros(P)
    final = np.zeros((P, cfg.n_out))
    alpha_end = np.zeros(P)
    kernel(scn, trigger)(cfg, inp, paths, starts, arrays, env_min, env_max, srows, traj, txlog, ntx, fail_code,
                         fail_time, fail_detail, final, alpha_end)
    acc.env_min = env_min.min(axis=0)
    acc.env_max = env_max.max(axis=0)
    return acc, sample, traj, txlog, ntx, fail_code, fail_time, fail_detail, final, alpha_end


def run_chunk(scn: Scenario, trigger, paths, n_blocks: int | None = None) -> SchemeStats:
    """Simulate paths ``paths`` (global indices) of one scheme; return their statistics.

    Same signature, semantics and return value as :func:`vnsim.engine.reference.run_chunk`
    (the unit of distribution: it depends only on ``(scn, trigger, paths)``). ``n_blocks``
    (default: 4 per numba thread) only decides how the chunk is split over threads.
    """
    if not supports(scn, trigger):
        raise ValueError(f"the fast engine cannot run scheme {trigger.name!r} of scenario {scn.name!r}: "
                         "a block has no `math` (see the rules in its base module)")
    paths = np.asarray(paths, dtype=np.int64)
    cfg, inp = semantics.config(scn, trigger), semantics.inputs(scn, trigger)
    if n_blocks is None:
        n_blocks = 4 * numba.get_num_threads()
    cap = 2 * (cfg.n_steps + 1) + 16
    acc, sample, traj, txlog, ntx, fail_code, fail_time, fail_detail, final, alpha_end = _run(
        scn, trigger, cfg, inp, paths, cap, n_blocks)
    if len(ntx) and ntx.max() > cap:  # more transmissions than rows: rerun the sample paths alone
        _, _, traj, txlog, ntx, *_ = _run(scn, trigger, cfg, inp, paths[sample], int(ntx.max()), 1)
    reasons = failure_reasons(scn.model, fail_code, fail_detail)
    failed = fail_code != 0
    failed, fail_time, reasons = lost_at_horizon(alpha_end, failed, fail_time, reasons, scn.horizon)
    samples = [{"path": int(paths[j]), "state": traj[s], "tx": txlog[s, :ntx[s], :4].copy(),
                "tx_link": txlog[s, :ntx[s], 4].astype(np.int64), "failed": bool(failed[j]),
                "fail_time": float(fail_time[j]), "fail_reason": str(reasons[j])} for s, j in enumerate(sample)]
    return SchemeStats.from_paths(scheme_meta(scn, trigger), acc, failed, fail_time, reasons, final, samples)


def run_scheme(scn: Scenario, trigger, runs: int | None = None, chunk: int = 20000) -> SchemeStats:
    """All paths of one scheme, in chunks of ``chunk`` paths (results do not depend on it)."""
    return run_in_chunks(run_chunk, scn, trigger, runs, chunk)
