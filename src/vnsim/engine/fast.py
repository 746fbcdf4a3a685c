"""The fast engine: the reference simulator's steps compiled with numba, paths in SIMD lockstep.

:func:`run_chunk` gives the same results as :func:`vnsim.engine.reference.run_chunk` on
the same draws, to the bit: the kernel runs the *same* functions — :mod:`vnsim.engine.semantics`
(:func:`~vnsim.engine.semantics.rk4_step`, :func:`~vnsim.engine.semantics.link_transmission`,
:func:`~vnsim.engine.semantics.grid_point`, :func:`~vnsim.engine.semantics.first_due`) and the
block math they call, with vnsim's own elementary functions (:mod:`vnsim.kernel`) — bound to
the scenario's blocks by :mod:`vnsim.kernel.binding` and compiled with :func:`numba.njit`.
What this module decides is only how paths are looped.

The engine is cut by concern: :mod:`vnsim.engine.loops` (the compiled loops, what the cache hashes),
:mod:`vnsim.engine.variants` (which kernel a scenario runs, bound and compiled) and this module
(the host side: arrays in, threads, statistics out).
"""

from __future__ import annotations

import numba
import numpy as np

from vnsim.engine import run_in_chunks, semantics
from vnsim.engine.loops import VECTOR, AccArrays
# the variant assembly's public names, also reached as fast.* (vnsim.live, the benchmarks, the tests)
from vnsim.engine.variants import (_variant_key, cached_on_disk, channel_classes, jits, kernel,  # noqa: F401
                                   kernel_inputs, kernel_roles, lane_roles, trigger_classes, variant_name)
from vnsim.metrics import PathAccumulators, SchemeStats, stability_setup
from vnsim.scenario import Scenario


_POOL = None


def _drive(run_blocks, n_blocks, args_before, args_after):
    """``run_blocks(*args_before, b, b + 1, *args_after)`` for every block, on ``numba.get_num_threads()`` threads.

    Python threads, not a numba ``prange``: the compiled loop releases the GIL, and numba's
    parallel top function cost as much compile time as the whole rest of a kernel.
    """
    global _POOL
    threads = min(int(numba.get_num_threads()), n_blocks)
    if threads <= 1:
        run_blocks(*args_before, 0, n_blocks, *args_after)
        return
    from concurrent.futures import ThreadPoolExecutor

    if _POOL is None or _POOL._max_workers < threads:
        _POOL = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="vnsim-fast")
    futures = [_POOL.submit(run_blocks, *args_before, b, b + 1, *args_after) for b in range(n_blocks)]
    for f in futures:
        f.result()


#: called with one line before a kernel is compiled (not when numba loads it from its cache); the CLI
#: prints it on stderr, the library logs it (``logging.getLogger("vnsim")``, level INFO)
COMPILE_NOTICE = None
_NOTICED: set = set()


def _notice_compile(scn, trigger, k):
    key = _variant_key(scn, trigger)
    if key in _NOTICED or cached_on_disk(k):
        return
    _NOTICED.add(key)
    # the estimate: cold compiles of one variant measured 15-23 s on 2 cores (AMD EPYC; benchmarks/bench.py)
    msg = (f"compiling kernels for {variant_name(scn, trigger)} (first run only, about 15-25 s on 2 cores; "
           "`vnsim warmup` does it ahead of time)")
    if COMPILE_NOTICE is not None:
        COMPILE_NOTICE(msg)
    else:
        import logging

        logging.getLogger("vnsim").info(msg)


def warmup(scn: Scenario) -> list[tuple[str, bool, float]]:
    """Compile (or load) the kernel of every distinct variant of ``scn``'s triggers; return
    ``(variant, compiled, seconds)`` each. One path over one step: only the compile matters."""
    import dataclasses
    import time

    short = dataclasses.replace(scn, horizon=scn.dt, runs=1, sample_paths=1)
    done, out = set(), []
    for trig in scn.triggers:
        if not supports(scn, trig) or _variant_key(scn, trig) in done:
            continue
        done.add(_variant_key(scn, trig))
        k = kernel(scn, trig)
        fresh = not k.signatures and not cached_on_disk(k)
        t0 = time.perf_counter()
        run_chunk(short, trig, [0])
        out.append((variant_name(scn, trig), fresh, time.perf_counter() - t0))
    return out


