"""The schemas of the shipped model, channel and trigger kinds, registered in :mod:`vnsim.registry`.

Each schema validates its table (``[vehicle]``, ``[channel]``, ``[[trigger]]``) and its
``build`` makes the block. A kind from outside the package is registered the same way
(:func:`vnsim.register_model`, docs/architecture.md).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Union

from pydantic import BaseModel, Field, model_validator

from vnsim import registry
from vnsim.channel import GilbertElliott, Ideal, IIDOutage
from vnsim.channel.base import MAX_PACKETS
from vnsim.config.errors import ConfigError
from vnsim.config.primitives import Finite, NonNeg, Pos, Strict
from vnsim.dynamics import AlphaL, Linear, TwoUnicycles
from vnsim.dynamics.platoon import Platoon
from vnsim.triggers import EventTriggered, Periodic, SelfTriggered
from vnsim.triggers.policy import Policy, PolicyTriggerConfig


class _AlphaLKeys(Strict):
    L0: Pos = 15.0
    alpha0_deg: Annotated[float, Field(gt=-90, lt=90, allow_inf_nan=False)] = -30.0
    Ld: Pos = 4.0
    alphad_deg: Annotated[float, Field(gt=-90, lt=90, allow_inf_nan=False)] = 20.0
    K_L: Pos = 1.0
    K_alpha: Pos = 1.0
    leader_speed_gain: Finite = 0.8
    leader_turn_gain: Finite = 2.2
    disturbance: NonNeg = 0.0
    L_min: Pos = 1.0

    def _kw(self):
        return dict(L0=self.L0, alpha0=math.radians(self.alpha0_deg), Ld=self.Ld,
                    alphad=math.radians(self.alphad_deg), K_L=self.K_L, K_alpha=self.K_alpha,
                    kv=self.leader_speed_gain, kw=self.leader_turn_gain, M=self.disturbance, L_min=self.L_min)


class AlphaLVehicle(_AlphaLKeys):
    model: Literal["alpha-L"]

    def build(self):
        return AlphaL(**self._kw())


class UnicyclesVehicle(_AlphaLKeys):
    model: Literal["unicycles"]
    d: Pos = 0.21

    def build(self):
        return TwoUnicycles(**self._kw(), d=self.d)


class LinearVehicle(Strict):
    model: Literal["linear"]
    A: list[list[Finite]]
    B: list[list[Finite]]
    K: list[list[Finite]]
    x0: list[Finite]
    disturbance: NonNeg = 0.0
    distance0: Pos = 4.0

    def shape_problem(self) -> str | None:
        """What is wrong with the shapes of ``A`` (n×n), ``B`` (n×m), ``K`` (m×n), ``x0`` (n), naming the key."""
        n = len(self.x0)
        if n == 0:
            return "vehicle.x0: needs at least one entry"
        for key, rows in (("A", self.A), ("B", self.B), ("K", self.K)):
            widths = [len(r) for r in rows]
            if not rows or not widths[0]:
                return f"vehicle.{key}: needs at least one row and one column"
            if any(w != widths[0] for w in widths):
                return f"vehicle.{key}: rows of unequal length {widths} (a matrix is a list of equal rows)"
        m = len(self.B[0])
        for key, rows, want in (("A", self.A, (n, n)), ("B", self.B, (n, m)), ("K", self.K, (m, n))):
            got = (len(rows), len(rows[0]))
            if got != want:
                return (f"vehicle.{key}: is {got[0]}×{got[1]}, must be {want[0]}×{want[1]} (n = {n} entries of x0, "
                        f"m = {m} columns of B: A is n×n, B n×m, K m×n)")
        return None

    def build(self):
        problem = self.shape_problem()
        if problem:
            raise ConfigError(problem)
        t = lambda m: tuple(tuple(r) for r in m)  # noqa: E731
        return Linear(A=t(self.A), B=t(self.B), K=t(self.K), x0=tuple(self.x0), M=self.disturbance,
                      distance0=self.distance0)


class LeaderProfile(Strict):
    """``[vehicle.leader]`` of a platoon: the leader's profile (:mod:`vnsim.dynamics.platoon`)."""

    profile: Literal["constant", "sinusoid", "brake"] = "constant"
    v0: NonNeg = 27.78  # m/s (100 km/h, Plexe's leaderSpeed default in its examples)
    amplitude: NonNeg = 0.0  # m/s (sinusoid)
    frequency: Pos = 0.2  # Hz (sinusoid)
    at: NonNeg = 5.0  # s (brake: start)
    decel: Pos = 4.0  # m/s^2 (brake)
    to: NonNeg = 10.0  # m/s (brake: final speed)

    @model_validator(mode="after")
    def _brake(self):
        if self.profile == "brake" and not self.to < self.v0:
            raise ValueError(f"to: the brake profile needs to < v0 (got to = {self.to}, v0 = {self.v0})")
        return self


