"""PettingZoo + SuperSuit + SB3: one PPO policy shared by every UAV agent, beside its base.

    python examples/pettingzoo_sb3.py [--steps 30000] [--n-envs 2] [--episodes 20]

:func:`slung.envs.sb3.multiagent_vec_env` is SuperSuit's ``MarkovVectorEnv`` per copy of
``slung.envs.parallel_env`` and ``ConcatVecEnv`` over the copies, wrapped for SB3 (one vector
slot per agent; ``VecMonitor`` records the episodes). Each agent learns a correction to its own
UAV's thrust from the plan tracker (``action="residual-tracker"``: zero is the tracker, which
flies the plan with the plan's thrusts fed forward and PDs on the payload and the cables), with
PPO's exploration started small (``log_std_init=-2``) so that early episodes still fly.

Both the trained policy and its base (the zero residual) then fly ``--episodes`` episodes of
paper-sim2 (seeds 100, 101, ...) in the PettingZoo env, one action per agent. What to expect at
the defaults (30k agent steps, about 10k env steps, a few minutes on a quiet core): the base
delivers without disturbances (1 of 1 in the short mode; the 20-episode figures of the defaults
were not measured when this was written, on a saturated machine), and the policy starts as the
base (PPO's initial action mean is ~0) and keeps delivering while its small exploration noise
trains the residual; ``--steps 192 --n-envs 1 --n-steps 64 --episodes 1`` is the tests' short
mode (1 of 1 delivered, policy and base). Multi-agent PPO from scratch (force actions, no base) takes far longer:
benchmarks/ppo_from_scratch.py and docs/environments.md.
"""

from __future__ import annotations

import argparse

import numpy as np
from stable_baselines3 import PPO

import slung.envs
from slung.envs.sb3 import multiagent_vec_env

OPTIONS = {"scenario": "paper-sim2", "action": "residual-tracker"}


def fly(env, act, seeds) -> tuple[list[bool], list[float]]:
    """Delivered flags and team returns of one episode per seed, ``act(agent, obs)`` per agent."""
    delivered, returns = [], []
    for seed in seeds:
        observations, _ = env.reset(seed=seed)
        total, info = 0.0, {}
        while env.agents:
            observations, rewards, _, _, infos = env.step({a: act(a, o) for a, o in observations.items()})
            total += float(np.mean(list(rewards.values())))
            info = next(iter(infos.values()))
        delivered.append(bool(info["is_success"]))
        returns.append(total)
    return delivered, returns


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=30_000, help="agent steps (n UAV slots per env step)")
    parser.add_argument("--n-envs", type=int, default=2)
    parser.add_argument("--n-steps", type=int, default=256)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    venv = multiagent_vec_env(n_envs=args.n_envs, seed=args.seed, **OPTIONS)
    model = PPO("MlpPolicy", venv, n_steps=args.n_steps, batch_size=64, learning_rate=3e-4, seed=args.seed,
                policy_kwargs={"log_std_init": -2.0, "net_arch": [64, 64]}, verbose=0)
    env = slung.envs.parallel_env(**OPTIONS)  # act per agent
    seeds = range(100, 100 + args.episodes)
    _, before = fly(env, lambda a, o: model.predict(o, deterministic=True)[0], seeds)
    model.learn(total_timesteps=args.steps)
    returns = [ep["r"] for ep in model.ep_info_buffer]
    delivered, after = fly(env, lambda a, o: model.predict(o, deterministic=True)[0], seeds)
    base, base_returns = fly(env, lambda a, o: np.zeros(env.action_space(a).shape, np.float32), seeds)
    print(f"training: {args.steps} agent steps, {len(returns)} recent episodes' mean return "
          f"{np.mean(returns) if returns else float('nan'):.1f} (VecMonitor, per agent slot)")
    print(f"shared PPO policy: delivered (success) {sum(delivered)} of {len(delivered)}, team return "
          f"{np.mean(after):.1f} (untrained {np.mean(before):.1f})")
    print(f"base (plan tracker, zero residual): delivered (success) {sum(base)} of {len(base)}, "
          f"team return {np.mean(base_returns):.1f}")


if __name__ == "__main__":
    main()
