"""The fast (numba) engine gives the reference engine's results on the same draws.

Equality means: the same transmission times (to round-off) and the same ``R_k``
in every sample path's log, the same counts and histograms, and every float
within 1e-12 relative. Not bitwise: NumPy's SIMD ``exp`` (and BLAS's order in
``E[2^{-R}]``) differ from libm in the last bit, and the reference uses them
on arrays; see the docstring of :mod:`vnsim.engine.fast`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from vnsim.channel import SDEBB, GilbertElliott, Ideal, IIDOutage
from vnsim.codec import BoxQuantizer
from vnsim.codec.quantizer import refine
from vnsim.dynamics import AlphaL, Linear
from vnsim.engine import fast, reference, rng
from vnsim.scenario import Scenario
from vnsim.triggers import EventTriggered, Periodic, SelfTriggered

RTOL = 1e-12
ATOL = 1e-13  # for values that are 0 in one engine and round-off in the other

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


def scenario(channel=None, model=None, horizon=1.0, runs=8, seed=3, sample_paths=3, triggers=TRIGGERS):
    return Scenario("fast-test", model or AlphaL(), channel or GilbertElliott(), BoxQuantizer(),
                    tuple(triggers), horizon=horizon, runs=runs, seed=seed, sample_paths=sample_paths)


def assert_same(a, b):
    """Reference stats ``a`` and fast stats ``b`` agree (module docstring)."""
    for name in ("runs", "failed_runs", "failure_reasons", "saturations", "transmissions", "n_intervals",
                 "name", "kind", "packets", "output_names"):
        assert getattr(a, name) == getattr(b, name), name
    for name in ("interval_hist", "R_counts", "rate_counts"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    np.testing.assert_array_equal(a.failure_times, b.failure_times)
    for name in ("interval_sum", "interval_min", "time_outside_omega", "err_sum", "err_sumsq", "final_min",
                 "final_max", "env_min", "env_max"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=RTOL, atol=ATOL, err_msg=name)
    np.testing.assert_allclose(b.interval_mean, a.interval_mean, rtol=RTOL)
    assert [s["path"] for s in a.samples] == [s["path"] for s in b.samples]
    for sa, sb in zip(a.samples, b.samples):
        assert sa["failed"] == sb["failed"]
        assert sa["tx"].shape == sb["tx"].shape, f"path {sa['path']}: transmissions differ"
        np.testing.assert_allclose(sb["tx"][:, 0], sa["tx"][:, 0], rtol=RTOL, atol=1e-15)  # t_k
        np.testing.assert_array_equal(sb["tx"][:, 1], sa["tx"][:, 1])  # R_k
        np.testing.assert_array_equal(sb["tx"][:, 3], sa["tx"][:, 3])  # saturated
        np.testing.assert_allclose(sb["tx"][:, 2], sa["tx"][:, 2], rtol=RTOL)  # U(t_k)
        assert sa["state"].shape == sb["state"].shape
        np.testing.assert_allclose(sb["state"], sa["state"], rtol=RTOL, atol=ATOL)


def compare(scn, trigger, paths=None):
    paths = np.arange(scn.runs) if paths is None else np.asarray(paths)
    a = reference.run_chunk(scn, trigger, paths)
    b = fast.run_chunk(scn, trigger, paths)
    assert_same(a, b)
    return a, b


# --- the scalar versions of the blocks' array code ------------------------------------------------
def test_uniform_scalar_is_uniform():
    args = [(0, 0, 0, 0), (1, 7, rng.STREAM_CHANNEL, 123), (2**40, 10**6, rng.STREAM_NOISE, 2**33)]
    with np.errstate(over="ignore"):
        for a in args:
            assert rng.uniform_scalar(*a) == rng.uniform(*a)
            assert fast.uniform_keyed(fast.key_scalar(*a[:3]), a[3]) == rng.uniform(*a)


@pytest.mark.parametrize("channel", CHANNELS, ids=str)
def test_markov_G_matches_distribution(channel):
    ch = CHANNELS[channel]
    scn = scenario(ch)
    cfg = fast._config(scn, TRIGGERS[1])
    r = np.random.default_rng(0)
    L = np.concatenate([r.uniform(0.1, 25, 300), [4.0, 15.0, 0.5]])
    a = np.concatenate([r.uniform(-1.7, 1.7, 300), [np.deg2rad(20), np.deg2rad(-30), 1.6]])
    law = np.zeros(ch.packets + 1)
    G_fast = np.array([fast.markov_G(cfg, Li, ai, law) for Li, ai in zip(L, a)])
    G_ref = np.array([TRIGGERS[1].G_value(ch, np.array([Li]), np.array([ai]))[0] for Li, ai in zip(L, a)])
    np.testing.assert_allclose(G_fast, G_ref, rtol=1e-14, atol=1e-16)


def test_sdebb_G_matches():
    sd = SDEBB()
    r = np.random.default_rng(1)
    L, a = r.uniform(0.1, 25, 300), r.uniform(-1.7, 1.7, 300)
    G = np.array([fast.sdebb_G(Li, ai, sd.power, sd.packets, sd.h_gain, sd.h_decay, sd.gamma_gain)
                  for Li, ai in zip(L, a)])
    # e^{-hγ} amplifies the last-bit difference of NumPy's SIMD exp in h by hγ (up to ~100)
    np.testing.assert_allclose(G, sd.G(L, a), rtol=RTOL, atol=1e-300)


def test_refine_scalar_matches_refine():
    q = BoxQuantizer()
    r = np.random.default_rng(2)
    for _ in range(500):
        U = r.uniform(1e-9, 2.0)
        xhat = r.uniform(-1, 1)
        y = xhat + r.uniform(-1.2, 1.2) * U
        R = int(r.integers(0, q.packets + 1))
        ref = refine(np.array([[y]]), np.array([[xhat]]), np.array([U]), np.array([R]), q)
        got = fast.refine_scalar(y, xhat, U, R, q.packets, q.U_min)
        assert got[0] == ref.xhat[0, 0] and got[1] == ref.U[0] and got[2] == ref.saturated[0]


# --- whole paths: directly built scenarios (always run) -------------------------------------------
@pytest.mark.parametrize("channel", CHANNELS, ids=str)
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
    for s in b.samples:
        tx = s["tx"]
        assert np.all(tx[(tx[:, 0] >= 1.5) & (tx[:, 0] < 2.1), 1] == 0)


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
        one = fast.run_chunk(scn, trigger, np.arange(12), n_blocks=1)
        many = fast.run_chunk(scn, trigger, np.arange(12), n_blocks=5)
        for f in dataclasses.fields(one):
            x, y = getattr(one, f.name), getattr(many, f.name)
            if f.name == "samples":
                for sx, sy in zip(x, y):
                    assert sx["path"] == sy["path"]
                    assert np.array_equal(sx["state"], sy["state"], equal_nan=True)
                    assert np.array_equal(sx["tx"], sy["tx"])
            elif isinstance(x, np.ndarray):
                assert np.array_equal(x, y, equal_nan=True), f.name
            else:
                assert x == y, f.name


def test_chunking_does_not_change_results():
    """Chunks merge to the one-chunk result: counts exactly, sums to round-off."""
    scn = scenario(runs=10, horizon=1.0)
    for trigger in TRIGGERS:
        whole = fast.run_scheme(scn, trigger, chunk=10)
        parts = fast.run_scheme(scn, trigger, chunk=3)
        ref_parts = reference.run_scheme(scn, trigger, chunk=4)
        assert_same(whole, parts)
        assert_same(ref_parts, parts)


def test_supports():
    scn = scenario()
    assert all(fast.supports(scn, t) for t in TRIGGERS)
    lin = dataclasses.replace(scn, model=Linear())
    assert not fast.supports(lin, TRIGGERS[0])
    with pytest.raises(ValueError, match="reference"):
        fast.run_chunk(lin, TRIGGERS[0], [0])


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
    config = pytest.importorskip("vnsim.config")
    return config.load_scenario(path)


BUNDLED = _bundled()
CASES = [(f, i) for f in BUNDLED for i in range(4)]  # every file lists at most 4 triggers (checked below)


@pytest.mark.parametrize("path,index", CASES, ids=[f"{f.parent.name}/{f.stem}-{i}" for f, i in CASES])
def test_bundled_scenario(path, index):
    scn = _load(path)
    assert len(scn.triggers) <= 4
    if index >= len(scn.triggers):
        pytest.skip("scenario has fewer triggers")
    trigger = scn.triggers[index]
    if not fast.supports(scn, trigger):
        pytest.skip(f"{trigger.name}: not supported by the fast engine (the CLI uses the reference)")
    # few paths and a short horizon; deep fades moved into the horizon so they are exercised
    fades = tuple((min(start, 0.8), duration) for start, duration in scn.channel.fades)
    short = dataclasses.replace(scn, runs=8, horizon=1.5, sample_paths=3,
                                channel=dataclasses.replace(scn.channel, fades=fades))
    compare(short, trigger)


# --- the lockstep kernel: vector sin/cos, lanes, groups ---------------------------------------------
def test_trig_within_one_ulp_of_libm():
    import math

    from vnsim.engine import _trig
    r = np.random.default_rng(4)
    x = np.concatenate([r.uniform(-4, 4, 4000), r.uniform(-_trig.TRIG_MAX, _trig.TRIG_MAX, 2000),
                        [0.0, -0.0, 1e-300, np.pi / 2, np.nextafter(np.pi / 2, 0), np.pi, _trig.TRIG_MAX]])
    for fn, ref in ((_trig.sin_r, math.sin), (_trig.cos_r, math.cos)):
        got = np.array([fn(v) for v in x])
        want = np.array([ref(v) for v in x])
        assert np.all(np.abs(got - want) <= np.spacing(np.abs(want))), fn.__name__
    # the intrinsic (what the kernel inlines) is bitwise the readable version
    assert all(_trig.sin_fast(v) == _trig.sin_r(v) and _trig.cos_fast(v) == _trig.cos_r(v) for v in x)
    # beyond TRIG_MAX libm; non-finite gives NaN
    assert _trig.sin_any(1e300) == math.sin(1e300) and _trig.cos_any(-3e5) == math.cos(-3e5)
    assert all(np.isnan(_trig.sin_any(v)) and np.isnan(_trig.cos_any(v)) for v in (np.inf, -np.inf, np.nan))


def test_vector_step_is_the_scalar_step():
    """Pass 1 of the lockstep kernel gives, lane by lane, the bits of the scalar step; lanes whose
    sin/cos arguments are out of range (or not finite) are flagged for the scalar step."""
    from vnsim.engine import _lockstep as ls
    cfg = fast._config(scenario(model=AlphaL(M=0.05)), TRIGGERS[1])
    n, r = ls.LANES, np.random.default_rng(5)
    V = np.zeros(ls._NROWS * n)

    def row(i):
        return V[i * n:(i + 1) * n]
    row(ls._L)[:] = r.uniform(0.5, 20, n)
    row(ls._A)[:] = r.uniform(-2, 2, n)
    row(ls._AH)[:] = r.uniform(-2, 2, n)
    row(ls._A)[3], row(ls._AH)[5], row(ls._A)[7] = 2e5, -3e6, np.nan
    row(ls._H)[:] = r.uniform(0, 1e-3, n)
    row(ls._W1)[:], row(ls._W2)[:] = r.uniform(-0.05, 0.05, n), r.uniform(-0.05, 0.05, n)
    row(ls._GO)[:] = 1.0
    row(ls._GO)[1] = 0.0
    before = V.copy()
    assert ls._rk4_lanes(cfg, V) == 3
    for lane in range(n):
        args = [before[i * n + lane] for i in (ls._L, ls._A, ls._AH, ls._W1, ls._W2, ls._H)]
        ok = lane not in (3, 5, 7)
        assert row(ls._OK)[lane] == (1.0 if ok else 0.0)
        got = (row(ls._L)[lane], row(ls._A)[lane], row(ls._AH)[lane])
        if lane == 1 or not ok:  # not stepped
            # bit for bit, NaN included (lane 7 holds a NaN angle: left as it was, not stepped)
            assert np.array_equal(np.array(got), np.array(args[:3]), equal_nan=True), (lane, got, args[:3])
        else:
            assert got == ls._rk4_any(cfg, *args)


def test_result_does_not_depend_on_the_lane():
    """A path gives the same bits whatever group and lane it runs in (paths not a multiple of LANES)."""
    from vnsim.engine import _lockstep as ls
    scn = scenario(runs=2 * ls.LANES + 5, sample_paths=2 * ls.LANES + 5, horizon=0.5)
    for trigger in TRIGGERS:
        whole = fast.run_chunk(scn, trigger, np.arange(scn.runs), n_blocks=3)
        shifted = fast.run_chunk(scn, trigger, np.arange(7, scn.runs), n_blocks=1)
        for sa, sb in zip(whole.samples[7:], shifted.samples):
            assert sa["path"] == sb["path"]
            assert np.array_equal(sa["state"], sb["state"], equal_nan=True)
            assert np.array_equal(sa["tx"], sb["tx"])
        one = fast.run_chunk(scn, trigger, np.arange(scn.runs), n_blocks=1)
        assert np.array_equal(one.R_counts, whole.R_counts) and one.interval_sum == whole.interval_sum
        assert np.array_equal(one.env_min, whole.env_min) and np.array_equal(one.env_max, whole.env_max)
