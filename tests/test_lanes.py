"""The fast engine's SIMD lanes: results do not depend on the lane count, the loops vectorise,
and a run gives the same bits on any machine (vnsim's own elementary functions, no libm).

The golden values below are bit patterns of results computed on one machine (x86-64, AVX2)
when the lanes landed. They are not "expected outputs" of an independent model: they pin the
promise that the same seed gives the same bits on any x86-64 or ARM machine, with any NumPy
and any C library (the engines call no libm function whose last bit may differ: see
:mod:`vnsim.kernel.binding`). A change of the block math or of the elementary functions
changes them on purpose; then they are regenerated with :func:`golden_bits`, and the commit
says why.
"""

from __future__ import annotations

import dataclasses
import platform

import numpy as np
import pytest
from helpers import assert_same, bits, make_scenario, make_trigger

from vnsim.channel import GilbertElliott
from vnsim.dynamics import AlphaL
from vnsim.engine import fast, loops, reference
from vnsim.kernel import binding

ST, ET, PER = make_trigger("self-markov"), make_trigger("event"), make_trigger("periodic")


def scenario(horizon=0.5, runs=11, seed=5, model=None):
    """The lanes' test case: 11 paths (a partial group of 16 lanes), ST, ET and P, two paths sampled."""
    return make_scenario(model or AlphaL(), GilbertElliott(), (ST, ET, PER), horizon=horizon, runs=runs, seed=seed,
                         sample_paths=2, name="lanes")


@pytest.mark.parametrize("trigger", [ST, ET, PER], ids=lambda t: t.name)
def test_lane_count_grouping_and_threads_change_no_bit(trigger):
    """W = 1, 3, 16 and 64 lanes, one or several blocks: the same bytes, and the reference engine's."""
    scn = scenario()
    paths = np.arange(scn.runs)
    ref = reference.run_chunk(scn, trigger, paths)
    for lanes, blocks in ((1, 1), (3, 1), (16, 1), (64, 1), (3, 4)):
        assert_same(ref, fast.run_chunk(scn, trigger, paths, n_blocks=blocks, lanes=lanes))


def test_a_lane_that_fails_leaves_its_neighbours_alone():
    """Some paths of a group fail (lost link) while the others go on: each path's trajectory and
    transmissions in the group are those of the path run alone (one lane), byte for byte."""
    model = AlphaL(alpha0=np.deg2rad(-80.0))  # starts near the antenna's edge: some paths lose the link
    scn = dataclasses.replace(scenario(horizon=1.5, runs=8, model=model), sample_paths=8)
    group = fast.run_chunk(scn, ST, np.arange(8), lanes=8)
    assert_same(reference.run_chunk(scn, ST, np.arange(8)), group)
    assert 0 < group.failed_runs < 8
    for p in range(8):
        alone = fast.run_chunk(scn, ST, [p], lanes=1).samples[0]
        assert alone["failed"] == group.samples[p]["failed"]
        assert bits(alone["state"]) == bits(group.samples[p]["state"]), p
        assert bits(alone["tx"]) == bits(group.samples[p]["tx"]), p


def _lane_loop(fn, scn, trigger):
    """``fn`` bound and compiled as the engine compiles it (same decorators), but not cached."""
    jits = {k: v for k, v in fast.jits(False).items() if k != "top"}  # fn is a lane loop, not the kernel's top
    return binding.bind(fn, binding.SCALAR, fast.kernel_roles(scn, trigger), tag="irtest", **jits)


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="checks x86 vector instructions")
@pytest.mark.parametrize("name", [pytest.param("lanes_rk4", marks=pytest.mark.slow), "lanes_grid"])  # rk4: a 9 s compile
def test_the_lane_loops_are_vectorised(name):
    """LLVM turns the RK4 lane loop of α–L (8 sincos, 4 right-hand sides) and the grid point's lane
    loop (16 arrays) into packed double-precision code.

    A branch, a libm call or an allocation in the block math would make a loop scalar (the
    engine stays correct, only slower), and so would arrays not marked ``noalias`` (LLVM gives
    up on a loop that needs too many overlap tests): this test says which.
    """
    scn = scenario()
    lane = _lane_loop(getattr(loops, name), scn, ST)
    W = 16
    X = np.vstack([np.full(W, 15.0), np.linspace(-0.5, 0.5, W)])
    z = lambda *s: np.zeros(s)  # noqa: E731
    args = {"lanes_rk4": (X, z(1, W), z(2, W), np.full(W, 1e-3), scn.model.params(), np.ones(W, np.bool_)),
            "lanes_grid": (X, z(1, W), scn.model.params(), z(W), np.zeros(W, np.int64), z(W), np.ones(W, np.bool_),
                           1e-3, 1.0, scn.model.setpoint, np.ones(2), z(2, W), z(2, W), z(2, W), z(W), z(2, W),
                           z(2, W), z(2, W))}[name]
    _call_compiled(lane, args + (0, W))
    ir = lane.inspect_llvm(lane.signatures[0])
    body = ir[ir.index("define "):].split("\n}\n")[0]
    assert "<4 x double>" in body or "<2 x double>" in body or "<8 x double>" in body, f"{name} is not vectorised"
    assert "NRT_" not in body, "the lane loop calls numba's runtime"


