"""The ``policy`` trigger (docs/learned.md): file format and checks, its math, and both engines to the bit.

One compiled kernel serves every policy of a model (its weights are run-time constants), so the
engine tests below compile one variant (~1-2 min cold, then numba's disk cache).
"""

from __future__ import annotations

import numpy as np
import pytest

from helpers import assert_same
from helpers import assert_same as assert_bitwise
from helpers import kernel_group, make_scenario, policy_trigger
from vnsim.channel import GilbertElliott
from vnsim.codec import BoxQuantizer
from vnsim.dynamics import AlphaL
from vnsim.engine import fast, reference, semantics
from vnsim.kernel import binding
from vnsim.scenario import Scenario
from vnsim.triggers.policy import (Policy, PolicyFileError, load_policy, policy_params, policy_score, save_policy,
                                   tanh)

# the learned trigger's kernel variant (its own, ~45 s cold): one worker compiles it for every test here
pytestmark = kernel_group(make_scenario(trigger=policy_trigger()), policy_trigger())

FEATURES = semantics.observation_names(AlphaL())
NF = len(FEATURES)
# a feature scale that makes every input O(1) on fig:states (s, rad, packets, m, rad, m, rad)
SCALE = np.array([20.0, 2.0, 0.5, 0.5, 0.5, 0.5, 10.0, 0.1, 1.0, 0.1, 1.0])


def mlp(seed=0, hidden=4, bias=-0.5):
    """Random weights, plus a first hidden unit that grows with τ (so that the rule fires every few tens of ms,
    earlier or later as the other features say)."""
    r = np.random.default_rng(seed)
    W1, b1, w2 = 0.5 * r.normal(size=(hidden, NF)), 0.5 * r.normal(size=hidden), 0.5 * r.normal(size=hidden)
    W1[0, 0], b1[0], w2[0] = 3.0, -1.5, 2.0
    return dict(kind="mlp", features=FEATURES, shift=np.zeros(NF), scale=SCALE, W1=W1, b1=b1, w2=w2, b2=bias)


def linear(w_tau=1.0, tau0=0.05):
    w = np.zeros(NF)
    w[0] = w_tau  # transmit once tau * scale > tau0 * scale
    return dict(kind="linear", features=FEATURES, shift=np.r_[tau0, np.zeros(NF - 1)], scale=SCALE, w=w, b=0.0)


def scenario(triggers, horizon=1.0, runs=8, seed=3):
    return Scenario("policy-test", AlphaL(), GilbertElliott(), BoxQuantizer(), tuple(triggers), horizon=horizon,
                    runs=runs, seed=seed, sample_paths=3)


def test_feature_names_are_the_documented_vector():
    assert FEATURES == ["tau", "U", "R1", "R2", "R3", "R4", "e_alpha", "chan_L", "chan_alpha", "xbar_L",
                        "xbar_alpha"]


def test_tanh_is_accurate_odd_and_saturates():
    z = np.linspace(-30, 30, 20001)
    F = binding.bind(tanh, binding.LIBM, {})
    got = F(z)
    assert np.max(np.abs(got - np.tanh(z))) <= 4 * np.finfo(float).eps
    assert np.array_equal(got, -F(-z))
    assert F(25.0) == 1.0 and F(-25.0) == -1.0 and F(0.0) == 0.0


def test_the_score_is_the_documented_formula():
    p = mlp(seed=2)
    tp = policy_params(p["kind"], p["shift"], p["scale"], W1=p["W1"], b1=p["b1"], w2=p["w2"], b2=p["b2"])
    ob = np.random.default_rng(5).normal(size=NF)
    z = (ob - p["shift"]) * p["scale"]
    expected = p["b2"] + p["w2"] @ np.tanh(p["W1"] @ z + p["b1"])
    got = binding.bind(policy_score, binding.LIBM, {})(ob, tp)
    assert got == pytest.approx(expected, rel=1e-12)
    q = linear()
    tq = policy_params("linear", q["shift"], q["scale"], w=q["w"], b=q["b"])
    assert binding.bind(policy_score, binding.LIBM, {})(ob, tq) == pytest.approx((ob[0] - 0.05) * 20.0, rel=1e-12)


