"""vnsim: self-triggered vehicular networked systems over state-dependent bursty fading channels.

The library API (:mod:`vnsim.api`)::

    import vnsim
    scn = vnsim.load_scenario("paper/states", runs=200, overrides={"vehicle.alphad_deg": 30})
    res = vnsim.simulate(scn)
    res.summary(); res.save("out/")

A model, channel or trigger from outside the package: ``vnsim.register_model(tag, schema, block)``
(or an entry point of the group ``vnsim.blocks``), then ``vnsim.check_model(block)``
(docs/architecture.md).
"""

__all__ = ["BlockCheckError", "ConfigError", "EngineError", "Scenario", "SchemeResult", "SimulationResult",
           "__version__", "check_channel", "check_model", "check_trigger", "load_result", "load_scenario", "load_sweep",
           "register_channel", "register_model", "register_trigger", "simulate"]

#: Where each public name lives. Imported on first use (PEP 562): ``import vnsim`` stays instant,
#: so the ``vnsim`` command (:mod:`vnsim.__main__`) catches a Ctrl-C during its heavy imports.
_LAZY = {"ConfigError": "vnsim.config", "EngineError": "vnsim.api", "Scenario": "vnsim.scenario",
         "SchemeResult": "vnsim.result_types", "SimulationResult": "vnsim.result_types", "load_scenario": "vnsim.api",
         "simulate": "vnsim.api", "load_sweep": "vnsim.sweep", "load_result": "vnsim.results",
         # extending vnsim with blocks from outside the package (docs/architecture.md)
         "register_model": "vnsim.registry", "register_channel": "vnsim.registry",
         "register_trigger": "vnsim.registry", "check_model": "vnsim.checks", "check_channel": "vnsim.checks",
         "check_trigger": "vnsim.checks", "BlockCheckError": "vnsim.checks"}


def _version() -> str:
    """The installed distribution's version (package metadata); ``0+unknown`` from a bare source tree."""
    from importlib import metadata

    try:
        return metadata.version("vnsim")
    except metadata.PackageNotFoundError:
        return "0+unknown"


def __getattr__(name):
    if name == "__version__":
        globals()[name] = value = _version()
        return value
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'vnsim' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + __all__)
