"""Reference engine (SPEC 4): determinism, chunk independence, failures, transmission times."""

import dataclasses
import math

import numpy as np
import pytest
from helpers import (
    DT, TRIGGER_KINDS, assert_same, chunk, differences, make_scenario, kernel_group_name, make_trigger, model, model_params, run, same,
    trajectory, tx_log,
)

from vnsim.channel import GilbertElliott, Ideal, IIDOutage
from vnsim.codec import BoxQuantizer
from vnsim.dynamics import AlphaL
from vnsim.records import SamplePaths

DEG = math.pi / 180


# --- determinism ------------------------------------------------------------------

@pytest.mark.parametrize("kind", TRIGGER_KINDS)
def test_same_seed_identical_summary(kind):
    scn = make_scenario(AlphaL(M=0.1), GilbertElliott(), make_trigger(kind), runs=3, horizon=0.6, seed=11)
    a, b = run(scn), run(scn)
    assert_same(a, b)  # every field, sample paths included
    # and the comparison can fail: another seed gives other draws
    c = run(dataclasses.replace(scn, seed=12))
    assert differences(a, c, skip=("samples",)) != []


# --- a path does not depend on its batch ------------------------------------------------

@pytest.mark.parametrize("kind", TRIGGER_KINDS)
@pytest.mark.parametrize("tag, channel",
                         model_params(GilbertElliott) + [("alpha-L", IIDOutage)])
def test_path_alone_equals_path_in_batch(tag, kind, channel):
    scn = make_scenario(model(tag, disturbance=0.1), channel(), make_trigger(kind), runs=8, horizon=0.6, seed=5,
                        sample_paths=4)
    alone, batch = chunk(scn, [3]), chunk(scn, np.arange(8))
    ta, tb = trajectory(alone, 3), trajectory(batch, 3)
    assert same(tx_log(alone, 3), tx_log(batch, 3)), "transmission log of path 3 depends on the batch"
    diff = np.nanmax(np.abs(ta.stack(list(ta)) - tb.stack(list(ta))))
    assert same(ta, tb), f"trajectory of path 3 depends on the batch (max diff {diff:.3g})"


@pytest.mark.parametrize("kind", TRIGGER_KINDS)
def test_chunk_size_does_not_change_stats(kind):
    """Bitwise, sums over paths included (SPEC 4: chunking never changes results)."""
    scn = make_scenario(AlphaL(M=0.1), GilbertElliott(), make_trigger(kind), runs=5, horizon=0.6, seed=3,
                        sample_paths=5)
    ref = run(scn, chunk=5)
    for c in (2, 3):
        other = run(scn, chunk=c)
        assert_same(ref, other)  # every field, sample paths included
        for name in ("interval_mean", "interval_min", "time_outside_omega", "received_mean"):
            assert same(float(getattr(ref, name)), float(getattr(other, name))), name
        for x, y in zip(ref.tracking_error(), other.tracking_error()):
            assert same(np.asarray(x), np.asarray(y))


# --- transmission times ------------------------------------------------------------------

@pytest.mark.parametrize("kind", TRIGGER_KINDS)
@pytest.mark.parametrize("tag", model_params())
def test_first_at_zero_all_before_horizon(tag, kind):
    scn = make_scenario(model(tag, disturbance=0.1), GilbertElliott(), make_trigger(kind), runs=2, horizon=1.0,
                        seed=1)
    s = run(scn)
    assert s.failed_runs == 0 and s.saturations == 0
    n_tx, links = 0, scn.model.n_links
    for p in range(2):
        tx = tx_log(s, p)
        for link in range(1, links + 1):  # each link its own sequence (a platoon has one per follower)
            t = tx.t[tx.link == link]
            assert t[0] == 0.0
            assert np.all(t < scn.horizon)
            assert np.all(np.diff(t) > 0)
        n_tx += len(tx.t)
    # the counters agree with the logs
    assert s.transmissions == n_tx
    assert s.n_intervals == n_tx - 2 * links
    assert s.interval_hist.sum() == s.n_intervals
    assert s.rate_counts.sum() == s.transmissions
    assert s.R_counts.sum() == s.transmissions


