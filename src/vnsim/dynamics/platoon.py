"""A platoon of N vehicles with Ploeg's CACC, one V2V link per follower (CACC studies with V2V links).

Vehicles ``0..N−1`` drive on a straight road; vehicle 0 leads. Every vehicle is the
third-order model of Ploeg et al. (2014, "Lp string stability of cascaded systems:
application to vehicle platooning", IEEE TCST 22(2)) as Plexe implements it:

    ṗ_i = v_i,   v̇_i = a_i,   ȧ_i = (u_i − a_i)/τ,

and every follower ``i >= 1`` runs Ploeg's CACC exactly as in SUMO/Plexe
``MSCFModel_CC::_ploeg``:

    u̇_i = (1/h) (−u_i + q_i),
    q_i = k_p (d_i − (r + h v_i)) + k_d (v_{i−1} − v_i − h a_i) + ẑ_i,

with ``d_i = p_{i−1} − p_i − car_length`` measured on board (radar: exact) and ``ẑ_i``
vehicle ``i``'s decoded copy of its predecessor's command ``u_{i−1}``, the only
quantity that crosses V2V link ``i`` (``i−1 → i``; link index ``ℓ = i − 1`` in the
engine). Plexe's defaults: ``h = 0.5 s, k_p = 0.2, k_d = 0.7, τ = 0.5 s, r = 2 m``.

Saturation. The command is saturated to ``[u_min, u_max]`` by saturating the filter's
input ``q_i`` (ours; Plexe clips the integrated command): ``u̇_i = (sat(q_i) − u_i)/h``
keeps ``u_i`` in the range when it starts there, so the applied command, the
transmitted one and the bound below all see one value. With an ideal channel and
small errors the saturation is inactive and the loop is Ploeg's.

Leader. Its command passes through the same filter, ``u̇_0 = (q_0(t) − u_0)/h``, with
``q_0`` from the profile (``[vehicle.leader]``):

* ``constant``: ``q_0 = 0`` (speed ``v0``);
* ``sinusoid`` (Plexe's sinusoidal scenario): the speed ``v0 + A sin 2πft`` through
  ``q_0 = (hs + 1)(τs + 1) a_ref = a_ref + (h + τ) ȧ_ref + h τ ä_ref`` with
  ``a_ref = A ω cos ωt`` (the inverse of the two lags; they start at rest, see
  :meth:`Platoon.initial_state` for the offset that leaves);
* ``brake``: ``q_0 = −decel`` from ``at`` for ``(v0 − to)/decel`` seconds, else 0 (a
  step through the two lags, so the leader reaches ``to`` with a smooth transient);

``q_0`` saturated like the followers'. So every link's transmitted quantity
``z = u_{i−1}`` obeys ``ż = (−z + q)/h`` with ``q ∈ [u_min, u_max]``.

The drive bound ``D`` (Assumption 2 of the paper for each link's box). The receiver
holds ``ẑ`` between receptions (ZOH: the predictor is ``dẑ/dt = 0``), so the error
``e = z − ẑ`` obeys ``ė = ż = −e/h + (q − ẑ)/h``, hence

    |ė| <= (1/h) |e| + D,   D = sup |q − ẑ| / h:   L_e = 1/h, L_w M = D.

Both ``q`` (saturated) and ``ẑ`` lie in ``[u_min, u_max]`` — ``ẑ(0^−) = 0`` does, and
every decoded ``ẑ`` is a cell centre of a box that :func:`~vnsim.codec.quantizer.box_update`
has intersected with ``[u_min, u_max]`` at the reception — so
``|q − ẑ| <= u_max − u_min`` and the default is ``D = (u_max − u_min)/h``, certified by
construction. (``|ė| <= D`` with ``L_e = 0`` holds too and is tighter; we keep
the ``L_e = 1/h`` form, the one (TI) is calibrated with.) A smaller
``drive_bound`` may be given; the saturation count then says whether it held.

The box is cut to ``[u_min, u_max]`` at every transmission (``tx_always_bounded``).
Soundness: ``z = sat(u)`` lies in the range at every instant, a fact of the model that both
ends know without any packet; both hold the same ``(ẑ, U)`` and learn the same ``R_k`` (ACK),
so both compute the same cut, and the state, being in the range, is in the cut box exactly
when it was in the box (the cut hides no saturation and adds none; a box that misses the
range entirely is counted as a saturation before it is reset). At a reception (``R_k >= 1``)
the box becomes the intersection and the cells are cut from it; with ``R_k = 0`` the
receiver got nothing, so ``ẑ`` stays and only ``U`` shrinks to the smallest half-width
centred at ``ẑ`` that holds the intersection (at most ``u_max − u_min``): without it a
silent link's box grew far past the range (40 m/s² for ST) before a reception bounded it.

Channel. Link ``ℓ`` (vehicle ``ℓ → ℓ+1``) sees the scenario's channel at
``L = d_{ℓ+1}`` (the gap), ``α = 0`` (a straight road): a larger gap is a worse channel.

Fallback (optional, ``fallback = θ``; off by default; asked for by Plexe users). Follower
``i`` keeps a copy ``β_i`` of its link's box half-width (a state: set to ``U(t_k^+)`` after
every transmission on the link, the ACK's value, and grown between them by
``β̇ = β/h + D``, Prop. 2's growth); while ``β_i > θ`` it drops the feed-forward term
(``q_i`` without ``ẑ_i``: Ploeg's controller as an ACC) until a reception brings the box
below ``θ``. The output ``fb_i`` is 1 while in fallback, so its mean tracking error times
the horizon is the fallback time per run (``"platoon"`` block). ``D`` still bounds the drive:
``q_i`` stays saturated. Without ``fallback`` the states and outputs below are absent.

Failure. A path fails on a collision, any ``d_i <= 0``; ``broken`` returns the first
such vehicle ``i`` and the result's reason is ``"collision (vehicle i)"``.

Outputs (the metrics' tracking errors, setpoint 0 unless said): the spacing errors
``e_i = d_i − (r + h v_i)``, the relative speeds ``v_{i−1} − v_i`` and the gaps ``d_i``
(setpoint ``r + h v0``, the nominal gap at the initial speed), ``i = 1..N−1``.

State layout (component-major): ``x[0] = t`` (named ``clock``; the leader's profile is a function of
time; ``ṫ = 1``), then ``(p_i, v_i, a_i, u_i)`` at ``1 + 4i``, then (with a fallback) ``β_{ℓ+1}``
at ``1 + 4N + ℓ``. Estimates: ``x̂[ℓ] = ẑ_{ℓ+1}``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from vnsim.dynamics.base import ErrorBound, ModelMath, VehicleModel

# the summary of a platoon's results lives apart (no kernel runs it); its names stay importable here
from vnsim.dynamics.platoon_summary import (  # noqa: F401
    per_run_max_spacing,
    platoon_summary,
    string_stability,
)

#: indices into ``Platoon.params()``
(P_N, P_H, P_KP, P_KD, P_TAU, P_R, P_UMIN, P_UMAX, P_CAR, P_PROFILE, P_V0, P_AMP, P_FREQ, P_AT, P_DECEL,
 P_TO, P_FBON, P_FB, P_D) = range(19)
#: leader profile codes (``P_PROFILE``)
PROFILES = {"constant": 0.0, "sinusoid": 1.0, "brake": 2.0}


def _sat(q, p):
    return np.minimum(np.maximum(q, p[P_UMIN]), p[P_UMAX])


def leader_q(t, p):
    """The leader's filter input ``q_0(t)`` (module docstring), saturated."""
    return _sat(leader_q_asked(t, p), p)


