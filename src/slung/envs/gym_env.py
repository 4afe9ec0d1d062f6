"""The centralised Gymnasium environment of the transport task (one agent flies all UAVs).

    env = gymnasium.make("slung/Track-v0", scenario="paper-sim2", backend="mujoco",
                         action="setpoint")

The full reference, with the observation table, is ``docs/environments.md``.

## Options
``scenario`` (a Scenario, a shipped name, a TOML path, or a suite name such as "forest-3uav" to
draw a new scenario at each reset; ``split`` picks the suite split), ``task`` ("track" |
"reach"), ``backend`` ("analytic" | "mujoco"), ``action`` (below), ``plan`` (track: a Plan or a
path; planned once and cached on disk if omitted, :mod:`slung.envs.scenarios`), ``solutions``
(a solutions folder or (scenario, plan) pairs: each reset draws a solved pair), ``config``
(:class:`EnvConfig`) or any EnvConfig field as a keyword (``reward="legacy"``, ``time_limit``,
...), ``disturbances="default"`` (the gust, mismatch and noise preset of the tracking
evaluation, :data:`slung.envs.DISTURBANCES`), ``render_mode`` ("rgb_array"; "human" opens
MuJoCo's passive viewer and syncs it at every step: mujoco backend only, and a display, else a
SlungError at make), ``width`` / ``height`` (pixels) and
``camera`` ("overview", "top" or None: a free side view) of the pictures, which show the goal
(green) and the planned payload path (blue).

``expert`` ("plan" | "replan") is what :meth:`TransportEnv.expert_action` flies: "plan" (the
default) the plan by the cascade PID with a swing damper; "replan" a receding-horizon
:class:`~slung.Replanner` per copy (re-planning every ``period`` from the sensed state, at the
copy's own time, moving obstacles where they are now), restarted at each reset, in the modes
that command thrusts ("force", "residual-force", "residual-tracker"; the setpoint modes raise).
``replan_options``: a dict of :class:`~slung.ReplanOptions` fields for it (e.g.
``{"delay": 0.05}``: a fixed compute delay, so runs do not depend on the machine's speed).
Neither changes the spaces.

## Action space
``Box(-1, 1, (n * k,))``: force mode, k = 3 per UAV, the thrust vector per axis piecewise
linear from the lower bound (-1) through the start's hover thrust (0) to the upper bound (1);
setpoint mode, k = 6, a position offset from the UAV (x ``setpoint_pos_range``) and a velocity
(x ``setpoint_vel_range``) for the built-in cascade PID; the residual modes add
``residual_scale`` x action to the expert's (or the plan tracker's) action, zero = that base.

## Observation space
``Box(-100, 100, (dim,), float32)``, relative positions and velocities, tensions, obstacle
slots, elapsed time and (track) the plan's look-ahead: :mod:`slung.envs.observe`.

## Rewards
"progress" (default): tracking / goal kernels and progress towards the goal per step (>= 0
but for the action penalty and a step away from the goal), ``success_bonus`` at success,
``-failure_penalty`` at a failure: flying on beats failing. "legacy": the earlier penalties.
Terms, weights and the per-step bound ``reward_bound``: :mod:`slung.envs.task`.

## Episode end
Terminations "divergence", "collision", "tension_lost", "swing", "separation",
"cable_vertical" (a cable steeper than 80 deg) and, in reach, "success"; truncation at the time
limit (track: t_N + hold). ``info["is_success"]``: delivery (the payload's mean distance to the
goal over the last second within 5 cm at the time limit) or reach's arrival.
"""

from __future__ import annotations

import os
import sys
import warnings
from collections.abc import Sequence
from dataclasses import fields
from typing import TYPE_CHECKING, Any, Literal, TypeAlias

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from slung.choices import Action, Backend, Expert, Split, Task
from slung.envs.config import DISTURBANCES, EnvConfig
from slung.envs.core import as_real_array
from slung.envs.episodes import Episodes
from slung.envs.observe import OBS_BOUND
from slung.envs.render import CAMERAS
from slung.envs.scenarios import ScenarioSource
from slung.errors import SlungError, ValidationError