class PlatoonVehicle(Strict):
    """``model = "platoon"``: N vehicles with Ploeg's CACC, one link per follower (:mod:`vnsim.dynamics.platoon`)."""

    model: Literal["platoon"]
    vehicles: Annotated[int, Field(ge=2, le=64)] = 8
    h: Pos = 0.5
    kp: Pos = 0.2
    kd: NonNeg = 0.7
    tau: Pos = 0.5
    standstill: NonNeg = 2.0
    u_min: Annotated[float, Field(lt=0, allow_inf_nan=False)] = -8.0
    u_max: Pos = 2.5
    drive_bound: Pos | None = None  # None: (u_max − u_min)/h, the certified default
    car_length: NonNeg = 4.0
    fallback: Pos | None = None  # box half-width (m/s^2) above which a follower drops ẑ (ACC); None: off
    leader: LeaderProfile = LeaderProfile()

    def build(self):
        ld = self.leader
        return Platoon(vehicles=self.vehicles, h=self.h, kp=self.kp, kd=self.kd, tau=self.tau,
                       standstill=self.standstill, u_min=self.u_min, u_max=self.u_max, drive_bound=self.drive_bound,
                       car_length=self.car_length, fallback=self.fallback, profile=ld.profile, v0=ld.v0, amplitude=ld.amplitude,
                       frequency=ld.frequency, at=ld.at, decel=ld.decel, to=ld.to)


class DeepFade(Strict):
    start: NonNeg
    duration: Pos


class ChannelKeys(Strict):
    """The keys every channel's table has (:class:`vnsim.channel.base.Channel`'s fields): a channel schema,
    the package's or a plugin's, subclasses it and passes :meth:`channel_kwargs` to its block."""

    power: Pos = 8.0
    packets: Annotated[int, Field(ge=1, le=MAX_PACKETS)] = 4
    received: Literal["prefix", "count"] = "prefix"
    slot: Union[Pos, Literal["none"]] = 0.001
    deep_fade: list[DeepFade] = []

    def channel_kwargs(self) -> dict:
        return dict(power=self.power, packets=self.packets, received=self.received,
                    slot=None if self.slot == "none" else self.slot,
                    fades=tuple((f.start, f.duration) for f in self.deep_fade))


class GEChannel(ChannelKeys):
    model: Literal["gilbert-elliott"]

    def build(self):
        return GilbertElliott(**self.channel_kwargs())


class OutageChannel(ChannelKeys):
    model: Literal["iid-outage"]
    threshold: Pos = 0.1
    nu: Annotated[float, Field(ge=2, le=4, allow_inf_nan=False)] = 2.0

    def build(self):
        return IIDOutage(**self.channel_kwargs(), threshold=self.threshold, nu=self.nu)


class IdealChannel(ChannelKeys):
    model: Literal["ideal"]

    def build(self):
        return Ideal(**self.channel_kwargs())



class SelfTrigger(Strict):
    name: str
    kind: Literal["self"]
    G: Literal["sdebb", "markov"]
    L_e: Pos | None = None
    rho: Pos | None = None
    w1: Pos | None = None
    w2: Pos | None = None
    c: NonNeg | None = None
    L_x: NonNeg | None = None
    chi1: NonNeg | None = None
    T_floor: Pos | None = None

    @model_validator(mode="after")
    def _either(self):
        if self.rho is not None and (self.w1 is not None or self.w2 is not None):
            raise ValueError("give either rho or w1, w2, not both")
        if (self.w1 is None) != (self.w2 is None):
            raise ValueError("w1 and w2 go together")
        if self.c is not None and (self.L_x is not None or self.chi1 is not None):
            raise ValueError("give either c or L_x, chi1, not both")
        if (self.L_x is None) != (self.chi1 is None):
            raise ValueError("L_x and chi1 go together")
        return self

    def build(self, model, sdebb, dt):
        b = model.error_bound()
        L_e = self.L_e if self.L_e is not None else b.L_e
        if not L_e > 0:
            raise ValueError(f"L_e: the vehicle's certified bound is {L_e} (all leader gains zero?); "
                             "(TI) needs L_e > 0: give L_e explicitly")
        w1 = self.w1 if self.w1 is not None else b.w1
        rho = self.rho if self.rho is not None else (self.w2 / self.w1 if self.w1 is not None else b.w2 / b.w1)
        if self.c is not None:
            c = self.c
        else:
            L_x = self.L_x if self.L_x is not None else b.L_x
            c = L_x * (self.chi1 or 0.0) / (L_e * w1)
        for key, v, how in (("rho", rho, "w2 / w1"), ("c", c, "L_x chi1 / (L_e w1)")):
            if not math.isfinite(v):  # huge and tiny inputs whose ratio leaves the float range
                raise ValueError(f"{key}: {how} = {v} is not finite; give {key} explicitly")
        return SelfTriggered(name=self.name, G=self.G, L_e=L_e, rho=rho, c=c,
                             T_floor=self.T_floor if self.T_floor is not None else dt, sdebb=sdebb)


