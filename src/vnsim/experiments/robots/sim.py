"""The paper's MobileSim experiment, re-run in MuJoCo (paper sec. "Experimental Results in
MobileSim Simulator"; claim C8, docs/claims.md#claims).

Two Pioneer 3-DX robots drive on a road with a sharp curve. The leader follows the
centre line by pure pursuit; the follower runs the α–L law eq:control with
``d = 0.21 m``, measuring ``L`` and ``φ`` on board and using the decoder's
``α̂``. The leader's bearing ``α`` reaches the follower only through the
state-dependent Gilbert–Elliott channel, box-quantized into ``R̄`` prioritized
packets, at times chosen by the event-triggered (ET) or self-triggered (ST)
scheme. Everything runs on the 20 ms sampling grid of the paper.

Certified error growth for the robots (our derivation; the paper is silent)
--------------------------------------------------------------------------
The leader does *not* move by ``v1 = 0.8 L``, ``ω1 = 2.2 α`` here, so the α–L
constant ``L_e = 3`` does not apply as such. The follower knows the leader's
``(v1, ω1)`` (read from the leader's odometry; an assumption, as in the paper's
experiment) and feeds them forward in eq:control. With the follower moving
exactly as commanded, eq:alpha-L and eq:control give

``dα/dt = (v1/L)(sin α̂ − sin α) + K_α(α_d − α̂)``, and with eq:pre_alpha
``de/dt = −(v1/L)(sin α − sin α̂) + Δ``, ``e = α − α̂``,

where ``Δ`` collects what the kinematic model leaves out: the motion limits
(the follower's commands saturate while it closes the initial gap), the wheel
servos' lag, slip. Hence ``|de/dt| <= (v1_max / L_min)|e| + |Δ|``:

* ``L_e = v1_max / L_min`` with ``v1_max = 0.6 m/s`` (the leader's cruise speed
  0.5 m/s plus 20 %; the run reports the measured ``v1``) and ``L_min = 0.5 m``
  (a stated lower bound on ``L``; the run reports ``min L``);
* ``L_w = 1`` and ``M`` a stated bound on ``|Δ|`` (rad/s). ``M`` cannot be
  derived from the kinematics; it is a design margin, checked after the run:
  every sample the measured growth of ``|e|`` is compared with Prop. 2's bound
  and the smallest ``M`` that would have covered it is reported
  (``M_needed``), together with the quantizer saturations (docs/semantics.md#quantizer: detected,
  counted, never hidden).

Triggers
--------
* ET (Wang & Lemmon): at every 20 ms sample, transmit when
  ``|α − α̂| > σ |[α − α_d, L − L_d]|`` (infinity norms, measured ``α`` and ``L``),
  ``σ = 0.1591`` (:class:`~vnsim.triggers.event_triggered.EventTriggered`).
* ST: eq. (TI) with ``G = "markov"`` (exact ``E[2^{−R}]`` of the chain; the
  sound choice, docs/decisions.md#sdebb-does-not-bound) or ``"sdebb"``, ``ρ = 1``, ``c = 0.5`` (a
  margin: with ``c = 0`` the box would not stay bounded when ``M > 0``),
  ``L_e`` as above, at the measured ``(L, α)``; the next time is rounded *up*
  to the 20 ms grid (never earlier than the law allows) and is at least one
  sample ahead (:class:`GridSelfTriggered`).

Both transmit at ``t = 0``.

The link: docs/semantics.md#one-path written once
-----------------------------
At a transmission the robots run the package's own sequence,
:func:`vnsim.engine.semantics.transmission` (the one both engines run: box,
channel, decoder jump, next time, booking), bound like the reference engine's
(:mod:`vnsim.kernel.binding`, NumPy with vnsim's own ``exp``, ``log``, …) to the
robots' blocks. What the robots add is not a model of their own motion (MuJoCo
integrates it) but what the sequence reads of it, the sampled state
``x = (L, α, L_m, α_m)`` (true and measured range and bearing; not the poses of
:class:`~vnsim.dynamics.TwoUnicycles`, whose ``measured`` is the exact bearing and
has no place for the sensors' noise):

* ``model_channel_state``: the true ``(L, α)`` — the physical channel sees the geometry;
* ``model_measured``: ``α_m`` — the encoder quantizes what the bearing sensor reports;
* ``model_trigger_state``: ``(L_m, α_m)`` — the leader's trigger knows only measurements;
* the box grows by :func:`~vnsim.engine.semantics.box_half_width` with the noise margin
  ``ν`` of the bearing sensor (``SimConfig.nu``):
  ``U = e^{L_e τ}(U⁺ + ν) + (e^{L_e τ} − 1) M / L_e + ν``; ``ν = 0`` is Prop. 2;
* the trigger: :class:`~vnsim.triggers.event_triggered.EventTriggered` (its grid test
  is called at every sample with the measured values) or :class:`GridSelfTriggered`.

``x̂`` between samples is not the engines' RK4 but the exact solution of
eq:pre_alpha over one sample (the follower acts on the 20 ms grid only). Draws:
the reference engine's streams and counters for ``path = 0`` (initial channel
state, per-transmission channel draws) and ``STREAM_NOISE`` for the sensors, so a
run is a pure function of its seed.

The code, one module per concern: :mod:`~vnsim.experiments.robots.scenario` (every number),
:mod:`~vnsim.experiments.robots.trigger` (ST on the grid), :mod:`~vnsim.experiments.robots.link`
(the sequence's roles and settings), :mod:`~vnsim.experiments.robots.run` (the sampled record) and
this module, the loop that steps MuJoCo (:func:`simulate_robots`).
"""

