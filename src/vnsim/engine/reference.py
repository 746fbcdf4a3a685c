"""The reference simulator: readable, following docs/semantics.md#one-path to the letter.

One call of :func:`run_chunk` simulates a block of paths of one scheme. The ODE and the
grid-point rules run vectorised over paths with NumPy (component-major arrays: ``X[c]``
is component ``c`` of every path); each transmission runs for its path alone. Every
step is a function of :mod:`vnsim.engine.semantics` or of a block, bound to the
scenario's blocks by :mod:`vnsim.kernel.binding` with :data:`~vnsim.kernel.binding.LIBM_UNGUARDED`
(NumPy with vnsim's own ``exp``, ``log``, … so that the compiled engine, which runs the
same functions, gives the same bits). A chunk runs under ``np.errstate(all="ignore")``:
floating-point trouble is the semantics' business (a non-finite state fails the path and is
counted, as in the compiled engine), and the counter-based draws wrap mod 2**64 by design. Per path:

* fixed-step RK4 on the ``dt`` grid; a scheduled transmission time inside a
  step is reached exactly by a partial step (self-triggered, periodic);
* grid tests (event-triggered) are checked on the grid only;
* at ``t_k``, in order: the encoder reads ``x(t_k)``; the channel delivers
  ``R_k``; the decoder jumps ``(x̂, U)``; the trigger picks ``t_{k+1}``;
* a path carries the model's ``n_links`` links, each with its own box, chain,
  schedule, draws and counters; links due at the same time transmit in link
  order (one at a time: the earliest due, the first among equals);
* every transmission time is ``< horizon`` (none at the final instant);
* a path fails (and stops) on a non-finite state, where the model is
  undefined (α–L: ``L <= 0``), or after more than ``lost_link_s`` with
  ``|α| >= π/2``, or when it ends the horizon outside the antenna range
  (:func:`~vnsim.engine.semantics.lost_at_horizon`); failures are counted with their time and reason;
  a sample path's trajectory ends with the state that failed (NaN after it);
* every draw is ``uniform(seed, path, stream, counter)``, so a path's result
  does not depend on chunking (see :mod:`vnsim.engine.rng`).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from vnsim.codec.quantizer import grow
from vnsim.engine import rng, run_in_chunks, semantics
from vnsim.engine.semantics import LK_LOST, LK_N, LK_TLAST, LK_TNEXT, LK_U, TIME_EPS, finish
from vnsim.kernel import binding
from vnsim.metrics import PathAccumulators, SchemeStats, book_norm, stability_setup
from vnsim.scenario import Scenario

__all__ = ["TIME_EPS", "run_chunk", "run_scheme"]

_BOUND: dict = {}


def bound_functions(scn: Scenario, trigger) -> SimpleNamespace:
    """The steps of docs/semantics.md#one-path and block functions bound to the blocks of ``scn`` and ``trigger`` (NumPy, libm)."""
    classes = (type(scn.model), type(scn.channel), type(trigger))
    if classes not in _BOUND:
        roles = semantics.roles(scn.model, scn.channel, trigger)
        memo: dict = {}

        def b(fn):
            return binding.bind(fn, binding.LIBM_UNGUARDED, roles, _memo=memo)

        _BOUND[classes] = SimpleNamespace(
            rk4_step=b(semantics.rk4_step), transmission=b(semantics.link_transmission),
            grid_point=b(semantics.grid_point), first_due=b(semantics.first_due),
            start_point=b(semantics.start_point), start_link=b(semantics.start_link_l),
            link_fires=b(semantics.link_fires), disturbance=b(semantics.disturbance),
            grow=b(grow), outputs=b(roles["model_outputs"]), measured=b(roles["model_measured"]),
            channel_state=b(roles["model_channel_state"]), fires=b(roles["trigger_fires"]))
    return _BOUND[classes]


def _outputs(F, X, mp, n_out):
    out = np.empty((n_out, X.shape[1]))
    F.outputs(X, mp, out)
    return out


def run_chunk(scn: Scenario, trigger, paths) -> SchemeStats:
    """Simulate paths ``paths`` (global indices) of one scheme; return their statistics.

    This is the unit of distribution: it depends only on ``(scn, trigger, paths)``.
    """
    with np.errstate(all="ignore"):  # see the module's docstring
        return _run_chunk(scn, trigger, paths)


