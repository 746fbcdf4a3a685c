"""docs/semantics.md#one-path, written once: the steps both engines run, on one path or on many.

The functions here are plain Python on floats and arrays, as the block math is. Both
engines bind them to the scenario's blocks (:mod:`vnsim.kernel.binding`: the role names
``model_rhs``, ``channel_packets``, ``trigger_schedule``, … become the scenario's
functions) and call them as written — the reference engine in Python, the fast engine
compiled:

* :func:`rk4_step` — one classical RK4 step of the augmented system ``(x, x̂)``; on
  component-major values, so the reference engine runs it on arrays over paths;
* :func:`transmission` — the sequence at a transmission time ``t_k``, for one path: the
  encoder reads ``x(t_k)`` (the box has grown since the last transmission); the channel
  delivers ``R_k``; the decoder jumps ``(x̂, U)`` (ACK feedback keeps the encoder in
  step); the trigger picks ``t_{k+1}`` from the true ``x(t_k)``; the transmission is
  booked. The robot experiment (:mod:`vnsim.experiments.robots.sim`) calls it too, with
  noisy sensors: there the encoder reads a measurement of ``x(t_k)``, hence the box's
  noise margin ``SimConfig.nu`` and the role ``model_trigger_state`` (both the exact
  state's for every model of the package: ``nu = 0``, the channel state);
* :func:`link_transmission`, :func:`start_link_l`, :func:`link_fires` — the same for
  link ``ℓ`` of a path that carries several (a model's ``n_links``, rule 9 of
  :mod:`vnsim.dynamics.base`): link ``ℓ`` reads its channel state
  (``model_link_state``) and its slice ``off[ℓ]:off[ℓ+1]`` of the transmitted
  components, and has its own link state (box, chain, schedule), draws and counters.
  Both engines run these, so one link is the case ``ℓ = 0`` of them (the same
  operations on the same values as :func:`transmission`);
* :func:`grid_check` — the failure rules at a grid point (component-major).

:class:`SimConfig` and :func:`inputs` flatten a scenario and a trigger into the scalars
and float arrays these functions read, so that compiled code sees no Python object.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from vnsim.kernel.lanes import inline_in_kernel

from vnsim.channel.base import HALF_PI, deliver, in_antenna_range
from vnsim.codec.quantizer import Q_BOUND, box_update, grow, quantizer_params
from vnsim.engine.rng import uniform_keyed
# the link state's layout and the observation's features are the triggers' (re-exported here)
from vnsim.triggers.observation import (LK_AP, LK_G, LK_K, LK_LOST, LK_LP, LK_N, LK_R, LK_TLAST,  # noqa: F401
                                        LK_TNEXT, LK_U, N_OBS_BASE, R_HIST, observation_names)
from vnsim.metrics import RATE_BIN, book_link, book_transmission, stability_setup, weighted_norm
from vnsim.kernel.roles import (model_rhs, model_predictor, model_measured, model_outputs, model_channel_state,
                               model_trigger_state, model_link_state, model_broken, model_on_reception,
                               channel_init, trigger_schedule, trigger_decide)

#: Times closer than this to a grid point count as on it (s).
TIME_EPS = 1e-12
#: failure codes of :func:`grid_check` and their reasons in results
FAILURE_REASONS = ("", "non-finite", "undefined", "lost link")


class SimConfig(NamedTuple):
    """The scalar settings of one scheme on one scenario."""

    seed: int
    n_steps: int
    dt: float
    horizon: float
    lost_link_s: float
    n_rate: int
    n_state: int
    n_tx: int
    n_out: int
    n_dist: int
    packets: int
    U0: float
    L_e: float
    L_w: float
    M: float
    checks_grid: bool
    stab_m: int
    #: bound on the encoder's measurement noise of the transmitted components (:func:`box_half_width`);
    #: 0 for every scenario (the encoder reads x exactly); the robot experiment sets it
    nu: float = 0.0
    #: links per path (the model's ``n_links``) and the outputs each link's grid test reads
    n_links: int = 1
    n_xbar: int = 0


class Inputs(NamedTuple):
    """The float arrays of one scheme on one scenario (constants of the blocks)."""

    mp: np.ndarray  # model.params()
    cp: np.ndarray  # channel.params()
    qp: np.ndarray  # quantizer_params(quantizer)
    tp: np.ndarray  # trigger.params()
    fades: np.ndarray  # (F, 2) deep fades: start, duration
    bounds: np.ndarray  # (n_tx, 2) range a reception proves (model.tx_bounds())
    x0: np.ndarray
    xh0: np.ndarray
    setpoint: np.ndarray
    weights: np.ndarray  # stability norm weights per output
    #: (n_links + 1,) offsets of each link's transmitted components (model.link_tx())
    link_off: np.ndarray = np.array([0, 1], dtype=np.int64)
    #: (n_links, n_sel) outputs whose tracking error each link's grid test reads (model.link_xbar())
    link_xbar: np.ndarray = np.zeros((1, 0), dtype=np.int64)


def config(scn, trigger) -> SimConfig:
    """:class:`SimConfig` of ``trigger`` on ``scn``."""
    m, q = scn.model, scn.quantizer
    b = m.error_bound()
    if scn.channel.packets != q.packets:
        raise ValueError(f"channel packets ({scn.channel.packets}) and quantizer packets ({q.packets}) differ")
    return SimConfig(
        seed=int(scn.seed), n_steps=int(scn.n_steps), dt=float(scn.dt), horizon=float(scn.horizon),
        lost_link_s=float(scn.lost_link_s), n_rate=int(np.ceil(scn.horizon / RATE_BIN - 1e-9)),
        n_state=int(m.n_state), n_tx=int(m.n_tx), n_out=len(m.output_names), n_dist=int(m.n_dist),
        packets=int(q.packets), U0=float(q.U0), L_e=float(b.L_e), L_w=float(b.L_w), M=float(b.M),
        checks_grid=bool(getattr(type(trigger), "checks_grid", False)), stab_m=int(stability_setup(scn).m),
        n_links=int(m.n_links), n_xbar=int(np.shape(m.link_xbar())[1]))


def inputs(scn, trigger) -> Inputs:
    """:class:`Inputs` of ``trigger`` on ``scn``."""
    m = scn.model
    qp = quantizer_params(scn.quantizer)
    if type(m).tx_always_bounded:  # tx_bounds() holds at every transmission (rule of the model): cut always
        qp[Q_BOUND] = 2.0
    return Inputs(
        mp=np.ascontiguousarray(m.params(), dtype=np.float64),
        cp=np.ascontiguousarray(scn.channel.params(), dtype=np.float64),
        qp=qp, tp=np.ascontiguousarray(trigger.params(), dtype=np.float64),
        fades=np.array(scn.channel.fades, dtype=np.float64).reshape(-1, 2),
        bounds=np.ascontiguousarray(m.tx_bounds(), dtype=np.float64).reshape(-1, 2),
        x0=np.asarray(m.initial_state(), dtype=np.float64), xh0=np.asarray(m.initial_estimate(), dtype=np.float64),
        setpoint=np.asarray(m.setpoint, dtype=np.float64),
        weights=np.ascontiguousarray(stability_setup(scn).weights_array, dtype=np.float64),
        link_off=np.ascontiguousarray(m.link_tx(), dtype=np.int64),
        link_xbar=np.ascontiguousarray(m.link_xbar(), dtype=np.int64).reshape(int(m.n_links), -1))


def rk4_step(x, xh, w, h, mp, ws):
    """One classical RK4 step of length ``h`` of ``(x, x̂)``, in place (docs/semantics.md#one-path).

    Component-major: ``x[c]`` is a float (one path) or an array over paths (then ``h``
    is an array too). ``ws`` holds ten work arrays shaped like ``x`` (four) and ``x̂``
    (four), then one of each for the stages.
    """
    k1, k2, k3, k4, q1, q2, q3, q4, xs, xhs = ws
    model_rhs(x, xh, w, mp, k1)
    model_predictor(x, xh, mp, q1)
    for c in range(x.shape[0]):
        xs[c] = x[c] + 0.5 * h * k1[c]
    for c in range(xh.shape[0]):
        xhs[c] = xh[c] + 0.5 * h * q1[c]
    model_rhs(xs, xhs, w, mp, k2)
    model_predictor(xs, xhs, mp, q2)
    for c in range(x.shape[0]):
        xs[c] = x[c] + 0.5 * h * k2[c]
    for c in range(xh.shape[0]):
        xhs[c] = xh[c] + 0.5 * h * q2[c]
    model_rhs(xs, xhs, w, mp, k3)
    model_predictor(xs, xhs, mp, q3)
    for c in range(x.shape[0]):
        xs[c] = x[c] + h * k3[c]
    for c in range(xh.shape[0]):
        xhs[c] = xh[c] + h * q3[c]
    model_rhs(xs, xhs, w, mp, k4)
    model_predictor(xs, xhs, mp, q4)
    h6 = h / 6.0
    for c in range(x.shape[0]):
        x[c] = x[c] + h6 * (k1[c] + 2.0 * k2[c] + 2.0 * k3[c] + k4[c])
    for c in range(xh.shape[0]):
        xh[c] = xh[c] + h6 * (q1[c] + 2.0 * q2[c] + 2.0 * q3[c] + q4[c])


def box_half_width(U_plus, tau, cfg):
    """``U(t_k + τ)`` from ``U(t_k^+)``: Prop. 2 (:func:`~vnsim.codec.quantizer.grow`) for an
    encoder that reads ``x`` with noise ``|n| <= ν`` (``ν = cfg.nu``).

    The true error is at most ``U⁺ + ν`` at ``t_k^+``, grows by Prop. 2, and the new
    measurement adds ``ν`` again: ``grow(U⁺ + ν, τ) + ν``. With ``ν = 0`` this is
    ``grow(U⁺, τ)`` bit for bit (adding ``0.0`` changes no positive float).
    """
    return grow(U_plus + cfg.nu, tau, cfg.L_e, cfg.L_w, cfg.M) + cfg.nu


def start_link(cfg, inp, x, u_init, link):
    """The link state at ``t = 0^−``: box ``U(0)``, channel at its stationary law at ``x(0)``."""
    L, a = model_channel_state(x, inp.mp)
    _start(cfg, inp, L, a, u_init, link)


def start_link_l(cfg, inp, l, x, u_init, link):
    """:func:`start_link` of link ``l`` (``link`` its row of the path's link states)."""
    L, a = model_link_state(x, inp.mp, l)
    _start(cfg, inp, L, a, u_init, link)


def single_link_state(x, p, l):
    """``model_link_state`` of a model with one link (no ``ModelMath.link_state``): its channel state."""
    return model_channel_state(x, p)


def _start(cfg, inp, L, a, u_init, link):
    link[LK_U] = cfg.U0
    link[LK_TLAST] = 0.0
    link[LK_TNEXT] = 0.0  # every scheme transmits at t = 0
    link[LK_K] = 0.0
    link[LK_LP] = L
    link[LK_AP] = a
    link[LK_G] = 1.0 if channel_init(L, a, u_init, inp.cp) else 0.0
    link[LK_LOST] = 0.0
    for r in range(R_HIST):
        link[LK_R + r] = 0.0


def transmission(cfg, inp, t, x, xh, link, key_ch, acc, j, y, u, X, law):
    """docs/semantics.md#one-path at a transmission time ``t`` for one path (module docstring), in place.

    ``x`` the true state, ``xh`` the estimate ``x̂(t^−)`` (becomes ``x̂(t^+)``), ``link``
    the link state (``LK_*``), ``key_ch`` the path's channel-stream key, ``acc`` the
    accumulators and ``j`` the path's row; ``y``, ``u``, ``X``, ``law`` are work arrays
    (``n_tx``, ``R̄ + 1``, ``R̄``, ``R̄ + 1``). Returns ``(R_k, U(t_k), saturated)``.
    """
    L, a = model_channel_state(x, inp.mp)
    model_measured(x, inp.mp, y)
    L_tr, a_tr = model_trigger_state(x, inp.mp)
    return _sequence(cfg, inp, 0, t, L, a, L_tr, a_tr, y, xh, inp.bounds, link, key_ch, acc, j, u, X, law)


@inline_in_kernel
def link_transmission(cfg, inp, l, t, x, xh, links, keys, acc, j, y, u, X, law):
    """:func:`transmission` on link ``l``: ``links[l]`` its link state, ``keys[l]`` its channel-stream key.

    The link reads its channel state ``model_link_state(x, p, l)`` (also what its trigger
    reads) and its components ``off[l]:off[l+1]`` of ``y`` and ``x̂`` (``inp.link_off``).
    """
    L, a = model_link_state(x, inp.mp, l)
    model_measured(x, inp.mp, y)
    lo, hi = inp.link_off[l], inp.link_off[l + 1]
    R, U_k, saturated = _sequence(cfg, inp, l, t, L, a, L, a, y[lo:hi], xh[lo:hi], inp.bounds[lo:hi], links[l],
                                  keys[l], acc, j, u, X, law)
    model_on_reception(x, inp.mp, l, R, links[l][LK_U])  # what the receiver keeps, if anything
    return R, U_k, saturated


def no_reception_hook(x, p, l, R, U):
    """``model_on_reception`` of models without ``ModelMath.on_reception``: nothing."""
    return None


@inline_in_kernel
def _sequence(cfg, inp, l, t, L, a, L_tr, a_tr, y, xh, bounds, link, key_ch, acc, j, u, X, law):
    """docs/semantics.md#one-path at ``t_k`` on one link, given what the encoder reads: the channel state ``(L, α)``,
    the trigger's ``(L_tr, α_tr)`` and the transmitted values ``y`` (``xh``, ``bounds`` the link's)."""
    # 1. the encoder reads x(t_k); the box has grown since the last transmission
    gap = t - link[LK_TLAST]
    U_k = box_half_width(link[LK_U], gap, cfg)
    # 2. the channel delivers R_k: draws (seed, path, channel stream, k (R̄+1) + q)
    base = int(link[LK_K]) * (cfg.packets + 1)
    for q in range(cfg.packets + 1):
        u[q] = uniform_keyed(key_ch, base + q)
    R, g = deliver(t, L, a, link[LK_LP], link[LK_AP], gap, link[LK_G] != 0.0, u, inp.cp, inp.fades, X)
    # 3. the decoder jumps (x̂, U); the ACK tells the encoder R_k
    U_new, saturated = box_update(y, xh, U_k, R, inp.qp, bounds)
    # 4. the trigger picks t_{k+1} from x(t_k) as the encoder reads it (the true one but for the robots)
    t_next, outside = trigger_schedule(t, L_tr, a_tr, inp.tp, inp.cp, law)
    # 5. booked; time outside Ω_x only inside the run
    book_transmission(acc, j, t, R, gap, link[LK_K] > 0.0, saturated,
                      (min(t_next, cfg.horizon) - t) if outside else 0.0)
    book_link(acc, j, l, R, gap, link[LK_K] > 0.0, saturated)
    link[LK_U] = U_new
    link[LK_TLAST] = t
    link[LK_TNEXT] = t_next
    link[LK_K] = link[LK_K] + 1.0
    link[LK_LP] = L
    link[LK_AP] = a
    link[LK_G] = 1.0 if g else 0.0
    for r in range(R_HIST - 1, 0, -1):  # the ACK history, latest first
        link[LK_R + r] = link[LK_R + r - 1]
    link[LK_R] = R
    return R, U_k, saturated


def first_due(tnext, t1, horizon):
    """The link that transmits next inside the grid step ending at ``t1`` (docs/semantics.md#one-path).

    ``tnext[l]`` is link ``l``'s scheduled time, component-major over links (a float per link for one
    path, an array over paths in NumPy). Returns ``(first, t_next, due)``: the earliest link (the first
    among equals; a NaN time is never earlier), its time, and whether it is due inside the step (by
    ``t1``, to :data:`TIME_EPS`) and before the horizon (no transmission at the final instant). Both
    engines call this in their loop over due transmissions.
    """
    first = np.where(tnext[0] < np.inf, 0, 0)
    t_next = tnext[0]
    for l in range(1, len(tnext)):
        earlier = tnext[l] < t_next
        first = np.where(earlier, l, first)
        t_next = np.where(earlier, tnext[l], t_next)
    due = (t_next < t1 + TIME_EPS) & (t_next < horizon - TIME_EPS)
    return first, t_next, due


def grid_check(x, xh, mp, lost, dt, lost_link_s):
    """Failure rules at a grid point (docs/semantics.md#failure), component-major.

    Returns ``(code, lost', detail)``: code 0 (alive), 1 non-finite state or estimate, 2 where
    the model is undefined (``model_broken``), 3 more than ``lost_link_s`` with ``|α| >= π/2``;
    ``lost'`` is the time spent outside the antenna range so far; ``detail`` the value of
    ``model_broken`` as a float (0 where defined; e.g. the vehicle that collided).
    """
    finite = np.isfinite(x[0])
    for c in range(1, x.shape[0]):
        finite = finite & np.isfinite(x[c])
    for c in range(xh.shape[0]):
        finite = finite & np.isfinite(xh[c])
    broken = model_broken(x, mp)
    L, alpha = model_channel_state(x, mp)
    lost_new = np.where(np.logical_not(in_antenna_range(alpha)), lost + dt, 0.0)
    code = np.where(np.logical_not(finite), 1,
                    np.where(broken, 2, np.where(lost_new > lost_link_s + TIME_EPS, 3, 0)))
    return code, lost_new, np.where(broken, broken * 1.0, 0.0)


def start_point(x, mp, sp, weights, out, xbar, em, xb):
    """The grid point ``t = 0`` of a path (docs/semantics.md#one-path), component-major: the outputs (into
    ``out``), ``x̄ = outputs − set-point`` (``xb``), ``|x̄|`` (``xbar``, and ``em``, its maximum so far); returns
    the stability norm of ``x̄``. Both engines start every path with this, then every link transmits."""
    model_outputs(x, mp, out)
    for c in range(out.shape[0]):
        xb[c] = out[c] - sp[c]
        xbar[c] = np.abs(xb[c])
        em[c] = xbar[c]
    return weighted_norm(xb, weights)


def grid_point(x, xh, mp, alive, lost, dt, lost_link_s, sp, weights, xbar, ei, es, em, xb, out):
    """The rules at a grid point (docs/semantics.md#one-path), component-major: the failure rules
    (:func:`grid_check`) for the paths ``alive``, the outputs (into ``out``), the tracking error
    (:func:`track`: ``xbar``, ``ei``, ``es``, ``em`` in place where the path is alive and stays so; ``xb``
    becomes ``x̄``) and the stability norm of ``x̄`` (``weights``).

    Returns ``(code, lost', detail, norm)``: ``code`` 0 where the path was not alive; ``lost'`` the time
    outside the antenna range (unchanged where not alive). Both engines call this at every grid point: the
    reference on arrays over its paths, the compiled one in a lane loop on one lane's values.
    """
    k, lost_new, detail = grid_check(x, xh, mp, lost, dt, lost_link_s)
    ok = alive & (k == 0)
    model_outputs(x, mp, out)
    track(out, sp, xbar, ei, es, em, xb, dt, ok)
    return np.where(alive, k, 0), np.where(alive, lost_new, lost), detail, weighted_norm(xb, weights)


def track(out, sp, xbar, ei, es, em, xb, dt, ok):
    """The tracking error at a grid point (docs/semantics.md#metrics), component-major, in place where ``ok``.

    ``out`` the outputs, ``sp`` the set-point; ``xbar`` holds ``|x̄|`` at the last grid
    point and becomes ``|x̄|`` at this one; ``ei``, ``es`` add the trapezoid of ``|x̄|`` and
    ``x̄²`` over the step of length ``dt``, ``em`` keeps the maximum of ``|x̄|``; ``xb``
    becomes ``x̄ = out − sp`` (everywhere: the grid test and the norm read it). ``ok`` is a
    flag (one path) or a flag per path: the paths alive at this grid point.
    """
    for c in range(out.shape[0]):
        xn = np.abs(out[c] - sp[c])
        ei[c] = np.where(ok, ei[c] + 0.5 * (xbar[c] + xn) * dt, ei[c])  # trapezoid
        es[c] = np.where(ok, es[c] + 0.5 * (xbar[c] * xbar[c] + xn * xn) * dt, es[c])
        em[c] = np.where(ok, np.maximum(em[c], xn), em[c])
        xbar[c] = np.where(ok, xn, xbar[c])
        xb[c] = out[c] - sp[c]


def link_fires(cfg, inp, l, t, x, y, xh, xb, lk, e, xs, ob):
    """The grid test of link ``l`` at grid time ``t`` (component-major): ``e = y − x̂`` on its components,
    ``x̄`` on the outputs ``inp.link_xbar[l]`` (``xb = outputs − setpoint``); ``e``, ``xs``, ``ob`` are
    work values (``ob``: ``N_OBS_BASE + n_tx + n_xbar`` rows, :func:`observe`).

    The trigger's ``decide`` (:func:`vnsim.triggers.base.decide_of`) also sees what else the encoder
    knows: the true state ``x`` and the link state ``lk`` (``lk[LK_*]``; box, last transmission, ACK
    history). Triggers that only test ``e`` and ``x̄`` ignore them (nothing is computed for them).
    """
    lo, hi = inp.link_off[l], inp.link_off[l + 1]
    for c in range(hi - lo):
        e[c] = y[lo + c] - xh[lo + c]
    for c in range(inp.link_xbar.shape[1]):
        xs[c] = xb[inp.link_xbar[l, c]]
    return trigger_decide(e[:hi - lo], xs, inp.tp, cfg, t, x, inp.mp, l, lk, ob)


def observe(cfg, t, x, mp, l, e, xbar, lk, ob):
    """The encoder's observation at grid time ``t`` on link ``l`` (docs/learned.md#features), into ``ob``.

    In order: ``τ = t − t_last`` (s), ``U(t)`` the box half-width now (:func:`box_half_width`),
    ``R_1 … R_{R_HIST}`` the ACK history (latest first, 0 before a transmission), ``e = y − x̂``
    (the link's components), the link's channel state ``(L, α)`` and ``x̄`` (the set-point error
    of the outputs the link's grid test reads). Component-major (each entry a float or an array
    over paths). Returns the number of features written. The policy trigger and
    :mod:`vnsim.gym` read this one function.
    """
    tau = t - lk[LK_TLAST]
    ob[0] = tau
    ob[1] = box_half_width(lk[LK_U], tau, cfg)
    for r in range(R_HIST):
        ob[2 + r] = lk[LK_R + r]
    o = 2 + R_HIST
    for c in range(e.shape[0]):
        ob[o + c] = e[c]
    o = o + e.shape[0]
    L, a = model_link_state(x, mp, l)
    ob[o] = L
    ob[o + 1] = a
    for c in range(xbar.shape[0]):
        ob[o + 2 + c] = xbar[c]
    return o + 2 + xbar.shape[0]


def disturbance(key_noise, step, c, M, n_dist):
    """Component ``c`` of the disturbance over grid step ``step``: uniform in ``[−M, M]``, constant over
    the step (docs/semantics.md#one-path), drawn from the path's noise stream ``key_noise`` at counter
    ``step · n_dist + c``. One path (a key) in compiled code, an array of keys in NumPy."""
    return M * (2.0 * uniform_keyed(key_noise, step * n_dist + c) - 1.0)


def failure_reasons(model, fail_code, fail_detail):
    """The reason of each path's failure (object array): the engine's, as the model words it
    (:meth:`~vnsim.dynamics.base.VehicleModel.failure_reason`, e.g. the vehicle that collided)."""
    out = np.array(FAILURE_REASONS, dtype=object)[fail_code]
    for j in np.flatnonzero(fail_code):
        out[j] = model.failure_reason(str(out[j]), float(fail_detail[j]))
    return out


def lost_at_horizon(alpha_end, failed, fail_time, fail_reason, horizon):
    """Count a path that ends the horizon outside the antenna range as failed.

    The semantics (docs/semantics.md#one-path) fail a path after ``lost_link_s`` outside ``|α| < π/2``; a path that
    left less than ``lost_link_s`` before the end has not met that rule yet, but
    its α (unbounded in the α–L model) is no tracking result either: one such
    run can dominate the survivors' mean error. Our decision where the paper is
    silent: it fails at the horizon, reason ``"lost link at horizon"``. Both
    engines call this on their final state.
    """
    new = ~failed & ~in_antenna_range(np.where(np.isfinite(alpha_end), alpha_end, np.pi))
    fail_time = np.where(new, horizon, fail_time)
    fail_reason = fail_reason.copy()
    fail_reason[new] = "lost link at horizon"
    return failed | new, fail_time, fail_reason


def finish(scn, trigger, paths, acc, fail_code, fail_time, fail_detail, final, alpha_end, sample_rows, trajs, txlogs):
    """The statistics of one chunk from what an engine kept of its paths (both engines end here).

    ``fail_code``, ``fail_time`` and ``fail_detail`` are per path (code 0: alive at the
    horizon); ``final`` the outputs and ``alpha_end`` the bearing of the final state (non-finite
    components read as 0); ``sample_rows`` the rows of the sample paths, with their trajectories
    ``trajs`` and their transmissions ``txlogs`` (rows ``t, R, U_before, saturated, link``).
    A path that ends outside the antenna range fails at the horizon (:func:`lost_at_horizon`).
    """
    from vnsim.engine import scheme_meta
    from vnsim.metrics import SchemeStats

    reasons = failure_reasons(scn.model, fail_code, fail_detail)
    failed, fail_time, reasons = lost_at_horizon(alpha_end, fail_code != 0, fail_time, reasons, scn.horizon)
    samples = [{"path": int(paths[j]), "state": traj, "tx": tx[:, :4].copy(), "tx_link": tx[:, 4].astype(np.int64),
                "failed": bool(failed[j]), "fail_time": float(fail_time[j]), "fail_reason": str(reasons[j])}
               for j, traj, tx in zip(sample_rows, trajs, txlogs)]
    return SchemeStats.from_paths(scheme_meta(scn, trigger), acc, failed, fail_time, reasons, final, samples)


def roles(model, channel, trigger) -> dict:
    """The role names of this module and of the blocks, bound to the scenario's blocks.

    ``model_trigger_state`` (what the trigger reads at ``t_k``) is the channel state: every
    model's encoder reads the exact state; only the robot experiment binds another.
    """
    from vnsim.triggers.base import decide_of  # here: vnsim.triggers.policy imports this module

    mm, cm, tm = type(model).math, type(channel).math, type(trigger).math
    return dict(model_rhs=mm.rhs, model_predictor=mm.predictor, model_measured=mm.measured,
                model_outputs=mm.outputs, model_channel_state=mm.channel_state, model_broken=mm.broken,
                model_trigger_state=mm.channel_state,
                model_link_state=mm.link_state if mm.link_state is not None else single_link_state,
                model_on_reception=mm.on_reception if mm.on_reception is not None else no_reception_hook,
                channel_init=cm.init, channel_packets=cm.packets, channel_law=cm.law,
                trigger_schedule=tm.schedule, trigger_fires=tm.fires, trigger_decide=decide_of(type(trigger)),
                encoder_observe=observe)


__all__ = ["FAILURE_REASONS", "HALF_PI", "Inputs", "LK_N", "LK_R", "N_OBS_BASE", "R_HIST", "SimConfig", "TIME_EPS",
           "box_half_width", "config", "disturbance", "failure_reasons", "finish", "first_due", "grid_check", "grid_point", "start_point", "inputs", "link_fires",
           "link_transmission", "lost_at_horizon", "observation_names", "observe", "rk4_step", "roles",
           "single_link_state", "start_link", "start_link_l", "track", "transmission"]
