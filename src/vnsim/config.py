"""Scenario files: TOML → validated, typed config → :class:`vnsim.scenario.Scenario` (SPEC 9).

Unknown keys, wrong types and out-of-range values are errors; each becomes one
line naming the key and what is allowed (:class:`ConfigError`). Angles are
given in degrees at this edge (keys ending ``_deg``) and radians inside.
"""

from __future__ import annotations

import math
import os
import tomllib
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


class ConfigError(ValueError):
    """A scenario file that cannot be used; the message names the key."""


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
    """``model = "platoon"``: N vehicles with Ploeg's CACC, one link per follower (issue 12)."""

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
    bound: Literal["none", "antenna"] = "none"  # SPEC 8.8; why it is sound: BoxQuantizer's Notes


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

    def build(self, model, sdebb, dt):
        return EventTriggered(name=self.name, sigma=self.sigma)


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
):
    registry.register(_family, _schema, _block, _what)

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


def format_validation_error(exc: ValidationError) -> str:
    """One line per problem: ``key: what is wrong (got VALUE)``."""
    by_key: dict[str, list[str]] = {}
    for err in exc.errors():
        key = _loc(err["loc"])
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            msg = "unknown key"
        elif err["type"] == "union_tag_invalid":
            msg = f"unknown value {err['input'].get(err['ctx']['discriminator'].strip(chr(39)), '?')!r}; allowed: {err['ctx']['expected_tags']}"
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


def parse_config(data: dict, source: str = "<scenario>") -> ScenarioConfig:
    """Validate a parsed TOML document (within :func:`check_limits`)."""
    check_limits(data, source)
    try:
        return ScenarioConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(f"{source}: {format_validation_error(exc)}") from None


def read_config(path: str | Path) -> ScenarioConfig:
    """Read and validate a scenario file; every problem raises :class:`ConfigError`."""
    return parse_config(read_toml(path), str(Path(path)))


def read_toml(path: str | Path) -> dict:
    """The parsed TOML document of a scenario file, not yet validated (:class:`ConfigError` if unreadable)."""
    path = Path(path)

    def read():
        try:
            return path.read_text(encoding="utf-8-sig")  # a byte-order mark (Windows editors) is not TOML
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"cannot read scenario file {str(path)!r}: "
                              f"{exc.strerror if isinstance(exc, OSError) else exc}") from None

    return parse_toml_text(path, read)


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
