"""Scenario files: TOML → validated, typed config → :class:`vnsim.scenario.Scenario` (docs/semantics.md#user-contract).

Unknown keys, wrong types and out-of-range values are errors; each becomes one
line naming the key and what is allowed (:class:`ConfigError`). Angles are
given in degrees at this edge (keys ending ``_deg``) and radians inside.
"""

from __future__ import annotations

import difflib
import math
import os
import re
import tomllib
import typing
from pathlib import Path
from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from vnsim import registry
from vnsim.channel import SDEBB, GilbertElliott, Ideal, IIDOutage
from vnsim.codec import BoxQuantizer
from vnsim.dynamics import AlphaL, Linear, TwoUnicycles
from vnsim.dynamics.platoon import Platoon
from vnsim.metrics import StabilitySpec
from vnsim.scenario import Scenario
from vnsim.triggers import EventTriggered, Periodic, SelfTriggered
from vnsim.triggers.policy import Policy, PolicyTriggerConfig


class ConfigError(ValueError):
    """A scenario file that cannot be used; the message names the key."""


def did_you_mean(word, choices) -> str:
    """``"; did you mean 'x'?"`` for the choice closest to a mistyped ``word`` (difflib), else ``""``."""
    by_lower = {str(c).lower(): str(c) for c in choices}  # case-insensitive: 'Et' finds 'ET'
    w = str(word).lower()
    # a long common start first ('alphad' is 'alphad_deg', not 'K_alpha'), then difflib's ratio
    lead = lambda c: len(os.path.commonprefix([w, c]))  # noqa: E731
    best = max(by_lower, key=lead, default=None)
    if best is not None and lead(best) >= max(3, 0.6 * len(w)):
        return f"; did you mean {by_lower[best]!r}?"
    close = difflib.get_close_matches(w, list(by_lower), n=1, cutoff=0.6)
    return f"; did you mean {by_lower[close[0]]!r}?" if close else ""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


Finite = Annotated[float, Field(allow_inf_nan=False)]
Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]
#: The grid is stored per step (envelopes, sample paths): refuse absurd lengths early.
MAX_STEPS = 10**8
#: Paths per trigger: 1e9 is days of compute on a cluster; more is a typo (e.g. ``--runs 10**30``).
MAX_RUNS = 10**9
#: Bounds on any input document (scenario and sweep files, dicts given to the API), README
#: "Limits": bytes of a file, levels of nesting (tables and arrays), entries of one array,
#: entries of ``[stability] tau`` and ``eps`` (each is a column of every summary).
MAX_FILE_BYTES = 1 << 20
MAX_DEPTH = 32
MAX_ARRAY = 10_000
MAX_STAB_POINTS = 1000


def check_limits(doc, source: str = "<scenario>") -> None:
    """Refuse a document nested deeper than :data:`MAX_DEPTH` or with an array longer than
    :data:`MAX_ARRAY` (:class:`ConfigError`, one line naming where); walks without recursion."""
    stack = [(doc, "", 0)]
    while stack:
        v, where, depth = stack.pop()
        if isinstance(v, dict):
            items = [(f"{where}.{k}" if where else str(k), x) for k, x in v.items()]
        elif isinstance(v, (list, tuple)):
            if len(v) > MAX_ARRAY:
                raise ConfigError(f"{source}: {where or '(top level)'}: {len(v)} entries; "
                                  f"at most {MAX_ARRAY} allowed")
            items = [(f"{where}[{i}]", x) for i, x in enumerate(v)]
        else:
            continue
        if depth >= MAX_DEPTH:
            raise ConfigError(f"{source}: {where or '(top level)'}: nested deeper than {MAX_DEPTH} levels "
                              f"(tables and arrays); at most {MAX_DEPTH} allowed")
        stack.extend((x, w, depth + 1) for w, x in items)


def parse_toml_text(path, read) -> dict:
    """``tomllib`` on the text ``read()`` gives, within the limits (file size, nesting, array length).

    ``read`` is called only when the file at ``path`` is at most :data:`MAX_FILE_BYTES`; every
    problem is one :class:`ConfigError` line (``RecursionError`` of a deep file included).
    """
    try:
        size = os.stat(path).st_size
    except OSError:
        size = 0  # read() reports it
    if size > MAX_FILE_BYTES:
        raise ConfigError(f"{path}: {size} bytes; a scenario or sweep file may have at most "
                          f"{MAX_FILE_BYTES} bytes")
    text = read()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{path}: nested deeper than {MAX_DEPTH} levels (tables and arrays); "
                          f"at most {MAX_DEPTH} allowed") from None
    check_limits(data, str(path))
    return data


