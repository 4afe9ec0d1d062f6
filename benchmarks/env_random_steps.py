"""Random actions through the environments: no non-finite value, every bound kept, no warning.

    PYTHONPATH=src python benchmarks/env_random_steps.py --backend analytic --steps 1000000 --envs 1000
    PYTHONPATH=src python benchmarks/env_random_steps.py --backend mujoco --steps 100000 --envs 1

Steps the native vector env (``gymnasium.make_vec``, autoreset, resets included) of
``slung/Track-v0`` and ``slung/Reach-v0`` with uniform random actions in every action mode in
turn, with RuntimeWarnings raised as errors, and prints per run: steps, episodes, the largest
|observation| against :data:`slung.envs.observe.OBS_BOUND`, the largest |reward| against the
env's ``reward_bound``, the terminations counted by reason, and the steepest cable (deg of
elevation) at a "cable_vertical" ending (the analytic model is singular at 90).
"""

from __future__ import annotations

import argparse
import collections
import json
import time
import warnings

import harness

harness.single_threaded()

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402

import slung.envs  # noqa: E402, F401 - registers the ids
from slung.envs.observe import OBS_BOUND  # noqa: E402

MODES = ("force", "setpoint", "residual", "residual-force", "residual-tracker")


def run(env_id: str, backend: str, action: str, steps: int, envs: int, seed: int, scenario: str) -> dict:
    """One run of about ``steps`` random steps (rounded up to whole vector steps)."""
    env = gymnasium.make_vec(env_id, num_envs=envs, vectorization_mode="vector_entry_point", scenario=scenario,
                             backend=backend, action=action)
    rng = np.random.default_rng(seed)
    bound = env.unwrapped.reward_bound if hasattr(env.unwrapped, "reward_bound") else env.reward_bound
    obs, _ = env.reset(seed=seed)
    reasons: collections.Counter = collections.Counter()
    worst_obs, worst_reward, episodes, nonfinite = float(np.abs(obs).max()), 0.0, 0, 0
    steepest = 0.0
    core = env.unwrapped.episodes.core  # the ended copies hold their last state until the next step
    t0 = time.perf_counter()
    for _ in range(-(-steps // envs)):
        actions = rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(actions)
        nonfinite += int((~np.isfinite(obs)).sum() + (~np.isfinite(reward)).sum())
        worst_obs = max(worst_obs, float(np.abs(obs).max()))
        worst_reward = max(worst_reward, float(np.abs(reward).max()))
        done = terminated | truncated
        episodes += int(done.sum())
        names = np.asarray(info["termination"])
        reasons.update(str(r) or "time_limit" for r in names[done])
        vertical = names == "cable_vertical"
        if vertical.any():
            steepest = max(steepest, float(np.degrees(np.abs(core.snapshot.beta[vertical])).max()))
    wall = time.perf_counter() - t0
    env.close()
    return {"env": env_id, "backend": backend, "action": action, "steps": -(-steps // envs) * envs,
            "episodes": episodes, "nonfinite": nonfinite, "max_abs_obs": worst_obs, "obs_bound": OBS_BOUND,
            "max_abs_reward": worst_reward, "reward_bound": bound, "terminations": dict(reasons),
            "steepest_cable_at_cable_vertical_deg": round(steepest, 2),
            "steps_per_s": round(-(-steps // envs) * envs / wall)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", default="analytic", choices=("analytic", "mujoco"))
    parser.add_argument("--steps", type=int, default=1_000_000, help="random steps per env id (split over the modes)")
    parser.add_argument("--envs", type=int, default=1000, help="copies in the vector env")
    parser.add_argument("--scenario", default="paper-sim2")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    warnings.simplefilter("error", RuntimeWarning)
    rows = []
    for env_id in ("slung/Track-v0", "slung/Reach-v0"):
        modes = MODES if env_id == "slung/Track-v0" else ("force", "setpoint")
        for action in modes:
            row = run(env_id, args.backend, action, args.steps // len(modes), args.envs, args.seed, args.scenario)
            rows.append(row)
            print(json.dumps(row), flush=True)
    total = sum(r["steps"] for r in rows)
    ok = all(r["nonfinite"] == 0 and r["max_abs_obs"] <= OBS_BOUND and r["max_abs_reward"] <= r["reward_bound"]
             for r in rows)
    print(json.dumps({"total_steps": total, "all_bounds_kept": ok}))


if __name__ == "__main__":
    main()
