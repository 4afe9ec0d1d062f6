"""Fly one episode with the re-planner in the loop and draw it.

    python examples/replan_closed_loop.py --suite crossing-3uav --index 0 --backend mujoco --out out/replan
    python examples/replan_closed_loop.py --suite ambush-3uav --index 3 --backend mujoco --clock cpu --out out/ambush

An ambush suite's first plan is made in its believed world (Suite.believed: the crossers standing
still) and flown in the true one, the re-planner estimating the obstacles' motion from their
measured poses (obstacles="constant-velocity"); the figure marks where the safety fallback flew.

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
from slung.closedloop.replanning import replan_record
from slung.envs import DISTURBANCES
from slung.families import Suite
from slung.plot.replanning import plot_replanned_path, plot_replans


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default=None, help="a suite (test split); default: the paper-sim2 scenario")
    parser.add_argument("--index", type=int, default=0)
    parser.add_argument("--backend", choices=["analytic", "mujoco"], default="analytic")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("out/replan"))
    parser.add_argument("--clock", choices=["wall", "cpu"], default="wall", help="ReplanOptions.clock")
    args = parser.parse_args()
    suite = Suite.load(args.suite) if args.suite else None
    scenario = suite.scenario("test", args.index) if suite else slung.Scenario.load("paper-sim2")
    believed = suite.believed("test", args.index) if suite else scenario  # the world the first plan is made in
    plan = slung.plan(believed)
    options = slung.ReplanOptions(clock=args.clock,
                                  obstacles="constant-velocity" if suite is not None and suite.surprising else "known")
    env = gymnasium.make("slung/Track-v0", scenario=scenario, plan=plan, backend=args.backend, action="force",
                         **DISTURBANCES)
    env.reset(seed=args.seed)
    episodes = env.unwrapped.episodes
    core, dt = episodes.core, episodes.config.control_dt
    replanner = slung.Replanner(scenario, plan, dt, options, hold=episodes.config.hold)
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
          f"solve median {1000 * stats['wall_median_s']:.0f} ms, {100 * stats['used_rate']:.0f} % took effect; "
          f"safety {replanner.safety}")
    args.out.mkdir(parents=True, exist_ok=True)
    plot_replans([replan_record(replanner.log)], args.out / "replans.png", period=replanner.options.period)
    plot_replanned_path(scenario, np.array(flown), replanner.log, args.out / "path.png", first=plan,
                        duration=len(flown) * dt, dt=dt,
                        fallbacks=[(e.t, e.until) for e in replanner.engagements])
    print(f"wrote {args.out / 'replans.png'} and {args.out / 'path.png'}")


if __name__ == "__main__":
    main()
