"""Platoons (issue 12): Ploeg's CACC over one link per follower, K links per path in both engines."""

from pathlib import Path

import numpy as np
import pytest
from helpers import BLOCK_ARGS, assert_same, kernel_group_name, make_scenario
from scipy.integrate import solve_ivp

from vnsim.channel import GilbertElliott, Ideal
from vnsim.api import load_scenario
from vnsim.config import ConfigError
from vnsim.dynamics.platoon import Platoon, platoon_summary
from vnsim.engine import fast, reference
from vnsim.triggers import Periodic

BUNDLED = Path(__file__).resolve().parent.parent / "scenarios" / "platoon"


def continuous_cacc(m: Platoon, t_eval):
    """The continuous platoon with ẑ_i = u_{i−1} exactly, written from the issue's equations (DOP853)."""
    N, h, tau = m.vehicles, m.h, m.tau
    w, A = 2 * np.pi * m.frequency, m.amplitude

    def sat(v):
        return min(max(v, m.u_min), m.u_max)

    def f(t, z):
        P, V, Acc, U = z[0::4], z[1::4], z[2::4], z[3::4]
        dz = np.zeros_like(z)
        for i in range(N):
            if i == 0:  # the sinusoid's a_ref = A ω cos ωt through the inverse of the two lags
                q = sat(A * w * (np.cos(w * t) - (h + tau) * w * np.sin(w * t) - h * tau * w * w * np.cos(w * t)))
            else:
                d = P[i - 1] - P[i] - m.car_length
                q = sat(m.kp * (d - (m.standstill + h * V[i])) + m.kd * (V[i - 1] - V[i] - h * Acc[i]) + sat(U[i - 1]))
            dz[4 * i], dz[4 * i + 1] = V[i], Acc[i]
            dz[4 * i + 2] = (sat(U[i]) - Acc[i]) / tau
            dz[4 * i + 3] = (q - U[i]) / h
        return dz

    sol = solve_ivp(f, (0.0, t_eval[-1]), m.initial_state()[1:], method="DOP853", t_eval=t_eval,
                    rtol=1e-11, atol=1e-11)
    return sol.y.T


def test_ideal_every_dt_matches_continuous_cacc_within_resolution():
    """Ideal channel, a transmission every dt: the platoon is the continuous CACC (ẑ = u) up to what
    the links hold: |u_i − u_i^cont| stays within the box's half-width (the quantizer's resolution
    over a hold), and the deviation is first order in the hold (halving dt halves it)."""
    m = Platoon(vehicles=4, profile="sinusoid", amplitude=1.0, frequency=0.2)
    dev = {}
    for dt in (0.01, 0.005):
        scn = make_scenario(m, Ideal(packets=8), [Periodic("every-dt", dt)], horizon=4.0, dt=dt, runs=1,
                            sample_paths=1, seed=1)
        s = reference.run_chunk(scn, scn.triggers[0], np.arange(1))
        st = s.samples[0]["state"]
        t = np.arange(st.shape[0]) * dt
        Z = continuous_cacc(m, t)
        X = st[:, 1:1 + 4 * m.vehicles]
        U = st[:, -m.n_links:]
        du = np.abs(X[:, 3::4] - Z[:, 3::4])
        assert du.max() <= U.max(), (du.max(), U.max())
        assert np.abs(X[:, 0::4] - Z[:, 0::4]).max() < 0.05  # m, over 4 s
        dev[dt] = np.abs(X - Z).max()
        assert s.saturations == 0
    assert 0.4 < dev[0.005] / dev[0.01] < 0.6, dev


@pytest.mark.parametrize("period", [0.01, 0.1])
def test_ideal_channel_string_stable(period):
    """Ideal channel, updates every 10 ms or 0.1 s: max_t |e_i| does not grow along the platoon
    (Ploeg's Γ(s) = 1/(hs + 1) for identical vehicles).

    With R̄ = 8 packets, so that the hold, not the quantizer, moves the errors. With R̄ = 4 the
    certified box (D = 21 m/s³) leaves ẑ coarse — U⁺ ≈ 0.013 m/s² at 10 ms, ≈ 0.15 m/s² at
    0.1 s — and that noise, independent per link, does not shrink along the platoon: max |e_i|
    then is not monotone (measured: 0.0096, 0.0094, 0.0081, 0.0075, 0.0086, … m at 10 ms).
    """
    m = Platoon(vehicles=6, profile="sinusoid", amplitude=1.0, frequency=0.2)
    scn = make_scenario(m, Ideal(packets=8), [Periodic("P", period)], horizon=10.0, dt=0.01, runs=1, sample_paths=1,
                        seed=1)
    s = reference.run_chunk(scn, scn.triggers[0], np.arange(1))
    emax = s.error_max()[0][:m.n_links]
    assert emax[0] > 1e-4  # the holds do move the spacing errors
    assert np.all(np.diff(emax) <= 1e-12 * emax[0]), emax
    block = platoon_summary(m, s)
    assert block["string_stability_inf"] <= 1.0 and block["collisions"] == 0
    assert s.saturations == 0


