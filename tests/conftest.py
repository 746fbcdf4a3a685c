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

# --- the quick tier of the heavy families --------------------------------------------------------
#: Parametrized families whose cases each run the reference engine for a second or more. The quick
#: tier (``-m "not slow"``) keeps a covering subset of each: every value of every parameter in at
#: least one case (greedy, in collection order), or, where a function is given, the cases it accepts;
#: the other cases are marked ``slow`` (CI runs them all). So a newly registered block still gets a
#: quick case of each family, and the quick tier stays near a minute on 2 cores (docs/testing.md).
_TWO_KINDS = ("self-markov", "event", "ST-markov", "ET")
QUICK_SUBSETS = {
    "test_engine.py::test_path_alone_equals_path_in_batch": None,
    "test_engine.py::test_first_at_zero_all_before_horizon": None,
    "test_engine.py::test_chunk_size_does_not_change_stats": lambda p: p["kind"] in _TWO_KINDS,
    "test_engine.py::test_same_seed_identical_summary": lambda p: p["kind"] in _TWO_KINDS,
    "test_channel.py::test_engine_fade_has_no_reception": None,
    "test_fast_engine.py::test_fast_matches_reference": None,
    "test_fast_engine.py::test_deep_fade_and_disturbance": lambda p: p["trigger"].name in _TWO_KINDS,
    "test_fast_engine.py::test_bundled_scenario": None,
    "test_models.py::test_linear_converges_over_real_channel": lambda p: p["kind"] in _TWO_KINDS,
}


#: A test measured at or over this many seconds on this machine class (2 cores, warm numba cache;
#: ``tests/durations.json``, refreshed by ``tests/tiers.py`` from a profile) is in the slow tier: the
#: reference engine takes ~0.4 ms a step, so a test that runs it over a few thousand steps costs
#: seconds, and the quick tier is meant to answer within about a minute (0.6 s: ~45 s on 2 cores, a
#: margin under the minute for this machine class's noise; at 0.8 s it was 56 s).
QUICK_BUDGET_S = 0.6
_DURATIONS_FILE = os.path.join(os.path.dirname(__file__), "durations.json")
#: ``VNSIM_TIERS_MEASURE=1``: ignore the file (the run that measures every quick candidate, tests/tiers.py)
DURATIONS = {}
if not os.environ.get("VNSIM_TIERS_MEASURE") and os.path.exists(_DURATIONS_FILE):
    with open(_DURATIONS_FILE, encoding="utf-8") as _f:
        DURATIONS = json.load(_f)


def _value_key(v):
    """A parameter value as the covering subset tells values apart: a path whole (two bundled files may
    share a file name), a block or trigger by its name, anything else by its repr."""
    if isinstance(v, os.PathLike):
        return os.fspath(v)
    return getattr(v, "name", None) or getattr(v, "__name__", None) or repr(v)


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Mark ``slow`` the cases of :data:`QUICK_SUBSETS`'s families outside their quick subset, and the
    tests measured at or over :data:`QUICK_BUDGET_S` (:data:`DURATIONS`)."""
    seen: dict = {}
    for item in items:
        if item.get_closest_marker("slow"):
            continue
        over = DURATIONS.get(item.nodeid, 0.0) >= QUICK_BUDGET_S
        family = f"{item.path.name}::{getattr(item, 'originalname', item.name)}"
        quick = True
        if family in QUICK_SUBSETS and hasattr(item, "callspec"):
            params, rule = item.callspec.params, QUICK_SUBSETS[family]
            if rule is not None:
                quick = rule(params)
            else:  # a case that brings a value no chosen case of the family has yet (chosen: quick, or over budget)
                covered = seen.setdefault(family, set())
                values = {(k, _value_key(v)) for k, v in params.items()}
                quick = not values <= covered
                if quick:
                    covered |= values
        if over or not quick:
            item.add_marker(pytest.mark.slow)


_PROFILE = os.environ.get("VNSIM_TEST_PROFILE")
_NOW: dict = {}


def _reset():
    _NOW.update(variants=[], steps={"reference": 0, "fast": 0}, compiles=[], compile_s=0.0)


_DEPTH = [0, 0.0]


def _install_profile():
    """Count, per test, what costs time: new kernel variants and simulated path-steps (wraps the engines)."""
    from vnsim.engine import fast, reference, variants

    kernel = fast.kernel

    def counted_kernel(scn, trigger):
        key = variants._variant_key(scn, trigger)
        new = key not in variants._VARIANTS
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