class ScenarioSection(_Strict):
    name: str = "scenario"
    description: str = ""
    horizon: Pos = 10.0
    dt: Pos = 0.001
    runs: Annotated[int, Field(ge=1, le=MAX_RUNS)] = 100
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 0
    lost_link_s: NonNeg = 1.0
    sample_paths: Annotated[int, Field(ge=0, le=1000)] = 5

    @model_validator(mode="after")
    def _grid(self):
        n = self.horizon / self.dt
        if n > MAX_STEPS:
            raise ValueError(f"horizon / dt = {n:.3g} steps; at most {MAX_STEPS:.0e} allowed")
        if round(n) < 1:
            raise ValueError(f"horizon ({self.horizon}) must be at least one dt ({self.dt})")
        if abs(n - round(n)) > 1e-6 * max(1.0, n):
            raise ValueError(f"horizon ({self.horizon}) must be a whole number of dt ({self.dt})")
        return self


class _AlphaLKeys(_Strict):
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


class LinearVehicle(_Strict):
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


class LeaderProfile(_Strict):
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


class PlatoonVehicle(_Strict):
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


class DeepFade(_Strict):
    start: NonNeg
    duration: Pos


class _ChannelKeys(_Strict):
    power: Pos = 8.0
    packets: Annotated[int, Field(ge=1, le=30)] = 4
    received: Literal["prefix", "count"] = "prefix"
    slot: Union[Pos, Literal["none"]] = 0.001
    deep_fade: list[DeepFade] = []

    def _kw(self):
        return dict(power=self.power, packets=self.packets, received=self.received,
                    slot=None if self.slot == "none" else self.slot,
                    fades=tuple((f.start, f.duration) for f in self.deep_fade))


class GEChannel(_ChannelKeys):
    model: Literal["gilbert-elliott"]

    def build(self):
        return GilbertElliott(**self._kw())


class OutageChannel(_ChannelKeys):
    model: Literal["iid-outage"]
    threshold: Pos = 0.1
    nu: Annotated[float, Field(ge=2, le=4, allow_inf_nan=False)] = 2.0

    def build(self):
        return IIDOutage(**self._kw(), threshold=self.threshold, nu=self.nu)


class IdealChannel(_ChannelKeys):
    model: Literal["ideal"]

    def build(self):
        return Ideal(**self._kw())


class QuantizerSection(_Strict):
    U0: Pos | None = None  # None: the model's default_U0 (α–L: π/2, the antenna half-range)
    U_min: Pos = 1e-9
    on_saturation: Literal["count", "zoom-out"] = "count"
    zoom_factor: Annotated[float, Field(gt=1, le=1000, allow_inf_nan=False)] = 2.0
    bound: Literal["none", "antenna"] = "none"  # docs/decisions.md#antenna-bound; why it is sound: BoxQuantizer's Notes


class SDEBBSection(_Strict):
    h_gain: Pos = 0.8
    h_decay: Pos = 0.25
    gamma_gain: Pos = 8.0


class StabilitySection(_Strict):
    """``[stability]``: settings of the E1/E2/P1/P2 estimates (:class:`vnsim.metrics.StabilitySpec`)."""

    step: Pos | None = None
    tau: Annotated[list[NonNeg], Field(min_length=1, max_length=MAX_STAB_POINTS)] | None = None
    eps: Annotated[list[Pos], Field(min_length=1, max_length=MAX_STAB_POINTS)] = [0.05, 0.1, 0.5]
    delta: NonNeg = 0.0
    weights: Annotated[list[NonNeg], Field(min_length=1)] | None = None

    def build(self, model, horizon: float, dt: float) -> StabilitySpec:
        """The spec, checked against the scenario's grid and the model's outputs (``ConfigError`` names the key)."""
        try:
            spec = StabilitySpec(step=self.step, tau=self.tau, eps=tuple(self.eps), delta=self.delta,
                                 weights=self.weights)
            spec.resolve(horizon, dt, model.output_names)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        return spec


class SelfTrigger(_Strict):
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


class EventTrigger(_Strict):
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


class PeriodicTrigger(_Strict):
    name: str
    kind: Literal["periodic"]
    period: Pos

    def build(self, model, sdebb, dt):
        return Periodic(name=self.name, period=self.period)


# the shipped kinds (vnsim.registry): the tag is each schema's Literal; the unions below read the registry
for _family, _schema, _block, _what in (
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
):
    registry.register(_family, _schema, _block, _what)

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