def supports(scn: Scenario, trigger) -> bool:
    """Whether this engine runs the scheme: every block whose math follows its base module's rules."""
    return all(hasattr(type(b), "math") for b in (scn.model, scn.channel, trigger))


#: paths per group of lanes (run in lockstep), at most (:func:`group_lanes`); results do not depend on it.
#: LLVM vectorises the small lane loops (the grid point's) with an unrolled body of several vectors and
#: runs fewer lanes in the scalar remainder loop: at 16 lanes the grid point cost 20 ns a lane, at 64 7 ns
LANES = 64



def group_lanes(P: int, threads: int) -> int:
    """Lanes per group for ``P`` paths on ``threads`` threads: :data:`LANES`, or fewer (a multiple of
    :data:`VECTOR`) where that would leave a thread without a group of paths."""
    per_thread = -(-P // max(int(threads), 1))
    return max(VECTOR, min(LANES, -(-per_thread // VECTOR) * VECTOR))


def _run(scn, trigger, cfg, inp, paths, cap, n_blocks, lanes=None):
    P, N = len(paths), cfg.n_steps
    W = group_lanes(P, numba.get_num_threads()) if lanes is None else int(lanes)
    stab = stability_setup(scn)
    acc = PathAccumulators(P, cfg.n_out, cfg.packets, N + 1, cfg.n_rate, n_stab=stab.n_pts, n_links=cfg.n_links)
    arrays = AccArrays(*(getattr(acc, name) for name in AccArrays._fields))
    groups = -(-P // W)  # blocks hold whole groups, so only the last group of a chunk has idle lanes
    n_blocks = max(1, min(n_blocks, groups))
    starts = np.minimum(W * np.round(np.linspace(0, groups, n_blocks + 1)).astype(np.int64), P)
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
    k = kernel(scn, trigger)
    if not getattr(k, "signatures", True):  # a dispatcher not compiled in this process (the live vehicle swaps in its own)
        _notice_compile(scn, trigger, k)
    _drive(k, n_blocks, (cfg, inp, paths, starts),
           (W, arrays, env_min, env_max, srows, traj, txlog, ntx, fail_code, fail_time, fail_detail, final, alpha_end))
    acc.env_min = env_min.min(axis=0)
    acc.env_max = env_max.max(axis=0)
    return acc, sample, traj, txlog, ntx, fail_code, fail_time, fail_detail, final, alpha_end


def run_chunk(scn: Scenario, trigger, paths, n_blocks: int | None = None, lanes: int | None = None) -> SchemeStats:
    """Simulate paths ``paths`` (global indices) of one scheme; return their statistics.

    Same signature, semantics and return value as :func:`vnsim.engine.reference.run_chunk`
    (the unit of distribution: it depends only on ``(scn, trigger, paths)``). ``n_blocks``
    (default: 4 per numba thread) and ``lanes`` (paths in lockstep, default :func:`group_lanes`) only
    decide how the chunk is split over threads and SIMD lanes.
    """
    if not supports(scn, trigger):
        raise ValueError(f"the fast engine cannot run scheme {trigger.name!r} of scenario {scn.name!r}: "
                         "a block has no `math` (see the rules in its base module)")
    paths = np.asarray(paths, dtype=np.int64)
    cfg, inp = semantics.config(scn, trigger), kernel_inputs(semantics.inputs(scn, trigger), trigger, scn.channel)
    if n_blocks is None:
        n_blocks = 4 * numba.get_num_threads()
    cap = 2 * (cfg.n_steps + 1) + 16
    acc, sample, traj, txlog, ntx, fail_code, fail_time, fail_detail, final, alpha_end = _run(
        scn, trigger, cfg, inp, paths, cap, n_blocks, lanes)
    if len(ntx) and ntx.max() > cap:  # more transmissions than rows: rerun the sample paths alone
        _, _, traj, txlog, ntx, *_ = _run(scn, trigger, cfg, inp, paths[sample], int(ntx.max()), 1, lanes)
    return semantics.finish(scn, trigger, paths, acc, fail_code, fail_time, fail_detail, final, alpha_end, sample,
                            list(traj), [txlog[s, :ntx[s]] for s in range(len(sample))])


def run_scheme(scn: Scenario, trigger, runs: int | None = None, chunk: int = 20000) -> SchemeStats:
    """All paths of one scheme, in chunks of ``chunk`` paths (results do not depend on it)."""
    return run_in_chunks(run_chunk, scn, trigger, runs, chunk)