def test_links_due_together_transmit_in_link_order_with_own_counters():
    m = Platoon(vehicles=4, profile="brake", at=0.2, decel=3.0, to=20.0)
    scn = make_scenario(m, GilbertElliott(power=16.0), [Periodic("P", 0.05)], horizon=0.5, dt=0.01, runs=2,
                        sample_paths=1, seed=1)
    s = reference.run_chunk(scn, scn.triggers[0], np.arange(2))
    tx, links = s.samples[0]["tx"], s.samples[0]["tx_link"]
    assert len(tx) == 10 * 3
    assert np.array_equal(links, np.tile(np.arange(3), 10))  # at each time link 0, 1, 2
    assert np.all(np.diff(tx[:, 0]) >= 0)
    assert s.link_transmissions.tolist() == [20, 20, 20] and s.transmissions == 60
    assert s.link_R_counts.sum(axis=0).tolist() == s.R_counts.tolist()
    # links draw from their own streams: their R sequences differ
    R = tx[:, 1].reshape(10, 3)
    assert not (np.array_equal(R[:, 0], R[:, 1]) and np.array_equal(R[:, 1], R[:, 2]))
    assert s.sample_names[-3:] == ("U_1", "U_2", "U_3")


def test_collision_fails_with_vehicle_and_time():
    """A hard brake while the links are silent for 2 s: a follower hits its predecessor."""
    m = Platoon(vehicles=3, profile="brake", at=0.1, decel=8.0, to=0.0, v0=30.0, kp=0.05, kd=0.05, h=0.5,
                standstill=0.5)
    scn = make_scenario(m, Ideal(), [Periodic("silent", 2.0)], horizon=4.0, dt=0.01, runs=1, sample_paths=1, seed=1)
    s = reference.run_chunk(scn, scn.triggers[0], np.arange(1))
    assert s.failed_runs == 1
    (reason,) = s.failure_reasons
    assert reason == "collision (vehicle 1)"
    assert 0.1 < s.failure_times[0] < 4.0
    assert s.samples[0]["fail_reason"] == reason
    assert platoon_summary(m, s)["collisions_by_vehicle"]["1"] == 1


def test_fallback_drops_feed_forward_while_the_box_is_large_and_is_counted():
    """With a lossy link and a threshold, followers spend time in ACC fallback (counted per
    follower); the receiver's copy of the box is the engine's box after each transmission; off
    (no threshold), nothing changes and no fallback states exist."""
    kw = dict(vehicles=4, profile="sinusoid", amplitude=1.0, frequency=0.2)
    ch = GilbertElliott(power=8.0)  # r ≈ 2 at the 15.9 m gap: long bursts of losses
    on, off = Platoon(**kw, fallback=0.5), Platoon(**kw)
    res = {}
    for m in (on, off):
        scn = make_scenario(m, ch, [Periodic("P", 0.05)], horizon=5.0, dt=0.01, runs=2, sample_paths=1, seed=1)
        res[m.fallback] = reference.run_chunk(scn, scn.triggers[0], np.arange(2))
    s = res[0.5]
    fb = platoon_summary(on, s)["fallback_time"]
    assert len(fb) == 3 and all(0.0 < v < 5.0 for v in fb), fb
    assert platoon_summary(off, res[None])["fallback_time"] is None
    assert len(off.state_names) == 1 + 16 and len(on.state_names) == 1 + 16 + 3
    # right after each transmission on link l the receiver's β equals the engine's U(t_k^+) column
    st, names = s.samples[0]["state"], s.sample_names
    beta = st[:, [names.index(f"box{i}") for i in (1, 2, 3)]]
    U = st[:, [names.index(f"U_{i}") for i in (1, 2, 3)]]
    assert np.allclose(beta[0], U[0], rtol=0, atol=1e-15)  # every link transmits at t = 0 (a grid point)
    assert np.allclose(beta, U, rtol=1e-6, atol=1e-9)  # RK4 of β̇ = β/h + D vs Prop. 2's exact growth
    assert s.saturations == 0 and s.failed_runs == 0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["sinusoid", "brake"])
