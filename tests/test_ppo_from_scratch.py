"""benchmarks/ppo_from_scratch.py end to end on a tiny budget: a run records its curve, its
final policy evaluated with the mean action and sampled, keeps its model when asked, and takes
the hyper-parameters it is given."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import ppo_from_scratch  # noqa: E402


def test_a_tiny_run_is_evaluated_both_ways_and_saved(tmp_path):
    run = ppo_from_scratch.train("slung/Reach-v0", "setpoint", 0, 256, 2, 64, 2, save=tmp_path,
                                 ppo={"learning_rate": 1e-4, "log_std_init": -1.0})
    assert run["seed"] == 0 and run["curve"] is not None
    for key in ("final", "final_stochastic"):
        assert run[key]["episodes"] == 2 and 0.0 <= run[key]["success"] <= 1.0
    assert (tmp_path / "seed-0.zip").is_file()
    from stable_baselines3 import PPO

    model = PPO.load(tmp_path / "seed-0.zip", device="cpu")
    assert abs(float(model.policy.log_std.detach().mean()) + 1.0) < 0.1  # log_std_init reached the policy
    assert model.learning_rate == 1e-4
