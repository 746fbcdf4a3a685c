"""Dynamic box quantizer (SPEC 3.2): cell arithmetic, MSB-first refinement, containment, U_min."""

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from helpers import CHANNELS, MODELS, TRIGGER_KINDS, make_scenario, make_trigger, run, trajectory, tx_log

from vnsim.channel import GilbertElliott, Ideal
from vnsim.codec import BoxQuantizer, cell_index, decode_bits, grow, packet_bits, refine
from vnsim.dynamics import AlphaL, TwoUnicycles


def arr(*v):
    return np.array(v, float)[:, None]


# --- cell arithmetic by hand ---------------------------------------------------

def test_cell_index_by_hand_unit_box():
    # box 0 ± 1, 2 packets -> 4 cells of width 0.5: [-1,-.5) [-.5,0) [0,.5) [.5,1]
    y = arr(-1.0, -0.9, -0.2, 0.0, 0.3, 0.99, 1.0)
    idx, sat = cell_index(y, np.zeros_like(y), np.ones(len(y)), 2)
    assert idx[:, 0].tolist() == [0, 0, 1, 2, 2, 3, 3]
    assert not sat.any()  # the box is closed: both edges are inside


def test_cell_index_by_hand_offset_box():
    # box 3 ± 2 = [1, 5], 3 packets -> 8 cells of width 0.5; 2.3 is in [2.0, 2.5): cell 2
    idx, sat = cell_index(arr(2.3, 1.2, 4.8), arr(3.0, 3.0, 3.0), np.full(3, 2.0), 3)
    assert idx[:, 0].tolist() == [2, 0, 7]
    assert not sat.any()


def test_cell_index_saturation_clamps_and_flags():
    y = arr(1.1, -1.2, np.nan, 0.5)
    idx, sat = cell_index(y, np.zeros_like(y), np.ones(4), 2)
    assert sat.tolist() == [True, True, True, False]
    assert idx[0, 0] == 3 and idx[1, 0] == 0  # nearest cell


def test_packet_bits_msb_first_by_hand():
    # 5 = 101b, 2 = 010b with 3 packets; bits[p, j, c] is packet j+1's bit of component c
    bits = packet_bits(np.array([[5, 2]]), 3)
    assert bits.shape == (1, 3, 2)
    assert bits[0, :, 0].tolist() == [1, 0, 1]
    assert bits[0, :, 1].tolist() == [0, 1, 0]


@pytest.mark.parametrize("R, centre, U_plus", [
    # box [1, 5], y = 2.3, cell index 2 = 010b at 8 cells
    (0, 3.0, 2.0),   # nothing received: unchanged
    (1, 2.0, 1.0),   # first bit 0: lower half [1, 3)
    (2, 2.5, 0.5),   # bits 01: [2, 3)
    (3, 2.25, 0.25),  # bits 010: [2, 2.5)
])
def test_refine_by_hand(R, centre, U_plus):
    q = BoxQuantizer(packets=3, U_min=1e-9)
    upd = refine(arr(2.3), arr(3.0), np.array([2.0]), np.array([R]), q)
    assert upd.xhat[0, 0] == pytest.approx(centre, abs=1e-15)
    assert upd.U[0] == pytest.approx(U_plus, abs=1e-15)
    assert not upd.saturated[0]
    bits = packet_bits(cell_index(arr(2.3), arr(3.0), np.array([2.0]), 3)[0], 3)[:, :R]
    assert decode_bits(bits, arr(3.0), np.array([2.0]))[0, 0] == pytest.approx(centre, abs=1e-15)


# --- MSB-first refinement: j packets == quantizing at 2^j cells ------------------

@settings(max_examples=200)
@given(
    packets=st.integers(1, 12),
    data=st.data(),
    centre=st.floats(-10, 10),
    U=st.floats(1e-6, 10.0),
    n=st.integers(1, 3),
)
def test_prefix_of_packets_is_coarser_quantizer(packets, data, centre, U, n):
    j = data.draw(st.integers(0, packets))
    # stay 1e-6 inside the box: building y = c − U + 2Us rounds at ~1e-16 |c| / U
    s = np.array(data.draw(st.lists(st.floats(1e-6, 1.0 - 1e-6), min_size=n, max_size=n)))
    c = np.full((1, n), centre)
    y = c - U + 2 * U * s[None, :]
    Ua = np.array([U])
    idx, sat = cell_index(y, c, Ua, packets)
    assert not sat.any()
    via_bits = decode_bits(packet_bits(idx, packets)[:, :j, :], c, Ua)
    via_refine = refine(y, c, Ua, np.array([j]), BoxQuantizer(packets=packets, U_min=0.0))
    if j == 0:
        expected = c
    else:
        coarse, _ = cell_index(y, c, Ua, j)  # quantize directly at 2^j cells
        expected = c - U + (2 * U / 2**j) * (coarse + 0.5)
    tol = 1e-12 * (abs(centre) + U)
    np.testing.assert_allclose(via_bits, expected, rtol=0, atol=tol)
    np.testing.assert_allclose(via_refine.xhat, expected, rtol=0, atol=tol)
    assert via_refine.U[0] == pytest.approx(U * 2.0**-j, rel=1e-15)
    # the new box still contains y
    assert np.all(np.abs(y - via_refine.xhat) <= via_refine.U[0] * (1 + 1e-9) + tol)


