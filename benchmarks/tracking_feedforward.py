"""How much of the expert's tracking error is the missing thrust feed-forward (analytic backend).

Flies the first ``--count`` solved records of a solutions folder twice, calm and with
``slung.envs.DISTURBANCES``: with the expert (cascade PID on the plan's setpoints, as the paper's
Pixhawks) and with the plan's own thrusts plus a PD on the UAV setpoints (force actions). The
time-optimal plan rides its thrust and tilt bounds, so the PID, which has no feed-forward, lags
it; the second controller shows what a policy that observes the plan's thrusts
(``action="residual-force"``) can reach. Prints the median payload tracking RMSE and peak swing.

    .venv/bin/python benchmarks/tracking_feedforward.py --solutions out/datasets/forest-3uav-train --count 6
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import slung  # noqa: F401 - registers the ids
from slung.data import load_solutions
from slung.envs import DISTURBANCES

KP, KD = 6.0, 4.0  # N/m, N s/m: the PD around the feed-forward


def fly(scenario, plan, seed: int, options: dict, feedforward: bool) -> tuple[float, float]:
    """(payload tracking RMSE m, peak swing deg) of one episode."""
    env = gym.make("slung/Track-v0", scenario=scenario, plan=plan, backend="analytic", action="force", **options)
    episodes = env.unwrapped.episodes
    core = episodes.core
    env.reset(seed=seed)
    errors, swing = [], 0.0
    while True:
        if feedforward:
            k = core.step_index
            pos, vel = episodes.reference.uav(k + 1)
            s = core.observed
            force = episodes.reference.uav_thrust(k) + KP * (pos - s.uav) + KD * (vel - s.uav_vel)
            action = core.force_to_action(force).reshape(-1)
        else:
            action = env.unwrapped.expert_action()
        _, _, terminated, truncated, info = env.step(action)
        errors.append(info["tracking_error"])
        swing = max(swing, info["swing_deg"])
        if terminated or truncated:
            return float(np.sqrt(np.mean(np.square(errors)))), swing


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--solutions", default="out/datasets/forest-3uav-train")
    parser.add_argument("--count", type=int, default=6)
    args = parser.parse_args(argv)
    sols = load_solutions(args.solutions)
    rows = np.flatnonzero(sols.success)[: args.count]
    print(f"{'conditions':<12}{'controller':<26}{'RMSE m (median)':>17}{'peak swing deg (median)':>25}")
    for name, options in (("calm", {}), ("disturbed", DISTURBANCES)):
        for label, ff in (("expert (PID)", False), ("plan thrust + PD", True)):
            runs = [fly(sols.scenario(r), sols.plan(r), int(r), options, ff) for r in rows]
            rmse, swing = np.median(np.array(runs), axis=0)
            print(f"{name:<12}{label:<26}{rmse:>17.4f}{swing:>25.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
