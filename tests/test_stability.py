"""Stochastic-stability estimates (issue 10, items 1-2): E1/E2/P1/P2 and runs until a confidence target.

Known answers: a deterministic path (every path the same, so the curve is that
path's own norm and the intervals have width 0), a channel that always or never
delivers, binomial proportions of known p against the Wilson / Clopper–Pearson
coverage; exact merging; ``ci_target`` stops where the fixed-runs prefix says and
equals a fixed-runs run with the same runs.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numba
import numpy as np
import pytest
from helpers import make_scenario, make_trigger, run, differences
from scipy.stats import binom, binomtest

from vnsim.channel import GilbertElliott, IIDOutage, Ideal
from vnsim.ci_target import check_targets, half_width, intervals, parse_cli, run_to_target, stage_two_runs
from vnsim.config import ConfigError, parse_config, read_toml, resolve_scenario
from vnsim.engine import reference, run_in_chunks
from vnsim.records import SamplePaths
from vnsim.metrics import (PathAccumulators, SchemeStats, StabilitySpec, book_norm, exact_moments, exact_sum,
                           weighted_norm)
from vnsim.theory.stability import stability_estimate, proportion

SPEC = StabilitySpec(step=0.05, tau=(0.1, 0.25), eps=(0.05, 9.5, 20.0), delta=0.0)


def _scn(channel, trigger=None, runs=3, horizon=0.3, spec=SPEC, **kw):
    scn = make_scenario(channel=channel, trigger=trigger or make_trigger("periodic", period=0.001), runs=runs,
                        horizon=horizon, **kw)
    return dataclasses.replace(scn, stability=spec)


def _path_norms(scn, paths, j):
    """``|x̄(t_i)|_w`` of sample path ``j`` of the record ``paths`` on the fine grid, from its stored trajectory."""
    m = scn.model
    out = np.stack([paths[n][j] for n in m.output_names], axis=-1)
    return weighted_norm((out - m.setpoint).T, np.array(scn.stability.weights or (1.0,) * out.shape[1]))


# --- the two kernel functions --------------------------------------------------------------------
def test_weighted_norm_numpy_numba_and_nan():
    rng = np.random.default_rng(1)
    xbar = rng.normal(size=(3, 50))
    w = np.array([1.0, 0.5, 2.0])
    want = np.max(w[:, None] * np.abs(xbar), axis=0)
    assert np.array_equal(weighted_norm(xbar, w), want)
    xbar[1, 7] = np.nan
    assert np.isnan(weighted_norm(xbar, w)[7]) and np.isfinite(np.delete(weighted_norm(xbar, w), 7)).all()
    jit = numba.njit(weighted_norm)  # compiles as written, on one path's floats
    got = np.array([jit(xbar[:, p].copy(), w) for p in range(50)])
    assert np.array_equal(np.isnan(got), np.isnan(want) | np.isnan(xbar).any(axis=0))
    assert np.array_equal(got[~np.isnan(got)], weighted_norm(xbar, w)[~np.isnan(got)])


def test_book_norm_numpy_numba_agree_with_definition():
    rng = np.random.default_rng(2)
    N, m, P = 20, 5, 4
    n_pts = N // m + 1
    v = rng.random((N + 1, P))
    a = PathAccumulators(P, 1, 1, 1, 1, n_stab=n_pts)
    for i in range(N + 1):
        book_norm(a.stab_at, a.stab_sup, np.arange(P), i, v[i], m)
    at_j, sup_j = np.full((P, n_pts), np.nan), np.full((P, n_pts - 1), np.nan)
    from vnsim.kernel import binding

    jit = binding.bind(book_norm, binding.SCALAR, {}, jit=numba.njit)  # as the engines compile block math
    for p in range(P):
        for i in range(N + 1):
            jit(at_j, sup_j, p, i, v[i, p], m)
    want_at = v[::m].T
    want_sup = np.stack([v[b * m + 1:(b + 1) * m + 1].max(axis=0) for b in range(n_pts - 1)], axis=1)
    for got_at, got_sup in ((a.stab_at, a.stab_sup), (at_j, sup_j)):
        assert np.array_equal(got_at, want_at) and np.array_equal(got_sup, want_sup)


def test_exact_moments_are_python_integer_sums():
    rng = np.random.default_rng(3)
    v = rng.random((300, 5)) * np.array([1e-12, 1e-3, 1.0, 1e4, 1e9])
    s1, s2 = exact_moments(v)
    for c in range(5):
        k = [int(round(x * 2.0**60)) for x in v[:, c]]
        assert s1[c] == sum(k) == exact_sum(v[:, c])
        assert s2[c] == sum(x * x for x in k)
    big = rng.random((40000, 1)) * 5000.0  # more rows than one int64 block, four limbs
    k = [int(round(x * 2.0**60)) for x in big[:, 0]]
    assert exact_moments(big) == ((sum(k),), (sum(x * x for x in k),))
    with pytest.raises(ValueError):
        exact_moments(np.array([[np.nan]]))


# --- known answers through the reference engine ---------------------------------------------------
@pytest.mark.parametrize("channel", [Ideal(), IIDOutage(threshold=1e-300), IIDOutage(threshold=1e6)],
                         ids=["ideal", "always-delivers", "never-delivers"])
def test_deterministic_paths_give_the_paths_own_norm(channel):
    """Every path is the same path: E|x̄(t)| is that path's norm exactly, every interval has width 0,
    and P1/P2 are 0 or 1 with the closed-form Clopper–Pearson ends ``(α/2)^(1/n)``."""
    if isinstance(channel, IIDOutage):  # ϖ(x) is exactly 1 resp. 0 on the whole path
        from vnsim.channel.outage import reception_probability
        w = reception_probability(np.array([15.0, 4.0]), np.radians([-30.0, 20.0]), channel.power,
                                  channel.threshold, channel.nu)
        assert np.all(w == (1.0 if channel.threshold < 1 else 0.0))
    scn = _scn(channel)
    st = run(scn, chunk=2)
    assert st.failed_runs == 0 and st.runs == 3
    est = stability_estimate(st)
    paths = SamplePaths.from_stats(st, model=scn.model)
    norms = [_path_norms(scn, paths, j) for j in range(len(paths))]
    assert all(np.array_equal(norms[0], x) for x in norms)  # the paths are identical
    v = norms[0]
    m = st.stability.m
    assert m == 50 and st.stability.n_pts == 7
    assert np.array_equal(est.mean, v[::m])  # exact, not approximately
    assert np.all(est.half == 0.0) and np.array_equal(est.ci_low, est.ci_high)
    assert est.sup.value == v[::m].max() and est.final.value == v[-1]
    n = st.runs
    cp_hi_at_0 = 1 - 0.025 ** (1 / n)
    for (tau, eps), p in est.P1.items():
        i0 = int(round(tau / scn.dt))
        k = n if v[i0:].max() >= eps else 0
        assert p.count == k and p.runs == n
        assert p.clopper_pearson == pytest.approx((0.0, cp_hi_at_0) if k == 0 else (1 - cp_hi_at_0, 1.0))
    assert {p.count for p in est.P1.values()} == {0, n}  # the eps straddle the path: both outcomes occur
    for eps, p in est.P2.items():
        assert p.count == (n if v[-1] >= SPEC.delta + eps else 0)


def test_weights_select_components():
    """Weights (0, 1): the norm is |α − α_d| in radians, whatever L does."""
    spec = StabilitySpec(step=0.1, tau=(0.1,), eps=(0.1,), weights=(0.0, 1.0))
    scn = _scn(Ideal(), runs=2, horizon=0.2, spec=spec)
    st = run(scn)
    alpha = SamplePaths.from_stats(st)["alpha"][0]
    assert np.array_equal(stability_estimate(st).mean, np.abs(alpha - scn.model.setpoint[1])[::100])


def test_failed_runs_count_as_exceedances_and_stay_out_of_the_curve():
    """Synthetic chunk: one failed path with small booked norms still exceeds; E over survivors only."""
    setup = StabilitySpec(step=0.1, tau=(0.0, 0.1), eps=(0.5, 2.0)).resolve(0.2, 0.1, ("y",))
    acc = PathAccumulators(3, 1, 1, 3, 1, n_stab=setup.n_pts)
    vals = np.array([[1.0, 0.2, 0.1], [3.0, 0.4, 0.3], [0.1, 0.1, np.nan]])  # path 2 fails after t = 0.1
    for i in range(3):
        alive = np.flatnonzero(~np.isnan(vals[:, i]))
        book_norm(acc.stab_at, acc.stab_sup, alive, i, vals[alive, i], setup.m)
    failed = np.array([False, False, True])
    meta = dict(name="s", kind="event", horizon=0.2, dt=0.1, packets=1, output_names=("y",),
                output_units=("m",), stability=setup)
    st = SchemeStats.from_paths(meta, acc, failed, np.array([np.nan, np.nan, 0.2]),
                                np.array(["", "", "lost link"], dtype=object), np.zeros((3, 1)), [])
    est = stability_estimate(st)
    assert est.mean == pytest.approx([2.0, 0.3, 0.2], rel=1e-15)  # paths 0 and 1 only
    assert est.failed_runs == 1 and est.runs == 3
    # sup_{t>=0}: 1.0, 3.0 (+ failed); sup_{t>=0.1}: 0.2, 0.4 (+ failed)
    assert st.p1_counts.tolist() == [[3, 2], [1, 1]]
    assert st.p2_counts.tolist() == [1, 1]  # |x̄(T)| = 0.1, 0.3: below both, the failed run exceeds


# --- intervals: binomial proportions of known p ---------------------------------------------------
@pytest.mark.parametrize("n", [1, 2, 7, 40, 100, 1000, 54321])
def test_intervals_equal_scipy_binomtest(n):
    """``proportion`` computes its intervals itself (beta quantiles, the Wilson formula); scipy's
    binomtest is an independent implementation of the same two intervals."""
    for k in sorted({0, 1, n // 3, n // 2, n - 1, n}):
        r, p = binomtest(k, n), proportion(k, n)
        w, cp = r.proportion_ci(0.95, method="wilson"), r.proportion_ci(0.95, method="exact")
        assert p.wilson == pytest.approx((w.low, w.high), rel=1e-9, abs=1e-12)
        assert p.clopper_pearson == pytest.approx((cp.low, cp.high), rel=1e-9, abs=1e-12)


def test_interval_coverage_exact_over_the_binomial_law():
    """Coverage of the 95% intervals, computed exactly: Clopper–Pearson never below 95%, Wilson near it."""
    n = 40
    ks = np.arange(n + 1)
    cis = {k: proportion(k, n) for k in ks}
    cov_cp, cov_w = [], []
    for p in np.linspace(0.02, 0.98, 49):
        pmf = binom.pmf(ks, n, p)
        cov_cp.append(sum(pmf[k] for k in ks if cis[k].clopper_pearson[0] <= p <= cis[k].clopper_pearson[1]))
        cov_w.append(sum(pmf[k] for k in ks if cis[k].wilson[0] <= p <= cis[k].wilson[1]))
    assert min(cov_cp) >= 0.95
    assert 0.93 <= np.mean(cov_w) <= 0.97 and np.mean(cov_cp) > np.mean(cov_w)


def test_binomial_simulation_through_the_accumulators():
    """Paths whose final norm is 1 with probability p, booked like an engine does: P2 recovers p and
    its intervals cover p as often as they promise."""
    rng = np.random.default_rng(4)
    p_true, n, reps = 0.3, 60, 300
    setup = StabilitySpec(step=0.1, tau=(0.0,), eps=(0.5,)).resolve(0.1, 0.1, ("y",))
    meta = dict(name="s", kind="event", horizon=0.1, dt=0.1, packets=1, output_names=("y",),
                output_units=("m",), stability=setup)
    hits = {"wilson": 0, "clopper_pearson": 0}
    total = 0
    for _ in range(reps):
        acc = PathAccumulators(n, 1, 1, 2, 1, n_stab=setup.n_pts)
        x = (rng.random(n) < p_true).astype(float)
        book_norm(acc.stab_at, acc.stab_sup, np.arange(n), 0, np.zeros(n), 1)
        book_norm(acc.stab_at, acc.stab_sup, np.arange(n), 1, x, 1)
        st = SchemeStats.from_paths(meta, acc, np.zeros(n, bool), np.full(n, np.nan),
                                    np.full(n, "", dtype=object), np.zeros((n, 1)), [])
        pr = stability_estimate(st).P2[0.5]
        assert pr.count == int(x.sum())
        total += pr.count
        for k in hits:
            lo, hi = getattr(pr, k)
            hits[k] += lo <= p_true <= hi
    assert total / (n * reps) == pytest.approx(p_true, abs=0.02)
    assert hits["clopper_pearson"] / reps >= 0.93  # nominal >= 0.95; 300 reps: sd ~ 0.013
    assert 0.90 <= hits["wilson"] / reps <= 0.99


# --- merging ---------------------------------------------------------------------------------------
STAB_FIELDS = ("stab_sum_fx", "stab_sumsq_fx", "p1_counts", "p2_counts", "stability")


def test_merge_is_associative_and_chunk_independent():
    scn = _scn(GilbertElliott(), trigger=make_trigger("event"), runs=6, horizon=0.2,
               spec=StabilitySpec(step=0.05, eps=(0.05, 9.9, 20.0)))
    trig = scn.triggers[0]
    a, b, c = (reference.run_chunk(scn, trig, np.array(p)) for p in ([0, 1], [2, 3, 4], [5]))
    left, right = a.merge(b).merge(c), a.merge(b.merge(c))
    whole = reference.run_chunk(scn, trig, np.arange(6))
    assert differences(left, right) == []
    assert differences(left, whole, skip=("samples",)) == []
    assert all(getattr(left, f) is not None for f in STAB_FIELDS)
    assert left.p1_counts.sum() > 0 and left.runs == 6


# --- settings: [stability] in a scenario file -----------------------------------------------------
def test_config_stability_table_and_errors():
    data = read_toml(resolve_scenario("paper/states"))
    ok = parse_config({**data, "stability": {"tau": [2, 5, 8], "eps": [0.1], "delta": 0.2, "weights": [1, 2]}})
    spec = ok.build().stability
    assert spec == StabilitySpec(tau=(2.0, 5.0, 8.0), eps=(0.1,), delta=0.2, weights=(1.0, 2.0))
    bad = {"step": 0.15, "tau": [11], "weights": [1], "eps": [], "delta": -1, "nope": 1}
    for key, value in bad.items():
        with pytest.raises(ConfigError) as exc:
            parse_config({**data, "stability": {key: value}}, "s.toml")
        msg = str(exc.value)
        assert f"stability.{key}" in msg and "\n" not in msg


def test_default_grid_fits_any_horizon():
    """No settings: step 0.1 s when it divides the horizon, τ at 0.2/0.5/0.8 of it (2, 5, 8 s for 10 s)."""
    s = StabilitySpec().resolve(10.0, 0.001, ("L", "alpha"))
    assert (s.step, s.n_pts, s.tau) == (0.1, 101, (2.0, 5.0, 8.0))
    s = StabilitySpec().resolve(0.05, 0.001, ("L",))
    assert (s.m, s.n_pts) == (50, 2)
    s = StabilitySpec().resolve(0.35, 0.001, ("L",))
    assert s.m == 70 and s.n_pts == 6  # 0.1 does not divide 0.35: the largest step <= 0.1 s that does


# --- summary.json, stability.parquet, the API ------------------------------------------------------
def test_summary_parquet_and_api(tmp_path):
    import pandas as pd

    import vnsim

    scn = _scn(GilbertElliott(), trigger=make_trigger("event"), runs=4, horizon=0.2,
               spec=StabilitySpec(step=0.1, eps=(0.05, 9.9)))
    res = vnsim.simulate(scn, engine="reference")
    st = res["ET"].stability
    assert st is not None and st.runs == 4
    doc = res.save(tmp_path / "out")
    blk = doc["schemes"]["ET"]["stability"]
    assert blk["E1"]["applies"] is True and blk["P2"]["applies"] is False
    assert blk["E1"]["final"]["value"] == pytest.approx(st.final.value)
    assert len(blk["P1"]["table"]) == len(st.setup.tau) * 2
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["schemes"]["ET"]["stability"] == blk
    curve = pd.read_parquet(tmp_path / "out" / "stability.parquet")
    assert list(curve.columns) == ["scheme", "t", "mean", "ci_low", "ci_high", "n"]
    assert np.array_equal(curve["mean"].to_numpy(), st.mean) and set(curve["n"]) == {4}


# --- run until a confidence target ----------------------------------------------------------------
def test_ci_target_names_are_checked():
    scn = _scn(GilbertElliott(), trigger=make_trigger("event"), runs=4, horizon=0.2,
               spec=StabilitySpec(step=0.1, tau=(0.1,), eps=(0.05, 9.9)))
    ok = check_targets(scn, {"tracking_error.alpha_deg": 1, "stability.P1[0.1, 9.9]": 0.1, "stability.P2": 0.2,
                             "stability.E1.sup": 0.5, "interval.frac_below_10ms": 0.1})
    assert len(ok) == 5
    for bad in ({"tracking_error.beta": 1}, {"stability.P1[0.2,9.9]": 1}, {"foo": 1},
                {"stability.P2[1]": 1}, {"tracking_error.L": 0}, {}):
        with pytest.raises(ValueError, match="ci_target"):
            check_targets(scn, bad)
    with pytest.raises(ValueError, match="at least 2"):
        check_targets(dataclasses.replace(scn, runs=1), {"tracking_error.alpha_deg": 1})
    assert parse_cli(["a.b=0.5", "stability.P1[2,0.1]=0.01"]) == {"a.b": 0.5, "stability.P1[2,0.1]": 0.01}
    with pytest.raises(ValueError, match="--ci-target"):
        parse_cli(["nohalfwidth"])


def test_stage_two_runs_is_steins_rule():
    from scipy.stats import t as student

    pad = (student.ppf(0.975, 9) / 1.96) ** 2
    assert stage_two_runs(10, 0.2, 0.1, 10**6) == math.ceil(10 * 4 * pad)  # (h0/h)² = 4
    assert stage_two_runs(10, 0.2, 0.1, 30) == 30  # capped by the room left
    assert stage_two_runs(10, 0.01, 0.1, 10**6) == 10  # at least the pilot's size
    assert stage_two_runs(10, float("nan"), 0.1, 500) == 500  # undefined: all the room
    assert stage_two_runs(10, 0.2, 0.1, 0) == 0


def test_ci_target_two_stages_interval_from_the_second_alone_and_equals_fixed_runs():
    block, cap = 3, 40
    scn = _scn(GilbertElliott(), trigger=make_trigger("event"), runs=block, horizon=0.2, sample_paths=1,
               spec=StabilitySpec(step=0.1, tau=(0.1,), eps=(0.05, 9.9)))
    trig = scn.triggers[0]
    metric = "tracking_error.alpha_deg"
    pilot = reference.run_chunk(scn, trig, np.arange(block))
    h0 = half_width(pilot, metric)
    target = h0 / 1.5  # asks for 3 × 1.5² × (t_2/1.96)² = 33 more paths
    n2 = stage_two_runs(block, h0, target, cap - block)
    assert block < n2 < cap - block
    got = run_to_target(reference.run_chunk, scn, trig, {metric: target}, max_runs=cap, chunk=2)
    rep = got.ci_target
    assert got.runs == block + n2 and rep["runs_used"] == block + n2 and rep["interval_runs"] == n2
    assert rep["pilot_runs"] == block and rep["pilot_half_width"][metric] == h0
    # the interval is the second stage's alone (paths block..block+n2-1), a fixed-n interval
    second = run_in_chunks(reference.run_chunk, scn, trig, chunk=5, paths=range(block, block + n2))
    assert rep["half_width"][metric] == half_width(second, metric)
    est, lo, hi = intervals(second, metric)[0]
    assert rep["estimate"][metric] == est and rep["ci"][metric] == [lo, hi]
    assert rep["met"][metric] == (rep["half_width"][metric] <= target)
    # the statistics are over every path, bit for bit a fixed-runs run of that many
    same_runs = run_in_chunks(reference.run_chunk, scn, trig, runs=block + n2, chunk=5)
    assert differences(got, same_runs, skip=("ci_target",)) == []
    # unreachable target: the second stage fills max_runs, target not met
    capped = run_to_target(reference.run_chunk, scn, trig, {metric: 1e-9, "stability.P1": 1e-9}, max_runs=7)
    assert capped.runs == 7 and capped.ci_target["interval_runs"] == 4 and capped.ci_target["all_met"] is False
    assert capped.ci_target["estimate"]["stability.P1"] is None  # a table has no single estimate
    assert differences(capped, run_in_chunks(reference.run_chunk, scn, trig, runs=7),
                             skip=("ci_target",)) == []
    # max_runs <= block: a fixed-runs run and its own interval
    fixed = run_to_target(reference.run_chunk, scn, trig, {metric: 1e-9}, max_runs=3)
    assert fixed.runs == 3 and fixed.ci_target["half_width"][metric] == h0
    with pytest.raises(ValueError, match="block"):
        run_to_target(reference.run_chunk, scn, trig, {metric: 1.0}, block=1)


# --- the command line ------------------------------------------------------------------------------
TINY = """
[scenario]
name = "tiny"
horizon = 0.2
runs = 2
sample_paths = 1
[vehicle]
model = "alpha-L"
[channel]
model = "gilbert-elliott"
[stability]
step = 0.1
tau = [0.1]
eps = [0.05, 9.9]
[[trigger]]
name = "ET"
kind = "event"
"""


def test_cli_ci_target_and_stability_block(tmp_path):
    from typer.testing import CliRunner

    from vnsim.cli import app

    scn_file = tmp_path / "tiny.toml"
    scn_file.write_text(TINY)
    runner = CliRunner()
    out = tmp_path / "out"
    r = runner.invoke(app, ["run", str(scn_file), "--out", str(out), "--engine", "reference",
                            "--ci-target", "stability.P1[0.1,9.9]=1e-9", "--max-runs", "5"])
    assert r.exit_code == 0, r.output
    doc = json.loads((out / "summary.json").read_text())["schemes"]["ET"]
    assert doc["runs"] == 5 and doc["ci_target"]["runs_used"] == 5 and doc["ci_target"]["all_met"] is False
    assert doc["stability"]["P1"]["table"][0]["runs"] == 5 and (out / "stability.parquet").exists()
    for args, key in ((["--ci-target", "stability.P1[0.3,9.9]=0.1"], "--ci-target"),
                      (["--ci-target", "tracking_error.alpha=0.1"], "--ci-target"),
                      (["--ci-target", "nohalfwidth"], "--ci-target"),
                      (["--max-runs", "10"], "--max-runs")):
        bad = runner.invoke(app, ["run", str(scn_file), "--out", str(tmp_path / "bad"), "--engine", "reference",
                                  *args])
        assert bad.exit_code == 2, bad.output
        assert key in bad.output and "Traceback" not in bad.output
        assert not (tmp_path / "bad" / "summary.json").exists()