def test_periodic_count_and_times_by_hand():
    # period 0.0123 s (off the dt grid) over 1 s: t_k = k 0.0123, k = 0..81 (81 · 0.0123 = 0.9963)
    scn = make_scenario(AlphaL(), GilbertElliott(), make_trigger("periodic", period=0.0123), runs=2,
                        horizon=1.0)
    s = run(scn)
    assert s.transmissions == 2 * 82
    t = tx_log(s).t
    np.testing.assert_allclose(t, 0.0123 * np.arange(82), atol=1e-12)
    assert s.interval_min == pytest.approx(0.0123, abs=1e-12)
    assert s.interval_mean == pytest.approx(0.0123, abs=1e-12)


def test_periodic_on_grid_excludes_final_instant():
    # period 0.04: t = 0, 0.04, …, 0.96 (25 times); t = 1.0 is the horizon and is not a transmission
    s = run(make_scenario(AlphaL(), Ideal(), make_trigger("periodic", period=0.04), runs=3, horizon=1.0))
    assert s.transmissions == 3 * 25


# --- failures -------------------------------------------------------------------------------

def exact_feedback_scenario(model, horizon, **kw):
    """Ideal channel, 30 packets, a transmission every 10 ms: α̂ = α up to ~1e-9 (exact feedback)."""
    return make_scenario(model, Ideal(packets=30), make_trigger("periodic", period=0.01),
                         BoxQuantizer(packets=30), horizon=horizon, **kw)


def test_failure_L_reaches_zero_at_hand_time():
    """K_L = −1, L(0) = 3 < L_d = 4: with α̂ = α, dL/dt = L − 4, L = 4 − e^t hits 0 at t = ln 4."""
    scn = exact_feedback_scenario(AlphaL(L0=3.0, K_L=-1.0), 2.0, runs=2)
    s = run(scn)
    assert s.failed_runs == 2 and s.survivors == 0
    assert s.failure_reasons == {"undefined": 2}
    for t in s.failure_times:
        assert math.log(4.0) <= t <= math.log(4.0) + DT + 1e-9  # first grid point with L <= 0
    traj = trajectory(s)
    k = int(round(s.failure_times[0] / DT))
    assert 0.0 < traj["L"][k - 1] < 4.0 - math.exp((k - 1) * DT) + 1e-6  # alive just before, L = 4 − e^t
    assert traj["L"][k] <= 0.0  # the state that failed is kept at its grid point ...
    assert np.all(np.isnan(traj.stack(list(traj))[k + 1:]))  # ... and nothing after it
    rec = SamplePaths.from_stats(s)
    assert rec.failed[0] and rec.fail_time[0] == s.failure_times[0] and rec.fail_reason[0] == "undefined"


def test_failure_lost_link_at_hand_time():
    """K_α = −1/2, α(0) = 30°, α_d = 20°: with α̂ = α, α = α_d + 10° e^{t/2} reaches 90° at t = 2 ln 7;
    the path fails after lost_link_s = 1 s more outside the antenna, at 2 ln 7 + 1 ≈ 4.892 s (α = 135°
    then, inside the model's ±180°)."""
    scn = exact_feedback_scenario(AlphaL(alpha0=30 * DEG, K_alpha=-0.5), 5.2, runs=2)
    s = run(scn)
    assert s.failed_runs == 2
    assert s.failure_reasons == {"lost link": 2}
    for t in s.failure_times:
        assert abs(t - (2 * math.log(7.0) + 1.0)) <= 2 * DT