Vehicle = registry.union("model")
ChannelCfg = registry.union("channel")
TriggerCfg = registry.union("trigger")


class ScenarioConfig(_Strict):
    """The whole scenario file."""

    scenario: ScenarioSection = ScenarioSection()
    vehicle: Vehicle
    channel: ChannelCfg
    quantizer: QuantizerSection = QuantizerSection()
    sdebb: SDEBBSection = SDEBBSection()
    stability: StabilitySection = StabilitySection()
    trigger: Annotated[list[TriggerCfg], Field(min_length=1)]

    @model_validator(mode="after")
    def _names(self):
        names = [t.name for t in self.trigger]
        for i, name in enumerate(names):
            if not name.strip():  # names key summary.json and label every table and figure
                raise ValueError(f"trigger[{i}].name: must not be empty")
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"trigger.name: names must be unique; repeated: {sorted(dup)}")
        for i, t in enumerate(self.trigger):
            if isinstance(t, SelfTrigger) and t.T_floor is not None and t.T_floor < self.scenario.dt:
                raise ValueError(f"trigger[{i}].T_floor: must be >= scenario.dt ({self.scenario.dt}), got {t.T_floor}")
            if isinstance(t, PeriodicTrigger) and t.period < self.scenario.dt:
                # a period below float resolution of t would never advance the clock
                raise ValueError(f"trigger[{i}].period: must be >= scenario.dt ({self.scenario.dt}), got {t.period}")
        return self

    @model_validator(mode="after")
    def _buildable(self):
        # what only the built blocks tell (matrix shapes, certified bounds, the initial box) is
        # checked while validating, so its message carries the file name like every other one
        self.build()
        return self

    def _initial_box(self, model) -> float:
        """``U(0)``: ``[quantizer] U0`` or the model's default; the box must hold ``x(0)`` and respect ``U_min``."""
        qs = self.quantizer
        U0 = qs.U0 if qs.U0 is not None else model.default_U0()
        given = "" if qs.U0 is not None else f" (the {self.vehicle.model!r} model's default)"
        need = model.initial_error()
        if U0 < qs.U_min:
            raise ConfigError(f"quantizer.U0: {U0:.6g}{given} is below quantizer.U_min = {qs.U_min:.6g}; "
                              "U_min is the floor U never shrinks below, so U0 >= U_min")
        if need > U0:
            raise ConfigError(f"quantizer.U0: the initial box x̂(0) ± {U0:.6g}{given} does not contain x(0) "
                              f"(|y(x(0)) − x̂(0)|∞ = {need!r}), so the first transmission saturates; "
                              f"the smallest U0 that works is {max(need, qs.U_min)!r}")
        return float(U0)

    def likely_mistakes(self) -> list[str]:
        """Valid settings that are almost surely not meant: one line each, naming the key (shown as warnings).

        README, scenario reference: which mistakes are errors and which warnings.
        """
        h = self.scenario.horizon
        out = []
        for i, f in enumerate(self.channel.deep_fade):
            if f.start >= h:
                out.append(f"channel.deep_fade[{i}].start: {f.start} s is not before the horizon ({h} s); "
                           "the fade has no effect")
        for i, t in enumerate(self.trigger):
            if isinstance(t, PeriodicTrigger) and t.period >= h:
                out.append(f"trigger[{i}].period: {t.period} s is not shorter than the horizon ({h} s); "
                           f"{t.name!r} transmits only at t = 0")
            if isinstance(t, SelfTrigger) and t.T_floor is not None and t.T_floor >= h:
                out.append(f"trigger[{i}].T_floor: {t.T_floor} s is not shorter than the horizon ({h} s); "
                           f"{t.name!r} transmits only at t = 0")
        if isinstance(self.vehicle, PlatoonVehicle) and (msg := self.vehicle.build().leader_warning(h, self.scenario.dt)):
            out.append(msg)  # accepted, with what the clipped leader does instead
        if "zoom_factor" in self.quantizer.model_fields_set and self.quantizer.on_saturation != "zoom-out":
            out.append("quantizer.zoom_factor: has no effect unless quantizer.on_saturation = \"zoom-out\"")
        return out

    def build(self, runs: int | None = None) -> Scenario:
        """The :class:`Scenario` of this config (``runs`` overrides ``[scenario] runs``)."""
        s = self.scenario
        if runs is not None and not 1 <= runs <= MAX_RUNS:
            raise ConfigError(f"runs: must be in 1..{MAX_RUNS:.0e}, got {runs}")
        model = self.vehicle.build()
        bad = {k: v for k, v in vars(model.error_bound()).items() if not math.isfinite(v)}
        if bad:  # the box growth (Prop. 2) and (TI) use these constants
            raise ConfigError(f"vehicle: the certified error bound is not finite ({bad}); the gains or the "
                              "disturbance are too large")
        ch = self.channel.build()
        sd = SDEBB(power=ch.power, packets=ch.packets, h_gain=self.sdebb.h_gain,
                   h_decay=self.sdebb.h_decay, gamma_gain=self.sdebb.gamma_gain)
        q = BoxQuantizer(packets=ch.packets, U0=self._initial_box(model), U_min=self.quantizer.U_min,
                         on_saturation=self.quantizer.on_saturation, zoom_factor=self.quantizer.zoom_factor,
                         bound=self.quantizer.bound)
        if q.bound == "antenna" and not (ch.directional and tuple(model.tx_names) == ("alpha",)):
            # a reception says α is in (−π/2, π/2) only when the antenna limits reception and α is sent
            raise ConfigError("quantizer.bound: 'antenna' needs a directional channel and a model that transmits "
                              f"alpha; got channel {self.channel.model!r}, model {self.vehicle.model!r}")
        triggers = []
        for i, t in enumerate(self.trigger):
            try:
                triggers.append(t.build(model, sd, s.dt))
            except ValueError as exc:  # a constant resolved from the model is unusable
                raise ConfigError(f"trigger[{i}].{exc}") from None
        triggers = tuple(triggers)
        return Scenario(name=s.name, model=model, channel=ch, quantizer=q, triggers=triggers,
                        horizon=s.horizon, dt=s.dt, runs=runs if runs is not None else s.runs,
                        seed=s.seed, lost_link_s=s.lost_link_s, sample_paths=s.sample_paths,
                        stability=self.stability.build(model, s.horizon, s.dt), config=self)


