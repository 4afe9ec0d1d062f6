"""Decentralised PettingZoo ParallelEnv: one agent per UAV, ``uav_0 .. uav_{n-1}``.

    env = slung.envs.parallel_env(scenario="paper-sim2", task="track", backend="mujoco")

Same options as :class:`~slung.envs.gym_env.TransportEnv`. Each agent acts for its own UAV
(3 force or 6 setpoint values in [-1, 1]) and observes itself, the payload, its teammates,
its nearest obstacles and, in the track task, its own planned setpoint and the planned payload
look-ahead (:func:`slung.envs.observe.per_agent`); ``state()`` is the centralised observation.
The reward is the team's, the same for every agent, and so are the infos (``is_success`` at
the end, as in the Gymnasium env). When the episode ends every agent leaves. Render mode
"rgb_array" only (``width``, ``height``, ``camera`` as for the Gymnasium env); ``reset`` takes
no options (an unknown key warns: PettingZoo's own API test passes one).
"""

from __future__ import annotations

import functools
from typing import Any, Literal

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from slung.choices import Action, Backend, Expert, Split, Task
from slung.envs.config import EnvConfig
from slung.envs.core import as_real_array
from slung.envs.episodes import Episodes
from slung.envs.gym_env import (
    RENDER_MODES,
    Camera,
    Info,
    PlanLike,
    ScenarioLike,
    SolutionsLike,
    check_render,
    check_reset,
    make_config,
)
from slung.envs.observe import OBS_BOUND
from slung.envs.scenarios import ScenarioSource
from slung.errors import SlungError, ValidationError


