"""How far from the true state are the raw measurement and the re-planner's observer?

Flies the re-planner (the tracking evaluation's protocol: MuJoCo, ``disturbances="default"``)
on ``--count`` test scenarios, and beside it, on the same sensed states and the thrusts the
re-planner commanded, a :class:`slung.closedloop.estimation.StateObserver` for every ``--model-errors``
pair (payload m/s^2, angles rad/s^2). Prints and writes the RMS error against the simulator's
true state of the payload position, the cable angles, the payload velocity and the angle rates.

    .venv/bin/python benchmarks/observer_errors.py --suite forest-3uav --count 2 \\
        --model-errors 4,1 1,1 4,4 --json benchmarks/results/observer_errors-forest-3uav.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import harness

harness.single_threaded()

import numpy as np  # noqa: E402


def fly(scenario, plan, seed: int, pairs: list[tuple[float, float]]) -> dict[str, list[np.ndarray]]:
    """One episode: per step the true state, the measured one and each observer's estimate."""
    from slung.closedloop.estimation import ObserverNoise, StateObserver
    from slung.envs import DISTURBANCES
    from slung.learn.tracking import evaluate as te
    from slung.learn.tracking.flights import fly_episode
    from slung.model.kinematics import state_from_positions
    from slung.model.system import coordinate_size

    env = te.replan_controller("mujoco").make_env(scenario, plan, dict(DISTURBANCES))
    dt = env.unwrapped.episodes.config.control_dt
    observers = {pair: StateObserver(scenario.system, dt, ObserverNoise(payload_acceleration=pair[0],
                                                                         angle_acceleration=pair[1]))
                 for pair in pairs}
    rows: dict = {"true": [], "raw": [], **{pair: [] for pair in pairs}}
    last = {"thrust": None}

    def act(env, obs):
        episodes = env.unwrapped.episodes
        true, sensed = episodes.core.snapshot, episodes.core.observed
        action = env.unwrapped.expert_action()
        measured = state_from_positions(sensed.payload[0], sensed.payload_vel[0], sensed.uav[0], sensed.uav_vel[0])
        n = scenario.system.n
        rows["true"].append(state_from_positions(true.payload[0], true.payload_vel[0], true.uav[0], true.uav_vel[0],
                                                 near_alpha=measured[3: coordinate_size(n): 2]))
        rows["raw"].append(measured)
        for pair, observer in observers.items():
            rows[pair].append(observer.update(measured, last["thrust"]))
        last["thrust"] = episodes.replanners.replanners[0].last_thrust
        return action

    try:
        fly_episode(env, False, act, seed)
    finally:
        env.close()
    return rows


def rms_errors(estimates: np.ndarray, true: np.ndarray, nq: int) -> dict[str, float]:
    """RMS errors (mean over coordinates) of (T, nx) estimates against (T, nx) true states."""
    error = estimates - true
    error[:, 3:nq] = np.remainder(error[:, 3:nq] + np.pi, 2 * np.pi) - np.pi
    rms = np.sqrt(np.mean(error ** 2, axis=0))
    return {"payload_position_m": float(rms[:3].mean()), "angles_rad": float(rms[3:nq].mean()),
            "payload_velocity_m_s": float(rms[nq: nq + 3].mean()), "angle_rates_rad_s": float(rms[nq + 3:].mean())}


def main(argv: list[str] | None = None) -> int:
    import slung
    from slung.families import Suite

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="forest-3uav")
    parser.add_argument("--split", default="test")
    parser.add_argument("--count", type=int, default=2)
    parser.add_argument("--model-errors", nargs="+", default=["4,1", "1,1", "4,4"],
                        help="payload,angles acceleration errors of an observer (repeatable)")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    pairs = [tuple(float(v) for v in text.split(",")) for text in args.model_errors]

    suite = Suite.load(args.suite)
    collected: dict = {}
    nq = None
    for i in range(args.count):
        scenario = suite.scenario(args.split, i)
        plan = slung.plan(scenario)
        if not plan.success:
            continue
        nq = scenario.system.nq
        for key, values in fly(scenario, plan, 1000 * i, pairs).items():
            collected.setdefault(key, []).extend(values)
    true = np.array(collected.pop("true"))
    result = {("raw" if key == "raw" else f"observer {key[0]:g},{key[1]:g}"): rms_errors(np.array(v), true, nq)
              for key, v in collected.items()}
    print(json.dumps(result, indent=1))
    if args.json is not None:
        harness.write_json(args.json, {"suite": args.suite, "count": args.count, "steps": len(true),
                                       "rms": result}, argv=sys.argv)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