def test_refine_per_path_R():
    # the same y at three paths with R = 0, 1, 2 — each path gets its own resolution
    q = BoxQuantizer(packets=2, U_min=0.0)
    y = arr(0.3, 0.3, 0.3)
    upd = refine(y, np.zeros_like(y), np.ones(3), np.array([0, 1, 2]), q)
    assert upd.xhat[:, 0].tolist() == [0.0, 0.5, 0.25]
    assert upd.U.tolist() == [1.0, 0.5, 0.25]


def test_grow_closed_form():
    # Prop. 2 by hand: U(τ) = e^{Lτ} U + (e^{Lτ} − 1) L_w M / L
    assert grow(0.1, 0.5, 3.0, 1.0, 0.0) == pytest.approx(0.1 * np.e**1.5, rel=1e-14)
    assert grow(0.1, 0.5, 3.0, 2.0, 0.3) == pytest.approx(0.1 * np.e**1.5 + (np.e**1.5 - 1) * 0.2, rel=1e-14)
    assert grow(0.1, 0.0, 3.0, 1.0, 0.5) == 0.1


# --- R = 0 changes nothing -----------------------------------------------------

@given(y=st.floats(-5, 5), c=st.floats(-5, 5), U=st.floats(1e-9, 10.0))
def test_R_zero_changes_nothing(y, c, U):
    upd = refine(arr(y), arr(c), np.array([U]), np.array([0]), BoxQuantizer(packets=4))
    assert upd.xhat[0, 0] == c and upd.U[0] == U


def test_R_zero_in_engine_predictor_only():
    """A fade over the whole horizon: x̂ follows the predictor, U grows by Prop. 2 from U0."""
    m = AlphaL()
    scn = make_scenario(m, Ideal(fades=((0.0, 10.0),)), make_trigger("periodic", period=0.1),
                        horizon=1.0, runs=1)
    s = run(scn)
    tx = tx_log(s)
    assert np.all(tx.R == 0)
    traj = trajectory(s)
    t = traj.t
    # eq:pre_alpha with α̂(0) = 0: α̂(t) = α_d (1 − e^{−K_α t})
    np.testing.assert_allclose(traj["alpha_hat"], m.alphad * (1 - np.exp(-t)), atol=1e-10)
    np.testing.assert_allclose(traj["U"], np.pi / 2 * np.exp(3.0 * t), rtol=1e-10)
    # logged U_k at t_k = k 0.1 is U0 e^{3 t_k}
    np.testing.assert_allclose(tx.U_before, np.pi / 2 * np.exp(3.0 * tx.t), rtol=1e-10)


# --- U_min floor ----------------------------------------------------------------

def test_U_min_floor_direct():
    q = BoxQuantizer(packets=4, U_min=1e-9)
    U, xhat = np.array([1.0]), arr(0.0)
    seen = []
    for _ in range(40):
        upd = refine(xhat + 0.3 * U[:, None], xhat, U, np.array([4]), q)
        xhat, U = upd.xhat, upd.U
        seen.append(U[0])
    # 16^-7 = 3.7e-9 > 1e-9 > 16^-8: the floor is reached at the 8th reception and kept
    assert seen[6] == pytest.approx(16.0**-7)
    assert all(u == 1e-9 for u in seen[7:])
    assert min(seen) >= 1e-9


@pytest.mark.parametrize("model", ["alpha-L", "unicycles"])
def test_U_min_floor_in_engine(model):
    """100 full receptions (ideal channel, period 0.01 s): U never below U_min and no saturation."""
    scn = make_scenario(MODELS[model](), Ideal(), make_trigger("periodic", period=0.01),
                        BoxQuantizer(U_min=1e-9),
                        runs=1, horizon=1.0)
    s = run(scn)
    traj, tx = trajectory(s), tx_log(s)
    assert len(tx) == 100
    assert s.saturations == 0
    # grid snapshots may sit ~1e-17 s before a transmission time (accumulated t + period)
    assert traj["U"].min() >= 1e-9 * (1 - 1e-12)
    assert tx.U_before.min() >= 1e-9
    # once on the floor, U_k before each jump is U_min grown over 0.01 s: 1e-9 e^{0.03}
    np.testing.assert_allclose(tx.U_before[20:], 1e-9 * np.exp(3.0 * 0.01), rtol=1e-6)