@pytest.mark.xdist_group(kernel_group_name(load_scenario(BUNDLED / "brake.toml")))
def test_bundled_scenarios_never_saturate(name):
    """The box contains u_{i−1} at every reception of every link (issue 12): 0 saturations.

    A property of the scenarios over their whole horizon, so on the fast engine (equal to the
    reference to the bit on these files: test_fast_engine.test_bundled_scenario); the reference took
    ~70 s a file here."""
    scn = load_scenario(BUNDLED / f"{name}.toml", runs=2)
    for trig in scn.triggers:
        s = fast.run_chunk(scn, trig, np.arange(2))
        assert s.saturations == 0 and int(s.link_saturations.sum()) == 0, trig.name
        assert s.failed_runs == 0, (trig.name, s.failure_reasons)


@pytest.mark.slow
@pytest.mark.xdist_group(kernel_group_name(make_scenario(Platoon(**BLOCK_ARGS[Platoon]), GilbertElliott())))
def test_fast_equals_reference_on_a_platoon():
    """Both engines bitwise equal on a held-out platoon (GE links; ST, ET, periodic), samples included."""
    scn = load_scenario(BUNDLED / "brake.toml", runs=3)
    m = Platoon(**BLOCK_ARGS[Platoon])  # 4 vehicles, sinusoid 1.5 m/s at 0.3 Hz, u_max 3, fallback 0.8 (helpers)
    scn = make_scenario(m, scn.channel, scn.triggers[:3], horizon=2.0, dt=0.005, runs=3, seed=7, sample_paths=2,
                        packets=4, name="held-out")
    for trig in scn.triggers:
        assert_same(reference.run_chunk(scn, trig, np.arange(3)), fast.run_chunk(scn, trig, np.arange(3)))


