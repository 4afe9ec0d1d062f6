"""Compute per control step: the DAgger students against the re-planner they imitate (µs).

Flies each controller on ``--count`` test scenarios (MuJoCo, ``disturbances="default"``) and
times, per 50 Hz control step, only the controller's own work, never the simulator:

* a student: its observation (``Episodes.observation`` or ``agent_observations``; with
  ``observe_integral`` it updates the integral term), the base thrusts its residual corrects
  (the plan tracker's, + the integral term in ``residual-tracker-integral``), and the policy's inference
  (``TrackingPolicy.action``: numpy, or with ``--torch-too`` also CPU torch, 1 thread);
* the re-planner: ``expert_action()``, i.e. its observer, the re-plans (solved in the control
  loop every 0.1 s, so their wall time is amortised over the steps) and the tracker with its
  integral term.

Times are CPU time of this process (``time.process_time``), not wall time: on a shared, loaded
machine the wall time of a 50 µs step is mostly the time the process waited for a core. The
re-planner's re-plans run in this process (IPOPT and MUMPS on one thread), so their CPU time is
counted in full.

    .venv/bin/python benchmarks/dagger_compute.py --policy track-dagger-forest-3uav --count 2 \\
        --repeats 3 --json benchmarks/results/dagger-compute-forest-3uav.json
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import harness

harness.single_threaded()

import numpy as np  # noqa: E402

from slung.envs import DISTURBANCES  # noqa: E402
from slung.envs.episodes import RESIDUAL  # noqa: E402


def student_steps(policy, scenario, plan, seed: int, options: dict) -> list[float]:
    """Seconds of the student's work at every step of one episode."""
    env = policy.make_env(scenario=scenario, plan=plan, **options)
    episodes = env.unwrapped.episodes if not policy.multiagent else env.episodes
    times = []
    env.reset(seed=seed)
    while True:
        episodes.drop_state_caches()  # the step's own observation made them: count them here
        t0 = time.process_time()
        obs = episodes.agent_observations()[0] if policy.multiagent else episodes.observation()[0]
        if episodes.action in RESIDUAL:  # (the integral term, if any, was updated by the observation)
            episodes._residual_base()
        action = policy.action(obs)
        times.append(time.process_time() - t0)
        if policy.multiagent:
            _, _, terms, truncs, _ = env.step({a: action[i] for i, a in enumerate(env.agents)})
            if any(terms.values()) or any(truncs.values()):
                break
        else:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                break
    env.close()
    return times


def replan_steps(scenario, plan, seed: int, options: dict) -> tuple[list[float], list[float]]:
    """Seconds of the re-planner's work at every step of one episode, and its re-plans' wall times."""
    import gymnasium

    import slung.envs  # noqa: F401

    env = gymnasium.make("slung/Track-v0", scenario=scenario, plan=plan, backend="mujoco", action="force",
                         expert="replan", **options)
    env.reset(seed=seed)
    times = []
    while True:
        t0 = time.process_time()
        action = env.unwrapped.expert_action()
        times.append(time.process_time() - t0)
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    walls = [r.wall_s for r in env.unwrapped.episodes.replanners.replanners[0].log]
    env.close()
    return times, walls


def measure(policies: list, names: list[str], sols, rows, options: dict, torch_too: bool) -> dict:
    """One round: the re-planner, then each student, on the same episodes; per controller its
    µs per step and (students) the re-planner's mean over its own."""
    out: dict = {}
    replan, walls = [], []
    for r in rows:
        t, w = replan_steps(sols.scenario(r), sols.plan(r), 1000 * int(sols.index[r]), DISTURBANCES)
        replan += t
        walls += w
    out["replan"] = {"us_per_step_mean": 1e6 * float(np.mean(replan)),
                     "us_per_step_median": 1e6 * float(np.median(replan)), "steps": len(replan),
                     "replans": len(walls), "replan_wall_median_s": float(np.median(walls)),
                     "replan_wall_mean_s": float(np.mean(walls))}
    for name, policy in zip(names, policies):
        for numpy_inference in (True, False) if torch_too else (True,):
            policy.numpy_inference = numpy_inference
            times = []
            for r in rows:
                times += student_steps(policy, sols.scenario(r), sols.plan(r), 1000 * int(sols.index[r]), options)
            mean = 1e6 * float(np.mean(times))
            out[Path(name).stem + ("" if numpy_inference else " (torch inference)")] = {
                "us_per_step_mean": mean, "us_per_step_median": 1e6 * harness.median(times),
                "us_per_step_p99": 1e6 * harness.percentile(times, 99), "steps": len(times),
                "replan_over_student": out["replan"]["us_per_step_mean"] / mean}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", action="append", required=True)
    parser.add_argument("--solutions", type=Path, default=Path("out/datasets/forest-3uav-test"))
    parser.add_argument("--count", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=1,
                        help="rounds of the whole measurement; the table gives each ratio's median over them")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--torch-too", action="store_true",
                        help="also time each student with its inference through torch (numpy_inference=False)")
    args = parser.parse_args()

    import torch

    from slung.data import load_solutions
    from slung.learn.policy_files import load

    torch.set_num_threads(1)
    sols = load_solutions(args.solutions)
    rows = np.flatnonzero(sols.success)[:args.count]
    options = {**DISTURBANCES, "backend": "mujoco"}
    policies = [load(name) for name in args.policy]
    rounds = [measure(policies, args.policy, sols, rows, options, args.torch_too) for _ in range(args.repeats)]
    out: dict = {"command": "python benchmarks/dagger_compute.py " + " ".join(
        f"--policy {p}" for p in args.policy) + f" --count {args.count} --repeats {args.repeats}",
        "episodes": len(rows), "rounds": rounds, "controllers": {}}
    for name in rounds[0]:
        per_round = [r[name] for r in rounds]
        summary = {key: harness.median([c[key] for c in per_round]) for key in per_round[0]}
        if "replan_over_student" in summary:
            summary["replan_over_student_per_round"] = [c["replan_over_student"] for c in per_round]
        out["controllers"][name] = summary
    print(f"| controller | µs per step, mean | median | re-planner / this (median of {args.repeats}) |")
    print("|---|---|---|---|")
    for name, c in out["controllers"].items():
        ratio = c.get("replan_over_student")
        spread = "" if ratio is None else " (" + ", ".join(f"{x:.0f}" for x in c["replan_over_student_per_round"]) + ")"
        print(f"| {name} | {c['us_per_step_mean']:.0f} | {c['us_per_step_median']:.0f} | "
              f"{'-' if ratio is None else f'{ratio:.0f}x'}{spread} |")
    if args.json:
        harness.write_json(args.json, out, benchmark="dagger_compute", argv=sys.argv)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
