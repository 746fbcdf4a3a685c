"""Scenario files: TOML → validated config → :class:`vnsim.scenario.Scenario` (docs/semantics.md#user-contract).

Unknown keys, wrong types and out-of-range values are errors; each becomes one
line naming the key and what is allowed (:class:`ConfigError`). Angles are
given in degrees at this edge (keys ending ``_deg``) and radians inside.

The package, by concern (every name is importable from ``vnsim.config``):

* :mod:`~vnsim.config.primitives` — :class:`Strict` (a table), finite numbers, the size limits;
* :mod:`~vnsim.config.errors` — :class:`ConfigError` and the one-line messages;
* :mod:`~vnsim.config.files` — reading TOML within the limits, the bundled scenarios;
* :mod:`~vnsim.config.kinds` — the schemas of the shipped models, channels and triggers,
  registered in :mod:`vnsim.registry`;
* :mod:`~vnsim.config.scenario` — :class:`ScenarioConfig`, validated against the kinds
  registered when it validates, and its build.
"""

from vnsim.config.errors import ConfigError, did_you_mean, format_validation_error
from vnsim.config.files import (bundled_dir, bundled_names, bundled_scenarios, check_limits, parse_toml_text,
                                read_toml, resolve_scenario)
from vnsim.config.kinds import (KEY_UNITS, AlphaLVehicle, ChannelKeys, DeepFade, EventTrigger, GEChannel,
                                IdealChannel, LeaderProfile, LinearVehicle, OutageChannel, PeriodicTrigger,
                                PlatoonVehicle, SelfTrigger, UnicyclesVehicle, key_doc)
from vnsim.config.primitives import (MAX_ARRAY, MAX_DEPTH, MAX_FILE_BYTES, MAX_RUNS, MAX_STAB_POINTS, MAX_STEPS,
                                     Finite, NonNeg, Pos, Strict)
from vnsim.config.scenario import (QuantizerSection, ScenarioConfig, ScenarioSection, SDEBBSection,
                                   StabilitySection, parse_config, read_config, recorded_config, scenario_model)

#: The former private name, kept for code not yet moved to :class:`Strict` (``experiments/sweep.py``).
_Strict = Strict

__all__ = ["KEY_UNITS", "MAX_ARRAY", "MAX_DEPTH", "MAX_FILE_BYTES", "MAX_RUNS", "MAX_STAB_POINTS",
           "MAX_STEPS", "AlphaLVehicle", "ChannelKeys", "ConfigError", "DeepFade", "EventTrigger", "Finite",
           "GEChannel", "IdealChannel", "LeaderProfile", "LinearVehicle", "NonNeg", "OutageChannel",
           "PeriodicTrigger", "PlatoonVehicle", "Pos", "QuantizerSection", "SDEBBSection", "ScenarioConfig",
           "ScenarioSection", "SelfTrigger", "StabilitySection", "Strict", "UnicyclesVehicle",
           "bundled_dir", "bundled_names", "bundled_scenarios", "check_limits", "did_you_mean",
           "format_validation_error", "key_doc", "parse_config", "parse_toml_text",
           "read_config", "read_toml", "recorded_config", "resolve_scenario", "scenario_model"]