def leader_q_asked(t, p):
    """The leader's filter input ``q_0(t)`` that the profile asks for, before the saturation."""
    w = 2.0 * np.pi * p[P_FREQ]
    A, h, tau = p[P_AMP], p[P_H], p[P_TAU]
    c, s = np.cos(w * t), np.sin(w * t)
    sinus = A * w * (c - (h + tau) * w * s - h * tau * w * w * c)
    end = p[P_AT] + (p[P_V0] - p[P_TO]) / p[P_DECEL]
    brake = np.where((t >= p[P_AT]) & (t < end), -p[P_DECEL], 0.0)
    return np.where(p[P_PROFILE] == 1.0, sinus, np.where(p[P_PROFILE] == 2.0, brake, 0.0 * t))


def gap(x, p, i):
    """``d_i = p_{i−1} − p_i − car_length`` (follower ``i >= 1``)."""
    return x[1 + 4 * (i - 1)] - x[1 + 4 * i] - p[P_CAR]


def platoon_rhs(x, xh, w, p, out):
    """``ModelMath.rhs``: the N vehicles, the followers' CACC reading ``ẑ`` (module docstring)."""
    n = int(p[P_N])
    h, tau = p[P_H], p[P_TAU]
    out[0] = 1.0 + 0.0 * x[0]
    for i in range(n):
        k = 1 + 4 * i
        if i == 0:
            q = leader_q(x[0], p)
        else:
            ff = xh[i - 1]
            if p[P_FBON] != 0.0:  # fallback: no feed-forward while the link's box exceeds θ
                ff = np.where(x[1 + 4 * n + i - 1] > p[P_FB], 0.0 * ff, ff)
            q = _sat(p[P_KP] * (gap(x, p, i) - (p[P_R] + h * x[k + 1]))
                     + p[P_KD] * (x[k - 3] - x[k + 1] - h * x[k + 2]) + ff, p)
        out[k] = x[k + 1]
        out[k + 1] = x[k + 2]
        out[k + 2] = (_sat(x[k + 3], p) - x[k + 2]) / tau
        out[k + 3] = (q - x[k + 3]) / h
    if p[P_FBON] != 0.0:
        for l in range(n - 1):  # the receivers' copies of their boxes grow as Prop. 2 says
            out[1 + 4 * n + l] = x[1 + 4 * n + l] / h + p[P_D]


