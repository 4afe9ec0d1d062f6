"""Behaviour cloning of the closed-loop expert from a Minari dataset; the clone delivers.

    python examples/bc_minari.py [--episodes 20] [--epochs 300] [--dataset-id slung/example-track-tracker-integral-v1]

Records the closed-loop expert on slung/Track-v0 (paper-sim2) into a Minari dataset if it is
not there yet (``slung.data.demos.fly`` + ``minari.create_dataset_from_buffers``; ``slung dataset
demos --expert replan`` makes the full-size ones of a suite): the plan tracker with the
re-planner's integral term (``expert="replan"`` with ``replan_options={"replan": False}``: no
solve, so it records fast), in the ``residual-tracker`` action mode, so the demonstrated actions
are that expert's correction to the plan tracker's thrusts. Then loads the dataset with
``minari.load_dataset``, fits an MLP to the (observation, action) pairs and flies it in
``dataset.recover_environment()`` (Monitor-wrapped) on ``--episodes`` new seeds (100, 101, ...).

What to expect (defaults, no disturbances; measured): the expert delivers 20 of 20
demonstrations, the fit ends at a loss of about 0.001 and the clone delivers 20 of 20 new
episodes, return ~26 in 435 steps each (delivered: the payload's mean distance to the goal over
the last second within 5 cm). The earlier version of this example cloned 4 open-loop episodes of the
plan + cascade PID in force mode and its clone crashed in 53 steps. ``--disturbances default``
makes it harder (the integral term's history is not in the observation, so the clone is a
proportional approximation of it). ``--episodes 2 --epochs 3 --time-limit 1.0`` is the short
mode of the tests (too short to deliver).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import minari
import numpy as np
import torch

EXPERT = {"action": "residual-tracker", "expert": "replan", "replan_options": {"replan": False}}


class LastInfo(gym.Wrapper):
    """Keeps the last step's info (``is_success`` is a bool, which the recorded arrays leave out)."""

    last_info: dict = {}

    def step(self, action):
        out = super().step(action)
        self.last_info = out[4]
        return out


def record(dataset_id: str, episodes: int, time_limit: float | None, disturbances: str) -> None:
    """Fly the closed-loop expert ``episodes`` times (seeds 0, 1, ...) into a new Minari dataset."""
    from minari.data_collector import EpisodeBuffer

    from slung.data.demos import fly

    env = LastInfo(gym.make("slung:slung/Track-v0", scenario="paper-sim2", time_limit=time_limit,
                            disturbances=disturbances, **EXPERT))
    buffers, delivered = [], 0
    for seed in range(episodes):
        episode, _ = fly(env, seed)
        delivered += bool(env.last_info["is_success"])
        buffers.append(EpisodeBuffer(id=seed, seed=seed, **episode))
    print(f"expert (plan tracker + integral): delivered {delivered} of {episodes} demonstrations")
    minari.create_dataset_from_buffers(dataset_id, buffers, env=env.env, data_format="hdf5",
                                       algorithm_name="slung closed-loop expert (plan tracker + integral term)",
                                       description="paper-sim2 track flights of the plan tracker with an integral term")
    env.close()


class Clone:
    """The fitted MLP with its input normalisation, SB3-style ``predict``."""

    def __init__(self, net: torch.nn.Module, mean: np.ndarray, std: np.ndarray) -> None:
        self.net, self.mean, self.std = net, mean, std

    def predict(self, obs: np.ndarray, deterministic: bool = True) -> tuple[np.ndarray, None]:
        with torch.no_grad():
            return self.net(torch.as_tensor((obs - self.mean) / self.std, dtype=torch.float32)).numpy(), None


def fit(obs: np.ndarray, act: np.ndarray, epochs: int, seed: int) -> Clone:
    """Full-batch Adam on the mean squared action error."""
    torch.manual_seed(seed)
    mean, std = obs.mean(0), obs.std(0) + 1e-3
    net = torch.nn.Sequential(torch.nn.Linear(obs.shape[1], 128), torch.nn.Tanh(), torch.nn.Linear(128, 128),
                              torch.nn.Tanh(), torch.nn.Linear(128, act.shape[1]), torch.nn.Tanh())
    optimiser = torch.optim.Adam(net.parameters(), lr=2e-3)
    x, y = torch.as_tensor((obs - mean) / std), torch.as_tensor(act)
    loss = torch.zeros(())
    for _ in range(epochs):
        loss = torch.nn.functional.mse_loss(net(x), y)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    print(f"BC: {len(obs)} pairs, {epochs} epochs, loss {loss.item():.5f}")
    return Clone(net, mean, std)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset-id", default="slung/example-track-tracker-integral-v1")
    parser.add_argument("--episodes", type=int, default=20, help="demonstrations, and evaluation episodes")
    parser.add_argument("--epochs", type=int, default=300)
    parser.add_argument("--time-limit", type=float, default=None, help="episode length (s; default the plan + hold)")
    parser.add_argument("--disturbances", default="none", choices=("none", "default"))
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    from stable_baselines3.common.monitor import Monitor

    if args.dataset_id not in minari.list_local_datasets():
        record(args.dataset_id, args.episodes, args.time_limit, args.disturbances)
    dataset = minari.load_dataset(args.dataset_id)
    obs = np.concatenate([ep.observations[:-1] for ep in dataset.iterate_episodes()]).astype(np.float32)
    act = np.concatenate([ep.actions for ep in dataset.iterate_episodes()]).astype(np.float32)
    print(f"{dataset.total_episodes} episodes, {len(obs)} steps in {args.dataset_id}")
    clone = fit(obs, act, args.epochs, args.seed)

    env = Monitor(dataset.recover_environment())
    delivered, steps = [], []
    for k in range(args.episodes):
        o, _ = env.reset(seed=100 + k)
        while True:
            o, _, terminated, truncated, info = env.step(clone.predict(o)[0])
            if terminated or truncated:
                break
        delivered.append(bool(info["is_success"]))
        steps.append(int(info["episode"]["l"]))
    env.close()
    print(f"BC clone: delivered (success) {sum(delivered)} of {len(delivered)} new episodes, "
          f"mean return {np.mean(env.get_episode_rewards()):.1f}, mean length {np.mean(steps):.0f} steps")


if __name__ == "__main__":
    main()
