"""PPO (stable-baselines3) training of tracking policies, centralised or parameter-shared.

    env_options = {"scenario": "forest-3uav", "solutions": "out/datasets/forest-3uav-train",
                   "backend": "mujoco", "action": "residual", **slung.envs.DISTURBANCES}
    tp = train_ppo(env_options, config=PPOConfig(steps=200_000), seed=0)
    tp.save("policies/ppo-forest-3uav.pt")

Centralised: SB3 ``PPO("MlpPolicy", ...)`` on ``gymnasium.make("slung/Track-v0", **env_options)``
copies (each in a :class:`~stable_baselines3.common.monitor.Monitor`, in a ``DummyVecEnv``: one
process, the machine has 2 cores). Multi-agent (``multiagent=True``): one policy shared by all
UAVs on the PettingZoo env, through SuperSuit's ``MarkovVectorEnv`` (each agent one slot of the
vector env) and ``ConcatVecEnv`` (several env copies), wrapped for SB3 and in a ``VecMonitor``.
The env copies are built here, not cloudpickled from one env as ``concat_vec_envs_v1`` does.

Starting points: ``init`` (a :class:`TrackingPolicy`, e.g. from behaviour cloning, same action
mode: its weights and normaliser are loaded), or from scratch. In ``action="residual"`` mode
(the policy adds a correction to the expert's setpoint action; zero = the expert) a policy from
scratch starts as the expert: the last layer of the action net is zeroed and log_std set small
(:attr:`PPOConfig.residual_log_std`), so the first rollouts fly at the expert's performance.
Without ``init`` the observation normaliser is fitted on :attr:`PPOConfig.stats_steps` steps
flown by the expert.

The training curve (per rollout: steps, mean episode reward and length from SB3's
``ep_info_buffer``, failure rate, tracking RMSE and peak swing of the episodes that ended when
the env's infos carry ``tracking_error`` / ``swing_deg``) goes into the policy's card with the
hyperparameters, seed, train seconds and steps/s. SB3's logger writes CSV into ``log_dir`` if
given, else nowhere (SB3 would otherwise leave a ``SB3-<date>`` folder in the temp dir).
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from slung.errors import ValidationError
from slung.learn.tracking_policy import TrackingPolicy, check_net, env_kwargs_of, policy_kwargs

ENV_IDS = {"track": "slung/Track-v0", "reach": "slung/Reach-v0"}


@dataclass(frozen=True)
class PPOConfig:
    """PPO hyperparameters (SB3 names) and the residual start.

    Attributes:
        steps: total env steps (agent steps for the multi-agent env: n per env step).
        n_envs: env copies stepped in turn (one process).
        n_steps: steps per copy (and per agent slot) in each rollout.
        batch_size, n_epochs, lr, gamma, gae_lambda, clip_range, ent_coef, vf_coef,
            max_grad_norm, target_kl: as in ``stable_baselines3.PPO``.
        residual_log_std: residual mode from scratch: initial log_std of the Gaussian.
        stats_steps: expert steps the observation normaliser is fitted on (no ``init``).
    """

    steps: int = 200_000
    n_envs: int = 4
    n_steps: int = 512
    batch_size: int = 256
    n_epochs: int = 10
    lr: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    target_kl: float | None = 0.05
    residual_log_std: float = -1.5
    stats_steps: int = 2000

    def __post_init__(self) -> None:
        for name in ("steps", "n_envs", "n_steps", "batch_size", "n_epochs", "stats_steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValidationError(name, f"must be an integer >= 1, got {value!r}")
        for name in ("lr", "gamma", "gae_lambda", "clip_range", "max_grad_norm"):
            if not (isinstance(getattr(self, name), (int, float)) and getattr(self, name) > 0):
                raise ValidationError(name, f"must be > 0, got {getattr(self, name)!r}")


# ---- environments -------------------------------------------------------------------------------
def _split_options(env_options: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    options = dict(env_options)
    task = options.pop("task", "track")
    if task not in ENV_IDS:
        raise ValidationError("task", f"must be one of {', '.join(ENV_IDS)}, got {task!r}")
    return task, options


def make_single_env(env_options: dict[str, Any], multiagent: bool):
    """One env of the options: the Gymnasium env, or the PettingZoo env (``multiagent``)."""
    task, options = _split_options(env_options)
    if multiagent:
        from slung.envs import parallel_env

        return parallel_env(task=task, **options)
    import gymnasium

    import slung.envs  # noqa: F401 - registers the ids

    return gymnasium.make(ENV_IDS[task], **options)


def make_vec_env(env_options: dict[str, Any], n_envs: int, multiagent: bool, seed: int):
    """The SB3 VecEnv PPO trains on (see the module docstring), seeded with ``seed``."""
    if multiagent:
        from stable_baselines3.common.vec_env import VecMonitor
        from supersuit.vector import ConcatVecEnv, MarkovVectorEnv

        def one():
            return MarkovVectorEnv(make_single_env(env_options, True))

        vec = VecMonitor(_sb3_wrapper()(ConcatVecEnv([one] * n_envs)))
        vec.seed(seed)
        return vec
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    vec = DummyVecEnv([lambda: Monitor(make_single_env(env_options, False))] * n_envs)
    vec.seed(seed)  # copy i resets with seed + i first
    return vec


def _sb3_wrapper():
    """SuperSuit's SB3 wrapper with what SB3's PPO expects of a VecEnv: ``seed`` (SuperSuit's
    has none: copy i then resets with seed + i, later resets go on from there) and
    ``TimeLimit.truncated`` in the infos (so PPO bootstraps the value at the time limit)."""
    from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

    class SeededSB3VecEnv(SB3VecEnvWrapper):
        def seed(self, seed: int | None = None) -> list[None]:
            if seed is not None:
                self.venv.reset(seed=seed)
            return [None] * self.num_envs

        def get_attr(self, attr_name: str, indices=None) -> list:
            if attr_name == "render_mode":  # SuperSuit's ConcatVecEnv has no get_attr
                return [None] * self.num_envs
            return super().get_attr(attr_name, indices)

        def step_wait(self):
            obs, rewards, terminations, truncations, infos = self.venv.step_wait()
            for info, term, trunc in zip(infos, terminations, truncations):
                if trunc and not term:
                    info["TimeLimit.truncated"] = True
            return obs, rewards, np.logical_or(terminations, truncations), infos

    return SeededSB3VecEnv


def expert_observations(env_options: dict[str, Any], multiagent: bool, steps: int, seed: int) -> np.ndarray:
    """Observations (>= steps rows; per agent when ``multiagent``) of the expert flying the
    env: zero actions in residual mode, the env's expert action otherwise."""
    env = make_single_env(env_options, multiagent)
    residual = env_options.get("action") == "residual"
    rows: list[np.ndarray] = []
    episode = 0
    try:
        while sum(len(r) for r in rows) < steps:
            obs, _ = env.reset(seed=seed + episode)
            episode += 1
            done = False
            while not done and sum(len(r) for r in rows) < steps:
                if multiagent:
                    rows.append(np.stack(list(obs.values())))
                    acts = ({a: np.zeros(env.action_space(a).shape, np.float32) for a in env.agents} if residual
                            else env.expert_actions())
                    obs, _, terms, truncs, _ = env.step(acts)
                    done = not env.agents
                else:
                    rows.append(obs[None])
                    act = np.zeros(env.action_space.shape, np.float32) if residual else env.unwrapped.expert_action()
                    obs, _, term, trunc, _ = env.step(act)
                    done = term or trunc
    finally:
        env.close()
    return np.concatenate(rows).astype(np.float32)