class TransportParallelEnv(ParallelEnv[str, np.ndarray, np.ndarray]):
    """PettingZoo version of the transport task (see the module docstring)."""

    metadata: dict[str, Any] = {"render_modes": RENDER_MODES, "name": "slung_transport_v0",
                                "is_parallelizable": True, "render_fps": 50}  # 1 / control_dt (the default)

    def __init__(self, scenario: ScenarioLike = "paper-sim2", task: Task = "track", backend: Backend = "analytic",
                 action: Action = "force", plan: PlanLike = None, split: Split = "train",
                 config: EnvConfig | None = None, render_mode: Literal["rgb_array"] | None = None,
                 solutions: SolutionsLike = None, width: int = 640, height: int = 480, camera: Camera | None = None,
                 expert: Expert = "plan", replan_options: dict[str, Any] | None = None,
                 disturbances: Literal["none", "default"] = "none", **overrides: Any) -> None:
        check_render(render_mode, backend, width, height, camera, human=False)
        self.render_size, self.camera = (int(width), int(height)), camera
        self.source = ScenarioSource(scenario, split, solutions)
        config = make_config(config, {"disturbances": disturbances, **overrides})
        self.options: dict[str, Any] = {"task": task, "backend": backend, "action": action, "config": config,
                                        "expert": expert, "replan_options": replan_options}
        first, first_plan = self.source.first
        self.episodes = Episodes(first, plan=plan if first_plan is None else first_plan, **self.options)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.episodes.config.control_dt))}
        n = self.episodes.n
        self.possible_agents = [f"uav_{i}" for i in range(n)]
        self.agents: list[str] = []
        # one space object per agent, the same on every call (PettingZoo's checks compare them)
        self._obs_spaces = {a: spaces.Box(-OBS_BOUND, OBS_BOUND, (self.episodes.agent_obs_size(),), np.float32)
                            for a in self.possible_agents}
        self._act_spaces = {a: spaces.Box(-1.0, 1.0, (self.episodes.action_size,), np.float32)
                            for a in self.possible_agents}
        self.state_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (self.episodes.obs_size(),), np.float32)
        self._rng = np.random.default_rng()
        self._renderer: Any = None

    @functools.cache  # noqa: B019 - spaces are fixed per instance
    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_spaces[self._agent(agent)]

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Box:
        return self._act_spaces[self._agent(agent)]

    def _agent(self, agent: str) -> str:
        if not isinstance(agent, str) or agent not in self._obs_spaces:
            raise ValidationError("agent", f"unknown agent {agent!r}; agents: {', '.join(self.possible_agents)}")
        return agent

    def reset(self, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[dict[str, np.ndarray], dict[str, Info]]:
        # PettingZoo's parallel_api_test resets with an arbitrary option: unknown keys warn here
        seed = check_reset(seed, options, unknown="warn")
        if seed is not None or not hasattr(self, "_seeded"):
            self._rng = np.random.default_rng(seed)
            self._seeded = True
        if self.source.varies:
            scenario, plan = self.source.draw(self._rng)
            if scenario is not self.episodes.scenario:
                self.episodes = Episodes(scenario, plan=plan, **self.options)
                self.close()  # the pictures show the new scenario
        self.episodes.reset(self._rng)
        self.agents = list(self.possible_agents)
        return self._observations(), {a: self.episodes.reset_info(0) for a in self.agents}

    def step(self, actions: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], dict[str, float],
                                                             dict[str, bool], dict[str, bool], dict[str, Info]]:
        if not self.agents:
            raise SlungError("step() called on an episode that has ended (or never started): call reset() first")
        if not isinstance(actions, dict):
            raise ValidationError("actions", f"needs a dict {{agent: action}} for agents {self.agents}, "
                                  f"got {type(actions).__name__}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValidationError("actions", f"needs one action per live agent; missing {missing}")
        unknown = [a for a in actions if a not in self.possible_agents]
        if unknown:
            raise ValidationError("actions", f"unknown agents {unknown}; the agents are {self.possible_agents}")
        joint = np.stack([as_real_array(actions[a], self._act_spaces[a].shape, f"actions[{a!r}]")
                          for a in self.possible_agents])
        reward, terminated, truncated, batch_info = self.episodes.step(joint[None])
        one = self.episodes.info_of(batch_info, 0)
        obs = self._observations()
        agents = list(self.agents)
        rewards = {a: float(reward[0]) for a in agents}
        terms = {a: bool(terminated[0]) for a in agents}
        truncs = {a: bool(truncated[0]) for a in agents}
        info = {a: dict(one) for a in agents}
        if terminated[0] or truncated[0]:
            self.agents = []
        return obs, rewards, terms, truncs, info

    @property
    def max_episode_steps(self) -> int:
        """Steps of the current episode's time limit (as for the Gymnasium env)."""
        return int(self.episodes.limit_steps)

    def state(self) -> np.ndarray:
        """The centralised observation (state_space)."""
        return self.episodes.observation()[0]

    def expert_actions(self) -> dict[str, np.ndarray]:
        """The expert's action per agent now; call once per step, before step()."""
        joint = self.episodes.expert_action()[0].reshape(self.episodes.n, -1)
        return {a: joint[i] for i, a in enumerate(self.possible_agents)}

    def _observations(self) -> dict[str, np.ndarray]:
        obs = self.episodes.agent_observations()[0]
        return {a: obs[i] for i, a in enumerate(self.possible_agents)}

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        from slung.envs.render import Renderer

        if self._renderer is None:
            width, height = self.render_size
            self._renderer = Renderer(self.episodes.scenario, width, height, self.camera, plan=self.episodes.plan)
        core = self.episodes.core
        if core.backend == "mujoco":
            return self._renderer.draw_data(core.sims[0].data)
        return self._renderer.draw_state(core.states()[0], float(core.times()[0]))

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def parallel_env(scenario: ScenarioLike = "paper-sim2", task: Task = "track", backend: Backend = "analytic",
                 action: Action = "force", plan: PlanLike = None, split: Split = "train",
                 config: EnvConfig | None = None, render_mode: Literal["rgb_array"] | None = None,
                 solutions: SolutionsLike = None, width: int = 640, height: int = 480, camera: Camera | None = None,
                 expert: Expert = "plan", replan_options: dict[str, Any] | None = None,
                 disturbances: Literal["none", "default"] = "none", **overrides: Any) -> TransportParallelEnv:
    """A :class:`TransportParallelEnv` (the options of the Gymnasium env; any :class:`EnvConfig`
    field may be given as a keyword, ``**overrides``)."""
    return TransportParallelEnv(scenario, task=task, backend=backend, action=action, plan=plan, split=split,
                                config=config, render_mode=render_mode, solutions=solutions, width=width,
                                height=height, camera=camera, expert=expert, replan_options=replan_options,
                                disturbances=disturbances, **overrides)