def test_file_round_trip_and_clear_errors(tmp_path):
    f = save_policy(tmp_path / "p.npz", **mlp())
    pol = Policy.from_file("L", f, AlphaL())
    assert pol.features == tuple(FEATURES) and pol.params()[:2].tolist() == [NF, 4]
    d = load_policy(f)
    for key, value, msg in [("W1", np.zeros((4, NF - 1)), r"W1 must have shape \(hidden >= 1, 11\)"),
                            ("b1", np.r_[np.nan, 0, 0, 0], "b1 holds non-finite values"),
                            ("kind", np.array("tree"), "kind is 'tree'; allowed: 'linear', 'mlp'"),
                            ("features", np.array(FEATURES[::-1]), "do not match the scenario's observation"),
                            ("format", np.array("v0"), "format is 'v0'")]:
        bad = dict(d, **{key: value})
        np.savez(tmp_path / "bad.npz", **bad)
        with pytest.raises(PolicyFileError, match=msg):
            load_policy(tmp_path / "bad.npz", FEATURES)
    (tmp_path / "junk.npz").write_text("not a zip")
    with pytest.raises(PolicyFileError, match="not a readable .npz"):
        load_policy(tmp_path / "junk.npz")
    with pytest.raises(PolicyFileError, match="no such file"):
        load_policy(tmp_path / "none.npz")


def test_linear_rule_on_tau_is_periodic_on_the_grid():
    """``transmit when τ > 50.5 ms``: every 51 grid steps (τ is read at the grid test: the first grid point after
    the threshold), a check of the features' meaning that needs no simulator of its own."""
    pol = Policy.from_weights("lin", **linear(tau0=0.0505))
    scn = scenario([pol], horizon=1.0, runs=2)
    st = reference.run_chunk(scn, pol, [0, 1])
    t = st.samples[0]["tx"][:, 0]
    assert np.allclose(np.diff(t), 0.051, atol=1e-9)
    assert len(t) == 20


@pytest.mark.parametrize("make", [lambda: mlp(seed=0), lambda: mlp(seed=1, hidden=2, bias=0.3),
                                  lambda: linear(tau0=0.02)], ids=["mlp4", "mlp2", "linear"])
def test_engines_agree_to_the_bit(make):
    pol = Policy.from_weights("pol", **make())
    scn = scenario([pol])
    paths = np.arange(scn.runs)
    a = reference.run_chunk(scn, pol, paths)
    b = fast.run_chunk(scn, pol, paths)
    assert_same(a, b)
    assert_bitwise(a, b)
    assert 10 * scn.runs <= a.transmissions <= 900 * scn.runs  # the rule fires, and not at every grid point


def test_lanes_and_threads_change_no_bit():
    pol = Policy.from_weights("pol", **mlp(seed=3))
    scn = scenario([pol], horizon=0.5, runs=11, seed=5)
    paths = np.arange(scn.runs)
    ref = reference.run_chunk(scn, pol, paths)
    for lanes, blocks in ((1, 1), (3, 4), (16, 1)):
        assert_bitwise(ref, fast.run_chunk(scn, pol, paths, n_blocks=blocks, lanes=lanes))


def test_one_kernel_serves_every_policy():
    a, b = (Policy.from_weights("a", **mlp(seed=0)), Policy.from_weights("b", **mlp(seed=9, hidden=7)))
    scn = scenario([a, b])
    assert fast.kernel(scn, a) is fast.kernel(scn, b)


# --- the scenario file and the command line ---------------------------------------------------------
def _scenario_file(tmp_path, file_line='file = "p.npz"', horizon=0.2):
    from helpers import small_scenario_toml

    text = (small_scenario_toml(horizon=horizon, runs=2)
            + f'[[trigger]]\nname = "learned"\nkind = "policy"\n{file_line}\n')
    p = tmp_path / "scn.toml"
    p.write_text(text)
    return p


def test_policy_kind_in_a_scenario_file_reads_the_file_next_to_it(tmp_path, monkeypatch):
    from vnsim.api import load_scenario

    save_policy(tmp_path / "p.npz", **mlp(seed=0))
    monkeypatch.chdir("/")  # a relative file is the scenario's folder's, not the working directory's
    scn = load_scenario(_scenario_file(tmp_path))
    pol = scn.triggers[-1]
    assert isinstance(pol, Policy) and pol.params()[:2].tolist() == [NF, 4]
    assert pol == Policy.from_file("learned", tmp_path / "p.npz", AlphaL())


