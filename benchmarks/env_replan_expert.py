"""The environments' two experts side by side: ``expert="plan"`` against ``expert="replan"``.

    PYTHONPATH=src python benchmarks/env_replan_expert.py [--scenario paper-sim2] [--seeds 5]
        [--backend analytic] [--action force] [--disturbances default] [--delay 0.05]

Flies ``slung/Track-v0`` with ``expert_action()`` from resets with seeds 0 .. seeds-1 for each
expert and prints per expert the share of episodes delivered (``info["is_success"]``), how the
failures ended, the median final payload error (m) and wall time per episode (s), and for the
re-planner its re-plans' statistics (count, IPOPT iterations, solve wall time). ``--delay``
fixes the re-plans' compute delay (s; "measured" uses each solve's wall time).
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter

import harness

harness.single_threaded()

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402

import slung.envs  # noqa: E402, F401 - registers the environments
from slung.envs.scenarios import ScenarioSource, plan_for  # noqa: E402


def fly(env, seed: int) -> tuple[dict, float]:
    """One episode with the env's expert: the last info and the wall time (s)."""
    t0 = time.perf_counter()
    env.reset(seed=seed)
    while True:
        _, _, terminated, truncated, info = env.step(env.unwrapped.expert_action())
        if terminated or truncated:
            return info, time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper-sim2")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--backend", choices=["analytic", "mujoco"], default="analytic")
    parser.add_argument("--action", choices=["force", "residual-force", "residual-tracker"], default="force")
    parser.add_argument("--disturbances", choices=["none", "default"], default="default")
    parser.add_argument("--delay", default="0.05", help="re-plans' compute delay in s, or 'measured'")
    args = parser.parse_args()
    scenario = ScenarioSource(args.scenario).fixed
    plan = plan_for(scenario)
    delay = args.delay if args.delay == "measured" else float(args.delay)
    results = {}
    for expert in ("plan", "replan"):
        options = {"replan_options": {"delay": delay}} if expert == "replan" else {}
        env = gymnasium.make("slung/Track-v0", scenario=scenario, plan=plan, backend=args.backend,
                             action=args.action, disturbances=args.disturbances, expert=expert, **options)
        infos, walls, replans = [], [], []
        for seed in range(args.seeds):
            info, wall = fly(env, seed)
            infos.append(info)
            walls.append(wall)
            if expert == "replan":
                replans += env.unwrapped.episodes.replanners.replanners[0].log
        env.close()
        row = {"delivered": float(np.mean([i["is_success"] for i in infos])),
               "endings": dict(Counter(i["termination"] or "time_limit" for i in infos)),
               "final_error_median_m": harness.median(i["payload_error"] for i in infos),
               "wall_median_s": harness.median(walls)}
        if replans:
            row.update({"replans": len(replans),
                        "used_rate": float(np.mean([np.isfinite(r.effective_at) for r in replans])),
                        "iterations_median": harness.median(r.iterations for r in replans),
                        "solve_wall_median_s": harness.median(r.wall_s for r in replans)})
        results[expert] = row
    print(json.dumps({"scenario": args.scenario, "backend": args.backend, "action": args.action,
                      "disturbances": args.disturbances, "seeds": args.seeds, "delay": args.delay,
                      "experts": results}, indent=1))


if __name__ == "__main__":
    main()