def platoon_on_reception(x, p, l, R, U):
    """``ModelMath.on_reception``: follower ``l + 1`` learns its box ``U(t_k^+)`` (fallback only)."""
    if p[P_FBON] != 0.0:
        x[1 + 4 * int(p[P_N]) + l] = U


def platoon_predictor(x, xh, p, out):
    """``ModelMath.predictor``: the receivers hold ``ẑ`` between receptions (ZOH)."""
    for c in range(xh.shape[0]):
        out[c] = 0.0 * xh[c]


def platoon_measured(x, p, out):
    """``ModelMath.measured``: ``y[ℓ] = u_ℓ`` (saturated), what link ``ℓ`` carries to vehicle ``ℓ+1``."""
    for l in range(int(p[P_N]) - 1):
        out[l] = _sat(x[1 + 4 * l + 3], p)


def platoon_outputs(x, p, out):
    """``ModelMath.outputs``: spacing errors, relative speeds, gaps (module docstring)."""
    n = int(p[P_N])
    for i in range(1, n):
        k = 1 + 4 * i
        d = gap(x, p, i)
        out[i - 1] = d - (p[P_R] + p[P_H] * x[k + 1])
        out[n - 1 + i - 1] = x[k - 3] - x[k + 1]
        out[2 * (n - 1) + i - 1] = d
        if p[P_FBON] != 0.0:
            out[3 * (n - 1) + i - 1] = np.where(x[1 + 4 * n + i - 1] > p[P_FB], 1.0, 0.0)


def platoon_link_state(x, p, l):
    """``ModelMath.link_state``: link ``ℓ`` sees ``L = d_{ℓ+1}``, ``α = 0``."""
    L = gap(x, p, l + 1)
    return L, 0.0 * L


def platoon_channel_state(x, p):
    """``ModelMath.channel_state``: link 0's (the antenna rule never applies: α = 0)."""
    return platoon_link_state(x, p, 0)


def platoon_broken(x, p):
    """``ModelMath.broken``: the first follower ``i`` with ``d_i <= 0`` (a collision), 0 if none."""
    n = int(p[P_N])
    first = 0.0 * x[0]
    for i in range(n - 1, 0, -1):
        first = np.where(gap(x, p, i) <= 0.0, float(i), first)
    return first


