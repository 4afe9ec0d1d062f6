"""A stable-baselines3 VecEnv over batched analytic episodes: many scenarios, many copies each.

PPO on the Gymnasium env steps one copy per Python call (~1000 steps/s on this machine). Here
``scenarios`` scenarios (solved records of a solutions folder) each run ``copies`` copies in
one :class:`~slung.envs.episodes.Episodes` batch of the analytic backend, so one call steps
them all: the same task, rewards, disturbances and observations as ``slung/Track-v0``
(``backend="analytic"``), one to two orders of magnitude more steps per second. A policy
trained here acts in the Gymnasium env (either backend) unchanged; ``slung train ppo
--batched`` uses it to pre-train before fine-tuning in MuJoCo.

SB3 conventions: a finished copy is reset at once (its last observation goes to
``info["terminal_observation"]``, ``info["TimeLimit.truncated"]`` marks a time-limit end) and
``info["episode"]`` carries the return and length, as ``Monitor`` would.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv

from slung.envs.config import EnvConfig
from slung.envs.episodes import Episodes
from slung.envs.gym_env import make_config
from slung.envs.scenarios import ScenarioSource
from slung.errors import ValidationError


class BatchedEpisodesVecEnv(VecEnv):
    """``len(cases) * copies`` analytic track-task environments in ``len(cases)`` batches.

    Args:
        cases: (scenario, plan) pairs, one batch each.
        copies: copies per case (B of each batch).
        action: the action mode ("residual", "residual-force", "residual-tracker", "setpoint" or "force").
        config: env options (EnvConfig); disturbances are drawn per copy.
        seed: seeds the reset noise and the disturbances.
    """

    def __init__(self, cases: list[tuple[Any, Any]], copies: int, action: str, config: EnvConfig,
                 seed: int = 0) -> None:
        if not cases:
            raise ValidationError("scenarios", "needs at least one (scenario, plan) case")
        if isinstance(copies, bool) or not isinstance(copies, int) or copies < 1:
            raise ValidationError("copies", f"must be an integer >= 1, got {copies!r}")
        self.batches = [Episodes(sc, "track", "analytic", action, copies, config, plan) for sc, plan in cases]
        sizes = {(b.obs_size(), b.n * b.action_size) for b in self.batches}
        if len(sizes) != 1:
            raise ValidationError("scenarios", "the cases differ in observation or action size (team sizes?)")
        obs_size, act_size = sizes.pop()
        self.copies = copies
        super().__init__(len(cases) * copies, spaces.Box(-np.inf, np.inf, (obs_size,), np.float32),
                         spaces.Box(-1.0, 1.0, (act_size,), np.float32))
        self._rng = np.random.default_rng(seed)
        self._actions: np.ndarray | None = None
        self._return = np.zeros(self.num_envs)
        self._length = np.zeros(self.num_envs, dtype=int)

    # ---- SB3 VecEnv ---------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        for batch in self.batches:
            batch.reset(self._rng)
        self._return[:] = 0.0
        self._length[:] = 0
        return self._observations()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)

    def step_wait(self):
        B = self.copies
        rewards = np.empty(self.num_envs, dtype=np.float32)
        dones = np.zeros(self.num_envs, dtype=bool)
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        obs = np.empty((self.num_envs, self.observation_space.shape[0]), dtype=np.float32)
        for j, batch in enumerate(self.batches):
            rows = slice(j * B, (j + 1) * B)
            reward, terminated, truncated, info = batch.step(self._actions[rows])
            rewards[rows] = reward
            obs[rows] = batch.observation()
            done = terminated | truncated
            for b in np.flatnonzero(~done):
                infos[j * B + b] = {"tracking_error": float(info["tracking_error"][b]),
                                    "swing_deg": float(info["swing_deg"][b])}
            for b in np.flatnonzero(done):
                infos[j * B + b] = {**batch.info_of(info, b), "terminal_observation": obs[j * B + b].copy(),
                                    "TimeLimit.truncated": bool(truncated[b] and not terminated[b])}
            dones[rows] = done
            if done.any():
                index = np.flatnonzero(done)
                batch.reset(self._rng, index)
                obs[rows][index] = batch.observation()[index]
        self._return += rewards
        self._length += 1
        for i in np.flatnonzero(dones):
            infos[i]["episode"] = {"r": float(self._return[i]), "l": int(self._length[i]), "t": 0.0}
        self._return[dones] = 0.0
        self._length[dones] = 0
        return obs, rewards, dones, infos

    def _observations(self) -> np.ndarray:
        return np.concatenate([batch.observation() for batch in self.batches])

    def close(self) -> None:
        pass

    def seed(self, seed: int | None = None) -> list[None]:
        self._rng = np.random.default_rng(seed)
        return [None] * self.num_envs

    def get_attr(self, attr_name: str, indices=None) -> list:
        if attr_name == "render_mode":
            return [None] * len(self._indices(indices))
        raise AttributeError(f"BatchedEpisodesVecEnv has no per-env attribute {attr_name!r}")

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError(f"BatchedEpisodesVecEnv cannot set {attr_name!r}")

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list:
        raise AttributeError(f"BatchedEpisodesVecEnv has no per-env method {method_name!r}")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)


def batched_vec_env(env_options: dict[str, Any], scenarios: int, copies: int, seed: int) -> BatchedEpisodesVecEnv:
    """The batched env of gymnasium.make-style options (``solutions`` or ``scenario`` +
    ``plan``, ``action``, EnvConfig fields): ``scenarios`` records drawn without replacement
    from the solutions folder (or the one scenario), ``copies`` copies each."""
    options = dict(env_options)
    if options.pop("task", "track") != "track":
        raise ValidationError("task", "the batched env runs the track task")
    if options.pop("backend", "analytic") != "analytic":
        raise ValidationError("backend", "the batched env runs the analytic backend")
    action = options.pop("action", "force")
    solutions, scenario, plan = options.pop("solutions", None), options.pop("scenario", "paper-sim2"), options.pop("plan", None)
    options.pop("split", None)
    config = make_config(None, options)
    source = ScenarioSource(scenario, "train", solutions)
    if source.records is not None:
        rng = np.random.default_rng(seed)
        picks = rng.choice(len(source.records), size=min(scenarios, len(source.records)), replace=False)
        cases = [source.records[int(i)] for i in picks]
    else:
        first, _ = source.first
        cases = [(first, plan)]
    return BatchedEpisodesVecEnv(cases, copies, action, config, seed)
