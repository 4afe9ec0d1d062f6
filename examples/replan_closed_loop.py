"""Fly one episode with the re-planner in the loop and draw it.

    python examples/replan_closed_loop.py --suite crossing-3uav --index 0 --backend mujoco --out out/replan

The team starts with a plan from the planner; every 0.1 s (or as soon as the last solve is
done) `slung.Replanner` plans again from the measured state, and a solve's wall time passes in
the simulation before its plan takes effect. The environment flies the re-planner's thrusts in
its force mode, with the default disturbances (gusts, payload-mass and cable-length mismatch,
sensor noise).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium
import numpy as np

import slung
from slung.envs import DISTURBANCES
from slung.families import Suite
from slung.plot.replanning import plot_replanned_path, plot_replans
from slung.replanning import replan_record


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default=None, help="a suite (test split); default: the paper-sim2 scenario")
    parser.add_argument("--index", type=int, default=0)
    parser.add_argument("--backend", choices=["analytic", "mujoco"], default="analytic")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("out/replan"))
    args = parser.parse_args()

    scenario = Suite.load(args.suite).scenario("test", args.index) if args.suite else slung.Scenario.load("paper-sim2")
    plan = slung.plan(scenario)
    env = gymnasium.make("slung/Track-v0", scenario=scenario, plan=plan, backend=args.backend, action="force",
                         **DISTURBANCES)
    env.reset(seed=args.seed)
    episodes = env.unwrapped.episodes
    core, dt = episodes.core, episodes.config.control_dt
    replanner = slung.Replanner(scenario, plan, dt, hold=episodes.config.hold)
    flown = [core.snapshot.payload[0].copy()]
    while True:
        sensed, t = core.observed, core.step_index[0] * dt
        force = replanner.thrust(t, sensed.payload[0], sensed.payload_vel[0], sensed.uav[0], sensed.uav_vel[0],
                                 scenario.obstacles_at(t))
        _, _, terminated, truncated, info = env.step(core.force_to_action(force[None]).reshape(-1))
        flown.append(core.snapshot.payload[0].copy())
        if terminated or truncated:
            break
    env.close()
    stats = replanner.statistics()
    print(f"{scenario.name}: success {info['is_success']}, {info['termination'] or 'ran to its time limit'}; "
          f"{stats['replans']} re-plans, iterations median {stats['iterations_median']:.0f}, "
          f"solve median {1000 * stats['wall_median_s']:.0f} ms, {100 * stats['used_rate']:.0f} % took effect")
    args.out.mkdir(parents=True, exist_ok=True)
    plot_replans([replan_record(replanner.log)], args.out / "replans.png", period=replanner.options.period)
    plot_replanned_path(scenario, np.array(flown), replanner.log, args.out / "path.png", first=plan,
                        duration=len(flown) * dt)
    print(f"wrote {args.out / 'replans.png'} and {args.out / 'path.png'}")


if __name__ == "__main__":
    main()
