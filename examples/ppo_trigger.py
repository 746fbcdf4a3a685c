"""PPO (stable-baselines3) on vnsim's Gymnasium environment of the encoder's decision (docs/learned.md).

    pip install 'vnsim[learn]' stable-baselines3
    python examples/ppo_trigger.py --steps 200000 --out ppo_trigger

Not run in CI (stable-baselines3 is not a dependency of vnsim). The environment runs the reference
engine, ~1-5 ms per decision (10^4 decisions per 10 s episode), so PPO on the full horizon takes
hours; the CMA-ES trainer (`vnsim learn`) evaluates hundreds of paths per second on the compiled
engine instead. The feature scaling below is the trainer's (vnsim.learn.normalisation).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import vnsim.gym  # noqa: F401 (registers vnsim/Trigger-v0)
from vnsim.api import load_scenario
from vnsim.learn import normalisation


class Scaled(gym.ObservationWrapper):
    """The features scaled as the trainer scales them (PPO wants O(1) inputs)."""

    def __init__(self, env, shift, scale):
        super().__init__(env)
        self.shift, self.scale = shift, scale
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=env.observation_space.shape, dtype=np.float32)

    def observation(self, ob):
        return ((ob - self.shift) * self.scale).astype(np.float32)


def main():
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=200_000)
    ap.add_argument("--horizon", type=float, default=2.0, help="episode length (s); shorter than the paper's 10 s")
    ap.add_argument("--lam", type=float, default=0.005, help="reward cost of one transmission")
    ap.add_argument("--out", default="ppo_trigger")
    args = ap.parse_args()
    scn = load_scenario("paper/states", overrides={"scenario.horizon": args.horizon})
    shift, scale = normalisation(scn)
    reward = vnsim.gym.Reward(weights=(0.0, 180 / np.pi), lam=args.lam)  # α error in degrees, as the report
    env = make_vec_env(lambda: Scaled(gym.make("vnsim/Trigger-v0", scenario=scn, reward=reward), shift, scale),
                       n_envs=4)
    model = PPO("MlpPolicy", env, verbose=1, n_steps=1024, batch_size=256)
    model.learn(total_timesteps=args.steps)
    model.save(args.out)


if __name__ == "__main__":
    main()
