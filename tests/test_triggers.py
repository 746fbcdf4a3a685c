"""Event generators (SPEC 3.4): (TI), monotonicity of T(x), event-triggered, periodic, fallback, floor."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from helpers import DT, RULES, make_scenario, make_trigger, run, self_triggered, tx_log

from vnsim.channel import GilbertElliott
from vnsim.dynamics import AlphaL
from vnsim.theory import interval_at
from vnsim.triggers import EventTriggered, Periodic, event_condition, transmission_interval

DEG = math.pi / 180


def G_markov_prefix_by_hand(L, alpha):
    r = L / (8 * math.cos(alpha))
    p12 = min(1.0, 0.08 * math.sqrt(math.pi * r / 2))
    p21 = min(1.0, 0.08 * math.sqrt(math.pi / 2) * math.sqrt(r) / math.expm1(0.25 * r))
    pi = p21 / (p12 + p21)
    ge = [1.0] + [pi * (1 - p12) ** (j - 1) for j in range(1, 5)] + [0.0]
    return sum((ge[k] - ge[k + 1]) * 2.0**-k for k in range(5))


def G_sdebb_by_hand(L, alpha):
    r = L / (8 * math.cos(alpha))
    y = 3.2 * math.exp(-0.25 * r) * 8 / r
    return math.exp(-y) * (1 + y)


def TI(G, L_e, rho, c):
    return math.log(1 + (1 - rho * G) / (rho * G + c)) / L_e


# --- (TI) by hand ---------------------------------------------------------------------

@pytest.mark.parametrize("G, L_e, rho, c, expected", [
    (0.1, 3.0, 1.0, 0.5, math.log(2.5) / 3),          # 1 + 0.9/0.6 = 2.5
    (0.1, 3.0, 2.0, 0.5, math.log(15 / 7) / 3),       # 1 + 0.8/0.7
    (0.1, 3.0, 1.0, 0.0, math.log(10.0) / 3),         # c = 0: T = ln(1/(ρG)) / L_e
    (0.25, 1.5, 2.0, 0.0, math.log(2.0) / 1.5),
    (0.5, 3.0, 2.0, 0.1, 0.0),                        # ρG = 1: outside Ω_x
    (0.9, 3.0, 2.0, 0.1, 0.0),                        # ρG > 1
    (0.0, 3.0, 1.0, 0.0, math.inf),                   # perfect channel, no margin
])
def test_transmission_interval_by_hand(G, L_e, rho, c, expected):
    assert float(transmission_interval(G, L_e, rho, c)) == pytest.approx(expected, rel=1e-12)


def test_schedule_by_hand_at_setpoint():
    L, a = np.array([4.0, 15.0]), np.array([20.0, -30.0]) * DEG
    t = np.array([2.5, 0.0])
    for G_kind, c, G_hand in (("markov", 3.33, G_markov_prefix_by_hand), ("sdebb", 7.77, G_sdebb_by_hand)):
        tr = self_triggered(G_kind, L_e=3.0, rho=1.0, c=c, T_floor=DT)
        t_next, outside = tr.schedule(GilbertElliott(), t, L, a)
        for i in range(2):
            assert t_next[i] - t[i] == pytest.approx(TI(G_hand(L[i], a[i]), 3.0, 1.0, c), rel=1e-9)
        assert not outside.any()


def test_first_interval_in_engine_is_TI_at_x0():
    """ST-sdebb, c = 7.77 at x(0) = (15 m, −30°): G ≈ 0.0081, T_1 = ln(1 + (1 − G)/(G + 7.77))/3 ≈ 0.040 s."""
    s = run(make_scenario(AlphaL(), GilbertElliott(), make_trigger("self-sdebb", c=7.77), runs=1,
                          horizon=0.2))
    T1 = TI(G_sdebb_by_hand(15.0, -30 * DEG), 3.0, 1.0, 7.77)
    assert 0.0395 < T1 < 0.0405
    assert tx_log(s).t[1] == pytest.approx(T1, rel=1e-12)


def test_event_condition_by_hand():
    xbar = np.array([[0.5, -0.2], [0.5, -0.2], [0.0, 0.0]])
    e = np.array([[0.1], [-0.07], [1e-12]])
    # σ |x̄|_inf = 0.1591 · 0.5 = 0.07955
    # component-major: e[c], xbar[c] are components over paths
    assert event_condition(e.T, xbar.T, 0.1591).tolist() == [True, False, True]
    assert event_condition(np.array([[0.01], [-0.2]]), np.array([[1.0]]), 0.1591).tolist() == [True]


def test_periodic_and_event_schedules():
    t = np.array([0.0, 0.3])
    t_next, out = Periodic("P", 0.04).schedule(None, t, t, t)
    np.testing.assert_allclose(t_next, [0.04, 0.34])
    assert not out.any()
    t_next, out = EventTriggered("ET").schedule(None, t, t, t)
    assert np.all(np.isinf(t_next)) and not out.any()


# --- T(x) decreasing in |x| (Theorem 1 remark) ------------------------------------------------

L_GRID = np.linspace(2.0, 40.0, 60)
A_GRID = np.linspace(0.0, 80.0, 60) * DEG


def assert_decreasing(T, strict):
    """Non-increasing, and lower at the far end. With "sdebb" and c > 0, G ~ 1e-40 near the vehicle:
    T = ln(1 + (1 − G)/(G + c))/L_e is then flat to machine precision, so only "markov" is strict."""
    assert np.all(np.isfinite(T))
    d = np.diff(T)
    assert np.all(d <= 0), f"increasing somewhere: {T}"
    assert T[-1] < T[0]
    if strict:
        assert np.all(d < 0), f"not strictly decreasing: {T}"


@pytest.mark.parametrize("rule", RULES)
@pytest.mark.parametrize("c", [0.0, 3.33])
@pytest.mark.parametrize("G", ["markov", "sdebb"])
def test_interval_decreasing_along_L(G, c, rule):
    tr, ch = self_triggered(G, c=c, T_floor=1e-9), GilbertElliott(received=rule)
    for alpha in (0.0, 20 * DEG, -40 * DEG):
        assert_decreasing(interval_at(tr, ch, L_GRID, np.full_like(L_GRID, alpha)), strict=G == "markov")


@pytest.mark.parametrize("rule", RULES)
@pytest.mark.parametrize("c", [0.0, 3.33])
@pytest.mark.parametrize("G", ["markov", "sdebb"])
def test_interval_decreasing_along_abs_alpha(G, c, rule):
    tr, ch = self_triggered(G, c=c, T_floor=1e-9), GilbertElliott(received=rule)
    for L in (2.0, 4.0, 15.0):
        T = interval_at(tr, ch, np.full_like(A_GRID, L), A_GRID)
        assert_decreasing(T, strict=G == "markov")
        np.testing.assert_allclose(interval_at(tr, ch, np.full_like(A_GRID, L), -A_GRID), T, rtol=1e-12)


# --- event-triggered: minimum interval is dt ------------------------------------------------

def test_event_triggered_min_interval_is_dt():
    """Near the set-point |x̄| is small, so the ET condition fires on consecutive grid points."""
    m = AlphaL(L0=4.0, alpha0=21 * DEG, M=0.05)
    s = run(make_scenario(m, GilbertElliott(), make_trigger("event"), runs=3, horizon=1.0, seed=2))
    assert s.interval_min == pytest.approx(DT, abs=1e-12)
    for p in range(3):
        t = tx_log(s, p).t
        np.testing.assert_allclose(t / DT, np.round(t / DT), atol=1e-6)  # on the grid
        assert np.all(np.diff(t) >= DT - 1e-12)  # at most one per grid point


# --- fallback outside Ω_x and the floor -------------------------------------------------------------

def test_fallback_outside_omega():
    """ρ = 100: ρG >= 100 · 2^{−4} > 1 everywhere (E[2^−R] >= 2^{−R̄}), so every interval is T_floor
    and all the simulated time is outside Ω_x: 100 transmissions of 0.01 s per 1 s path."""
    tr = self_triggered("markov", rho=100.0, c=0.0, T_floor=0.01)
    s = run(make_scenario(AlphaL(), GilbertElliott(), tr, runs=2, horizon=1.0))
    assert s.transmissions == 200
    assert s.interval_min == pytest.approx(0.01, rel=1e-9)
    assert s.interval_mean == pytest.approx(0.01, rel=1e-9)
    assert s.time_outside_omega == pytest.approx(2 * 1.0, rel=1e-9)


def test_no_time_outside_inside_omega():
    tr = self_triggered("markov", rho=1.0, c=3.33)
    s = run(make_scenario(AlphaL(), GilbertElliott(), tr, runs=2, horizon=1.0))
    assert s.time_outside_omega == 0.0


@settings(max_examples=200)
@given(
    L=st.floats(0.05, 200.0), alpha=st.floats(-3.2, 3.2), rho=st.floats(0.01, 100.0), c=st.floats(0.0, 100.0),
    T_floor=st.floats(1e-4, 0.1), L_e=st.floats(0.1, 10.0), G=st.sampled_from(["markov", "sdebb"]),
    rule=st.sampled_from(RULES),
)
def test_schedule_never_below_floor(L, alpha, rho, c, T_floor, L_e, G, rule):
    tr = self_triggered(G, L_e=L_e, rho=rho, c=c, T_floor=T_floor)
    t_next, outside = tr.schedule(GilbertElliott(received=rule), np.array([1.0]), np.array([L]),
                                  np.array([alpha]))
    T = t_next[0] - 1.0
    assert not np.isnan(T)
    assert T >= T_floor * (1 - 1e-12)
    if outside[0]:
        assert T == pytest.approx(T_floor)


@settings(max_examples=6)
@given(seed=st.integers(0, 2**31), G=st.sampled_from(["markov", "sdebb"]))
def test_engine_intervals_never_below_floor(seed, G):
    """A huge margin c makes (TI) tiny (~1e-4 s), so the floor 0.02 s binds at every transmission."""
    tr = self_triggered(G, c=1000.0, T_floor=0.02)
    s = run(make_scenario(AlphaL(M=0.05), GilbertElliott(), tr, runs=2, horizon=0.5, seed=seed))
    assert s.interval_min >= 0.02 - 1e-12
    assert s.interval_min == pytest.approx(0.02, rel=1e-9)
    assert s.time_outside_omega == 0.0  # the floor is not the fallback


def test_event_trigger_weights_off_by_default_and_the_weighted_norm_when_given():
    """Issue 19: ``weights`` (one per component of x̄) make the threshold σ max_c w_c |x̄_c|; None: the paper's."""
    from vnsim.triggers.event_triggered import event_fires

    e = np.array([[0.02]])  # α − α̂ (rad)
    xbar = np.array([[11.0, 0.1]])  # (L − L_d, α − α_d): the 11 m error dominates the paper's norm
    paper = EventTriggered("ET", 0.1591)
    assert paper.params().tolist() == [0.1591] and paper.weights is None
    assert not paper.fires(e, xbar)[0]  # 0.02 < 0.1591 × 11
    alpha_only = EventTriggered("ETw", 0.1591, weights=(0, 1))
    assert alpha_only.params().tolist() == [0.1591, 0.0, 1.0]
    assert alpha_only.fires(e, xbar)[0]  # 0.02 > 0.1591 × 0.1
    assert event_fires(e.T, xbar.T, np.array([0.1591, 1.0, 1.0]))[0] == paper.fires(e, xbar)[0]
    with pytest.raises(ValueError, match="weights"):
        EventTriggered("bad", weights=(0, 0))


