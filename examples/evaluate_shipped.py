"""Evaluate a shipped tracking policy beside the closed-loop expert, on the same seeded episodes.

    python examples/evaluate_shipped.py [POLICY] [--episodes 20] [--backend mujoco] [--scenario paper-sim2]

POLICY is any name in policies/ (``slung.policies.load``; default the headline
``track-ppo-tracker-forest-3uav``), centralised or per UAV. Both fly ``--episodes`` episodes
(seeds 0, 1, ...) of the scenario with the evaluation's disturbances (gusts, payload mass and
cable length mismatch, sensor noise): the policy through stable-baselines3's
``evaluate_policy`` on a ``Monitor``-wrapped env (a per-UAV policy through its PettingZoo env),
the expert (the re-planner's plan tracker with its integral term, flying the plan) through
``slung.learn.tracking.evaluate.fly``. Delivered = the evaluation's window: the payload's mean
distance to the plan's end over the last second of the episode within 5 cm
(``EnvConfig.goal_tolerance`` / ``delivery_settle``), the same test as ``slung evaluate tracking``.

What to expect (paper-sim2, MuJoCo, seeds 0-19, measured): the expert delivers 20 of 20 (final
payload error median 3.3 cm); the headline policy 3 of 20, most misses 1-3 cm outside the 5 cm
window (on its own test distribution, forest-3uav, it delivers 72 %: policies/track-ppo-tracker-forest-3uav.md). Why
it misses: the cable-length mismatch (+-2 %, 3 cm on a 1.5 m cable). Its base, the plan tracker,
has PDs on the payload and the cables but no integral term, so a longer or shorter cable leaves
the payload a few cm off the goal at the hover, which the residual was not trained to remove
(analytic backend, seeds 0-3, mean distance over the last second: 2.1 cm without disturbances,
2-3 cm with the mass error alone, 1-3 cm with the sensor noise alone, 3-7 cm with the gusts
alone, 4-8 cm with the cable-length error alone); the expert's integral term removes the offset.
``--episodes 2`` is the short mode the tests run.
"""

from __future__ import annotations

import argparse

import numpy as np

import slung
import slung.policies

HEADLINE = "track-ppo-tracker-forest-3uav"


def evaluate_centralised(policy, env_options: dict, episodes: int, seed: int) -> list[bool]:
    """Delivered flags of ``episodes`` episodes by SB3's evaluate_policy on a Monitor-wrapped env."""
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([lambda: Monitor(policy.make_env(**env_options))])
    venv.seed(seed)  # the first reset takes seed, the following ones continue its generator
    delivered: list[bool] = []
    errors: list[float] = []

    def on_step(local, _globals):
        if local["dones"][0]:
            delivered.append(bool(local["infos"][0]["is_success"]))
            errors.append(float(local["infos"][0]["payload_error"]))

    mean, std = evaluate_policy(policy, venv, n_eval_episodes=episodes, deterministic=True, callback=on_step)
    venv.close()
    print(f"  policy return {mean:.1f} +- {std:.1f} (SB3 evaluate_policy, Monitor-wrapped), final payload error "
          f"median {np.median(errors) * 100:.1f} cm")
    return delivered


def evaluate_per_uav(policy, env_options: dict, episodes: int, seed: int) -> list[bool]:
    """Delivered flags of a per-UAV policy flown in its PettingZoo env (one action per agent)."""
    from slung.learn.tracking.flights import fly_episode

    env = policy.make_env(**env_options)
    delivered = []
    for k in range(episodes):
        last: dict = {}
        fly_episode(env, True, lambda env, obs: policy.act(obs), seed + k, on_step=last.update)
        delivered.append(bool(last.get("is_success", False)))
    env.close()
    return delivered


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policy", nargs="?", default=HEADLINE, help=f"a shipped policy's name (default {HEADLINE})")
    parser.add_argument("--policy", dest="policy_option", default=None, help="the same, as an option")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--backend", default="mujoco", choices=("analytic", "mujoco"))
    parser.add_argument("--scenario", default="paper-sim2")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode (the others follow)")
    parser.add_argument("--no-expert", action="store_true", help="fly the policy only")
    args = parser.parse_args()
    name = args.policy_option or args.policy

    from slung.envs.scenarios import plan_for
    from slung.learn.tracking.evaluate import fly, integral_tracker_controller

    scenario = slung.Scenario.load(args.scenario)
    plan = plan_for(scenario)  # planned once, then read from the disk cache
    policy = slung.policies.load(name)
    options = {"scenario": scenario, "plan": plan, "backend": args.backend, "disturbances": "default"}
    print(f"{name} ({'per UAV' if policy.multiagent else 'centralised'}, {policy.env_kwargs.get('action')}) on "
          f"{scenario.name}, {args.backend}, default disturbances, {args.episodes} episodes from seed {args.seed}")
    evaluate = evaluate_per_uav if policy.multiagent else evaluate_centralised
    results = {name: evaluate(policy, options, args.episodes, args.seed)}
    if not args.no_expert:
        from slung.envs import DISTURBANCES

        expert = integral_tracker_controller(args.backend)
        flights = [fly(expert, scenario, plan, args.seed + k, dict(DISTURBANCES)) for k in range(args.episodes)]
        results["expert (tracker + integral)"] = [f.delivered for f in flights]
        errors = np.array([f.final_error for f in flights])
        print(f"  expert final payload error median {np.median(errors) * 100:.1f} cm")
    for who, delivered in results.items():
        print(f"{who}: delivered (success) {sum(delivered)} of {len(delivered)} ({np.mean(delivered):.0%})")


if __name__ == "__main__":
    main()