@dataclass(frozen=True)
class Platoon(VehicleModel):
    """N vehicles with Ploeg's CACC; one link per follower (module docstring for every symbol)."""

    vehicles: int = 8
    h: float = 0.5
    kp: float = 0.2
    kd: float = 0.7
    tau: float = 0.5
    standstill: float = 2.0
    u_min: float = -8.0
    u_max: float = 2.5
    drive_bound: float | None = None
    car_length: float = 4.0
    fallback: float | None = None
    profile: str = "constant"
    v0: float = 27.78
    amplitude: float = 0.0
    frequency: float = 0.2
    at: float = 5.0
    decel: float = 4.0
    to: float = 10.0
    n_dist: int = 0
    math = ModelMath(rhs=platoon_rhs, predictor=platoon_predictor, measured=platoon_measured,
                     outputs=platoon_outputs, channel_state=platoon_channel_state, broken=platoon_broken,
                     link_state=platoon_link_state, on_reception=platoon_on_reception)
    tx_always_bounded = True

    def __post_init__(self):
        if self.vehicles < 2:
            raise ValueError(f"vehicles: a platoon needs at least 2 vehicles (got {self.vehicles})")
        if not self.u_min < 0.0 < self.u_max:
            raise ValueError(f"u_min < 0 < u_max needed (got {self.u_min}, {self.u_max}): ẑ(0) = 0 lies in the range")
        if self.profile not in PROFILES:
            raise ValueError(f"profile: unknown {self.profile!r}; allowed: {', '.join(map(repr, PROFILES))}")

    @property
    def state_names(self):
        fb = tuple(f"box{i}" for i in range(1, self.vehicles)) if self.fallback is not None else ()
        return ("clock",) + tuple(f"{s}{i}" for i in range(self.vehicles) for s in ("p", "v", "a", "u")) + fb

    @property
    def state_units(self):
        fb = ("m/s^2",) * (self.vehicles - 1) if self.fallback is not None else ()
        return ("s",) + ("m", "m/s", "m/s^2", "m/s^2") * self.vehicles + fb

    @property
    def tx_names(self):
        return tuple(f"u{l}" for l in range(self.vehicles - 1))

    @property
    def tx_units(self):
        return ("m/s^2",) * (self.vehicles - 1)

    @property
    def output_names(self):
        f = range(1, self.vehicles)
        fb = tuple(f"fb{i}" for i in f) if self.fallback is not None else ()
        return tuple(f"e{i}" for i in f) + tuple(f"dv{i}" for i in f) + tuple(f"d{i}" for i in f) + fb

    @property
    def output_units(self):
        fb = ("",) * (self.vehicles - 1) if self.fallback is not None else ()
        return ("m",) * (self.vehicles - 1) + ("m/s",) * (self.vehicles - 1) + ("m",) * (self.vehicles - 1) + fb

    @property
    def n_tx(self) -> int:
        return self.vehicles - 1

    @property
    def n_links(self) -> int:
        return self.vehicles - 1

    def link_tx(self):
        return np.arange(self.vehicles, dtype=np.int64)

    def link_xbar(self):
        """Link ``ℓ``'s event test reads ``(e_{ℓ+1}, v_ℓ − v_{ℓ+1})`` (the errors of the follower it feeds)."""
        n = self.vehicles - 1
        return np.array([[l, n + l] for l in range(n)], dtype=np.int64)

    def link_names(self):
        return tuple(str(i) for i in range(1, self.vehicles))

    @property
    def D(self) -> float:
        """The drive bound (module docstring): ``drive_bound`` or ``(u_max − u_min)/h``."""
        return float(self.drive_bound) if self.drive_bound is not None else (self.u_max - self.u_min) / self.h

    def initial_state(self):
        """Every vehicle at ``v0`` and its desired gap, at rest in acceleration (``a = u = 0``).

        An equilibrium of the platoon: every spacing error starts at 0 with ``ė = 0``, and with
        ``ẑ_i = u_{i−1}`` exactly it stays 0 (the error of Ploeg's CACC obeys
        ``(τs + 1) s² e = −(k_p + k_d s) e``, whatever the leader does), so what the links deliver
        late or coarsely is what moves it. For the sinusoid the two lags start at rest, so the
        leader's speed is ``v0 + A sin 2πft − Aω(h + τ)`` once their transients
        (``e^{−t/h}``, ``e^{−t/τ}``) have died out.
        """
        x = np.zeros(self.n_state)
        for i in range(self.vehicles):
            k = 1 + 4 * i
            x[k] = -i * (self.standstill + self.h * self.v0 + self.car_length)
            x[k + 1] = self.v0
        if self.fallback is not None:  # the first transmission (t = 0) sets them; U(0) until then
            x[1 + 4 * self.vehicles:] = self.default_U0()
        return x

    def initial_estimate(self):
        return np.zeros(self.vehicles - 1)

    def params(self):
        return np.array([self.vehicles, self.h, self.kp, self.kd, self.tau, self.standstill, self.u_min, self.u_max,
                         self.car_length, PROFILES[self.profile], self.v0, self.amplitude, self.frequency, self.at,
                         self.decel, self.to, 0.0 if self.fallback is None else 1.0,
                         np.inf if self.fallback is None else self.fallback, self.D], dtype=np.float64)

    @property
    def setpoint(self):
        n = self.vehicles - 1
        fb = np.zeros(n if self.fallback is not None else 0)
        return np.concatenate([np.zeros(2 * n), np.full(n, self.standstill + self.h * self.v0), fb])

    def error_bound(self):
        return ErrorBound(L_e=1.0 / self.h, L_x=0.0, L_w=1.0, w1=1.0, w2=1.0, M=self.D)

    def tx_bounds(self):
        return np.tile([self.u_min, self.u_max], (self.vehicles - 1, 1)).astype(float)

    def default_U0(self) -> float:
        """``max(u_max, −u_min)``: the box ``0 ± U0`` holds the whole command range."""
        return float(max(self.u_max, -self.u_min))

    def failure_reason(self, reason: str, detail: float) -> str:
        if reason == "undefined" and detail >= 1.0:
            return f"collision (vehicle {int(detail)})"
        return reason

    def leader_check(self, horizon: float, step: float = 0.001) -> dict:
        """:func:`_leader_check` (cached: the CLI's warning and every scheme's summary ask for it)."""
        return dict(_leader_check(self, float(horizon), float(step)))

    def _leader_check(self, horizon: float, step: float = 0.001) -> dict:
        """Does the leader's profile ask for a filter input outside ``[u_min, u_max]``?

        A saturated leader does not follow its profile (a sinusoid clipped on one side has a
        negative mean acceleration and slows down), so such a scenario is accepted with a
        warning (``likely_mistakes``; the ``"leader"`` entry of the summary's ``"platoon"``
        block) that gives what it does instead. Returned:

        ``peak_q``: the largest and smallest ``q_0`` asked over ``[0, horizon]`` (on a grid of
        ``step``, at most 1 ms); ``analytic_peak``: for the sinusoid the amplitude of ``q_0``,
        ``Aω √((1 − hτω²)² + ((h + τ)ω)²)``, for the brake ``−decel``, else 0; ``saturated``:
        some ``q_0`` outside the range on the grid; ``clip_fraction``: the fraction of the
        horizon at the clip (grid); ``analytic_clip_fraction``: for the sinusoid, the fraction
        of a period at the clip, ``(arccos(u_max/a) + arccos(−u_min/a))/π`` for each level the
        amplitude ``a`` passes (equal to the grid's over whole periods); ``final_speed``: the
        leader's speed at the horizon with the clip (its three states integrated alone by RK4,
        step ≤ 10 ms: they do not depend on the followers); ``nominal_final_speed``: the same
        without the clip.
        """
        p = self.params()
        dt = min(float(step), 1e-3)
        t = np.linspace(0.0, horizon, int(round(horizon / dt)) + 1)
        q = leader_q_asked(t, p)
        out_of = (q > self.u_max) | (q < self.u_min)
        w = 2.0 * np.pi * self.frequency
        if self.profile == "sinusoid":
            a = self.amplitude * w * math.hypot(1.0 - self.h * self.tau * w * w, (self.h + self.tau) * w)
            peak = a
            frac = sum(math.acos(c / a) for c in (self.u_max, -self.u_min) if a > c) / math.pi
        else:
            peak = -self.decel if self.profile == "brake" else 0.0
            frac = None

        def speed(clip: bool) -> float:
            n = max(1, int(math.ceil(horizon / 0.01 - 1e-9)))
            h = horizon / n
            x = np.array([self.v0, 0.0, 0.0])  # v, a, u as initial_state

            def f(tt, x):
                qq = leader_q(tt, p) if clip else leader_q_asked(tt, p)
                return np.array([x[1], (min(max(x[2], self.u_min), self.u_max) if clip else x[2]) - x[1],
                                 qq - x[2]]) / np.array([1.0, self.tau, self.h])
            for k in range(n):
                tt = k * h
                k1 = f(tt, x)
                k2 = f(tt + h / 2, x + h / 2 * k1)
                k3 = f(tt + h / 2, x + h / 2 * k2)
                k4 = f(tt + h, x + h * k3)
                x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            return float(x[0])

        sat = bool(out_of.any())
        return {"saturated": sat, "peak_q": [float(q.max()), float(q.min())], "analytic_peak": float(peak),
                "range": [self.u_min, self.u_max], "clip_fraction": float(out_of.mean()),
                "analytic_clip_fraction": frac, "final_speed": speed(True) if sat else speed(False),
                "nominal_final_speed": speed(False)}

    def leader_warning(self, horizon: float, step: float = 0.001) -> str | None:
        """The one-line warning of :meth:`leader_check` (``None`` when the profile is not clipped)."""
        c = self.leader_check(horizon, step)
        if not c["saturated"]:
            return None
        return (f"vehicle.leader: the {self.profile} profile asks for a filter input q_0 in "
                f"[{c['peak_q'][1]:.3g}, {c['peak_q'][0]:.3g}] m/s^2, outside [u_min, u_max] = "
                f"[{self.u_min:g}, {self.u_max:g}]: clipped for {c['clip_fraction']:.1%} of the horizon "
                f"({c['clip_fraction'] * horizon:.3g} of {horizon:g} s); the leader ends at "
                f"{c['final_speed']:.3g} m/s instead of the profile's {c['nominal_final_speed']:.3g} m/s")


@functools.lru_cache(maxsize=32)
def _leader_check(model: Platoon, horizon: float, step: float) -> dict:
    return model._leader_check(horizon, step)