from __future__ import annotations

import math

import numpy as np

from vnsim.dynamics.unicycles import follower_control, relative_pose
from vnsim.engine import rng
from vnsim.engine.semantics import LK_N, LK_TLAST, LK_TNEXT, LK_U
from vnsim.experiments.robots.control import limit_command, wheel_speeds
from vnsim.experiments.robots.link import N_STATE, RobotState, link_config, link_functions, link_inputs
from vnsim.experiments.robots.model import load_model, robots_mjcf
from vnsim.experiments.robots.road import pure_pursuit
from vnsim.experiments.robots.run import RobotRun
from vnsim.experiments.robots.scenario import SCHEMES, RobotScenario
from vnsim.experiments.robots.trigger import GRID_EPS
from vnsim.metrics import PathAccumulators


def _pose(data, qadr):
    q = data.qpos[qadr:qadr + 7]
    th = 2.0 * math.atan2(q[6], q[3])  # yaw of a (near-)planar free body, quaternion (w, x, y, z)
    return float(q[0]), float(q[1]), math.atan2(math.sin(th), math.cos(th))


def _velocity(data, dadr, th):
    v = data.qvel[dadr:dadr + 6]
    return float(v[0] * math.cos(th) + v[1] * math.sin(th)), float(v[5])


def simulate_robots(scn: RobotScenario, scheme: str) -> RobotRun:
    """Run one scheme (``"event"`` or ``"self"``) on the robots; return the sampled run."""
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
    import mujoco

    p, lim, road, ch, q = scn.robot, scn.limits, scn.road, scn.channel, scn.quantizer
    lead0, foll0 = scn.initial_poses()
    model, data = load_model(robots_mjcf(p, road, lead0, foll0, scn.physics_dt))
    jl = model.joint("leader_root")
    jf = model.joint("follower_root")
    ql, qf, dl, df = int(jl.qposadr[0]), int(jf.qposadr[0]), int(jl.dofadr[0]), int(jf.dofadr[0])
    mujoco.mj_forward(model, data)
    substeps = int(round(scn.sample / scn.physics_dt))
    N, h, d = scn.n_samples, scn.sample, scn.d
    trigger = scn.trigger(scheme)
    cfg, inp, F = link_config(scn, trigger), link_inputs(scn, trigger), link_functions(ch, trigger)
    decay = math.exp(-scn.K_alpha * h)  # exact solution of eq:pre_alpha over one sample
    grow_h = math.exp(scn.L_e * h)

    rows = {k: np.full((N + 1,) + s, np.nan) for k, s in
            dict(leader=(3,), follower=(3,), L=(), alpha=(), alpha_meas=(), L_meas=(), phi=(), alpha_hat=(), U=(),
                 cmd_leader=(2,), cmd_follower=(2,), v1w1=(2,)).items()}
    tx = np.zeros(N + 1, bool)
    R_log = np.full(N + 1, -1, np.int64)

    # the one path's link (semantics.LK_*: box, last/next time, channel state), accumulators, work arrays
    link = np.zeros(LK_N)
    acc = PathAccumulators(1, cfg.n_out, cfg.packets, N + 1, cfg.n_rate)
    with np.errstate(over="ignore"):  # uint64 arithmetic wraps by design
        key_ch = int(rng.key(scn.seed, 0, rng.STREAM_CHANNEL))
    y, u, Xp, law = np.zeros(1), np.zeros(q.packets + 1), np.zeros(q.packets, bool), np.zeros(q.packets + 1)
    x = np.zeros(N_STATE)             # RobotState (L, α, L_m, α_m) at the sample: what the sequence reads
    alpha_hat = np.zeros(1)           # α̂(0^−) = 0 (docs/semantics.md#one-path)
    outside = 0
    e_prev_plus = None
    M_needed = np.zeros(N + 1)
    v_lead = v_foll = 0.0

    for k in range(N + 1):
        t = k * h
        xl, yl, thl = _pose(data, ql)
        xf, yf, thf = _pose(data, qf)
        v1, w1 = _velocity(data, dl, thl)
        L, alpha, phi = (float(z) for z in relative_pose(xl, yl, thl, xf, yf, thf, d))
        if k > 0:
            alpha_hat[0] = scn.alphad + (alpha_hat[0] - scn.alphad) * decay
            # a-posteriori check of Prop. 2's growth bound over the last sample, on the true α
            e_minus = abs(alpha - float(alpha_hat[0]))
            excess = e_minus - grow_h * e_prev_plus
            M_needed[k] = max(0.0, excess * scn.L_e / (grow_h - 1.0))
        # sensors: bounded uniform noise, a pure function of (seed, sample, component)
        un = rng.uniform(scn.seed, 0, rng.STREAM_NOISE, 2 * k + np.arange(2))
        alpha_m = alpha + scn.nu * (2.0 * float(un[0]) - 1.0)
        L_m = L + scn.noise_L * (2.0 * float(un[1]) - 1.0)
        rows["alpha_meas"][k], rows["L_meas"][k] = alpha_m, L_m
        rows["leader"][k] = (xl, yl, thl)
        rows["follower"][k] = (xf, yf, thf)
        rows["L"][k], rows["alpha"][k], rows["phi"][k] = L, alpha, phi
        rows["v1w1"][k] = (v1, w1)
        x[:] = RobotState(L=L, alpha=alpha, L_meas=L_m, alpha_meas=alpha_m)
        if k == 0:  # the channel at its stationary law at x(0), the box U(0), a transmission due at t = 0
            F.start_link(cfg, inp, x, float(rng.uniform(scn.seed, 0, rng.STREAM_INIT, 0)), link)
        if k == N:  # final sample: state only, no transmission or command at the horizon
            rows["alpha_hat"][k] = float(alpha_hat[0])
            rows["U"][k] = float(F.box_half_width(link[LK_U], t - link[LK_TLAST], cfg))
            break

        # --- event generator: a scheduled time (t = 0; ST's, on the grid) or ET's test --------------
        fire = t >= link[LK_TNEXT] - GRID_EPS  # ET's next time is inf: only its test sends
        if not fire and cfg.checks_grid:
            F.measured(x, inp.mp, y)
            fire = bool(F.fires(y - alpha_hat, np.array([alpha_m - scn.alphad, L_m - scn.Ld]), inp.tp))
        if fire:  # docs/semantics.md#one-path at t_k, the sequence both engines run
            booked_outside = acc.time_outside_omega[0]
            with np.errstate(over="ignore"):  # the counter-based draws wrap mod 2**64 by design
                R, _, _ = F.transmission(cfg, inp, t, x, alpha_hat, link, key_ch, acc, 0, y, u, Xp, law)
            tx[k], R_log[k] = True, int(R)
            # x(t_k) outside Ω_x books the time to the next transmission (>= one sample): count those
            outside += int(acc.time_outside_omega[0] > booked_outside)
        ah = float(alpha_hat[0])
        rows["alpha_hat"][k] = ah
        rows["U"][k] = float(F.box_half_width(link[LK_U], t - link[LK_TLAST], cfg))
        e_prev_plus = abs(alpha - ah)  # true error after the jump

        # --- leader: pure pursuit along the centre line, stopping before the road ends --------
        s, _ = road.nearest(xl, yl)
        remaining = road.length - s - 0.5
        v_target = min(scn.cruise, math.sqrt(2.0 * lim.decel * max(remaining, 0.0)))
        w_target = pure_pursuit(road, xl, yl, thl, max(v_lead, 0.05), scn.lookahead)
        v_lead, w_lead = limit_command(v_target, w_target, v_lead, h, lim)
        # --- follower: eq:control with α̂, the measured L, φ and the leader's (v1, ω1) ------
        v2, w2 = follower_control(L_m, phi, ah, v1, w1, scn.Ld, scn.alphad, scn.K_L, scn.K_alpha, d)
        v_foll, w_foll = limit_command(float(v2), float(w2), v_foll, h, lim)
        rows["cmd_leader"][k] = (v_lead, w_lead)
        rows["cmd_follower"][k] = (v_foll, w_foll)
        data.ctrl[0:2] = wheel_speeds(v_lead, w_lead, p.wheel_radius, p.axle_length)
        data.ctrl[2:4] = wheel_speeds(v_foll, w_foll, p.wheel_radius, p.axle_length)
        for _ in range(substeps):
            mujoco.mj_step(model, data)

    return RobotRun(scheme=scheme, t=np.arange(N + 1) * h, tx=tx, R=R_log, saturations=int(acc.saturations[0]),
                    outside_omega=outside, M_needed=M_needed, **rows)
