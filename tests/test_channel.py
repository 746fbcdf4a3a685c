"""Channels (SPEC 3.3): Gilbert–Elliott chain, antenna, deep fades, R rules, i.i.d. outage, ideal."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from helpers import ANTENNA_CHANNELS, CHANNELS, RULES, TRIGGER_KINDS, make_scenario, make_trigger, run, tx_log

from vnsim.channel import (
    SDEBB, GilbertElliott, Ideal, IIDOutage, in_fade, n_step_good, received_packets, reception_probability,
    stationary_good, transition_probs,
)
from vnsim.dynamics import AlphaL

DEG = np.pi / 180
#: states (L m, α rad) from the set-point to the far, bad channel, plus the clipped p12 = 1 regime
STATES = [(4.0, 20 * DEG), (15.0, -30 * DEG), (8.0, 45 * DEG), (30.0, 0.0), (2.0, -70 * DEG), (900.0, 0.0)]


def probs_by_hand(L, alpha, p=8.0):
    """SPEC 3.3 formulas, typed again with the math module."""
    r = L / (p * math.cos(alpha))
    p12 = min(1.0, 0.08 * math.sqrt(math.pi * r / 2))
    p21 = min(1.0, 0.08 * math.sqrt(math.pi / 2) * math.sqrt(r) / math.expm1(0.25 * r))
    return p12, p21


def chain_matrix(p12, p21):
    """Transition matrix, state order (good, bad)."""
    return np.array([[1 - p12, p12], [p21, 1 - p21]])


def simulate_chain(pi_g, p12, p21, packets, n, rng):
    """Independent Monte Carlo of the chain from stationarity: one step before each packet."""
    g = rng.random(n) < pi_g
    X = np.zeros((n, packets), bool)
    for j in range(packets):
        u = rng.random(n)
        g = np.where(g, u >= p12, u < p21)
        X[:, j] = g
    return X


# --- transition probabilities and the n-step closed form -----------------------------

@pytest.mark.parametrize("L, alpha", STATES)
def test_transition_probs_by_hand(L, alpha):
    p12, p21 = transition_probs(np.array([L]), np.array([alpha]), 8.0)
    e12, e21 = probs_by_hand(L, alpha)
    assert p12[0] == pytest.approx(e12, rel=1e-12)
    assert p21[0] == pytest.approx(e21, rel=1e-12, abs=1e-300)


def test_transition_probs_clip():
    # 0.08 sqrt(π r / 2) >= 1  ⇔  r >= 2 / (π 0.08²) ≈ 99.5: p12 clipped to exactly 1
    p12, p21 = transition_probs(np.array([8.0 * 100.0, 8.0 * 99.0]), np.zeros(2), 8.0)
    assert p12[0] == 1.0 and p12[1] < 1.0
    # p21 > 1 for small r (sqrt(r)/(e^{r/4}−1) ~ 4/sqrt(r)): clipped to 1
    _, p21 = transition_probs(np.array([1e-4]), np.zeros(1), 8.0)
    assert p21[0] == 1.0


@settings(max_examples=300)
@given(p12=st.floats(0.0, 1.0), p21=st.floats(0.0, 1.0), n=st.integers(0, 300), good=st.booleans())
def test_n_step_closed_form_equals_matrix_power(p12, p21, n, good):
    Pn = np.linalg.matrix_power(chain_matrix(p12, p21), n)
    expected = Pn[0 if good else 1, 0]
    got = n_step_good(np.array([good]), np.array([p12]), np.array([p21]), np.array([n]))[0]
    assert got == pytest.approx(expected, abs=1e-10)


@given(p12=st.floats(1e-6, 1.0), p21=st.floats(1e-6, 1.0))
def test_stationary_is_invariant(p12, p21):
    pi = stationary_good(p12, p21)
    v = np.array([pi, 1 - pi]) @ chain_matrix(p12, p21)
    assert v[0] == pytest.approx(pi, abs=1e-12)


# --- law of R and E[2^-R] ----------------------------------------------------------

@pytest.mark.parametrize("rule", RULES)
@pytest.mark.parametrize("name", sorted(CHANNELS))
def test_law_sums_to_one(name, rule):
    ch = CHANNELS[name](received=rule)
    L = np.array([0.5, 4.0, 15.0, 60.0, 900.0, 4.0, 4.0, 4.0])
    a = np.array([0.0, 20.0, -30.0, 80.0, 0.0, 89.99, 90.0, -120.0]) * DEG
    law = ch.distribution(L, a)
    assert law.shape == (8, ch.packets + 1)
    assert np.all(law >= -1e-15)
    np.testing.assert_allclose(law.sum(axis=-1), 1.0, atol=1e-12)


def exact_law_by_hand(L, alpha, rule, packets=4):
    """Prefix: P(R >= j) = π_G (1 − p12)^{j−1}; count: sum over all 2^R̄ reception patterns."""
    p12, p21 = probs_by_hand(L, alpha)
    pi = p21 / (p12 + p21)
    law = np.zeros(packets + 1)
    if rule == "prefix":
        ge = [1.0] + [pi * (1 - p12) ** (j - 1) for j in range(1, packets + 1)] + [0.0]
        return np.array([ge[r] - ge[r + 1] for r in range(packets + 1)])
    P = chain_matrix(p12, p21)
    for pattern in range(2**packets):
        xs = [(pattern >> j) & 1 for j in range(packets)]
        # first step from stationarity stays stationary
        prob = pi if xs[0] else 1 - pi
        for a, b in zip(xs, xs[1:]):
            prob *= P[1 - a, 1 - b]
        law[sum(xs)] += prob
    return law


@pytest.mark.parametrize("rule", RULES)
@pytest.mark.parametrize("L, alpha", STATES[:5])
def test_ge_law_by_hand(L, alpha, rule):
    law = GilbertElliott(received=rule).distribution(np.array(L), np.array(alpha))
    np.testing.assert_allclose(law, exact_law_by_hand(L, alpha, rule), atol=1e-12)


@pytest.mark.parametrize("rule", RULES)
@pytest.mark.parametrize("L, alpha", STATES)
def test_ge_expected_resolution_vs_monte_carlo(L, alpha, rule):
    """Exact E[2^−R] and law of R against an independent simulation of the chain (5σ)."""
    ch = GilbertElliott(received=rule)
    law = ch.distribution(np.array([L]), np.array([alpha]))[0]
    p12, p21 = transition_probs(np.array([L]), np.array([alpha]), 8.0)
    n = 200_000
    X = simulate_chain(stationary_good(p12, p21)[0], p12[0], p21[0], ch.packets, n, np.random.default_rng(1))
    R = X.sum(axis=1) if rule == "count" else np.cumprod(X, axis=1).sum(axis=1)
    y = 2.0 ** -R
    assert abs(y.mean() - law @ 2.0 ** -np.arange(5)) <= 5 * y.std() / math.sqrt(n) + 1e-9
    freq = np.bincount(R, minlength=5) / n
    assert np.all(np.abs(freq - law) <= 5 * np.sqrt(law * (1 - law) / n) + 1e-12)


@pytest.mark.parametrize("rule", RULES)
@pytest.mark.parametrize("name", sorted(CHANNELS))
@pytest.mark.parametrize("L, alpha", [(4.0, 20 * DEG), (15.0, -30 * DEG)])
def test_deliver_samples_the_distribution(name, rule, L, alpha):
    """The sampler used by the engine (init_state + deliver at t = 0) has the law ``distribution``."""
    ch = CHANNELS[name](received=rule)
    n = 100_000
    rng = np.random.default_rng(2)
    Ls, As = np.full(n, L), np.full(n, alpha)
    g = ch.init_state(Ls, As, rng.random(n))
    R, _ = ch.deliver(np.zeros(n), Ls, As, Ls, As, np.zeros(n), g, rng.random((n, ch.packets + 1)))
    law = ch.distribution(np.array([L]), np.array([alpha]))[0]
    freq = np.bincount(R, minlength=ch.packets + 1) / n
    assert np.all(np.abs(freq - law) <= 5 * np.sqrt(law * (1 - law) / n) + 1e-12)


# --- evolution between transmissions ----------------------------------------------

@pytest.mark.parametrize("slot, n_slots", [(0.001, 7), (0.001, 0), (0.002, 25), (None, 40)])
def test_gap_evolution(slot, n_slots):
    """From the bad state, P(packet 1 received) = [P_prev^n P_now]_{B,G}, n = gap / slot (0 if frozen)."""
    ch = GilbertElliott(slot=slot)
    (Lp, ap), (L, a) = (15.0, -30 * DEG), (4.0, 20 * DEG)  # the gap uses the state at its start
    gap = n_slots * (slot or 0.001)
    n = 200_000
    rng = np.random.default_rng(3)
    X, _ = ch.packets_received(np.full(n, L), np.full(n, a), np.full(n, Lp), np.full(n, ap), np.full(n, gap),
                               np.zeros(n, bool), rng.random((n, ch.packets + 1)))
    steps = 0 if slot is None else n_slots
    P_prev, P_now = chain_matrix(*probs_by_hand(Lp, ap)), chain_matrix(*probs_by_hand(L, a))
    p = (np.linalg.matrix_power(P_prev, steps) @ P_now)[1, 0]
    assert abs(X[:, 0].mean() - p) <= 5 * math.sqrt(p * (1 - p) / n)


# --- received packets, by hand ---------------------------------------------------

@pytest.mark.parametrize("X, prefix, count", [
    ([1, 1, 0, 1], 2, 3), ([0, 1, 1, 1], 0, 3), ([1, 1, 1, 1], 4, 4),
    ([0, 0, 0, 0], 0, 0), ([1, 0, 0, 0], 1, 1),
])
def test_received_packets_by_hand(X, prefix, count):
    assert received_packets(np.array([X]), "prefix")[0] == prefix
    assert received_packets(np.array([X]), "count")[0] == count


# --- the directional antenna: |α| >= π/2 ------------------------------------------

EDGE = np.array([np.pi / 2, -np.pi / 2, 1.6, -2.0, np.pi, 3.5, -10.0])


def test_antenna_edge_no_nan_and_no_packets():
    n = len(EDGE)
    L = np.full(n, 4.0)
    rng = np.random.default_rng(4)
    with np.errstate(all="raise"):
        p12, p21 = transition_probs(L, EDGE, 8.0)
        assert np.all(np.isfinite(p12)) and np.all(np.isfinite(p21))
        sd = SDEBB()
        h, gam, G = sd.h(L, EDGE), sd.gamma(L, EDGE), sd.G(L, EDGE)
        assert np.all(h == 0.0) and np.all(np.isfinite(gam)) and np.all(G == 1.0)
        for name in ANTENNA_CHANNELS:
            for rule in RULES:
                ch = CHANNELS[name](received=rule)
                law = ch.distribution(L, EDGE)
                assert np.all(np.isfinite(law))
                np.testing.assert_array_equal(law[:, 0], 1.0)  # R = 0 surely
                g = ch.init_state(L, EDGE, np.zeros(n))  # u = 0 would pick "good" for any π_G > 0
                R, g2 = ch.deliver(np.zeros(n), L, EDGE, L, EDGE, np.full(n, 0.05), g, np.zeros((n, 5)))
                assert np.all(R == 0)
                R, _ = ch.deliver(np.zeros(n), L, EDGE, L, EDGE, np.full(n, 0.05), np.ones(n, bool),
                                  rng.random((n, 5)))
                assert np.all(R == 0)
        for kind in ("self-markov", "self-sdebb"):
            tr = make_trigger(kind, T_floor=0.002)
            t_next, outside = tr.schedule(GilbertElliott(), np.zeros(n), L, EDGE)
            assert np.all(np.isfinite(t_next)) and np.all(outside)
            np.testing.assert_array_equal(t_next, 0.002)


def test_just_inside_antenna_no_nan():
    a = np.array([np.pi / 2 - 1e-12, -(np.pi / 2 - 1e-9), 1.5])
    L = np.full(3, 4.0)
    with np.errstate(invalid="raise"):
        for name in sorted(CHANNELS):
            assert np.all(np.isfinite(CHANNELS[name]().distribution(L, a)))
        assert np.all(np.isfinite(SDEBB().G(L, a)))


# --- deep fade -------------------------------------------------------------------

def test_in_fade_half_open():
    fades = ((3.0, 0.6), (5.0, 0.1))
    t = np.array([2.999, 3.0, 3.3, 3.5999, 3.6, 5.05, 5.1])
    assert in_fade(t, fades).tolist() == [False, True, True, True, False, True, False]


@pytest.mark.parametrize("rule", RULES)
@pytest.mark.parametrize("name", sorted(CHANNELS))
def test_deliver_in_fade_drops_everything(name, rule):
    ch = CHANNELS[name](received=rule, fades=((3.0, 0.6),))
    n = 200
    L, a = np.full(n, 4.0), np.full(n, 20 * DEG)  # the best channel of the paper
    rng = np.random.default_rng(5)
    R, _ = ch.deliver(np.full(n, 3.2), L, a, L, a, np.full(n, 0.01), np.ones(n, bool), rng.random((n, 5)))
    assert np.all(R == 0)
    R, _ = ch.deliver(np.full(n, 3.6), L, a, L, a, np.full(n, 0.01), np.ones(n, bool), rng.random((n, 5)))
    assert R.max() > 0  # the end of the fade is open: packets come through again


@pytest.mark.parametrize("kind", TRIGGER_KINDS)
@pytest.mark.parametrize("name", sorted(CHANNELS))
def test_engine_fade_has_no_reception(name, kind):
    fade = (0.3, 0.3)
    m = AlphaL(L0=5.0, alpha0=10 * DEG, M=0.05)
    scn = make_scenario(m, CHANNELS[name](fades=(fade,)), make_trigger(kind), runs=2, horizon=1.0, seed=7)
    s = run(scn)
    n_in = 0
    for p in range(2):
        tx = tx_log(s, p)
        inside = (tx.t >= fade[0]) & (tx.t < fade[0] + fade[1])
        assert np.all(tx.R[inside] == 0)
        n_in += inside.sum()
        assert tx.R[~inside].max() > 0
    if kind != "event":
        assert n_in > 0  # the test is not vacuous


# --- i.i.d. outage and ideal ----------------------------------------------------------

def test_reception_probability_by_hand():
    w = reception_probability(np.array([4.0, 15.0]), np.array([20.0, -30.0]) * DEG, 8.0, 0.1, 2.0)
    assert w[0] == pytest.approx(math.exp(-0.1 * 16 / (8 * math.cos(20 * DEG))), rel=1e-12)  # ≈ 0.81
    assert w[1] == pytest.approx(math.exp(-0.1 * 225 / (8 * math.cos(30 * DEG))), rel=1e-12)  # ≈ 0.04


@pytest.mark.parametrize("packets", [1, 4, 7])
@pytest.mark.parametrize("L, alpha", [(4.0, 20 * DEG), (15.0, -30 * DEG), (8.0, 60 * DEG)])
def test_iid_law(L, alpha, packets):
    ch_c, ch_p = IIDOutage(received="count", packets=packets), IIDOutage(received="prefix", packets=packets)
    w = math.exp(-0.1 * L**2 / (8 * math.cos(alpha)))
    binom = [math.comb(packets, r) * w**r * (1 - w) ** (packets - r) for r in range(packets + 1)]
    np.testing.assert_allclose(ch_c.distribution(np.array(L), np.array(alpha)), binom, atol=1e-14)
    geom = [w**r * (1 - w) for r in range(packets)] + [w**packets]  # first loss after r packets
    np.testing.assert_allclose(ch_p.distribution(np.array(L), np.array(alpha)), geom, atol=1e-14)


@pytest.mark.parametrize("rule", RULES)
@pytest.mark.parametrize("packets", [1, 4, 30])
def test_ideal_gives_all_packets(packets, rule):
    ch = Ideal(packets=packets, received=rule)
    n = 50
    rng = np.random.default_rng(6)
    L, a = rng.uniform(0.5, 50, n), rng.uniform(-1.5, 1.5, n)
    R, _ = ch.deliver(np.zeros(n), L, a, L, a, np.full(n, 0.1), ch.init_state(L, a, rng.random(n)),
                      rng.random((n, packets + 1)))
    assert np.all(R == packets)
    law = ch.distribution(L, a)
    np.testing.assert_array_equal(law[:, -1], 1.0)


@pytest.mark.slow  # a fresh process that compiles the channel's loop: ~3 s
def test_the_channel_law_loop_in_a_fresh_process_binds_vnsim_s_functions():
    """``Channel.distribution`` compiles a loop over states with the compiled namespace; in a process where no
    engine was imported first it must still bind vnsim's own elementary functions (and ``where``), so its
    law equals, to the bit, the law the reference engine's namespace computes from the same source."""
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent("""
        import numpy as np
        from vnsim.channel import GilbertElliott
        ch = GilbertElliott()
        L, a = np.array([4.0, 12.5, 30.0]), np.array([0.3, -1.2, 0.01])
        got = ch.distribution(L, a)
        from vnsim.kernel.binding import LIBM, bind
        law = bind(type(ch).math.law, LIBM, {})
        want = np.zeros((3, ch.packets + 1))
        for i in range(3):
            law(float(L[i]), float(a[i]), ch.params(), want[i])
        assert got.view(np.int64).tolist() == want.view(np.int64).tolist(), (got, want)
        print("ok")
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-2000:]