def test_cli_bad_policy_file_is_one_line_exit_2(tmp_path):
    from typer.testing import CliRunner

    from vnsim.cli import app

    runner = CliRunner()
    bad = dict(mlp(), features=FEATURES[:-1], shift=np.zeros(NF - 1), scale=SCALE[:-1])
    bad["W1"] = bad["W1"][:, :-1]
    save_policy(tmp_path / "p.npz", **bad)  # a policy of another model: 10 features
    res = runner.invoke(app, ["run", str(_scenario_file(tmp_path)), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    msg = res.output.strip()
    assert "trigger[2].file" in msg and "do not match the scenario's observation" in msg and "Traceback" not in msg
    assert not (tmp_path / "o").exists()
    res = runner.invoke(app, ["run", str(_scenario_file(tmp_path, 'file = "none.npz"')), "--out",
                              str(tmp_path / "o")])
    assert res.exit_code == 2 and "no such file" in res.output and len(res.output.strip().splitlines()) == 1


def test_learn_trains_writes_a_valid_policy_and_evaluates_held_out_paths(tmp_path):
    """Two CMA-ES generations on a 0.2 s scenario: the file loads as a trigger, the cost never rose above the
    start's (CMA-ES keeps the best), and the held-out paths are 0 … runs − 1, training ones from 10^6."""
    import json

    from typer.testing import CliRunner

    from vnsim.cli import app

    res = CliRunner().invoke(app, ["learn", str(_plain(tmp_path)), "--out", str(tmp_path / "L"), "--budget", "16",
                                   "--paths", "4", "--hidden", "2"])
    assert res.exit_code == 0, res.output
    out = json.loads((tmp_path / "L" / "learn.json").read_text())
    assert out["train_paths"] == [10**6, 10**6 + 3] and out["held_out"]["paths"] == [0, 1]
    assert out["evaluations"] >= 16 and out["train"]["cost"] == min(h["best_cost"] for h in out["history"])
    # the first line said how the budget rounds up: the run made that many evaluations
    assert f"budget 16 evaluations → 2 generations of 13 = {out['evaluations']} evaluations" in res.output
    pol = Policy.from_file("x", tmp_path / "L" / "policy.npz", AlphaL())
    assert pol.params()[1] == 2
    bad = CliRunner().invoke(app, ["learn", str(_plain(tmp_path)), "--out", str(tmp_path / "M"), "--output", "v"])
    assert bad.exit_code == 2 and "--output: 'v' is not an output" in bad.output


def _plain(tmp_path):
    from helpers import small_scenario_toml

    p = tmp_path / "plain.toml"
    p.write_text(small_scenario_toml(horizon=0.2, runs=2))
    return p


def test_learn_says_at_once_how_the_budget_rounds_to_whole_generations(tmp_path, monkeypatch, capsys):
    """Issue 30: the first line (stderr) comes before the first evaluation and states the rounding."""
    from vnsim import cli, learn

    class Stop(Exception):
        pass

    seen = []

    def first(*a, **k):
        seen.append(capsys.readouterr().err)
        raise Stop

    monkeypatch.setattr(learn, "evaluate", first)
    with pytest.raises(Stop):
        cli.learn(str(_plain(tmp_path)), str(tmp_path / "L"), budget=24, hidden=2, paths=4, lam=0.05, output="alpha",
                  seed=1)
    line = seen[0].strip().splitlines()[-1]
    assert line.startswith("learn: CMA-ES over the ") and "4 training paths per evaluation" in line
    import re

    m = re.search(r"budget 24 evaluations → (\d+) generations of (\d+) = (\d+) evaluations", line)
    g, lam, n = map(int, m.groups())
    assert n == g * lam >= 24 and (g - 1) * lam <= 24


@pytest.mark.parametrize("budget, popsize, gens", [(24, 11, 3), (22, 11, 3), (21, 11, 2), (1, 8, 1), (16, 8, 3)])
def test_generations_is_cmas_rule(budget, popsize, gens):
    from vnsim.learn import generations

    assert generations(budget, popsize) == gens