def _loc(loc) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part in registry.all_tags() or part.startswith(("function-", "constrained-", "literal[")) or part in ("float", "int"):
            continue
        else:
            out += ("." if out else "") + part
    return out or "(top level)"


def _models_in(annotation) -> list:
    """Every pydantic model inside a field's annotation (through unions, lists, ``Annotated``)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [m for a in typing.get_args(annotation) for m in _models_in(a)]


def _keys_at(loc) -> list[str]:
    """The keys the table at ``loc`` (a pydantic error location, tags included) accepts."""
    models: list = [ScenarioConfig]
    for part in loc:
        if isinstance(part, int):
            continue
        tagged = [m for m in models if any(typing.get_origin(f.annotation) is Literal
                                           and part in typing.get_args(f.annotation)
                                           for f in m.model_fields.values())]
        if tagged and part in registry.all_tags():
            models = tagged
            continue
        models = [x for m in models if part in m.model_fields for x in _models_in(m.model_fields[part].annotation)]
    return sorted({k for m in models for k in m.model_fields})


def _key_line(text: str | None, key: str) -> int | None:
    """The line (1-based) of the TOML text where the dotted ``key`` is set, if it can be found.

    tomllib keeps no positions, so the line is found in the text: a line ``leaf = ...`` under a
    header of the key's table (a key's own table header ``[leaf]`` for a table), else the first
    ``leaf = ...`` anywhere.
    """
    if not text:
        return None
    parts = [p for p in re.split(r"\.|\[\d+\]", key) if p]
    if not parts:
        return None
    leaf, table = parts[-1], parts[0] if len(parts) > 1 else None
    assign = re.compile(rf"""^\s*(["']?){re.escape(leaf)}\1\s*=""")
    header = re.compile(r"^\s*\[\[?\s*([^\]]+?)\s*\]\]?")
    current, first = None, None
    for n, line in enumerate(text.splitlines(), 1):
        h = header.match(line)
        if h:
            current = h.group(1).split(".")
            if table is None and current[-1] == leaf:
                return n
            continue
        if assign.match(line):
            if table is None or (current and current[0] == table):
                return n
            first = first or n
    return first


def format_validation_error(exc: ValidationError, text: str | None = None) -> str:
    """One line per problem: ``key: what is wrong (got VALUE)``; with the file's ``text``, its line."""
    by_key: dict[str, list[str]] = {}
    for err in exc.errors():
        key = _loc(err["loc"])
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            leaf = err["loc"][-1]
            msg = "unknown key" + did_you_mean(leaf, _keys_at(err["loc"][:-1]))
            line = _key_line(text, key)
            if line is not None:
                msg += f" (line {line})"
        elif err["type"] == "union_tag_invalid":
            bad = err['input'].get(err['ctx']['discriminator'].strip(chr(39)), '?')
            family = registry.family_of_table(key.split("[")[0].split(".")[0])
            msg = (f"unknown value {bad!r}; allowed: {err['ctx']['expected_tags']}"
                   + (did_you_mean(bad, registry.tags(family)) if family else ""))
        elif err["type"] == "union_tag_not_found":
            tag = err["ctx"]["discriminator"].strip("'")
            family = registry.family_of_table(key.split("[")[0].split(".")[0])
            allowed = ", ".join(map(repr, registry.tags(family))) if family else "?"
            msg = f"missing key {key}.{tag} (allowed: {allowed})"
        got = err.get("input")
        show = "" if err["type"] in ("extra_forbidden", "missing", "union_tag_invalid") or isinstance(got, dict) else f" (got {got!r})"
        msgs = by_key.setdefault(key, [])
        if msg + show not in msgs:
            msgs.append(msg + show)
    # a union (e.g. slot = number | "none") reports one message per branch: join them with "or"
    # a whole-file check names its own key in its message ("trigger[1].T_floor: ...")
    return "; ".join(" or ".join(v) if k == "(top level)" else f"{k}: {' or '.join(v)}"
                     for k, v in by_key.items())


def parse_config(data: dict, source: str = "<scenario>", text: str | None = None) -> ScenarioConfig:
    """Validate a parsed TOML document within :func:`check_limits` (``text``: the file's text, so an
    unknown key gets its line)."""
    check_limits(data, source)
    try:
        return ScenarioConfig.model_validate(data, context={"source": source})  # relative policy files
    except ValidationError as exc:
        raise ConfigError(f"{source}: {format_validation_error(exc, text)}") from None


def read_config(path: str | Path) -> ScenarioConfig:
    """Read and validate a scenario file; every problem raises :class:`ConfigError`."""
    data, text = read_toml(path, with_text=True)
    return parse_config(data, str(Path(path)), text)


def bundled_names() -> list[str]:
    """The names of the bundled scenarios (``paper/states``), as ``vnsim run`` accepts them."""
    return [str(p.relative_to(bundled_dir()).with_suffix("")) for p in bundled_scenarios()]


def read_toml(path: str | Path, with_text: bool = False):
    """The parsed TOML document of a scenario file, not yet validated (:class:`ConfigError` if unreadable).

    With ``with_text``, ``(document, text)``. A name that is neither a file nor a bundled
    scenario gets the closest bundled name (difflib) and a pointer to ``vnsim scenarios``.
    """
    path = Path(path)
    box: dict = {}

    def read():
        try:
            box["text"] = path.read_text(encoding="utf-8-sig")  # a byte-order mark (Windows editors) is not TOML
        except FileNotFoundError:
            hint = did_you_mean(str(path).removesuffix(".toml"), bundled_names())
            raise ConfigError(f"cannot read scenario file {str(path)!r}: no such file, and no bundled scenario of "
                              f"that name{hint} ('vnsim scenarios' lists the bundled names)") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"cannot read scenario file {str(path)!r}: "
                              f"{exc.strerror if isinstance(exc, OSError) else exc}") from None
        return box["text"]

    data = parse_toml_text(path, read)  # within the limits: file size, nesting, array lengths
    return (data, box.get("text")) if with_text else data


def load_scenario(path: str | Path, runs: int | None = None) -> Scenario:
    """Read a scenario file and build its :class:`Scenario`."""
    return read_config(path).build(runs=runs)


def bundled_dir() -> Path:
    """Folder of the bundled scenarios: inside the installed wheel, or ``scenarios/`` of a source checkout."""
    installed = Path(__file__).resolve().parent / "_bundled_scenarios"
    if installed.is_dir():
        return installed
    return Path(__file__).resolve().parents[2] / "scenarios"


def bundled_scenarios() -> list[Path]:
    """Every bundled scenario file, sorted."""
    return sorted(bundled_dir().rglob("*.toml"))


def resolve_scenario(arg: str | Path) -> Path:
    """A path as given if it exists, else a bundled scenario by name (``paper/states`` or ``paper/states.toml``)."""
    p = Path(arg)
    if p.exists():
        return p
    name = str(arg).removesuffix(".toml")
    cand = bundled_dir() / f"{name}.toml"
    if cand.exists():
        return cand
    return p  # reading it gives the clear "cannot read" error
