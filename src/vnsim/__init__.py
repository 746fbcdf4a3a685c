"""vnsim: self-triggered vehicular networked systems over state-dependent bursty fading channels.

The library API (:mod:`vnsim.api`)::

    import vnsim
    scn = vnsim.load_scenario("paper/states", runs=200, overrides={"vehicle.alphad_deg": 30})
    res = vnsim.simulate(scn)
    res.summary(); res.save("out/")
"""

from vnsim.api import EngineError, SchemeResult, SimulationResult, load_scenario, simulate
from vnsim.config import ConfigError
from vnsim.scenario import Scenario

__all__ = ["ConfigError", "EngineError", "Scenario", "SchemeResult", "SimulationResult", "load_scenario",
           "simulate"]