class EventTrigger(Strict):
    name: str
    kind: Literal["event"]
    sigma: Pos = 0.1591
    weights: list[NonNeg] | None = None  # one per component of x̄; None: the paper's |x̄|∞

    def build(self, model, sdebb, dt):
        if self.weights is not None and len(self.weights) != model.link_xbar().shape[1]:
            names = [model.output_names[int(i)] for i in model.link_xbar()[0]]
            raise ValueError(f"weights: needs one weight per component of x̄ {names} (got {len(self.weights)})")
        return EventTriggered(name=self.name, sigma=self.sigma,
                              weights=None if self.weights is None else tuple(self.weights))


class PeriodicTrigger(Strict):
    name: str
    kind: Literal["periodic"]
    period: Pos

    def build(self, model, sdebb, dt):
        return Periodic(name=self.name, period=self.period)


#: the shipped kinds: (family, schema, block, description); the tag is each schema's Literal, and
#: vnsim.config.scenario builds its unions from the registry when it validates
SHIPPED = (
    ("model", AlphaLVehicle, AlphaL, "reduced α–L model of the leader–follower pair, state (L, α)"),
    ("model", UnicyclesVehicle, TwoUnicycles, "two unicycles (leader and follower poses), α–L controller"),
    ("model", LinearVehicle, Linear, "linear plant dx/dt = Ax − BKx̂ + w (every state transmitted)"),
    ("model", PlatoonVehicle, Platoon, "N-vehicle platoon, Ploeg's CACC, one V2V link per follower (u_{i−1})"),
    ("channel", GEChannel, GilbertElliott, "the paper's state-dependent Gilbert–Elliott channel (bursty fading)"),
    ("channel", OutageChannel, IIDOutage, "memoryless: packets i.i.d., lost with the outage probability ϖ(x)"),
    ("channel", IdealChannel, Ideal, "every packet received at every transmission"),
    ("trigger", SelfTrigger, SelfTriggered, "self-triggered, interval (TI) of Theorem 1 with G = sdebb | markov"),
    ("trigger", EventTrigger, EventTriggered, "event-triggered, |e| > σ|x̄| checked on the dt grid"),
    ("trigger", PeriodicTrigger, Periodic, "transmit every period seconds from t = 0"),
    ("trigger", PolicyTriggerConfig, Policy, "learned rule (linear or MLP) over what the encoder knows, on the dt grid"),
)


def register_shipped() -> None:
    """Register the shipped kinds in :mod:`vnsim.registry` (vnsim's own entry point of ``vnsim.blocks``).

    The registry calls it before any plugin, at its first read, so that no plugin can take a
    shipped tag; registering the same kinds again is a no-op.
    """
    for family, schema, block, what in SHIPPED:
        registry.register(family, schema, block, what)

#: Units of the keys of the model, channel and trigger tables (``vnsim scenarios --kinds``); a key not
#: listed has no unit (a count, a gain without dimension, a choice). Angles are degrees at this edge.
KEY_UNITS = {
    "L0": "m", "Ld": "m", "alpha0_deg": "deg", "alphad_deg": "deg", "K_L": "1/s", "K_alpha": "1/s",
    "leader_speed_gain": "1/s", "leader_turn_gain": "1/s", "L_min": "m", "d": "m", "distance0": "m",
    "disturbance": "state unit/s", "slot": "s", "period": "s", "T_floor": "s", "L_e": "1/s",
    "h": "s", "kp": "1/s²", "kd": "1/s", "tau": "s", "standstill": "m", "u_min": "m/s²", "u_max": "m/s²",
    "drive_bound": "m/s³", "car_length": "m", "fallback": "m/s²", "threshold": "", "nu": "",
}


def key_doc(schema, key: str) -> str:
    """``key (unit) = default`` of one key of a kind's table: ``required`` without a default, ``auto``
    where the default is computed from the other keys (the README's scenario reference says how)."""
    from pydantic_core import PydanticUndefined

    f = schema.model_fields[key]
    unit = KEY_UNITS.get(key, "")
    name = f"{key} ({unit})" if unit else key
    if f.default is PydanticUndefined and f.default_factory is None:
        return f"{name}: required"
    default = f.default_factory() if f.default is PydanticUndefined else f.default
    if isinstance(default, BaseModel):
        return f"{name}: a table"
    return f"{name} = {'auto' if default is None else repr(default)}"