# ---- training curve -----------------------------------------------------------------------------
def _curve_callback(total: int, progress: bool):
    from stable_baselines3.common.callbacks import BaseCallback

    class Curves(BaseCallback):
        """Per rollout: steps, episode reward/length (SB3's ep_info_buffer), failure rate,
        tracking RMSE and peak swing of the episodes that ended; a progress bar."""

        def __init__(self) -> None:
            super().__init__()
            self.curves: dict[str, list] = {k: [] for k in ("steps", "ep_rew_mean", "ep_len_mean", "failure_rate",
                                                            "tracking_rmse", "peak_swing_deg", "seconds")}
            self.ended: deque = deque(maxlen=100)
            self.t0 = time.perf_counter()
            self.bar = None

        def _on_training_start(self) -> None:
            self.acc = [_blank() for _ in range(self.training_env.num_envs)]
            if progress:
                try:
                    from tqdm.auto import tqdm

                    self.bar = tqdm(total=total, desc="ppo", unit="step")
                except ImportError:
                    self.bar = None

        def _on_step(self) -> bool:
            for acc, info, done in zip(self.acc, self.locals["infos"], self.locals["dones"]):
                if "tracking_error" in info:
                    acc["se"] += float(info["tracking_error"]) ** 2
                    acc["n"] += 1
                if "swing_deg" in info:
                    acc["swing"] = max(acc["swing"], float(info["swing_deg"]))
                if done:
                    self.ended.append({"failed": info.get("termination", "") not in ("", "success"),
                                       "rmse": math.sqrt(acc["se"] / acc["n"]) if acc["n"] else math.nan,
                                       "swing": acc["swing"] if acc["n"] or acc["swing"] else math.nan})
                    acc.update(_blank())
            return True

        def _on_rollout_end(self) -> None:
            buf = list(self.model.ep_info_buffer)
            ended = list(self.ended)
            row = {"steps": int(self.num_timesteps),
                   "ep_rew_mean": _mean([e["r"] for e in buf]), "ep_len_mean": _mean([e["l"] for e in buf]),
                   "failure_rate": _mean([float(e["failed"]) for e in ended]),
                   "tracking_rmse": _mean([e["rmse"] for e in ended]),
                   "peak_swing_deg": _mean([e["swing"] for e in ended]),
                   "seconds": time.perf_counter() - self.t0}
            for key, value in row.items():
                self.curves[key].append(value)
            if self.bar is not None:
                self.bar.update(self.num_timesteps - self.bar.n)
                self.bar.set_postfix(rew=f"{row['ep_rew_mean']:.3g}", fail=f"{row['failure_rate']:.2f}")
            elif progress:
                print(f"ppo: {self.num_timesteps}/{total} steps, ep_rew_mean {row['ep_rew_mean']:.4g}, "
                      f"failure rate {row['failure_rate']:.2f}", flush=True)

        def _on_training_end(self) -> None:
            if self.bar is not None:
                self.bar.close()

    return Curves()