def test_without_floor_round_off_saturates():
    """U_min = 0: once U is below round-off, saturation is detected (SPEC 3.2's reason for U_min).

    Two unicycles: α is computed from poses while α̂ is integrated, so round-off makes them
    differ by ~1 ulp; 4 bits per 0.01 s shrink U below 1 ulp of α after ~13 receptions.
    (For the α–L model α and α̂ become bitwise equal and then follow identical arithmetic.)
    """
    scn = make_scenario(TwoUnicycles(), Ideal(), make_trigger("periodic", period=0.01),
                        BoxQuantizer(U_min=0.0),
                        runs=1, horizon=1.0)
    s = run(scn)
    assert s.saturations > 0
    assert tx_log(s).saturated[:10].sum() == 0  # the first receptions are fine


def test_saturation_detected_and_counted():
    """Force the state outside the box: U0 = 0.01 around α̂ = 0 while α(0) = −30°."""
    scn = make_scenario(AlphaL(), Ideal(), make_trigger("periodic", period=0.1), BoxQuantizer(U0=0.01),
                        runs=3, horizon=0.3)
    s = run(scn)
    assert s.saturations >= 3
    for p in range(3):
        assert tx_log(s, p).saturated[0]  # the t = 0 transmission saturated


# --- the box contains the state under the model's bound ---------------------------

@pytest.mark.slow
@settings(max_examples=12)
@given(
    seed=st.integers(0, 2**31),
    L0=st.floats(3.0, 20.0),
    alpha0_deg=st.floats(-60.0, 60.0),
    M=st.sampled_from([0.0, 0.05, 0.3]),
    kind=st.sampled_from(TRIGGER_KINDS),
    model=st.sampled_from(["alpha-L", "unicycles"]),
    channel=st.sampled_from(sorted(CHANNELS)),
)
# found by the suite: the learned trigger lets this follower go; its bearing passes ±180° and the path stops
@example(seed=2147483646, L0=3.0, alpha0_deg=41.0, M=0.0, kind="policy", model="alpha-L", channel="gilbert-elliott")
def test_box_contains_state(seed, L0, alpha0_deg, M, kind, model, channel):
    m = MODELS[model](L0=L0, alpha0=np.deg2rad(alpha0_deg), M=M)
    scn = make_scenario(m, CHANNELS[channel](), make_trigger(kind), runs=2, horizon=1.0, seed=seed)
    s = run(scn)
    # a far, badly received follower may lose the link (i.i.d. outage at L0 ≈ 13 m receives ~12% of
    # packets); that is a failure, not a saturation — saturations are counted over all paths. A lost
    # α–L follower's bearing may run away within the lost-link grace and stop the path at ±180° (seen
    # with the learned trigger, which has no Theorem 1 guarantee: seed 2147483646, L0 = 3, α0 = 41°).
    assert set(s.failure_reasons) <= {"lost link", "lost link at horizon", "bearing beyond ±180°"}
    assert s.saturations == 0
    for p in range(2):
        traj = trajectory(s, p)
        alpha = m.measured(traj.stack(m.state_names))[:, 0]
        live = np.isfinite(alpha)  # a failed path's trajectory is NaN after the state that failed
        # on the whole grid, not only at transmissions: |α − α̂| <= U(t)
        assert np.all((np.abs(alpha - traj["alpha_hat"]) <= traj["U"] * (1 + 1e-9) + 1e-12)[live])
        assert traj["U"][live].min() >= scn.quantizer.U_min * (1 - 1e-12)


@settings(max_examples=8)
@given(seed=st.integers(0, 2**31), M=st.sampled_from([0.0, 0.2]), kind=st.sampled_from(TRIGGER_KINDS))
def test_box_contains_state_linear(seed, M, kind):
    from vnsim.dynamics import Linear

    m = Linear(x0=(1.0, -0.5), M=M)
    scn = make_scenario(m, GilbertElliott(), make_trigger(kind), BoxQuantizer(U0=2.0), runs=2, horizon=1.0,
                        seed=seed)
    s = run(scn)
    assert s.saturations == 0
    traj = trajectory(s)
    e = np.abs(traj.stack(m.state_names) - traj.stack([f"{n}_hat" for n in m.tx_names])).max(axis=1)
    assert np.all(e <= traj["U"] * (1 + 1e-9) + 1e-12)


