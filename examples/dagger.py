"""DAgger: a tracking policy that learns to fly like the re-planner, without an optimiser.

    python examples/dagger.py --short     # seconds: stand-in hover plans, the re-planner's tracker
                                          # + integral term as the expert (no re-plans), analytic
    python examples/dagger.py             # forest-3uav in MuJoCo with the full re-planner (long)

Iteration 0 flies the re-planner and clones it (behaviour cloning); each later iteration flies
the newest student with the disturbances, asks the re-planner what it would do in every state
the student visited, adds those labels to the data and trains the next student
(``slung.learn.tracking.dagger``; the CLI is ``slung train dagger``). The student is a
stable-baselines3 policy: it is flown here with SB3's ``evaluate_policy`` and with the slung
evaluation (``slung evaluate tracking --policy FILE``).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="a tiny run that finishes in seconds")
    parser.add_argument("--iterations", type=int, default=None)
    parser.add_argument("--count", type=int, default=None, help="training scenarios")
    parser.add_argument("--multiagent", action="store_true", help="one shared per-UAV policy")
    args = parser.parse_args()

    from slung.data import solve_dataset
    from slung.learn.tracking.dagger import DaggerConfig, run_dagger
    from slung.learn.tracking.evaluate import fly, policy_controller

    work = Path(tempfile.mkdtemp(prefix="slung-dagger-"))
    if args.short:
        solutions = work / "sols"
        from slung.data.testing import replan_ready_options

        solve_dataset("forest-3uav", solutions, count=2, expert="slung.data.testing:hover_expert",
                      options={"t_final": 1.0, "plan_options": replan_ready_options()}, progress=False, workers=1)
        config = DaggerConfig(str(solutions), count=args.count or 2, iterations=args.iterations or 2,
                              backend="analytic", multiagent=args.multiagent, replan_options={"replan": False},
                              env_options={"time_limit": 0.5}, max_epochs=3, net={"net_arch": [32, 32]})
        backend, options, episodes = "serial", {"time_limit": 0.5}, 2
    else:
        solutions = Path("out/datasets/forest-3uav-train")
        if not solutions.exists():
            solve_dataset("forest-3uav", solutions, split="train", count=args.count or 8, workers=2)
        config = DaggerConfig(str(solutions), count=args.count or 8, iterations=args.iterations or 3,
                              multiagent=args.multiagent)
        backend, options, episodes = "process", config.options(), 4
    report = run_dagger(config, work / "run", backend=backend, workers=2, progress=not args.short)
    print(report.table())
    policy = report.policy

    # SB3's evaluate_policy on the policy's own env (centralised students)
    from slung.learn.tracking.dagger import _solutions

    sols = _solutions(config.solutions)
    scenario, plan = sols.scenario(0), sols.plan(0)
    if not policy.multiagent:
        from stable_baselines3.common.evaluation import evaluate_policy

        env = policy.make_env(scenario=scenario, plan=plan, backend=config.backend, **options)
        mean, std = evaluate_policy(policy, env, n_eval_episodes=1)
        env.close()
        print(f"evaluate_policy: return {mean:.3g} +- {std:.2g}")
    results = [fly(policy_controller("student", policy, config.backend), sols.scenario(i % len(sols)),
                   sols.plan(i % len(sols)), 1000 * i + 1, options) for i in range(episodes)]
    for r in results:
        print(f"{r.scenario} seed {r.seed}: success {r.success}, delivered {r.delivered}, "
              f"final error {r.final_error:.3f} m, {r.steps} steps{' ' + r.termination if r.termination else ''}")
    print(f"student success {np.mean([r.success for r in results]):.0%} over {episodes} episodes "
          f"(run folder {work / 'run'})")


if __name__ == "__main__":
    main()