if TYPE_CHECKING:
    from slung.planner import Plan
    from slung.scenario import Scenario

RENDER_MODES = ["rgb_array"]  # both backends, offscreen
# the Gymnasium env's: "human" opens MuJoCo's passive viewer (mujoco backend, needs a display)
GYM_RENDER_MODES = [*RENDER_MODES, "human"]
_CONFIG_FIELDS = {f.name for f in fields(EnvConfig)}

# the types of the environments' options (the public signatures below use them)
ScenarioLike: TypeAlias = "Scenario | str | os.PathLike[str]"  # a Scenario, shipped name, TOML path or suite
PlanLike: TypeAlias = "Plan | str | os.PathLike[str] | None"  # a Plan or a saved plan's path; None: planned
SolutionsLike: TypeAlias = "str | os.PathLike[str] | Sequence[tuple[Scenario, Plan]] | None"  # solved pairs
RenderMode = Literal["rgb_array", "human"]
Camera = Literal["overview", "top"]
Observation = np.ndarray  # float32 (observation_space.shape,)
ActionArray = np.ndarray  # (action_space.shape,) in [-1, 1]
Info = dict[str, Any]


def make_config(config: EnvConfig | None, overrides: dict[str, Any]) -> EnvConfig:
    """``config`` (or the defaults) with EnvConfig fields given as keywords replaced;
    ``disturbances="default"`` stands for the preset :data:`DISTURBANCES` (fields given too win);
    ``"none"`` (the default) adds no preset and leaves what ``config`` and the fields set."""
    overrides = dict(overrides)
    preset = overrides.pop("disturbances", "none")
    if preset not in ("default", "none"):
        raise ValidationError("disturbances", f"must be 'default' (the preset) or 'none', got {preset!r}")
    if preset == "default":
        overrides = {**DISTURBANCES, **overrides}
    unknown = set(overrides) - _CONFIG_FIELDS
    if unknown:
        raise ValidationError(sorted(unknown)[0], f"unknown option; EnvConfig fields: {', '.join(sorted(_CONFIG_FIELDS))}")
    if config is not None and not isinstance(config, EnvConfig):
        raise ValidationError("config", f"must be a slung.envs.EnvConfig (or give its fields as keywords), "
                              f"got {type(config).__name__}")
    base = config or EnvConfig()
    return EnvConfig(**{**{f: getattr(base, f) for f in _CONFIG_FIELDS}, **overrides})


def check_render(render_mode: str | None, backend: str, width: Any, height: Any, camera: str | None,
                 human: bool) -> None:
    """ValidationErrors naming ``render_mode``, ``width``, ``height`` or ``camera``."""
    modes = RENDER_MODES + (["human"] if human and backend == "mujoco" else [])
    if render_mode is not None and render_mode not in modes:
        raise ValidationError("render_mode", f"must be one of {modes} or None with backend {backend!r}, "
                              f"got {render_mode!r}")
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 16 <= value <= 8192:
            raise ValidationError(name, f"must be an integer number of pixels in [16, 8192], got {value!r}")
    if camera is not None and camera not in CAMERAS:
        raise ValidationError("camera", f"must be one of {CAMERAS} or None (a free camera), got {camera!r}")


def has_display() -> bool:
    """Whether a window can be opened: macOS and Windows, or a ``DISPLAY`` / ``WAYLAND_DISPLAY``."""
    return sys.platform in ("darwin", "win32") or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def check_human_render(render_mode: str | None) -> None:
    """A :class:`SlungError` for ``render_mode="human"`` where no window can be opened."""
    if render_mode == "human" and not has_display():
        raise SlungError("render_mode='human' opens MuJoCo's viewer, which needs a display (none here: "
                         "DISPLAY and WAYLAND_DISPLAY are unset); use render_mode='rgb_array' and save the frames")


