"""How much of the expert's tracking error and swing a feed-forward tracker removes.

Flies the first ``--count`` solved records of a solutions folder, calm and with
``slung.envs.DISTURBANCES``, with:

* the expert (cascade PID on the plan's setpoints, as the paper's Pixhawks);
* the plan's own thrusts plus a PD on the UAV positions (force actions): the time-optimal plan
  rides its thrust and tilt bounds, so the PID, which has no feed-forward, lags it;
* :class:`slung.control.PlanTracker` at a few gains: the same feed-forward with one PD on the
  payload (the team together) and one on each cable vector (its own UAV), the base of
  ``action="residual-tracker"``. Equal payload and cable gains are the PD on the UAV positions.

Prints the median payload tracking RMSE and peak swing per controller; one seed per scenario.

    .venv/bin/python benchmarks/tracking_feedforward.py --solutions out/datasets/forest-3uav-val --count 6 --backend mujoco
"""

from __future__ import annotations

import argparse

import harness

harness.single_threaded()

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import slung  # noqa: E402, F401 - registers the ids
from slung.control import PlanTracker, TrackerGains  # noqa: E402
from slung.data import load_solutions  # noqa: E402
from slung.envs import DISTURBANCES  # noqa: E402
from slung.learn.tracking.flights import fly_episode  # noqa: E402

# (label, gains or None for the expert): kp/kd on the payload, then on the cables (N/m, N s/m)
CONTROLLERS = (
    ("expert (PID)", None),
    ("plan thrust + PD on UAVs", TrackerGains(6.0, 4.0, 6.0, 4.0)),
    ("tracker 6/4, cables 12/6", TrackerGains(6.0, 4.0, 12.0, 6.0)),
    ("tracker 6/4, cables 20/8", TrackerGains(6.0, 4.0, 20.0, 8.0)),
    ("tracker 10/6, cables 15/6", TrackerGains(10.0, 6.0, 15.0, 6.0)),
    ("tracker 12/8, cables 20/8", TrackerGains(12.0, 8.0, 20.0, 8.0)),
    ("tracker 15/8, cables 25/9 (default)", TrackerGains()),
)


def fly(scenario, plan, seed: int, options: dict, gains: TrackerGains | None, backend: str) -> tuple[float, float]:
    """(payload tracking RMSE m, peak swing deg) of one episode."""
    env = gym.make("slung/Track-v0", scenario=scenario, plan=plan, backend=backend, action="force", **options)
    core = env.unwrapped.episodes.core
    tracker = None if gains is None else PlanTracker(env.unwrapped.episodes.reference, gains)

    def act(env, obs):
        if tracker is None:
            return env.unwrapped.expert_action()
        s = core.observed
        return core.force_to_action(tracker(core.step_index, s.uav, s.uav_vel, s.payload, s.payload_vel)).reshape(-1)

    try:
        ended = fly_episode(env, False, act, seed)
    finally:
        env.close()
    return ended["rmse"], ended["peak_swing_deg"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--solutions", default="out/datasets/forest-3uav-val")
    parser.add_argument("--count", type=int, default=6)
    parser.add_argument("--backend", choices=["analytic", "mujoco"], default="mujoco")
    args = parser.parse_args(argv)
    sols = load_solutions(args.solutions)
    rows = np.flatnonzero(sols.success)[: args.count]
    print(f"{args.solutions}, {len(rows)} scenarios, {args.backend}")
    print(f"{'conditions':<12}{'controller':<38}{'RMSE m (median)':>17}{'peak swing deg (median)':>25}")
    for name, options in (("calm", {}), ("disturbed", DISTURBANCES)):
        for label, gains in CONTROLLERS:
            runs = [fly(sols.scenario(r), sols.plan(r), int(r), options, gains, args.backend) for r in rows]
            rmse, swing = (harness.median(column) for column in zip(*runs, strict=True))
            print(f"{name:<12}{label:<38}{rmse:>17.4f}{swing:>25.2f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