def test_failure_lost_link_at_horizon():
    """The same path with the horizon at 4.5 s: it left the antenna range at 2 ln 7 ≈ 3.892 s, less
    than lost_link_s before the end, so it fails at the horizon ("lost link at horizon")."""
    scn = exact_feedback_scenario(AlphaL(alpha0=30 * DEG, K_alpha=-0.5), 4.5, runs=2)
    s = run(scn)
    assert s.failed_runs == 2 and s.survivors == 0
    assert s.failure_reasons == {"lost link at horizon": 2}
    assert s.failure_times == [4.5, 4.5]
    assert s.samples[0]["failed"]
    # a horizon before the exit (2 ln 7) leaves it a survivor
    assert run(exact_feedback_scenario(AlphaL(alpha0=30 * DEG, K_alpha=-0.5), 3.8, runs=1)).failed_runs == 0


@pytest.mark.slow  # the fast engine's α–L × ideal variant: compiled (~50 s cold) for this test alone in the quick tier
@pytest.mark.xdist_group(kernel_group_name(exact_feedback_scenario(AlphaL(), 1.0)))
def test_failure_where_the_model_stops_meaning_anything_both_engines():
    """Issue 19: K_α = −1, α = α_d + 10° e^t passes 180° at t = ln 16 ≈ 2.773 s, before the lost-link
    grace ends (ln 7 + 1 ≈ 2.946 s): the path stops at the first grid point past ±180°, reason
    "bearing beyond ±180°", in both engines; the envelope holds nothing past that point."""
    from vnsim.engine import fast

    scn = exact_feedback_scenario(AlphaL(alpha0=30 * DEG, K_alpha=-1.0), 3.5, runs=2)
    s = run(scn)
    assert s.failure_reasons == {"bearing beyond ±180°": 2}
    for t in s.failure_times:
        assert math.log(16.0) <= t <= math.log(16.0) + DT + 1e-9
    f = fast.run_chunk(scn, scn.triggers[0], np.arange(2))
    assert f.failure_reasons == s.failure_reasons and f.failure_times == s.failure_times
    assert np.nanmax(np.degrees(s.env_max[:, 1])) <= 180.0 + 1.0  # one 1 ms step past the bound at most


def test_failure_mixed_with_survivors_metrics_over_survivors():
    """Two scenarios merged: failures are counted beside the survivors' metrics."""
    ok = run(exact_feedback_scenario(AlphaL(), 2.0, runs=2))
    bad = run(exact_feedback_scenario(AlphaL(L0=3.0, K_L=-1.0), 2.0, runs=1))
    m = ok.merge(bad)
    assert m.runs == 3 and m.failed_runs == 1 and m.survivors == 2
    assert m.transmissions == ok.transmissions  # counted over survivors only
    assert len(m.failure_times) == 1


def test_no_failure_in_nominal_runs():
    for kind in TRIGGER_KINDS:
        s = run(make_scenario(AlphaL(), GilbertElliott(), make_trigger(kind), runs=2, horizon=1.0))
        assert s.failed_runs == 0 and s.failure_reasons == {}


@pytest.mark.parametrize("name", ["sin", "cos", "exp", "expm1", "log", "log1p", "arctan2", "power"])
def test_engines_bind_vnsim_s_own_elementary_functions(name):
    """Both engines' namespaces give vnsim's elementary functions, not NumPy's or the C library's:
    the reference's (NumPy, in Python) and the compiled one's (numba, on scalars) agree to the byte
    on arrays and scalars, specials included (accuracy: tests/test_elementary_*.py)."""
    from vnsim.kernel import binding

    binding.install_numba_overloads()
    rng = np.random.default_rng(7)
    x = np.concatenate([rng.uniform(-30, 30, 300), [0.0, -0.0, np.inf, -np.inf, np.nan, 1e-300, 700.0]])
    args = (x, rng.uniform(-3, 3, x.size)) if name in ("arctan2", "power") else (x,)
    if name in ("log", "log1p", "power"):
        args = (np.abs(args[0]),) + args[1:]
    ref, comp = getattr(binding.LIBM, name), getattr(binding.SCALAR, name)
    assert ref._fn is binding.ELEMENTARY[name]
    with np.errstate(all="ignore"):
        got = np.asarray(ref(*args), dtype=np.float64)
    want = np.array([comp(*(float(a[k]) for a in args)) for k in range(x.size)])
    assert got.tobytes() == want.tobytes()
