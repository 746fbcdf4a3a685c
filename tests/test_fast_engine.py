"""The fast (numba) engine gives the reference engine's results on the same draws, to the bit.

Both engines run the same functions (:mod:`vnsim.engine.semantics` and the block math),
the reference in Python with the C library's ``exp``/``log``/… (``binding.LIBM``), the fast
one compiled; so every count, time, ``R_k``, state and sum must be *equal*, over the full
horizon, not only close (module docstring of :mod:`vnsim.engine.fast`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from numba import njit

from vnsim.channel import SDEBB, GilbertElliott, Ideal, IIDOutage
from vnsim.codec import BoxQuantizer
from vnsim.dynamics import AlphaL, Linear, TwoUnicycles
from vnsim.engine import fast, reference, rng
from vnsim.records import Transmissions
from vnsim.scenario import Scenario
from vnsim.triggers import EventTriggered, Periodic, SelfTriggered

TRIGGERS = (
    SelfTriggered("ST-sdebb", "sdebb", 3.0, 1.0, 7.77, 0.001, SDEBB()),
    SelfTriggered("ST-markov", "markov", 3.0, 1.0, 3.33, 0.001, SDEBB()),
    EventTriggered("ET", 0.1591),
    Periodic("P", 0.04),
)
CHANNELS = {
    "ge-prefix": GilbertElliott(),
    "ge-count": GilbertElliott(received="count"),
    "ge-frozen": GilbertElliott(slot=None),
    "iid-prefix": IIDOutage(),
    "iid-count": IIDOutage(received="count"),
    "ideal": Ideal(),
}


def scenario(channel=None, model=None, horizon=1.0, runs=8, seed=3, sample_paths=3, triggers=TRIGGERS,
             quantizer=None):
    return Scenario("fast-test", model or AlphaL(), channel or GilbertElliott(), quantizer or BoxQuantizer(),
                    tuple(triggers), horizon=horizon, runs=runs, seed=seed, sample_paths=sample_paths)


def assert_same(a, b):
    """Stats ``a`` and ``b`` are equal field by field, samples included (NaN equal to NaN)."""
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name == "samples":
            assert [s["path"] for s in x] == [s["path"] for s in y]
            for sx, sy in zip(x, y):
                assert sx["failed"] == sy["failed"] and sx["fail_reason"] == sy["fail_reason"]
                assert np.array_equal(sx["fail_time"], sy["fail_time"], equal_nan=True)
                assert np.array_equal(sx["tx"], sy["tx"]), f"path {sx['path']}: transmissions differ"
                assert np.array_equal(sx["state"], sy["state"], equal_nan=True), f"path {sx['path']}: states"
        elif isinstance(x, np.ndarray):
            assert np.array_equal(x, y, equal_nan=True), f.name
        elif isinstance(x, float) and np.isnan(x):
            assert np.isnan(y), f.name
        else:
            assert x == y, f.name


def compare(scn, trigger, paths=None):
    paths = np.arange(scn.runs) if paths is None else np.asarray(paths)
    a = reference.run_chunk(scn, trigger, paths)
    b = fast.run_chunk(scn, trigger, paths)
    assert_same(a, b)
    return a, b


# --- whole paths: directly built scenarios (always run) -------------------------------------------
# the default tier keeps the Gilbert–Elliott variants (compiled once for the CLI tests too); every other
# channel class is one more compiled variant per trigger class (~15 s each, cold), so those run in CI only
_CHANNEL_PARAMS = [c if c.startswith("ge-") else pytest.param(c, marks=pytest.mark.slow) for c in CHANNELS]


@pytest.mark.parametrize("channel", _CHANNEL_PARAMS, ids=str)
@pytest.mark.parametrize("trigger", TRIGGERS, ids=lambda t: t.name)
def test_fast_matches_reference(channel, trigger):
    compare(scenario(CHANNELS[channel]), trigger)


@pytest.mark.parametrize("trigger", TRIGGERS, ids=lambda t: t.name)
def test_deep_fade_and_disturbance(trigger):
    """4 s with a deep fade from 1.5 s and a disturbance M > 0 (draws on the noise stream)."""
    model = AlphaL(M=0.05, L_min=1.0)
    scn = scenario(GilbertElliott(fades=((1.5, 0.6),)), model=model, horizon=4.0, runs=6, seed=11)
    a, b = compare(scn, trigger)
    # the fade is visible: no packet arrives during it
    tx = Transmissions.from_stats(b)
    assert len(set(tx.path)) == len(b.samples) > 0
    assert np.all(tx.R[(tx.t >= 1.5) & (tx.t < 2.1)] == 0)


@pytest.mark.slow
def test_failures_match():
    """Paths that fail (lost link with a bad initial bearing, L <= 0) stop at the same time, same reason."""
    model = AlphaL(alpha0=np.deg2rad(85.0), alphad=np.deg2rad(80.0), L0=3.0, Ld=0.5, K_L=2.0)
    scn = scenario(GilbertElliott(), model=model, horizon=3.0, runs=8, seed=5)
    failed = sum(compare(scn, trigger)[0].failed_runs for trigger in TRIGGERS)
    assert failed > 0, "the case is meant to fail paths"


def test_many_transmissions_per_step():
    """Outside Ω_x (ρ G >= 1) every interval is T_floor = 0.2 ms: five transmissions per RK4 step,
    more than the kernel's first guess of log rows, so the sample paths are re-run with room."""
    trigger = SelfTriggered("ST-floor", "markov", 3.0, 4.0, 3.33, 0.0002, SDEBB())
    scn = scenario(horizon=0.3, runs=3, sample_paths=2, triggers=(trigger,))
    a, b = compare(scn, trigger)
    assert b.samples[0]["tx"].shape[0] > 2 * (scn.n_steps + 1) + 16