def _call_compiled(fn, args):
    """Call ``fn`` (compiled without a CPython wrapper) from a compiled function of the same arguments."""
    from numba import njit

    names = ", ".join(f"a{i}" for i in range(len(args)))
    g = {"fn": fn}
    exec(f"def call({names}):\n    fn({names})", g)
    njit(g["call"])(*args)


# --- golden bits: the same seed gives the same bits on any machine --------------------------------
def golden_bits(scn, trigger):
    """What :data:`GOLDEN` pins of one run: counts, the exact tracking-error sums, and a SHA-256 of the
    sample paths' trajectories and transmissions and of the envelopes (every float's bytes)."""
    import hashlib

    s = fast.run_chunk(scn, trigger, np.arange(scn.runs))
    h = hashlib.sha256()
    for smp in s.samples:
        h.update(bits(smp["state"]))
        h.update(bits(smp["tx"]))
    h.update(bits(s.env_min))
    h.update(bits(s.env_max))
    h.update(bits(s.final_min))
    h.update(bits(s.final_max))
    return dict(transmissions=int(s.transmissions), failed=int(s.failed_runs),
                err_sum_fx=[int(v) for v in s.err_sum_fx], digest=h.hexdigest()[:32])


#: regenerated with :func:`golden_bits` after the fma rewrite of the elementary functions: ET
#: and P kept their bits (the sines, cosines and exponentials that moved by an ulp did not reach a stored bit of
#: this run); ST-markov's changed with 232206e (prefix_law by a running product), not with the fma rewrite
#: (the same bits with and without it)
GOLDEN = {
    "ST-markov": {"transmissions": 130, "failed": 0, "err_sum_fx": [109972764631283208192, 8739614680348942848],
                  "digest": "4c78e5b863a32c46d8c8319918b659d2"},
    "ET": {"transmissions": 17, "failed": 0, "err_sum_fx": [108321045376421236736, 10104149107390083072],
           "digest": "70072a83b01f60a2ca5dcf5314f06424"},
    "P": {"transmissions": 143, "failed": 0, "err_sum_fx": [109960779108840439808, 8744279241276124672],
          "digest": "cb0737061b0cc1bc2929de0f48c78f55"},
}


@pytest.mark.parametrize("trigger", [ST, ET, PER], ids=lambda t: t.name)
def test_golden_bits(trigger):
    """fig:states' α–L × Gilbert–Elliott, 11 paths × 0.5 s, seed 5: these exact bits on every machine."""
    expected = GOLDEN[trigger.name]
    got = golden_bits(scenario(), trigger)
    assert got == expected, f"golden bits of {trigger.name} changed: {got}"


# --- first run: the compile notice and `vnsim warmup` ---------------------------------------------
def test_compile_notice_names_the_variant_once(monkeypatch):
    """Before a kernel compiles, one line names what is compiled; once per variant and process."""
    said = []
    monkeypatch.setattr(fast, "COMPILE_NOTICE", said.append)
    monkeypatch.setattr(fast, "_NOTICED", set())
    monkeypatch.setattr(fast, "cached_on_disk", lambda dispatcher: False)
    scn = scenario()
    k = fast.kernel(scn, ST)
    fast._notice_compile(scn, ST, k)
    fast._notice_compile(scn, ET, fast.kernel(scn, ET))  # the same kernel serves ET: no second line
    assert len(said) == 1
    assert said[0].startswith("compiling kernels for alpha-L × (gilbert-elliott, iid-outage, ideal) × "
                              "(self, event, periodic)")
    assert "first run only" in said[0] and "vnsim warmup" in said[0]


def test_no_notice_when_numba_has_the_kernel_on_disk(monkeypatch):
    said = []
    monkeypatch.setattr(fast, "COMPILE_NOTICE", said.append)
    monkeypatch.setattr(fast, "_NOTICED", set())
    monkeypatch.setattr(fast, "cached_on_disk", lambda dispatcher: True)
    scn = scenario()
    fast._notice_compile(scn, ST, fast.kernel(scn, ST))
    assert said == []


def test_cached_on_disk_reads_numba_s_index():
    """After a run of a package scenario numba holds its kernel on disk (the private index we read
    is there, in the numba range pyproject.toml pins); a user's block is never cached."""
    scn = scenario()
    fast.run_chunk(scn, ST, [0])
    assert fast.cached_on_disk(fast.kernel(scn, ST))


@pytest.mark.slow
def test_warmup_compiles_each_variant_once_and_then_loads_it():
    """``fast.warmup`` runs every distinct kernel of a scenario once: fig:states has one (three kinds)."""
    scn = scenario()
    out = fast.warmup(scn)
    assert [v for v, _, _ in out] == ["alpha-L × (gilbert-elliott, iid-outage, ideal) × (self, event, periodic)"]
    again = fast.warmup(scn)
    assert again[0][1] is False  # loaded, not compiled