def test_zoom_out_grows_the_box_until_the_state_is_inside():
    """``on_saturation = "zoom-out"``: with a reception the box grows by the factor until y is inside
    (then the usual refinement); without one nothing changes (the decoder learnt nothing)."""
    q = BoxQuantizer(on_saturation="zoom-out", zoom_factor=2.0, packets=4)
    y, xhat, U = np.array([[5.3]]), np.array([[0.0]]), np.array([1.0])
    up = refine(y, xhat, U, np.array([2]), q)
    assert up.saturated[0]  # still counted: the state was outside the box it was sent in
    # 1 → 2 → 4 → 8 contains 5.3; R = 2 cuts [−8, 8] into 4 cells of width 4: 5.3 is in [4, 8]
    assert up.U[0] == pytest.approx(8.0 / 4) and up.xhat[0, 0] == pytest.approx(6.0)
    assert abs(y[0, 0] - up.xhat[0, 0]) <= up.U[0]  # the refined box holds the state
    none = refine(y, xhat, U, np.array([0]), q)
    assert none.saturated[0] and none.U[0] == 1.0 and none.xhat[0, 0] == 0.0
    counted = refine(y, xhat, U, np.array([2]), BoxQuantizer(packets=4))  # the paper's: clamp to the edge
    assert counted.saturated[0] and counted.U[0] == 0.25 and not abs(y[0, 0] - counted.xhat[0, 0]) <= counted.U[0]


def test_antenna_bound_intersects_at_receptions_only():
    """``bound = "antenna"``: a reception proves |α| < π/2, so the box is cut to the range first."""
    q = BoxQuantizer(bound="antenna", packets=4)
    half = np.pi / 2
    bounds = np.array([[-half, half]])
    y, xhat, U = np.array([[0.3]]), np.array([[2.0]]), np.array([3.0])  # box [−1, 5] ∩ range = [−1, π/2]
    up = refine(y, xhat, U, np.array([1]), q, bounds)
    lo, hi = -1.0, half
    c, u = 0.5 * (lo + hi), 0.5 * (hi - lo)
    assert not up.saturated[0]
    assert up.U[0] == pytest.approx(u / 2) and up.xhat[0, 0] == pytest.approx(c + u / 2)  # 0.3 > c: upper half
    same = refine(y, xhat, U, np.array([0]), q, bounds)
    assert same.U[0] == 3.0 and same.xhat[0, 0] == 2.0


def test_a_box_that_misses_the_range_is_a_saturation_with_or_without_the_bound():
    """Issue 19: y = 0.5, box 3 ± 1 misses (−π/2, π/2): saturated with the antenna bound too (never hidden)."""
    half = np.pi / 2
    bounds = np.array([[-half, half]])
    y, xhat, U = np.array([[0.5]]), np.array([[3.0]]), np.array([1.0])
    for q in (BoxQuantizer(packets=4), BoxQuantizer(packets=4, bound="antenna")):
        for R in (0, 1, 4):
            assert refine(y, xhat, U, np.array([R]), q, bounds).saturated[0], (q.bound, R)
    # inside the box: no saturation with the bound, and the cut keeps y inside the new box
    inside = refine(np.array([[2.5]]), np.array([[2.0]]), np.array([1.0]), np.array([1]),
                    BoxQuantizer(packets=4, bound="antenna"), np.array([[-3.0, 3.0]]))
    assert not inside.saturated[0]


def test_always_bounded_cut_at_every_transmission_keeps_the_estimate_when_nothing_arrives():
    """qp[Q_BOUND] = 2 (tx_always_bounded, the platoon links): R = 0 shrinks U around x̂, R >= 1 intersects."""
    from vnsim.codec.quantizer import Q_BOUND, box_update, quantizer_params

    qp = quantizer_params(BoxQuantizer(packets=4))
    qp[Q_BOUND] = 2.0
    bounds = np.array([[-8.0, 2.5]])
    xh = np.array([1.0])
    U, sat = box_update(np.array([-2.0]), xh, 40.0, 0, qp, bounds)  # a silent link's box of 40 m/s²
    assert xh[0] == 1.0 and U == 9.0 and not sat  # max(1 − (−8), 2.5 − 1): centred at x̂, holds the range
    xh = np.array([1.0])
    U, sat = box_update(np.array([-2.0]), xh, 40.0, 1, qp, bounds)
    assert U == pytest.approx(10.5 / 4) and not sat  # the range [−8, 2.5], halved
    assert abs(-2.0 - xh[0]) <= U
    xh = np.array([30.0])  # the box 30 ± 1 misses the range: counted, at R = 0 too
    assert box_update(np.array([-2.0]), xh, 1.0, 0, qp, bounds)[1]
    # mode 1 (antenna) does nothing at R = 0
    qp[Q_BOUND] = 1.0
    xh = np.array([1.0])
    assert box_update(np.array([-2.0]), xh, 40.0, 0, qp, bounds) == (40.0, False) and xh[0] == 1.0
