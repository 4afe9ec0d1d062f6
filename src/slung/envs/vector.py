"""Native vector environment: B copies in one batched simulator (``gymnasium.make_vec``).

With the analytic backend all copies step as one numpy operation (the fast path for RL);
with MuJoCo the copies are B models stepped in turn. Autoreset follows Gymnasium's
``NEXT_STEP`` mode: a copy that ended is reset by the following ``step`` call, which returns
its first observation with reward 0 and ignores its action. A suite scenario (a new scenario
per reset) is not supported here: use ``vectorization_mode="sync"``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from slung.choices import Action, Backend, Expert, Task
from slung.envs import task
from slung.envs.config import EnvConfig
from slung.envs.core import as_real_array
from slung.envs.episodes import Episodes
from slung.envs.gym_env import check_reset, make_config
from slung.envs.observe import OBS_BOUND
from slung.envs.scenarios import ScenarioSource
from slung.errors import ValidationError
from slung.infra.untrusted import check_number

#: copies one vector env holds at most (each keeps its simulator state and observation buffers)
MAX_NUM_ENVS = 100_000


class TransportVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` copies of the centralised env (same options as :class:`TransportEnv`)."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, scenario="paper-sim2", task: Task = "track", backend: Backend = "analytic",
                 action: Action = "force", plan=None, config: EnvConfig | None = None, render_mode: str | None = None,
                 expert: Expert = "plan", replan_options: dict | None = None, **overrides) -> None:
        check_number("num_envs", num_envs, low=1, high=MAX_NUM_ENVS, integer=True)  # before any allocation
        if render_mode is not None:
            raise ValidationError("render_mode", "the native vector env does not render; use vectorization_mode='sync'")
        source = ScenarioSource(scenario)
        if source.suite is not None:
            raise ValidationError("scenario", "a suite draws a scenario per reset; use vectorization_mode='sync'")
        self.num_envs = num_envs
        self.episodes = Episodes(source.fixed, task, backend, action, num_envs, make_config(config, overrides), plan,
                                 expert=expert, replan_options=replan_options)
        self.single_observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (self.episodes.obs_size(),), np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (self.episodes.n * self.episodes.action_size,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._done = np.zeros(num_envs, dtype=bool)
        self._started = False

    @property
    def reward_bound(self) -> float:
        """The bound on ``|reward|`` of every step (:func:`slung.envs.task.reward_bound`)."""
        return self.episodes.reward_bound

    def reset(self, *, seed=None, options=None):
        seed = check_reset(seed, options)
        super().reset(seed=seed)
        self.episodes.reset(self.np_random)
        self._done[:] = False
        self._started = True
        return self.episodes.observation(), self._masked(self._reset_info())

    def step(self, actions):
        if not self._started:
            from slung.errors import SlungError

            raise SlungError("step() before reset(): call reset() first")
        actions = as_real_array(actions, self.action_space.shape, "actions")
        restart = self._done.copy()
        if restart.any():  # the ended copies' actions are ignored; keep them finite for the check
            actions = np.where(restart[:, None], 0.0, actions)
        reward, terminated, truncated, info = self.episodes.step(actions, active=~restart)
        if restart.any():
            index = np.flatnonzero(restart)
            self.episodes.reset(self.np_random, index)
            reward[index] = 0.0
            terminated[index] = False
            truncated[index] = False
            info = _blank_rows(info, index, {b: self.episodes.reset_info(b) for b in index})
        self._done = terminated | truncated
        return self.episodes.observation(), reward.astype(np.float64), terminated, truncated, self._masked(info)

    def expert_action(self) -> np.ndarray:
        """The expert's actions (num_envs, action size); call once per step, before step()."""
        return self.episodes.expert_action()

    def _reset_info(self) -> dict:
        rows = [self.episodes.reset_info(b) for b in range(self.num_envs)]
        return {"reward_terms": {k: np.zeros(self.num_envs) for k in rows[0]["reward_terms"]},
                "costs": {k: np.array([r["costs"][k] for r in rows]) for k in rows[0]["costs"]},
                "cost": np.array([r["cost"] for r in rows]), "termination_code": np.zeros(self.num_envs, np.int64),
                "is_success": np.zeros(self.num_envs, dtype=bool), "t": np.zeros(self.num_envs),
                "payload_error": np.array([r["payload_error"] for r in rows])}

    def _masked(self, info: dict) -> dict:
        """Gymnasium's vector info layout: every array with an all-true ``_key`` mask, plus
        ``termination`` names (:data:`slung.envs.task.REASONS`)."""
        out: dict = {}
        mask = np.ones(self.num_envs, dtype=bool)
        for key, value in info.items():
            out[key] = self._masked(value) if isinstance(value, dict) else value
            out[f"_{key}"] = mask
        if "termination_code" in info:
            out["termination"] = np.asarray(task.REASONS, dtype=object)[info["termination_code"]]
            out["_termination"] = mask
        return out


def _blank_rows(info: dict, index: np.ndarray, rows: dict) -> dict:
    """The info with rows ``index`` set as after a reset: ``rows`` maps each to its reset info
    (:meth:`~slung.envs.episodes.Episodes.reset_info`); codes and reward terms 0."""
    out: dict[str, Any] = {}
    for key, value in info.items():
        if isinstance(value, dict):
            out[key] = _blank_rows(value, index, {b: r[key] for b, r in rows.items()})
            continue
        value = np.array(value, copy=True)
        for b in index:
            value[b] = rows[b].get(key, 0) if key != "termination_code" else 0
        out[key] = value
    return out
