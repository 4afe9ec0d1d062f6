"""Gymnasium quick start: make slung/Track-v0, fly the built-in expert and random actions.

    python examples/quickstart.py [--episodes 1] [--scenario paper-sim2]

What to expect (paper-sim2, seed 0, ...): the expert (the plan by the cascade PID) delivers
(``is_success=True``) in 435 steps, t_N 3.7 s + 5 s hold at 50 Hz; random actions end the episode
within a few dozen steps (a failure termination); zero actions (each UAV's start hover thrust)
hover until the time limit without delivering.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import slung.envs  # noqa: F401 - registers the slung/... ids


def run_episode(env, act, seed: int) -> tuple[float, int, dict]:
    """(return, steps, last info) of one episode flown by ``act(obs)``."""
    obs, info = env.reset(seed=seed)
    total, steps = 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(act(obs))
        total, steps = total + reward, steps + 1
        if terminated or truncated:
            return total, steps, info


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1)
    parser.add_argument("--scenario", default="paper-sim2")
    args = parser.parse_args()

    env = gym.make("slung/Track-v0", scenario=args.scenario)  # plans once, then from the disk cache
    print("observation", env.observation_space.shape, "action", env.action_space.shape)
    for seed in range(args.episodes):
        ret, steps, info = run_episode(env, lambda obs: env.unwrapped.expert_action(), seed)
        print(f"expert: return {ret:.1f} in {steps} steps, is_success={info['is_success']}")
        ret, steps, info = run_episode(env, lambda obs: env.action_space.sample(), seed)
        print(f"random: return {ret:.1f} in {steps} steps, ended by {info['termination'] or 'time limit'}")
        ret, steps, info = run_episode(env, lambda obs: np.zeros(env.action_space.shape, np.float32), seed)
        print(f"zero (hover): return {ret:.1f} in {steps} steps")
    env.close()


if __name__ == "__main__":
    main()
