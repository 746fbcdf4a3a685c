"""vnsim.gym (docs/learned.md#environment): Gymnasium's checker, the reward's definition, and the lockstep
promise: the environment run with a policy's actions equals the ``policy`` trigger's run, to the bit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import vnsim.gym as vg  # noqa: E402
from helpers import assert_same as assert_bitwise  # noqa: E402
from helpers import kernel_group, make_scenario, policy_trigger  # noqa: E402
from test_policy import mlp  # noqa: E402
from vnsim.channel import GilbertElliott  # noqa: E402
from vnsim.codec import BoxQuantizer  # noqa: E402
from vnsim.dynamics import AlphaL  # noqa: E402
from vnsim.engine import fast  # noqa: E402
from vnsim.scenario import Scenario  # noqa: E402
from vnsim.triggers.policy import Policy  # noqa: E402

# the learned trigger's kernel variant (its own, ~45 s cold): one worker compiles it for every test here
pytestmark = kernel_group(make_scenario(trigger=policy_trigger()), policy_trigger())


def scenario(horizon=0.3, sample_paths=10**7):
    return Scenario("gym-test", AlphaL(), GilbertElliott(), BoxQuantizer(), (), horizon=horizon, runs=4, seed=7,
                    sample_paths=sample_paths)


def test_check_env_passes_and_the_ids_are_registered():
    env = vg.TriggerEnv(scenario(horizon=0.05), reward={"lam": 0.01})
    check_env(env, skip_render_check=True)
    env.close()
    check_env(vg.TriggerIntervalEnv(scenario(horizon=0.05), T_max=0.02), skip_render_check=True)
    made = gym.make(vg.ENV_ID, scenario=scenario(horizon=0.05))
    assert isinstance(made.unwrapped, vg.TriggerEnv)
    made.close()


def test_lockstep_with_the_policy_trigger_to_the_bit():
    """Actions from the policy's own score on the environment's observations: the episode's statistics are
    byte for byte the compiled engine's run of the ``policy`` trigger on the same path."""
    scn = scenario()
    pol = Policy.from_weights("pol", **mlp(seed=0))
    env = vg.TriggerEnv(scn)
    for path in (0, 3):
        ob, info = env.reset(options={"path": path})
        actions = []
        while True:
            a = int(pol.score(ob) > 0.0)
            actions.append(a)
            ob, r, term, trunc, info = env.step(a)
            if term or trunc:
                break
        got = info["stats"]
        want = fast.run_chunk(dataclasses.replace(scn, triggers=(pol,)), pol, [path])
        assert_bitwise(dataclasses.replace(got, name="pol", kind="policy"), want)
        assert info["transmissions"] == want.transmissions + 0 == 1 + sum(actions)
        assert 3 < want.transmissions < 150
    env.close()


def test_reward_is_the_weighted_error_trapezoid_plus_lambda_per_transmission():
    env = vg.TriggerEnv(scenario(horizon=0.1), reward=vg.Reward(weights=(0.5, 2.0), lam=0.3))
    ob, info = env.reset(seed=4)
    assert env.path_low <= info["path"] < env.path_high
    rng = np.random.default_rng(0)
    total, expected, prev, t_prev = 0.0, 0.0, ob, info["t"]
    while True:
        a = int(rng.random() < 0.1)
        ob, r, term, trunc, info = env.step(a)
        total += r
        if term or trunc:
            expected -= 0.3 * a
            break
        err = lambda o: 0.5 * abs(o[-2]) + 2.0 * abs(o[-1])  # noqa: E731
        expected -= 0.5 * (err(prev) + err(ob)) * (info["t"] - t_prev) + 0.3 * a
        prev, t_prev = ob, info["t"]
    assert trunc and not term and total == pytest.approx(expected, rel=1e-12)
    # the same seed, the same path and the same first observation
    ob2, info2 = env.reset(seed=4)
    assert info2["path"] == env.path
    env.close()


def test_interval_env_transmits_when_tau_reaches_the_chosen_interval():
    env = vg.TriggerIntervalEnv(scenario(horizon=0.3), T_max=0.1)
    ob, info = env.reset(options={"path": 1})
    times = [0.0]
    while True:
        ob, r, term, trunc, info = env.step(np.array([0.0205]))
        if term or trunc:
            break
        assert ob[0] == pytest.approx(0.001)  # the observation after a transmission: τ = dt
        times.append(info["t"] - 0.001)
    assert np.allclose(np.diff(times), 0.021)
    assert info["stats"].transmissions == len(times)
    env.close()


def test_vector_env_steps_independent_paths():
    venv = gym.make_vec(vg.ENV_ID, num_envs=3, vectorization_mode="vector_entry_point",
                        scenario=scenario(horizon=0.02))
    obs, info = venv.reset(seed=11)
    assert obs.shape == (3, 11) and len(set(info["path"].tolist())) == 3  # three different paths
    obs, r, term, trunc, info = venv.step(np.array([1, 0, 1]))
    assert r.shape == (3,) and not term.any()
    venv.close()


FRESH = """
import gymnasium
env = gymnasium.make({env_id!r})
obs, info = env.reset(seed=0)
obs, reward, terminated, truncated, info = env.step(1)
print(type(env.unwrapped).__name__, env.action_space, obs.shape, info["t"], info["transmissions"])
env.close()
"""


@pytest.mark.parametrize("env_id, kind", [("vnsim.gym:vnsim/Trigger-v0", "TriggerEnv Discrete(2)"),
                                          ("vnsim.gym:vnsim/TriggerInterval-v0", "TriggerIntervalEnv Box")])
def test_make_works_in_a_fresh_interpreter(env_id, kind):
    """Gymnasium >= 1.0's way for an installed package (docs/learned.md#making-the-environment):
    ``module:id`` imports the module that registers the id, nothing imported beforehand."""
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-c", FRESH.format(env_id=env_id)], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith(kind) and " (11,) " in p.stdout, p.stdout


def test_the_bare_id_needs_the_import_on_gymnasium_1():
    """Gymnasium 1.0 removed the ``gymnasium.envs`` entry-point plugins: the bare id is found only after
    ``import vnsim.gym``. If a Gymnasium loads entry points again, this fails: then register vnsim's
    environments through that group (docs/learned.md#making-the-environment)."""
    import subprocess
    import sys

    code = "import gymnasium\ntry:\n    gymnasium.make('vnsim/Trigger-v0')\nexcept gymnasium.error.NamespaceNotFound:\n" \
           "    print('not found')\nimport vnsim.gym\nprint(gymnasium.spec('vnsim/Trigger-v0').id)\n"
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["not", "found", "vnsim/Trigger-v0"], p.stdout
