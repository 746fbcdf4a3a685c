"""The whole scenario file: its tables, the validation against the registered kinds, the build."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, Field, ValidationError, create_model, model_validator

from vnsim import registry
from vnsim.channel import SDEBB
from vnsim.codec import BoxQuantizer
from vnsim.config.errors import ConfigError, format_validation_error
from vnsim.config.hints import bounded
from vnsim.config.files import check_limits, read_toml
from vnsim.config.kinds import PeriodicTrigger, PlatoonVehicle, SelfTrigger
from vnsim.config.primitives import MAX_RUNS, MAX_STAB_POINTS, MAX_STEPS, NonNeg, Pos, Strict
from vnsim.metrics import StabilitySpec
from vnsim.scenario import Scenario


class ScenarioSection(Strict):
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



class QuantizerSection(Strict):
    U0: Pos | None = None  # None: the model's default_U0 (α–L: π/2, the antenna half-range)
    U_min: Pos = 1e-9
    on_saturation: Literal["count", "zoom-out"] = "count"
    zoom_factor: Annotated[float, Field(gt=1, le=1000, allow_inf_nan=False)] = 2.0
    bound: Literal["none", "antenna"] = "none"  # docs/decisions.md#antenna-bound; why it is sound: BoxQuantizer's Notes


class SDEBBSection(Strict):
    h_gain: Pos = 0.8
    h_decay: Pos = 0.25
    gamma_gain: Pos = 8.0


class StabilitySection(Strict):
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



class ScenarioConfig(Strict):
    """The whole scenario file.

    ``vehicle``, ``channel`` and each ``trigger`` are one of the kinds registered in
    :mod:`vnsim.registry` *when the file is validated*: :meth:`model_validate` (and
    :func:`parse_config`) validate with :func:`scenario_model`, a subclass whose fields are
    the registry's discriminated unions at that moment, so a kind registered after this
    module was imported (a plugin, ``vnsim.register_model``) is accepted. Build a config with
    :meth:`model_validate` (or :func:`parse_config`); calling the class directly is refused.
    """

    scenario: ScenarioSection = ScenarioSection()
    vehicle: BaseModel  # one registered model's schema (the field of scenario_model())
    channel: BaseModel  # one registered channel's schema
    quantizer: QuantizerSection = QuantizerSection()
    sdebb: SDEBBSection = SDEBBSection()
    stability: StabilitySection = StabilitySection()
    trigger: list[BaseModel]  # registered triggers' schemas, at least one

    @classmethod
    def model_validate(cls, obj, **kwargs):
        if cls is ScenarioConfig:
            return scenario_model().model_validate(obj, **kwargs)
        return super().model_validate(obj, **kwargs)

    @model_validator(mode="before")
    @classmethod
    def _registered_spelling(cls, data):
        if cls is ScenarioConfig:
            raise TypeError("build a ScenarioConfig with ScenarioConfig.model_validate(dict) or "
                            "vnsim.config.parse_config (its kinds are read from the registry then)")
        if not isinstance(data, dict):
            return data
        # a kind's tag in either spelling of its version ("x" is "x-v0") becomes the tag as registered, so
        # that the discriminated union (exact tags) takes it and the config records one spelling
        data = dict(data)
        for family, (table, key) in registry.FAMILIES.items():
            value = data.get(table)
            if isinstance(value, dict):
                data[table] = _respell(family, key, value)
            elif isinstance(value, list):
                data[table] = [_respell(family, key, v) if isinstance(v, dict) else v for v in value]
        return data

    def __reduce__(self):
        # the validating class is built at run time (scenario_model), so pickle by value: the keys that
        # were set (model_fields_set: likely_mistakes reads it), validated again on loading
        return (_from_dump, (self.model_dump(exclude_unset=True),))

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



#: the ``[scenario]`` keys that are plain fields of :class:`Scenario` (same name, same value)
_SETTINGS = ("name", "horizon", "dt", "runs", "seed", "lost_link_s", "sample_paths")


def recorded_config(scn: Scenario) -> ScenarioConfig | None:
    """The config of the scenario ``scn`` as it is now: what its manifest records (docs/decisions.md).

    ``scn.config`` is the config ``scn`` was built from; :func:`dataclasses.replace` carries it to a
    changed copy. So the ``[scenario]`` settings (``name``, ``horizon``, ``dt``, ``runs``, ``seed``,
    ``lost_link_s``, ``sample_paths``) are taken from ``scn``'s fields, and the config so made is
    built again: its blocks must be ``scn``'s. A model, channel, quantizer, trigger or stability
    spec replaced by hand has no config that builds it, and is refused rather than recorded
    wrongly. ``None`` for a scenario built in code (no config).

    Raises
    ------
    ConfigError
        the settings taken from ``scn`` are not valid, or its blocks are not what its config builds
        (the message names them and says how to change them instead: ``load_scenario(overrides=)``).
    """
    cfg = scn.config
    if cfg is None:
        return None
    data = cfg.model_dump()
    data["scenario"] = {**data["scenario"], **{k: getattr(scn, k) for k in _SETTINGS}}
    cfg = parse_config(data, f"scenario {scn.name!r}")
    built = cfg.build()
    changed = [f.name for f in dataclasses.fields(Scenario)
               if f.compare and getattr(built, f.name) != getattr(scn, f.name)]
    if changed:
        verb = "is" if len(changed) == 1 else "are"
        raise ConfigError(f"scenario {scn.name!r}: its {' and '.join(changed)} {verb} not what its config "
                          "builds (a block replaced with dataclasses.replace, or a setting such as dt that "
                          "the blocks depend on), so no config records it; change it through the config "
                          "instead: "
                          "vnsim.load_scenario(..., overrides={'vehicle.KEY': value})")
    return cfg


def _respell(family: str, key: str, table: dict) -> dict:
    kind = registry.resolve(family, table.get(key))
    return {**table, key: kind.tag} if kind is not None and kind.tag != table[key] else table


def _from_dump(data: dict) -> "ScenarioConfig":
    return ScenarioConfig.model_validate(data)


#: generation of the registry -> the scenario schema with the unions of that moment
_BY_GENERATION: dict[int, type] = {}


def scenario_model() -> type[ScenarioConfig]:
    """The scenario schema for the kinds registered now: :class:`ScenarioConfig` with ``vehicle``,
    ``channel`` and ``trigger`` typed by the registry's discriminated unions (built again only when
    the registry has changed; loads the entry-point plugins first, once)."""
    gen = registry.generation()
    model = _BY_GENERATION.get(gen)
    if model is None:
        model = create_model(
            "ScenarioConfig", __base__=ScenarioConfig, __module__=__name__,
            __doc__=ScenarioConfig.__doc__,
            vehicle=(registry.union("model"), ...), channel=(registry.union("channel"), ...),
            trigger=(Annotated[list[registry.union("trigger")], Field(min_length=1)], ...))
        _BY_GENERATION.clear()
        _BY_GENERATION[gen] = model
    return model


def parse_config(data: dict, source: str = "<scenario>", text: str | None = None) -> ScenarioConfig:
    """Validate a parsed TOML document within :func:`check_limits` (``text``: the file's text, so an
    unknown key gets its line)."""
    check_limits(data, source)
    try:
        return ScenarioConfig.model_validate(data, context={"source": source})  # relative policy files
    except ValidationError as exc:
        # bounded: a file of thousands of unknown keys gets a short message at once (hints.py)
        raise ConfigError(f"{source}: {format_validation_error(bounded(exc), scenario_model(), text)}") from None


def read_config(path: str | Path) -> ScenarioConfig:
    """Read and validate a scenario file; every problem raises :class:`ConfigError`."""
    data, text = read_toml(path, with_text=True)
    return parse_config(data, str(Path(path)), text)


