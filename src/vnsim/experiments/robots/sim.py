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
(:mod:`vnsim.engine._bind`, NumPy with the C library's ``exp``, ``log``, …) to the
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
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from types import SimpleNamespace
from typing import ClassVar

import numpy as np

from vnsim.channel.base import HALF_PI
from vnsim.channel.gilbert_elliott import GilbertElliott
from vnsim.channel.sdebb import SDEBB
from vnsim.codec.quantizer import BoxQuantizer, quantizer_params
from vnsim.dynamics.unicycles import follower_control, relative_pose
from vnsim.engine import _bind, rng, semantics
from vnsim.engine.semantics import LK_N, LK_TLAST, LK_TNEXT, LK_U
from vnsim.experiments.robots.control import MotionLimits, limit_command, wheel_speeds
from vnsim.experiments.robots.model import Pioneer3DX, load_model, robots_mjcf
from vnsim.experiments.robots.road import Road, pure_pursuit
from vnsim.metrics import RATE_BIN, PathAccumulators
from vnsim.triggers.base import TriggerMath, never_fires
from vnsim.triggers.event_triggered import EventTriggered
from vnsim.triggers.self_triggered import SelfTriggered, self_schedule

SCHEMES = ("event", "self")
LABELS = {"event": "ET (event-triggered)", "self": "ST (self-triggered)"}
GRID_EPS = 1e-9


@dataclass(frozen=True)
class RobotScenario:
    """Every number of the robot experiment (SI units, angles in rad unless ``_deg``).

    Parameters
    ----------
    seconds : horizon (s); sample : control and sampling period (s), 20 ms;
    physics_dt : MuJoCo step (s), <= 2 ms; seed : root of the channel draws
    robot, limits, road : the blocks
    cruise : leader cruise speed (m/s); lookahead : pure-pursuit look-ahead (m)
    L0, alpha0_deg : initial formation (m, deg); the follower heads along the road
    Ld, alphad_deg : set-point (m, deg); K_L, K_alpha : gains of eq:control (1/s)
    channel, quantizer : Gilbert–Elliott channel and box quantizer
    sigma : ET threshold; G : ST's ``"markov"`` or ``"sdebb"``
    v1_max, L_min, M : constants of the certified error bound (module docstring)
    c : margin of (TI); with ``c = 0`` the box's expected contraction ``G e^{L_e T}`` is exactly 1,
        so with ``M > 0`` it would not stay bounded; ``c = 0.5`` gives ``(1 + c) G / (G + c) ≈ 0.29``
        at the set-point
    noise_alpha_deg, noise_L : bounds of the uniform sensor noise on the measured ``α`` (leader's
        bearing sensor) and ``L`` (range, used by both robots); 0 gives perfect sensors
    formation_L, formation_alpha_deg, formation_hold : "formation reached" when
        ``|L − L_d| < formation_L`` and ``|α − α_d| < formation_alpha_deg`` hold for ``formation_hold`` s
    """

    seconds: float = 20.0
    sample: float = 0.02
    physics_dt: float = 0.001
    seed: int = 0
    robot: Pioneer3DX = field(default_factory=Pioneer3DX)
    limits: MotionLimits = field(default_factory=MotionLimits)
    road: Road = field(default_factory=Road)
    cruise: float = 0.5
    lookahead: float = 0.8
    L0: float = 3.0
    alpha0_deg: float = -25.0
    Ld: float = 1.0
    alphad_deg: float = 0.0
    K_L: float = 1.0
    K_alpha: float = 1.0
    channel: GilbertElliott = field(default_factory=GilbertElliott)
    quantizer: BoxQuantizer = field(default_factory=BoxQuantizer)
    sigma: float = 0.1591
    G: str = "markov"
    v1_max: float = 0.6
    L_min: float = 0.5
    M: float = 0.4
    c: float = 0.5
    noise_alpha_deg: float = 0.5
    noise_L: float = 0.01
    formation_L: float = 0.1
    formation_alpha_deg: float = 5.0
    formation_hold: float = 1.0

    def __post_init__(self):
        if not self.seconds > 0:
            raise ValueError(f"seconds must be > 0, got {self.seconds}")
        if not 0 < self.physics_dt <= 0.002:
            raise ValueError(f"physics_dt must be in (0, 0.002] s, got {self.physics_dt}")
        ratio = self.sample / self.physics_dt
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError("sample must be a whole number of physics steps")
        if self.G not in ("markov", "sdebb"):
            raise ValueError(f"G must be 'markov' or 'sdebb', got {self.G!r}")
        if self.channel.packets != self.quantizer.packets:
            raise ValueError(f"channel packets ({self.channel.packets}) and quantizer packets "
                             f"({self.quantizer.packets}) differ")

    @property
    def alphad(self) -> float:
        return math.radians(self.alphad_deg)

    @property
    def d(self) -> float:
        return self.robot.front

    @property
    def nu(self) -> float:
        """Bound on the bearing-measurement noise (rad)."""
        return math.radians(self.noise_alpha_deg)

    @property
    def L_e(self) -> float:
        """Certified ``L_e = v1_max / L_min`` (1/s), see the module docstring."""
        return self.v1_max / self.L_min

    @property
    def n_samples(self) -> int:
        return int(round(self.seconds / self.sample))

    def initial_poses(self):
        """Leader at the origin heading +x; follower's front ``L0`` behind at bearing ``α0``.

        ``α = θ1 − β`` with ``β`` the line of sight from the follower's front to the
        leader (:func:`vnsim.dynamics.unicycles.relative_pose`), so with ``θ1 = 0`` the
        front point is ``P1 − L0 (cos β, sin β)``, ``β = −α0``. The follower heads along
        the road (``θ2 = 0``), its centre ``d`` behind its front.
        """
        beta = -math.radians(self.alpha0_deg)
        fx, fy = -self.L0 * math.cos(beta), -self.L0 * math.sin(beta)
        return (0.0, 0.0, 0.0), (fx - self.d, fy, 0.0)

    def self_trigger(self) -> SelfTriggered:
        return SelfTriggered(name="ST", G=self.G, L_e=self.L_e, rho=1.0, c=self.c, T_floor=self.sample,
                             sdebb=SDEBB(power=self.channel.power, packets=self.quantizer.packets))

    def trigger(self, scheme: str):
        """The trigger block of ``scheme``: ET checked every sample, or ST on the sampling grid."""
        if scheme == "event":
            return EventTriggered(name="ET", sigma=self.sigma)
        return GridSelfTriggered(self.self_trigger(), self.sample)


#: index of the sampling period in :meth:`GridSelfTriggered.params` (after :class:`SelfTriggered`'s)
T_GRID = 10


def grid_self_schedule(t, L, alpha, tp, cp, law):
    """``TriggerMath.schedule`` of the robots' ST: eq. (TI), rounded *up* to the grid ``tp[T_GRID]``.

    Never earlier than the law allows, and at least one sample ahead: the robots act
    on the sampling grid only.
    """
    t_raw, outside = self_schedule(t, L, alpha, tp, cp, law)
    if not t_raw < np.inf:  # (TI) gives no next time (c = 0 and G = 0): none on the grid either
        return t_raw, outside
    h = tp[T_GRID]
    steps = max(1.0, np.ceil((t_raw - t) / h - GRID_EPS))
    return t + steps * h, outside


@dataclass(frozen=True)
class GridSelfTriggered:
    """The robots' ST: :class:`SelfTriggered`'s (TI) with its times rounded up to the ``sample`` grid."""

    st: SelfTriggered
    sample: float
    kind: str = "self"
    math: ClassVar[TriggerMath] = TriggerMath(schedule=grid_self_schedule, fires=never_fires)
    checks_grid: ClassVar[bool] = False

    @property
    def name(self) -> str:
        return self.st.name

    def params(self) -> np.ndarray:
        tp = self.st.params()
        assert tp.shape == (T_GRID,), "SelfTriggered.params() changed: move T_GRID"
        return np.append(tp, self.sample)


# --- what the docs/semantics.md#one-path sequence reads of the robots: x = (L, α, L_m, α_m) at the sample ---------------
X_L, X_ALPHA, X_L_MEAS, X_ALPHA_MEAS = range(4)


def robot_channel_state(x, p):
    """Role ``model_channel_state``: the true ``(L, α)``, the geometry the physical channel sees."""
    return x[X_L], x[X_ALPHA]


def robot_measured(x, p, out):
    """Role ``model_measured``: the measured bearing ``α_m``, what the encoder quantizes."""
    out[0] = x[X_ALPHA_MEAS]


def robot_trigger_state(x, p):
    """Role ``model_trigger_state``: the measured ``(L_m, α_m)``, all the leader's trigger knows."""
    return x[X_L_MEAS], x[X_ALPHA_MEAS]


def link_config(scn: RobotScenario, trigger) -> semantics.SimConfig:
    """The scalars :func:`~vnsim.engine.semantics.transmission` reads, for the robots.

    One path on the sampling grid; the certified constants ``L_e = v1_max / L_min``,
    ``L_w = 1``, ``M`` and the sensor-noise margin ``ν`` of the box (module docstring).
    The robots never stop a run, so ``lost_link_s`` is infinite.
    """
    q = scn.quantizer
    return semantics.SimConfig(
        seed=int(scn.seed), n_steps=scn.n_samples, dt=float(scn.sample), horizon=float(scn.seconds),
        lost_link_s=math.inf, n_rate=int(np.ceil(scn.seconds / RATE_BIN - 1e-9)), n_state=4, n_tx=1, n_out=2,
        n_dist=0, packets=int(q.packets), U0=float(q.U0), L_e=float(scn.L_e), L_w=1.0, M=float(scn.M),
        checks_grid=bool(type(trigger).checks_grid), stab_m=0, nu=float(scn.nu))


def link_inputs(scn: RobotScenario, trigger) -> semantics.Inputs:
    """The arrays :func:`~vnsim.engine.semantics.transmission` reads, for the robots.

    ``bounds``: a reception proves ``|α| < π/2``, so the measured ``α_m`` lies within
    ``π/2 + ν`` (read only with ``quantizer.bound = "antenna"``). ``x0`` is NaN: the
    robots' state comes from MuJoCo.
    """
    ch = scn.channel
    return semantics.Inputs(
        mp=np.zeros(0), cp=np.ascontiguousarray(ch.params(), dtype=np.float64), qp=quantizer_params(scn.quantizer),
        tp=np.ascontiguousarray(trigger.params(), dtype=np.float64),
        fades=np.array(ch.fades, dtype=np.float64).reshape(-1, 2),
        bounds=np.array([[-HALF_PI - scn.nu, HALF_PI + scn.nu]]), x0=np.full(4, np.nan), xh0=np.zeros(1),
        setpoint=np.array([scn.Ld, scn.alphad]), weights=np.ones(2))


_BOUND: dict = {}


def link_functions(channel, trigger) -> SimpleNamespace:
    """The docs/semantics.md#one-path steps bound to the robots' roles and blocks (NumPy with libm, as the reference engine)."""
    classes = (type(channel), type(trigger))
    if classes not in _BOUND:
        cm, tm = type(channel).math, type(trigger).math
        roles = dict(model_channel_state=robot_channel_state, model_measured=robot_measured,
                     model_trigger_state=robot_trigger_state, channel_init=cm.init, channel_packets=cm.packets,
                     channel_law=cm.law, trigger_schedule=tm.schedule, trigger_fires=tm.fires)
        memo: dict = {}

        def b(fn):
            return _bind.bind(fn, _bind.LIBM, roles, _memo=memo)

        _BOUND[classes] = SimpleNamespace(
            transmission=b(semantics.transmission), start_link=b(semantics.start_link),
            box_half_width=b(semantics.box_half_width), measured=b(robot_measured), fires=b(tm.fires))
    return _BOUND[classes]


@dataclass
class RobotRun:
    """Sampled trajectories of one scheme (row ``k`` is ``t = k·sample``; SI units).

    ``leader``/``follower``: ``(x, y, θ)`` of each axle midpoint; ``L, alpha, phi`` from
    :func:`relative_pose` (true); ``alpha_meas``, ``L_meas``: what the sensors report; ``alpha_hat`` and ``U`` after the decoder's jump at that
    sample; ``cmd_leader``/``cmd_follower``: limited ``(v, ω)`` commands sent at the
    sample; ``v1w1``: the leader's measured ``(v1, ω1)``; ``tx``: transmitted at the
    sample; ``R``: packets usable (``-1`` if no transmission).
    """

    scheme: str
    t: np.ndarray
    leader: np.ndarray
    follower: np.ndarray
    L: np.ndarray
    alpha: np.ndarray
    alpha_meas: np.ndarray
    L_meas: np.ndarray
    phi: np.ndarray
    alpha_hat: np.ndarray
    U: np.ndarray
    cmd_leader: np.ndarray
    cmd_follower: np.ndarray
    v1w1: np.ndarray
    tx: np.ndarray
    R: np.ndarray
    saturations: int = 0
    outside_omega: int = 0
    M_needed: np.ndarray | None = None

    @property
    def tx_times(self) -> np.ndarray:
        return self.t[self.tx]

    def arrays(self) -> dict[str, np.ndarray]:
        """All arrays by name (for determinism checks and export)."""
        return {k: v for k, v in asdict(self).items() if isinstance(v, np.ndarray)}


def _pose(data, qadr):
    q = data.qpos[qadr:qadr + 7]
    th = 2.0 * math.atan2(q[6], q[3])  # yaw of a (near-)planar free body, quaternion (w, x, y, z)
    return float(q[0]), float(q[1]), math.atan2(math.sin(th), math.cos(th))


def _velocity(data, dadr, th):
    v = data.qvel[dadr:dadr + 6]
    return float(v[0] * math.cos(th) + v[1] * math.sin(th)), float(v[5])


def simulate(scn: RobotScenario, scheme: str) -> RobotRun:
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
    x = np.zeros(4)                   # (L, α, L_m, α_m) at the sample: what the sequence reads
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
        x[:] = (L, alpha, L_m, alpha_m)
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
