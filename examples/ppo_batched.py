"""PPO from scratch on the batched analytic env (stock stable-baselines3, default hyper-parameters).

    python examples/ppo_batched.py [--steps 500000] [--n-envs 16] [--env slung/Track-v0] [--episodes 20]

:func:`slung.envs.sb3.vec_env` steps all copies as one numpy operation; the trained policy acts
in ``gymnasium.make("slung/Track-v0")`` (either backend) unchanged. The deterministic policy
and the built-in expert (the plan by the cascade PID) then fly the same ``--episodes`` seeded
episodes (``VecMonitor``-wrapped, SB3's ``evaluate_policy``).

What to expect (Track-v0, 5e5 steps, about 8-25 min on one core): the expert delivers 20 of 20;
PPO from scratch delivered 20/20 on 2 of 3 seeds in benchmarks/ppo_from_scratch.py's runs
(docs/ppo-from-scratch-track.png; the third fell back to 0/20 after 73 % at 400k steps), so
seed 0 (the default) delivers. ``--steps 256 --n-envs 4 --n-steps 64 --episodes 2`` is the
tests' short mode (no learning).
"""

from __future__ import annotations

import argparse

import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.evaluation import evaluate_policy

from slung.envs.sb3 import vec_env


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=500_000)
    parser.add_argument("--n-envs", type=int, default=16)
    parser.add_argument("--n-steps", type=int, default=256, help="PPO rollout length per env")
    parser.add_argument("--env", default="slung/Track-v0")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=20)
    args = parser.parse_args()

    venv = vec_env(args.env, n_envs=args.n_envs, seed=args.seed, scenario="paper-sim2")
    model = PPO("MlpPolicy", venv, n_steps=args.n_steps, seed=args.seed, verbose=0)
    model.learn(total_timesteps=args.steps)
    for who, act in ((f"PPO from scratch, {args.steps} steps", lambda obs: model.predict(obs, deterministic=True)[0]),
                     ("expert (plan + cascade PID)", expert_actions)):
        mean, std, delivered = evaluate(args.env, args.episodes, args.seed + 10_000, act)
        print(f"{who}: return {mean:.1f} +- {std:.1f}, delivered (success) "
              f"{sum(delivered)} of {len(delivered)} ({np.mean(delivered):.0%})")


def expert_actions(obs: np.ndarray) -> np.ndarray:
    """The built-in expert's actions for every copy of the evaluation env (set by evaluate)."""
    return expert_actions.venv.expert_actions()


def evaluate(env_id: str, episodes: int, seed: int, act) -> tuple[float, float, list[bool]]:
    """One episode per copy (seeds ``seed``, ``seed + 1``, ...), VecMonitor-wrapped for SB3's
    evaluate_policy; returns mean and std of the returns and the delivered flags."""
    from stable_baselines3.common.vec_env import VecMonitor

    venv = vec_env(env_id, n_envs=episodes, seed=seed)
    expert_actions.venv = venv
    delivered: list[bool] = []

    class Act:  # evaluate_policy's policy: predict(obs, state, episode_start, deterministic)
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return act(obs), None

    def on_step(local, _globals):
        if local["done"]:
            delivered.append(bool(local["info"]["is_success"]))

    mean, std = evaluate_policy(Act(), VecMonitor(venv), n_eval_episodes=episodes, callback=on_step)
    return float(mean), float(std), delivered


if __name__ == "__main__":
    main()