def check_reset(seed: Any, options: Any, unknown: str = "raise") -> int | None:
    """ValidationErrors for a seed that is not None or an integer >= 0, and for ``options``
    that are not a dict; reset takes no option, so a key raises (``unknown="raise"``) or warns
    (``"warn"``: the PettingZoo env, whose API test resets with an arbitrary option). Returns
    the seed as a Python int (numpy integers are accepted)."""
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
        raise ValidationError("seed", f"must be None or an integer >= 0, got {seed!r}")
    if options is not None:
        if not isinstance(options, dict):
            raise ValidationError("options", f"must be a dict or None, got {type(options).__name__}")
        if options and unknown == "warn":
            warnings.warn(f"reset options {sorted(map(str, options))} ignored: reset takes none", stacklevel=3)
        elif options:
            raise ValidationError("options", f"unknown reset options {sorted(map(str, options))}; "
                                  "reset takes none (give environment options to make())")
    return None if seed is None else int(seed)


class TransportEnv(gym.Env[np.ndarray, np.ndarray]):
    """Centralised transport environment (see the module docstring for the options; any
    :class:`EnvConfig` field may be given as a keyword, ``**overrides``)."""

    metadata: dict[str, Any] = {"render_modes": GYM_RENDER_MODES, "render_fps": 50}  # 1 / control_dt (the default)

    def __init__(self, scenario: ScenarioLike = "paper-sim2", task: Task = "track", backend: Backend = "analytic",
                 action: Action = "force", plan: PlanLike = None, split: Split = "train",
                 config: EnvConfig | None = None, render_mode: RenderMode | None = None,
                 solutions: SolutionsLike = None, width: int = 640, height: int = 480, camera: Camera | None = None,
                 expert: Expert = "plan", replan_options: dict[str, Any] | None = None,
                 disturbances: Literal["none", "default"] = "none", **overrides: Any) -> None:
        check_render(render_mode, backend, width, height, camera, human=True)
        check_human_render(render_mode)
        self.render_size = (int(width), int(height))
        self.camera = camera
        self.source = ScenarioSource(scenario, split, solutions)
        config = make_config(config, {"disturbances": disturbances, **overrides})
        self.options: dict[str, Any] = {"task": task, "backend": backend, "action": action, "config": config,
                                        "expert": expert, "replan_options": replan_options}
        first, first_plan = self.source.first
        self.episodes = Episodes(first, plan=plan if first_plan is None else first_plan, **self.options)
        self.render_mode = render_mode
        # this instance's modes ("human" where it can open: the env checker makes the env in each)
        modes = GYM_RENDER_MODES if backend == "mujoco" and has_display() else RENDER_MODES
        self.metadata = {**self.metadata, "render_modes": list(modes),
                         "render_fps": int(round(1.0 / self.episodes.config.control_dt))}
        self.observation_space: spaces.Box = spaces.Box(-OBS_BOUND, OBS_BOUND, (self.episodes.obs_size(),),
                                                        np.float32)
        self.action_space: spaces.Box = spaces.Box(-1.0, 1.0, (self.episodes.n * self.episodes.action_size,), np.float32)
        self._needs_reset = True
        self._renderer: Any = None
        self._viewer: Any = None

    @property
    def scenario(self) -> Scenario:
        """The scenario of the current episode."""
        return self.episodes.scenario

    @property
    def max_episode_steps(self) -> int:
        """Steps of the current episode's time limit, after which the env truncates itself
        (track: t_N + hold of the episode's plan, reach: 20 s, or ``time_limit``). The ids'
        ``spec.max_episode_steps`` is None: the length depends on the plan and the options, so
        no :class:`gymnasium.wrappers.TimeLimit` is added (it would cut a longer plan short)."""
        return int(self.episodes.limit_steps)

    @property
    def reward_bound(self) -> float:
        """The bound on ``|reward|`` of every step (:func:`slung.envs.task.reward_bound`)."""
        return self.episodes.reward_bound

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Observation, Info]:
        seed = check_reset(seed, options)
        super().reset(seed=seed)
        if self.source.varies:
            scenario, plan = self.source.draw(self.np_random)
            if scenario is not self.episodes.scenario:
                self.episodes = Episodes(scenario, plan=plan, **self.options)
            self._close_renderer()
        self.episodes.reset(self.np_random)
        self._needs_reset = False
        return self.episodes.observation()[0], self.episodes.reset_info(0)

    def step(self, action: ActionArray) -> tuple[Observation, float, bool, bool, Info]:
        if self._needs_reset:
            raise SlungError("step() called on an episode that has ended (or never started): call reset() first")
        action = as_real_array(action, self.action_space.shape, "action")
        reward, terminated, truncated, info = self.episodes.step(action[None])
        self._needs_reset = bool(terminated[0] or truncated[0])
        if self.render_mode == "human":
            self.render()
        return (self.episodes.observation()[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]),
                self.episodes.info_of(info, 0))

    def expert_action(self) -> np.ndarray:
        """The expert's action (action_space shape) now; call once per step, before step()."""
        return self.episodes.expert_action()[0]

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() without render_mode: pass render_mode='rgb_array' to make()")
            return None
        core = self.episodes.core
        if self.render_mode == "human":
            self._render_human(core)
            return None
        if self._renderer is None:
            from slung.envs.render import Renderer

            width, height = self.render_size
            self._renderer = Renderer(self.episodes.scenario, width, height, self.camera, plan=self.episodes.plan)
        if core.backend == "mujoco":
            return self._renderer.draw_data(core.sims[0].data)
        return self._renderer.draw_state(core.states()[0], float(core.times()[0]))

    def _render_human(self, core: Any) -> None:
        import mujoco.viewer

        if core.backend != "mujoco":
            raise SlungError("render_mode='human' shows the MuJoCo scene: use backend='mujoco' "
                             "(or 'rgb_array' with the analytic backend)")
        if self._viewer is None:
            try:
                self._viewer = mujoco.viewer.launch_passive(core.sims[0].model, core.sims[0].data)
            except Exception as exc:
                raise SlungError(f"render_mode='human' needs a display ({exc}); use 'rgb_array'") from exc
        self._viewer.sync()
        return None

    def _close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def close(self) -> None:
        self._close_renderer()
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None