def _blank() -> dict[str, float]:
    return {"se": 0.0, "n": 0, "swing": 0.0}


def _mean(values: list[float]) -> float:
    values = [v for v in values if v is not None and not math.isnan(v)]
    return float(np.mean(values)) if values else math.nan


# ---- PPO ----------------------------------------------------------------------------------------
def check_init(init: TrackingPolicy, multiagent: bool, action: str, obs_size: int, act_size: int) -> None:
    """Raise :class:`ValidationError` (field ``init``) unless ``init`` fits the env trained in."""
    if init.multiagent != multiagent:
        raise ValidationError("init", f"is a {'multi-agent' if init.multiagent else 'centralised'} policy; "
                                      f"this run trains a {'multi-agent' if multiagent else 'centralised'} one")
    if init.env_kwargs.get("action") != action:
        raise ValidationError("init", f"acts in action mode {init.env_kwargs.get('action')!r}, this env uses "
                                      f"{action!r} (a residual policy starts from the expert without --init)")
    if (init.obs_size, init.act_size) != (obs_size, act_size):
        raise ValidationError("init", f"has observation/action sizes {init.obs_size}/{init.act_size}, the env "
                                      f"{obs_size}/{act_size}")


def train_ppo(env_options: dict[str, Any], *, multiagent: bool = False, init: TrackingPolicy | None = None,
              net: dict[str, Any] | None = None, config: PPOConfig | None = None, seed: int = 0,
              progress: bool = True, log_dir: str | Path | None = None) -> TrackingPolicy:
    """Train PPO on the env of ``env_options`` (gymnasium.make / parallel_env keywords:
    scenario, plan, solutions, task, backend, action, EnvConfig fields incl. disturbances);
    returns the policy (algo "ppo") with its card (see the module docstring)."""
    from stable_baselines3 import PPO

    config = config or PPOConfig()
    torch.set_num_threads(1)
    task, rest = _split_options(env_options)
    action = rest.get("action", "force")
    net = check_net(init.net if init is not None else (net or {}))
    t0 = time.perf_counter()
    vec = make_vec_env(env_options, config.n_envs, multiagent, seed)
    try:
        obs_size, act_size = int(vec.observation_space.shape[0]), int(vec.action_space.shape[0])
        if init is not None:
            check_init(init, multiagent, action, obs_size, act_size)
        model = PPO("MlpPolicy", vec, policy_kwargs=policy_kwargs(net), seed=seed, device="cpu", verbose=0,
                    n_steps=config.n_steps, batch_size=config.batch_size, n_epochs=config.n_epochs,
                    learning_rate=config.lr, gamma=config.gamma, gae_lambda=config.gae_lambda,
                    clip_range=config.clip_range, ent_coef=config.ent_coef, vf_coef=config.vf_coef,
                    max_grad_norm=config.max_grad_norm, target_kl=config.target_kl)
        _start(model.policy, init, env_options, multiagent, action, config, seed)
        model.set_logger(_logger(log_dir))
        callback = _curve_callback(config.steps, progress)
        learn_t0 = time.perf_counter()
        model.learn(total_timesteps=config.steps, callback=callback, progress_bar=False)
        learn_s = time.perf_counter() - learn_t0
    finally:
        vec.close()
    seconds = time.perf_counter() - t0
    from slung.envs.gym_env import make_config

    env_config = make_config(None, {k: v for k, v in rest.items() if k in _config_fields()})
    card = {"seed": seed, "hyperparameters": {**asdict(config), "net": net},
            "data": {"env": ENV_IDS[task] if not multiagent else "slung.envs.parallel_env", "task": task},
            "train_env": {**env_options}, "init": {"algo": init.algo, "command": init.card.get("command")} if init is not None else None,
            "train_seconds": seconds, "curves": callback.curves,
            "speed": f"{model.num_timesteps / max(learn_s, 1e-9):.0f} steps/s ({model.num_timesteps} "
                     f"{'agent ' if multiagent else ''}steps in {learn_s:.0f} s)",
            "metrics": {"final_ep_rew_mean": callback.curves["ep_rew_mean"][-1] if callback.curves["ep_rew_mean"] else None,
                        "first_ep_rew_mean": callback.curves["ep_rew_mean"][0] if callback.curves["ep_rew_mean"] else None}}
    return TrackingPolicy(model.policy, "ppo", multiagent, env_kwargs_of(task, rest.get("backend", "analytic"),
                                                                           action, env_config), net, card)


def _config_fields() -> set[str]:
    from dataclasses import fields

    from slung.envs.config import EnvConfig

    return {f.name for f in fields(EnvConfig)}


def _start(policy, init: TrackingPolicy | None, env_options: dict[str, Any], multiagent: bool, action: str,
           config: PPOConfig, seed: int) -> None:
    """Load ``init``, or fit the normaliser on expert flights (and in residual mode start as
    the expert: zero action-net output, small log_std)."""
    if init is not None:
        policy.load_state_dict(init.policy.state_dict())
        return
    policy.features_extractor.fit(expert_observations(env_options, multiagent, config.stats_steps, seed + 10_000))
    if action == "residual":
        with torch.no_grad():
            policy.action_net.weight.zero_()
            policy.action_net.bias.zero_()
            policy.log_std.fill_(config.residual_log_std)


def _logger(log_dir: str | Path | None):
    from stable_baselines3.common.logger import Logger, configure

    if log_dir is None:
        return Logger(folder=None, output_formats=[])
    return configure(str(log_dir), ["csv"])


__all__ = ["PPOConfig", "check_init", "expert_observations", "make_single_env", "make_vec_env", "train_ppo"]