def test_config_errors_name_the_key(tmp_path):
    src = (BUNDLED / "brake.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(src.replace("to = 10.0", "to = 40.0"))
    with pytest.raises(ConfigError, match="to"):
        load_scenario(bad)
    bad.write_text(src.replace("vehicles = 8", "vehicles = 1"))
    with pytest.raises(ConfigError, match="vehicles"):
        load_scenario(bad)


def test_bundled_scenarios_load():
    for name in ("sinusoid", "brake"):
        scn = load_scenario(BUNDLED / f"{name}.toml")
        assert isinstance(scn.model, Platoon) and scn.model.vehicles == 8
        assert [t.kind for t in scn.triggers] == ["self", "event", "periodic", "periodic"]
        assert type(scn.channel) is GilbertElliott
        assert scn.model.error_bound().M == pytest.approx((2.5 + 8.0) / 0.5)


def test_a_saturating_leader_is_accepted_with_a_warning_that_says_what_it_does():
    """Issue 19: A = 2.5 m/s at 0.25 Hz asks for q_0 up to 6.35 m/s² > u_max = 2.5: clipped 7.4 of 20 s,
    the leader slows to 4.4 m/s. Checked against the analytic amplitude, the arccos fraction and an
    independent DOP853 integration of the clipped leader."""
    m = Platoon(vehicles=3, profile="sinusoid", amplitude=2.5, frequency=0.25, v0=25.0)
    c = m.leader_check(20.0)
    w = 2 * np.pi * 0.25
    a = 2.5 * w * np.hypot(1 - 0.25 * w * w, 1.0 * w)
    assert c["saturated"] and c["analytic_peak"] == pytest.approx(a) and a == pytest.approx(6.349, abs=1e-3)
    assert c["peak_q"][0] == pytest.approx(a, rel=1e-6) and c["peak_q"][1] == pytest.approx(-a, rel=1e-6)
    assert c["analytic_clip_fraction"] == pytest.approx(np.arccos(2.5 / a) / np.pi)  # -a > u_min: one side only
    assert c["clip_fraction"] == pytest.approx(c["analytic_clip_fraction"], abs=2e-4)  # 5 whole periods
    assert c["clip_fraction"] * 20 == pytest.approx(7.42, abs=0.01)

    def f(t, z):
        q = 2.5 * w * ((1 - 0.25 * w * w) * np.cos(w * t) - w * np.sin(w * t))
        return [z[1], (z[2] - z[1]) / 0.5, (min(max(q, -8.0), 2.5) - z[2]) / 0.5]

    sol = solve_ivp(f, (0, 20), [25.0, 0, 0], method="DOP853", rtol=1e-10, atol=1e-10, max_step=0.01)
    assert c["final_speed"] == pytest.approx(sol.y[0, -1], abs=2e-3) and c["final_speed"] == pytest.approx(4.40, abs=0.01)
    assert c["nominal_final_speed"] == pytest.approx(25 - 2.5 * w * 1.0, abs=1e-3)  # v0 + A sin(10π) − Aω(h+τ)
    msg = m.leader_warning(20.0)
    assert "vehicle.leader" in msg and "37.1%" in msg and "4.4 m/s" in msg
    # the bundled profiles are not clipped: no warning, and the same answer as unclipped
    for name in ("sinusoid", "brake"):
        scn = load_scenario(BUNDLED / f"{name}.toml")
        assert scn.model.leader_warning(scn.horizon) is None
        assert not any("vehicle.leader" in w for w in scn.config.likely_mistakes())
        assert scn.model.leader_check(scn.horizon)["clip_fraction"] == 0.0


def test_the_config_warns_about_a_clipped_leader(tmp_path):
    src = (BUNDLED / "sinusoid.toml").read_text().replace("amplitude = 1.0", "amplitude = 2.5").replace(
        "frequency = 0.2", "frequency = 0.25")
    f = tmp_path / "clip.toml"
    f.write_text(src)
    scn = load_scenario(f)
    msgs = [w for w in scn.config.likely_mistakes() if w.startswith("vehicle.leader")]
    assert len(msgs) == 1 and "clipped for" in msgs[0]


def test_string_stability_growth_rate_and_verdicts():
    """Issue 19: the slope of log max|e_i| against i, fitted per run (np.polyfit), mean with a 95% t interval."""
    from scipy.stats import t as student

    from vnsim.dynamics.platoon import string_stability

    rng = np.random.default_rng(3)
    i = np.arange(1, 8)
    for rate, want in ((-0.1, "string stable"), (0.1, "string unstable"), (0.0, "not resolved")):
        e = 0.05 * np.exp(rate * i)[None, :] * np.exp(rng.normal(0, 0.05, (30, 7)))
        b = string_stability(e)
        slopes = [np.polyfit(i, np.log(row), 1)[0] for row in e]
        h = student.ppf(0.975, 29) * np.std(slopes, ddof=1) / np.sqrt(30)
        assert b["growth_rate"] == pytest.approx(np.mean(slopes))
        assert b["growth_rate_ci95"] == pytest.approx([np.mean(slopes) - h, np.mean(slopes) + h])
        assert b["verdict"] == want, (rate, b["growth_rate_ci95"])
        r = e[:, 3] / e[:, 2]
        assert b["pair_ratio"]["4"]["mean"] == pytest.approx(r.mean()) and b["runs"] == 30
    # errors that fall steadily along the platoon while one noisy pair exceeds 1 (issue 19's 100 Hz case)
    e = np.tile([0.039, 0.030, 0.031, 0.025, 0.022, 0.020, 0.019], (20, 1)) * np.exp(rng.normal(0, 0.02, (20, 7)))
    b = string_stability(e)
    assert b["pair_ratio"]["3"]["mean"] > 1 and b["verdict"] == "string stable"
    # a run with a zero maximum has no logarithm: left out and counted
    e[0, 2] = 0.0
    assert string_stability(e)["runs_left_out"] == 1 and string_stability(e)["runs"] == 19


def test_per_run_max_spacing_is_what_the_engine_books():
    """The per-run maxima read off the sample paths average to the engine's error_max (all runs sampled)."""
    from vnsim.dynamics.platoon import per_run_max_spacing

    m = Platoon(vehicles=4, profile="sinusoid", amplitude=1.0, frequency=0.3)
    scn = make_scenario(m, GilbertElliott(packets=4), [Periodic(name="p", period=0.05)], horizon=2.0, dt=0.01, runs=3,
                        sample_paths=3, seed=1)
    s = reference.run_chunk(scn, scn.triggers[0], np.arange(3))
    e = per_run_max_spacing(m, s.samples)
    assert e.shape == (3, 3)
    assert e.mean(axis=0) == pytest.approx(s.error_max()[0][:3], rel=1e-12)
    blk = platoon_summary(m, s)["string_stability"]
    assert blk["runs"] == 3 and blk["source"].startswith("every run") and blk["verdict"] in (
        "string stable", "string unstable", "not resolved")
