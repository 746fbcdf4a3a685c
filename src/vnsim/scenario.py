"""A resolved scenario: the blocks wired together, plus the simulation settings.

:mod:`vnsim.config` builds it from a TOML file; code can build it directly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from vnsim.channel.base import Channel
from vnsim.codec.quantizer import BoxQuantizer
from vnsim.dynamics.base import VehicleModel
from vnsim.metrics import StabilitySpec


@dataclass(frozen=True)
class Scenario:
    """Everything one ``vnsim run`` simulates.

    Parameters
    ----------
    name : label
    model, channel, quantizer : the blocks
    triggers : tuple of trigger blocks, each run on the same scenario and draws
    horizon : simulated time (s); dt : RK4 step and event-check grid (s)
    runs : number of sample paths; seed : root of every random draw
    lost_link_s : a path fails after this long with ``|α| >= π/2`` (s)
    sample_paths : how many paths (the first indices) keep full trajectories
    stability : what the stochastic-stability estimates measure (:class:`vnsim.metrics.StabilitySpec`)
    config : the validated :class:`vnsim.config.ScenarioConfig` it was built from, if any.
        :func:`dataclasses.replace` carries it to the changed copy unchanged, so the manifest
        records :func:`vnsim.config.recorded_config` of the scenario instead: the settings from
        its fields, its blocks checked against what the config builds
        (docs/decisions.md#the-manifest-records-the-scenario-that-ran)
    """

    name: str
    model: VehicleModel
    channel: Channel
    quantizer: BoxQuantizer
    triggers: tuple
    horizon: float = 10.0
    dt: float = 0.001
    runs: int = 100
    seed: int = 0
    lost_link_s: float = 1.0
    sample_paths: int = 5
    stability: StabilitySpec = StabilitySpec()
    config: object = field(default=None, compare=False, repr=False)

    @property
    def n_steps(self) -> int:
        return int(round(self.horizon / self.dt))
