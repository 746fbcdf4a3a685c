"""Shared pytest configuration: hypothesis profiles, the ``helpers`` import path, and the suite's profile.

``VNSIM_TEST_PROFILE=FILE python -m pytest ...`` writes one JSON line per test to ``FILE``
(``FILE.<worker>`` under xdist): its duration, the kernel variants it was the first in its
process to build (and whether numba had them on disk), and the path-steps it simulated on
each engine. It is how the suite's time was measured (README, "Tests"): a cold compile costs
~50 s on an idle core, a reference path-step ~1000 times a fast one.
"""

import json
import os
import sys
import time

import pytest
from hypothesis import HealthCheck, settings

sys.path.insert(0, os.path.dirname(__file__))

# Engine runs inside property tests take ~0.1-0.5 s each: no deadline, few examples.
settings.register_profile(
    "default", deadline=None, max_examples=50, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile("ci", parent=settings.get_profile("default"), derandomize=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

_PROFILE = os.environ.get("VNSIM_TEST_PROFILE")
_NOW: dict = {}


def _reset():
    _NOW.update(variants=[], steps={"reference": 0, "fast": 0}, compiles=[], compile_s=0.0)


_DEPTH = [0, 0.0]


def _install_profile():
    """Count, per test, what costs time: new kernel variants and simulated path-steps (wraps the engines)."""
    from vnsim.engine import fast, reference

    kernel = fast.kernel

    def counted_kernel(scn, trigger):
        key = fast._variant_key(scn, trigger)
        new = key not in fast._VARIANTS
        k = kernel(scn, trigger)
        if new:
            _NOW["variants"].append({"variant": fast.variant_name(scn, trigger), "key": repr(key),
                                     "on_disk": fast.cached_on_disk(k)})
        return k

    fast.kernel = counted_kernel
    for name, mod in (("reference", reference), ("fast", fast)):
        def counted(scn, trigger, paths, *a, _run=mod.run_chunk, _name=name, **k):
            _NOW["steps"][_name] += len(paths) * scn.n_steps
            return _run(scn, trigger, paths, *a, **k)

        mod.run_chunk = counted

    from numba.core import event

    class Compiles(event.Listener):
        """numba compiles (cache misses only: a load from numba's disk cache fires no event), outermost ones."""

        def on_start(self, ev):
            _DEPTH[0] += 1
            if _DEPTH[0] == 1:
                _DEPTH[1] = time.perf_counter()

        def on_end(self, ev):
            _DEPTH[0] -= 1
            if _DEPTH[0] == 0:
                _NOW["compile_s"] += time.perf_counter() - _DEPTH[1]
                _NOW["compiles"].append(getattr(ev.data["dispatcher"], "__name__", "?"))

    event.register("numba:compile", Compiles())


if _PROFILE:
    _reset()
    _install_profile()

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_protocol(item, nextitem):
        _reset()
        t0 = time.perf_counter()
        yield
        worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
        row = {"test": item.nodeid, "worker": worker, "seconds": round(time.perf_counter() - t0, 3),
               "slow": item.get_closest_marker("slow") is not None, **_NOW,
               "compile_s": round(_NOW["compile_s"], 3)}
        with open(f"{_PROFILE}.{worker}" if worker != "main" else _PROFILE, "a") as f:
            f.write(json.dumps(row) + "\n")