def test_weighted_event_trigger_config_and_rate(tmp_path):
    from vnsim.api import load_scenario
    from vnsim.config import ConfigError
    from vnsim.engine import reference

    runs = {}
    for w in (None, (0.0, 1.0)):
        trig = EventTriggered("ET", 0.1591, weights=w)
        scn = make_scenario(AlphaL(), GilbertElliott(), trig, horizon=1.0, runs=1)
        runs[w] = reference.run_chunk(scn, trig, np.arange(1)).transmissions
    assert runs[(0.0, 1.0)] > runs[None]  # without the 11 m distance error in the norm the threshold is lower
    src = ("[scenario]\nname = 'w'\nhorizon = 0.2\n[vehicle]\nmodel = 'alpha-L'\n[channel]\nmodel = 'ideal'\n"
           "[[trigger]]\nname = 'ET'\nkind = 'event'\nweights = {w}\n")
    f = tmp_path / "w.toml"
    f.write_text(src.format(w="[0, 1]"))
    assert load_scenario(f).triggers[0].weights == (0.0, 1.0)
    for bad in ("[1]", "[0, 0]", "[-1, 1]"):
        f.write_text(src.format(w=bad))
        with pytest.raises(ConfigError, match="weights"):
            load_scenario(f)


@pytest.mark.slow
def test_weighted_event_trigger_fast_equals_reference():
    from helpers import assert_same

    from vnsim.engine import fast, reference

    trig = EventTriggered("ETw", 0.1591, weights=(0.0, 1.0))
    scn = make_scenario(AlphaL(), GilbertElliott(), trig, horizon=1.0, runs=2)
    a, b = reference.run_chunk(scn, trig, np.arange(2)), fast.run_chunk(scn, trig, np.arange(2))
    assert a.transmissions > 2
    assert_same(a, b)  # every field, sample paths included