def _run_chunk(scn: Scenario, trigger, paths) -> SchemeStats:
    paths = np.asarray(paths, dtype=np.int64)
    cfg, inp = semantics.config(scn, trigger), semantics.inputs(scn, trigger)
    F = bound_functions(scn, trigger)
    N, dt, T_end, P = cfg.n_steps, cfg.dt, cfg.horizon, len(paths)
    n, m, n_out, R1, K = cfg.n_state, cfg.n_tx, cfg.n_out, cfg.packets + 1, cfg.n_links
    stab = stability_setup(scn)
    acc = PathAccumulators(P, n_out, cfg.packets, N + 1, cfg.n_rate, n_stab=stab.n_pts, n_links=K)
    sp = inp.setpoint[:, None]
    X = np.repeat(inp.x0[:, None], P, axis=1)  # component-major: X[c] is component c of every path
    XH = np.repeat(inp.xh0[:, None], P, axis=1)
    links = np.zeros((P, K, LK_N))  # links[j, l]: link l of path j (semantics.LK_*)
    # link l draws from its own stream (rng.link_stream) and its own initial counter (l)
    keys = [[int(k) for k in rng.key(cfg.seed, paths, rng.link_stream(l))] for l in range(K)]
    key_noise = rng.key(cfg.seed, paths, rng.STREAM_NOISE)  # the disturbance's stream
    key_ch = [[keys[l][j] for l in range(K)] for j in range(P)]
    u_init = np.stack([rng.uniform(cfg.seed, paths, rng.STREAM_INIT, l) for l in range(K)], axis=1)
    for j in range(P):
        for l in range(K):
            F.start_link(cfg, inp, l, X[:, j], float(u_init[j, l]), links[j, l])
    alive = np.ones(P, bool)
    fail_time = np.full(P, np.nan)
    fail_code = np.zeros(P, np.int64)
    fail_detail = np.zeros(P)
    y, u, Xp, law = np.zeros(m), np.zeros(R1), np.zeros(cfg.packets, bool), np.zeros(R1)
    sample_rows = [j for j, p in enumerate(paths) if p < scn.sample_paths]
    log = {j: [] for j in sample_rows}
    rows = np.asarray(sample_rows, dtype=np.int64)
    traj = np.full((len(rows), N + 1, n + m + K), np.nan)  # traj[s]: the trajectory of row sample_rows[s]

    def transmit(rows, t, link):
        """Transmit on link ``link[j]`` (an array over rows, or one link) of each path ``j`` in ``rows``."""
        for j in rows:
            l = int(link[j] if np.ndim(link) else link)
            R, U_k, sat = F.transmission(cfg, inp, l, float(t[j] if np.ndim(t) else t), X[:, j], XH[:, j],
                                         links[j], key_ch[j], acc, j, y, u, Xp, law)
            if j in log:
                log[j].append((float(links[j, l, LK_TLAST]), int(R), float(U_k), bool(sat), l))

    def snapshot(i, t, failing=None):
        """Row ``i`` of the sample paths' trajectories: ``x``, ``x̂`` and each link's ``U(t)`` (all sample paths at once)."""
        keep = alive[rows] if failing is None else alive[rows] | failing[rows]
        s = np.flatnonzero(keep)  # a path that fails keeps the state that failed, NaN after it
        if s.size:
            r = rows[s]
            U_t = [F.grow(links[r, l, LK_U], t - links[r, l, LK_TLAST], cfg.L_e, cfg.L_w, cfg.M) for l in range(K)]
            traj[s, i] = np.concatenate([X[:, r], XH[:, r], np.stack(U_t)]).T

    # |x̄| at the last grid point and the tracking error's sums, component-major; t = 0 as the lanes start it
    out, xbar, EM, xb = (np.empty((n_out, P)) for _ in range(4))
    EI, ES = np.zeros((n_out, P)), np.zeros((n_out, P))
    norm = F.start_point(X, inp.mp, sp, inp.weights, out, xbar, EM, xb)
    acc.record_grid(0, out.T, alive)
    book_norm(acc.stab_at, acc.stab_sup, np.arange(P), 0, np.broadcast_to(norm, (P,)), stab.m)
    for l in range(K):  # every link transmits at t = 0, in link order
        transmit(range(P), 0.0, l)
    snapshot(0, 0.0)
    for i in range(N):
        t0, t1 = i * dt, (i + 1) * dt
        W = np.zeros((cfg.n_dist, P))
        if cfg.M != 0.0 and cfg.n_dist:
            W = np.stack([F.disturbance(key_noise, i, c, cfg.M, cfg.n_dist) for c in range(cfg.n_dist)])
        tau = np.full(P, t0)
        # integrate to the grid point, stopping exactly at scheduled transmissions
        while True:
            first, t_next, due = F.first_due(links[:, :, LK_TNEXT].T, t1, T_end)  # over links, component-major
            due = alive & due
            target = np.where(due, t_next, t1)
            run = np.flatnonzero(alive & (target > tau))
            if run.size:
                xr, xhr = X[:, run].copy(), XH[:, run].copy()
                ws = tuple(np.empty_like(xr) for _ in range(4)) + tuple(np.empty_like(xhr) for _ in range(4)) \
                    + (np.empty_like(xr), np.empty_like(xhr))
                F.rk4_step(xr, xhr, W[:, run], target[run] - tau[run], inp.mp, ws)
                X[:, run], XH[:, run] = xr, xhr
            tau = np.where(alive, target, tau)
            fire = np.flatnonzero(due)
            if fire.size == 0:
                break
            transmit(fire, t_next, first)
        # grid point i + 1: failures, tracking error, norm (the fast engine's lanes call the same function),
        # then the envelope, stability booking and grid test of the paths still alive
        out_all, xb_all = np.empty((n_out, P)), np.empty((n_out, P))
        code, lost, detail, norm = F.grid_point(X, XH, inp.mp, alive, links[:, 0, LK_LOST], dt, cfg.lost_link_s,
                                                sp, inp.weights, xbar, EI, ES, EM, xb_all, out_all)
        links[:, 0, LK_LOST] = lost
        new = code != 0  # 0 where the path had failed before
        fail_code[new], fail_time[new] = code[new], t1
        fail_detail[new] = np.broadcast_to(detail, (P,))[new]
        alive &= ~new
        live = np.flatnonzero(alive)
        out, xb = out_all[:, live], xb_all[:, live]
        book_norm(acc.stab_at, acc.stab_sup, live, i + 1, np.broadcast_to(norm, (P,))[live], stab.m)
        acc.record_grid(i + 1, out.T, np.ones(live.size, bool))
        if cfg.checks_grid and i + 1 < N and live.size:
            ym = np.empty((m, live.size))
            F.measured(X[:, live], inp.mp, ym)
            e, xs = np.empty((m, live.size)), np.empty((cfg.n_xbar, live.size))
            ob = np.empty((semantics.N_OBS_BASE + m + cfg.n_xbar, live.size))
            for l in range(K):  # link order; a link's test reads only its own components of x̂
                lk = links[live, l, :].T  # component-major: lk[LK_*] over the live paths
                fire = live[np.asarray(F.link_fires(cfg, inp, l, t1, X[:, live], ym, XH[:, live], xb, lk, e, xs, ob),
                                       bool)]
                transmit(fire, t1, l)
        snapshot(i + 1, t1, new)

    acc.abs_error_integral[:], acc.sq_error_integral[:], acc.abs_error_max[:] = EI.T, ES.T, EM.T
    Xf = np.where(np.isfinite(X), X, 0.0)
    final = _outputs(F, Xf, inp.mp, n_out).T
    _, alpha_end = F.channel_state(Xf, inp.mp)
    return finish(scn, trigger, paths, acc, fail_code, fail_time, fail_detail, final, np.broadcast_to(alpha_end, (P,)),
                  sample_rows, list(traj), [np.array(log[j], dtype=float).reshape(-1, 5)
                                                               for j in sample_rows])


def run_scheme(scn: Scenario, trigger, runs: int | None = None, chunk: int = 100) -> SchemeStats:
    """All paths of one scheme, in chunks of ``chunk`` paths (results do not depend on it)."""
    return run_in_chunks(run_chunk, scn, trigger, runs, chunk)