class TrackEnv(TransportEnv):
    """The track task: follow the plan (its look-ahead is observed)."""

    def __init__(self, scenario: ScenarioLike = "paper-sim2", *, backend: Backend = "analytic",
                 action: Action = "force", plan: PlanLike = None, split: Split = "train",
                 config: EnvConfig | None = None, render_mode: RenderMode | None = None,
                 solutions: SolutionsLike = None, width: int = 640, height: int = 480, camera: Camera | None = None,
                 expert: Expert = "plan", replan_options: dict[str, Any] | None = None,
                 disturbances: Literal["none", "default"] = "none", **overrides: Any) -> None:
        super().__init__(scenario, task="track", backend=backend, action=action, plan=plan, split=split,
                         config=config, render_mode=render_mode, solutions=solutions, width=width, height=height,
                         camera=camera, expert=expert, replan_options=replan_options, disturbances=disturbances,
                         **overrides)


class ReachEnv(TransportEnv):
    """The reach task: deliver the payload to the goal, no reference."""

    def __init__(self, scenario: ScenarioLike = "paper-sim2", *, backend: Backend = "analytic",
                 action: Action = "force", plan: PlanLike = None, split: Split = "train",
                 config: EnvConfig | None = None, render_mode: RenderMode | None = None,
                 solutions: SolutionsLike = None, width: int = 640, height: int = 480, camera: Camera | None = None,
                 expert: Expert = "plan", replan_options: dict[str, Any] | None = None,
                 disturbances: Literal["none", "default"] = "none", **overrides: Any) -> None:
        super().__init__(scenario, task="reach", backend=backend, action=action, plan=plan, split=split,
                         config=config, render_mode=render_mode, solutions=solutions, width=width, height=height,
                         camera=camera, expert=expert, replan_options=replan_options, disturbances=disturbances,
                         **overrides)