def test_paths_not_starting_at_zero():
    scn = scenario(runs=20, sample_paths=12)
    compare(scn, TRIGGERS[1], paths=np.arange(9, 17))


def test_splitting_over_threads_is_bitwise_neutral():
    """How a chunk is split into blocks (threads) does not change a single bit."""
    scn = scenario(runs=12, horizon=1.0)
    for trigger in TRIGGERS:
        assert_same(fast.run_chunk(scn, trigger, np.arange(12), n_blocks=1),
                    fast.run_chunk(scn, trigger, np.arange(12), n_blocks=5))


def test_chunking_does_not_change_results():
    """Chunks merge to the one-chunk result, bit for bit (exact sums), in both engines."""
    scn = scenario(runs=10, horizon=1.0)
    for trigger in TRIGGERS:
        whole = fast.run_scheme(scn, trigger, chunk=10)
        parts = fast.run_scheme(scn, trigger, chunk=3)
        ref_parts = reference.run_scheme(scn, trigger, chunk=4)
        assert_same(whole, parts)
        assert_same(ref_parts, parts)


def test_supports():
    """Every shipped block runs compiled; a block without ``math`` is refused, never run another way."""
    scn = scenario()
    assert all(fast.supports(scn, t) for t in TRIGGERS)
    assert all(fast.supports(dataclasses.replace(scn, model=m), TRIGGERS[0]) for m in (Linear(), TwoUnicycles()))

    @dataclasses.dataclass(frozen=True)
    class NoMath:
        name: str = "x"
        kind: str = "custom"

    assert not fast.supports(scn, NoMath())
    with pytest.raises(ValueError, match="math"):
        fast.run_chunk(scn, NoMath(), [0])


def test_deterministic():
    scn = scenario(runs=4)
    a = fast.run_chunk(scn, TRIGGERS[1], np.arange(4))
    b = fast.run_chunk(scn, TRIGGERS[1], np.arange(4))
    assert a.interval_sum == b.interval_sum and np.array_equal(a.env_min, b.env_min)


# --- every bundled scenario and every trigger in it ------------------------------------------------
def _bundled():
    try:
        from vnsim.config import bundled_scenarios
        files = bundled_scenarios()
    except ImportError:
        files = sorted((Path(__file__).resolve().parents[1] / "scenarios").rglob("*.toml"))
    return [f for f in files]


