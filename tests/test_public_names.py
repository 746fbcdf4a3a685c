"""No two public things with one name: a public function or class name of vnsim means one object.

Walks every public module of the package (no part of its dotted name starts with ``_``) and collects
the functions and classes each exposes (its ``__all__``, else its names without a leading ``_``) that
are vnsim's own. A re-export (the same object under the same name elsewhere, e.g. ``vnsim.sweep``'s
names in ``vnsim.experiments.sweep``) is one thing; two different objects under one name are two.
The command-line modules are left out: a command's function is named after its command (``cli.sweep``,
``cli.reproduce``) and is no Python API (nothing imports the CLI).
"""

from __future__ import annotations

import functools
import importlib
import inspect
import pkgutil

import pytest

import vnsim

#: importing every module (the reproduction pipeline, the compiled engine, plotting) takes ~7 s on its own
pytestmark = pytest.mark.slow

CLI_MODULES = {"vnsim.cli", "vnsim.live.cli", "vnsim.experiments.robots.cli"}

#: Names defined by more than one module, each with the exact set of modules that define it: only the
#: engine interface, one name per engine by design (the last clashes of issue 17 were renamed:
#: memory.check_memory, sweep.spec.canonical_json, live.node.resolve_address, live.serve.write_stats_json,
#: live.vehicle.vehicle_kernel, live.protocol.encode_measurement/decode_measurement).
KNOWN = {
    # an engine module is used as ``mod.run_chunk`` / ``mod.run_scheme`` (vnsim.api.choose_engine): same
    # interface, one implementation per engine
    "run_chunk": {"vnsim.engine.fast", "vnsim.engine.reference"},
    "run_scheme": {"vnsim.engine.fast", "vnsim.engine.reference"},
}


def public_modules():
    for m in pkgutil.walk_packages(vnsim.__path__, "vnsim."):
        if any(part.startswith("_") for part in m.name.split(".")[1:]) or m.name in CLI_MODULES:
            continue
        try:
            yield importlib.import_module(m.name)
        except ModuleNotFoundError as exc:  # an optional extra that is not installed
            if (exc.name or "").startswith("vnsim"):
                raise


@functools.cache
def definitions() -> dict[str, dict[int, str]]:
    """Public name -> {id(object): the module that defines it}, over every public module."""
    out: dict[str, dict[int, str]] = {}
    for mod in public_modules():
        names = getattr(mod, "__all__", None) or [n for n in vars(mod) if not n.startswith("_")]
        for n in names:
            obj = getattr(mod, n, None)
            if getattr(obj, "_vnsim_role", None) is not None:
                continue  # a role's placeholder (vnsim.kernel.roles) is the role's name by design
            if (inspect.isclass(obj) or inspect.isfunction(obj)) and obj.__module__.startswith("vnsim"):
                out.setdefault(n, {})[id(obj)] = obj.__module__
    return out


def test_no_public_name_means_two_things():
    defs = definitions()
    assert len(defs) > 300  # the walk saw the package (and not only the top level)
    clashes = {n: set(objs.values()) for n, objs in defs.items() if len(objs) > 1}
    unknown = {n: m for n, m in clashes.items() if KNOWN.get(n) != m}
    assert not unknown, f"one public name, several objects (rename one, or re-export the same object): {unknown}"


def test_the_renamed_pairs_stay_apart():
    """The clashes resolved in issue 17: api's load_scenario/simulate/load_result are the only ones."""
    import vnsim.api
    import vnsim.results

    defs = definitions()
    for name in ("load_scenario", "simulate", "scheme_summary", "estimate", "grid_check", "load_result"):
        assert len(defs.get(name, {})) <= 1, (name, defs.get(name))
    assert vnsim.load_result is vnsim.results.load_result and vnsim.load_scenario is vnsim.api.load_scenario
    assert not hasattr(vnsim.api, "load_result") and not hasattr(importlib.import_module("vnsim.config"),
                                                                   "load_scenario")
