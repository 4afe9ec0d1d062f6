"""Where the single env's step goes: cProfile of ``TrackEnv.step`` on both backends, grouped.

    .venv/bin/python benchmarks/env_step_profile.py [--steps 400] [--disturbances default] [--json out.json]

Flies the expert on slung/Track-v0 (paper-sim2) and profiles only ``env.step`` (the expert's
own time is not counted). Groups (shares of the step, and µs per step under the profiler,
which inflates Python calls more than C):

* ``physics``: ``mujoco.mj_step`` (MuJoCo), the RK4 step of the model (analytic);
* ``attitude law``: the MuJoCo backend's geometric attitude controller at 250 Hz;
* ``clearance``: cable-obstacle distances (both backends compute them every step);
* ``measurement``: the rest of reading the state into a Snapshot (kinematics, collisions);
* ``disturbances``: gusts and sensor noise; ``actions``: checks and the action-to-thrust map;
* ``observation``, ``rewards`` (terms and costs), ``terminations``;
* ``rest``: everything else in the step (Python overhead of the env layers, infos).

Shares are what the profile says about where to work; absolute speed is benchmarks/env_speed.py.

``--json``: a harness JSON, ``results`` the seconds per step by backend and group (the load
average is the machine's ``load_1min``).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys

import harness

harness.single_threaded()

# (group, (file suffix, function name)): cumulative times; nested groups are subtracted below
PROBES = {
    "step": ("envs/gym_env.py", "step"),
    "mj_step": ("~", "<built-in method mujoco._functions.mj_step>"),
    "mujoco_sim_step": ("sim/mujoco_backend.py", "step"),
    "attitude": ("sim/mujoco_backend.py", "_attitude_controls"),
    "mujoco_clearance": ("sim/mujoco_backend.py", "_clearance"),
    "analytic_sim_step": ("sim/analytic.py", "step"),
    "clearance": ("sim/geometry_checks.py", "cable_obstacle_clearance"),
    "measure": ("envs/core.py", "measure"),
    "observe_dist": ("envs/disturbances.py", "observe"),
    "wind": ("envs/disturbances.py", "advance_wind"),
    "check_action": ("envs/core.py", "check_action"),
    "forces": ("envs/core.py", "forces"),
    "observation": ("envs/episodes.py", "observation"),
    "rewards": ("envs/task.py", "rewards"),
    "terminations": ("envs/task.py", "terminations"),
}


def cumulative(stats: pstats.Stats) -> dict[str, float]:
    """Cumulative seconds of each probe (0 where it was not called)."""
    out = dict.fromkeys(PROBES, 0.0)
    for (filename, _line, name), (_cc, _nc, _tt, ct, _callers) in stats.stats.items():  # type: ignore[attr-defined]
        for key, (suffix, func) in PROBES.items():
            if name == func and (filename.endswith(suffix) or suffix == "~" and filename == "~"):
                out[key] += ct
    return out


def groups(c: dict[str, float], backend: str) -> dict[str, float]:
    """Non-overlapping groups (s) from the cumulative probe times."""
    if backend == "mujoco":
        physics, attitude = c["mj_step"], c["attitude"]
        clearance = c["mujoco_clearance"]
        sim_rest = c["mujoco_sim_step"] - physics - attitude - clearance
        measurement = c["measure"]
    else:
        physics, attitude, sim_rest = c["analytic_sim_step"], 0.0, 0.0
        clearance = c["clearance"]  # inside measure
        measurement = c["measure"] - clearance
    g = {"physics": physics, "attitude law": attitude, "simulator (other)": sim_rest, "clearance": clearance,
         "measurement": measurement, "disturbances": c["observe_dist"] + c["wind"],
         "actions": c["check_action"] + c["forces"], "observation": c["observation"], "rewards": c["rewards"],
         "terminations": c["terminations"]}
    g["rest"] = c["step"] - sum(g.values())
    return g


def profile(backend: str, steps: int, env_options: dict) -> dict[str, float]:
    from slung.envs import TrackEnv

    env = TrackEnv(backend=backend, tension_lost_time=1e6, **env_options)
    env.reset(seed=0)
    actions = []
    for _ in range(steps):  # the expert's actions first, so that only step() is profiled
        actions.append(env.expert_action())
        _, _, terminated, truncated, _ = env.step(actions[-1])
        if terminated or truncated:
            break
    env.reset(seed=0)
    profiler = cProfile.Profile()
    profiler.enable()
    for action in actions:
        env.step(action)
    profiler.disable()
    env.close()
    return {k: v / len(actions) for k, v in groups(cumulative(pstats.Stats(profiler)), backend).items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--disturbances", default="none", choices=("none", "default"))
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    results = {b: profile(b, args.steps, {"disturbances": args.disturbances}) for b in ("mujoco", "analytic")}
    names = list(results["mujoco"])
    print(f"TrackEnv.step profile, paper-sim2, {args.steps} expert steps, disturbances {args.disturbances} "
          "(share of the step; µs per step under cProfile)")
    print(f"{'group':<20}{'mujoco':>18}{'analytic':>18}")
    for name in names:
        cells = []
        for b in ("mujoco", "analytic"):
            total = sum(results[b].values())
            cells.append(f"{100 * results[b][name] / total:5.1f} % {1e6 * results[b][name]:7.0f}")
        print(f"{name:<20}{cells[0]:>18}{cells[1]:>18}")
    print(f"{'step':<20}{1e6 * sum(results['mujoco'].values()):>16.0f}us{1e6 * sum(results['analytic'].values()):>16.0f}us")
    if args.json:
        command = sys.argv if argv is None else [__file__, *argv]
        harness.write_json(args.json, results, benchmark="env_step_profile", argv=command, steps=args.steps,
                           disturbances=args.disturbances)
    return 0


if __name__ == "__main__":
    sys.exit(main())