def _load(path):
    from vnsim.api import load_scenario

    return load_scenario(path)


BUNDLED = _bundled()
CASES = [(f, i) for f in BUNDLED for i in range(4)]  # every file lists at most 4 triggers (checked below)
# the default tier keeps the paper's scenarios (their kernels are compiled for the CLI tests anyway); each
# other model (platoon) is one more compiled variant per trigger kind (~30–50 s cold), so those run in CI only
SHORT_CASES = [c if c[0].parent.name == "paper" else pytest.param(*c, marks=pytest.mark.slow) for c in CASES]


@pytest.mark.parametrize("path,index", SHORT_CASES, ids=[f"{f.parent.name}/{f.stem}-{i}" for f, i in CASES])
def test_bundled_scenario(path, index):
    scn = _load(path)
    assert len(scn.triggers) <= 4
    if index >= len(scn.triggers):
        pytest.skip("scenario has fewer triggers")
    trigger = scn.triggers[index]
    assert fast.supports(scn, trigger)
    # few paths and a short horizon; deep fades moved into the horizon so they are exercised
    fades = tuple((min(start, 0.8), duration) for start, duration in scn.channel.fades)
    short = dataclasses.replace(scn, runs=8, horizon=1.5, sample_paths=3,
                                channel=dataclasses.replace(scn.channel, fades=fades))
    compare(short, trigger)


@pytest.mark.slow
@pytest.mark.parametrize("path,index", CASES, ids=[f"{f.parent.name}/{f.stem}-{i}" for f, i in CASES])
def test_bundled_scenario_full_horizon(path, index):
    """Every bundled scenario and trigger over its whole horizon (the paper's 10 s), 2 paths: bitwise equal."""
    scn = _load(path)
    if index >= len(scn.triggers):
        pytest.skip("scenario has fewer triggers")
    compare(dataclasses.replace(scn, runs=2, sample_paths=1), scn.triggers[index])




def test_uniform_keyed_compiled_is_uniform():
    """The compiled draws are the reference's: the same SplitMix64 hash of (seed, path, stream, counter)."""
    from vnsim.kernel import binding

    keyed = binding.bind(rng.uniform_keyed, binding.SCALAR, {}, jit=njit)
    key = binding.bind(rng.key_scalar, binding.SCALAR, {}, jit=njit)
    args = [(0, 0, 0, 0), (1, 7, rng.STREAM_CHANNEL, 123), (2**40, 10**6, rng.STREAM_NOISE, 2**33)]
    with np.errstate(over="ignore"):
        for a in args:
            assert keyed(key(*a[:3]), a[3]) == rng.uniform(*a) == rng.uniform_scalar(*a)


@pytest.mark.slow
@pytest.mark.parametrize("model", [AlphaL(M=0.05), TwoUnicycles(M=0.05),
                                   Linear(A=((0.0, 1.0), (-1.0, -1.0)), x0=(1.0, -0.5), M=0.02)],
                         ids=["alpha-L", "unicycles", "linear"])
@pytest.mark.parametrize("trigger", TRIGGERS, ids=lambda t: t.name)
def test_every_model_full_horizon(model, trigger):
    """Every model, every trigger kind, 10 s (the paper's horizon), disturbance on: bitwise equal."""
    U0 = model.default_U0()
    scn = scenario(GilbertElliott(fades=((3.0, 0.6),)), model=model, horizon=10.0, runs=3, sample_paths=2,
                   seed=21, quantizer=BoxQuantizer(U0=U0))
    compare(scn, trigger)


@pytest.mark.parametrize("bound", ["none", "antenna"])
@pytest.mark.parametrize("on_saturation", ["count", "zoom-out"])
def test_quantizer_policies_match(bound, on_saturation):
    """The antenna bound and the zoom-out policy are block math: both engines give the same bits."""
    q = BoxQuantizer(bound=bound, on_saturation=on_saturation, U0=0.2)  # U0 too small: saturates at t = 0
    scn = scenario(quantizer=q, horizon=1.0, runs=6)
    a, b = compare(scn, TRIGGERS[2])
    if on_saturation == "count":
        assert a.saturations > 0
