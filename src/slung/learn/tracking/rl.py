"""PPO (stable-baselines3) training of tracking policies, centralised or parameter-shared.

    env_options = {"solutions": "out/datasets/forest-3uav-train", "backend": "mujoco",
                   "action": "residual", **slung.envs.DISTURBANCES}
    tp = train_ppo(env_options, config=PPOConfig(steps=200_000), seed=0)
    tp.save("policies/track-ppo-forest-3uav.pt")

Centralised: SB3 ``PPO("MlpPolicy", ...)`` on ``gymnasium.make("slung/Track-v0", **env_options)``;
multi-agent (``multiagent=True``): one policy shared by all UAVs on the PettingZoo env through
SuperSuit (:mod:`slung.learn.tracking.rl_envs`).

Starting points: ``init`` (a :class:`TrackingPolicy`, e.g. from behaviour cloning, same action
mode: its weights and normaliser are loaded), or from scratch. In ``action="residual"`` mode
(the policy adds a correction to the expert's setpoint action; zero = the expert) a policy from
scratch starts as the expert: the last layer of the action net is zeroed and log_std set small
(:attr:`PPOConfig.residual_log_std`), so the first rollouts fly at the expert's performance.
Without ``init`` the observation normaliser is fitted on :attr:`PPOConfig.stats_steps` steps
flown by the expert. For :attr:`PPOConfig.critic_warmup` steps only the value function learns
(the policy's parameters are frozen): PPO's first updates then follow advantages of a fitted
critic instead of a random one, which would pull a good starting policy anywhere.

Curves in the card: ``curves`` per rollout (steps, mean episode reward and length from SB3's
``ep_info_buffer``, failure rate, tracking RMSE and peak swing of the last 100 episodes that
ended: a moving window over random scenarios) and ``eval_curves`` every
:attr:`PPOConfig.eval_every` steps: the deterministic policy on :attr:`PPOConfig.eval_episodes`
fixed (scenario, seed) episodes, with the expert's figures on the same episodes in
``metrics["expert_eval"]``. SB3's logger writes CSV into ``log_dir`` if given, else nowhere (SB3
would otherwise leave a ``SB3-<date>`` folder in the temp dir).
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch

from slung.envs.config import EnvConfig
from slung.envs.episodes import RESIDUAL
from slung.errors import ValidationError
from slung.learn.tracking.batched_env import batched_vec_env
from slung.learn.tracking.flights import expert_act, expert_observations, fly_many, policy_act
from slung.learn.tracking.policy import TrackingPolicy, check_net, env_kwargs_of, policy_kwargs
from slung.learn.tracking.rl_envs import ENV_IDS, make_single_env, make_vec_env, split_options

EVAL_SEED = 1_000_000  # the fixed evaluation episodes reset with EVAL_SEED + i


@dataclass(frozen=True)
class PPOConfig:
    """PPO hyperparameters (SB3 names), the residual start and the in-training evaluation.

    Attributes:
        steps: total env steps (agent steps for the multi-agent env: n per env step).
        n_envs: env copies stepped in turn (one process).
        n_steps: steps per copy (and per agent slot) in each rollout.
        batch_size, n_epochs, lr, gamma, gae_lambda, clip_range, ent_coef, vf_coef,
            max_grad_norm, target_kl, sde_sample_freq: as in ``stable_baselines3.PPO``
            (``sde_sample_freq`` with a ``use_sde`` network: steps between noise matrices; -1:
            one per rollout).
        residual_log_std: residual mode from scratch: initial log_std of the Gaussian.
        stats_steps: expert steps the observation normaliser is fitted on (no ``init``).
        critic_warmup: first steps in which only the value function is trained.
        eval_every: steps between evaluations on the fixed episodes (0: none).
        eval_episodes: fixed (scenario, seed) episodes of each evaluation.
        batched: copies per scenario in the batched analytic env
            (:mod:`slung.learn.tracking.batched_env`; ``n_envs`` scenarios); 0: the Gymnasium env.
    """

    steps: int = 200_000
    n_envs: int = 4
    n_steps: int = 512
    batch_size: int = 256
    n_epochs: int = 10
    lr: float = 1e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    target_kl: float | None = 0.05
    sde_sample_freq: int = 16
    residual_log_std: float = -1.5
    stats_steps: int = 2000
    critic_warmup: int = 10_000
    eval_every: int = 25_000
    eval_episodes: int = 8
    batched: int = 0

    def __post_init__(self) -> None:
        for name in ("steps", "n_envs", "n_steps", "batch_size", "n_epochs", "stats_steps", "eval_episodes"):
            _check_int(name, getattr(self, name), 1)
        for name in ("critic_warmup", "eval_every", "batched"):
            _check_int(name, getattr(self, name), 0)
        _check_int("sde_sample_freq", self.sde_sample_freq, -1)
        for name in ("lr", "gamma", "gae_lambda", "clip_range", "max_grad_norm"):
            if not (isinstance(getattr(self, name), (int, float)) and getattr(self, name) > 0):
                raise ValidationError(name, f"must be > 0, got {getattr(self, name)!r}")


def _check_int(name: str, value: Any, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValidationError(name, f"must be an integer >= {low}, got {value!r}")


# ---- curves and evaluation ----------------------------------------------------------------------
def _callback(config: PPOConfig, env_options: dict[str, Any], multiagent: bool, progress: bool):
    from stable_baselines3.common.callbacks import BaseCallback

    class Curves(BaseCallback):
        """Rollout curves, fixed-episode evaluations, the critic warm-up and a progress bar."""

        def __init__(self) -> None:
            super().__init__()
            self.curves: dict[str, list] = {k: [] for k in ("steps", "ep_rew_mean", "ep_len_mean", "failure_rate",
                                                            "tracking_rmse", "peak_swing_deg", "seconds")}
            self.eval_curves: dict[str, list] = {k: [] for k in ("steps", "return", "rmse", "peak_swing_deg",
                                                                 "failed", "steps_per_episode")}
            self.expert_eval: dict[str, float] | None = None
            self.ended: deque = deque(maxlen=100)
            self.t0 = time.perf_counter()
            self.bar = None
            self.next_eval = config.eval_every

        def _on_training_start(self) -> None:
            self.acc = [_blank() for _ in range(self.training_env.num_envs)]
            self.bar = _bar(config.steps) if progress else None
            _freeze_actor(self.model.policy, config.critic_warmup > 0)
            if config.eval_every:
                self.eval_env = make_single_env(env_options, multiagent)
                self.seeds = [EVAL_SEED + i for i in range(config.eval_episodes)]
                self.expert_eval = fly_many(self.eval_env, multiagent,
                                            expert_act(env_options.get("action", "force"), multiagent), self.seeds)
                self._evaluate()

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
                                       "swing": acc["swing"] if acc["swing"] > -math.inf else math.nan})
                    acc.update(_blank())
            return True

        def _on_rollout_end(self) -> None:
            buf, ended = list(self.model.ep_info_buffer or ()), list(self.ended)
            row = {"steps": int(self.num_timesteps),
                   "ep_rew_mean": _mean([e["r"] for e in buf]), "ep_len_mean": _mean([e["l"] for e in buf]),
                   "failure_rate": _mean([float(e["failed"]) for e in ended]),
                   "tracking_rmse": _mean([e["rmse"] for e in ended]),
                   "peak_swing_deg": _mean([e["swing"] for e in ended]), "seconds": time.perf_counter() - self.t0}
            for key, value in row.items():
                self.curves[key].append(value)
            if self.num_timesteps >= config.critic_warmup:
                _freeze_actor(self.model.policy, False)  # the next update trains the actor too
            if config.eval_every and self.num_timesteps >= self.next_eval:
                self._evaluate()
                self.next_eval += config.eval_every
            self._report(row)

        def _evaluate(self) -> None:
            def predict(x: np.ndarray) -> np.ndarray:
                return np.clip(self.model.policy.predict(x, deterministic=True)[0], -1.0, 1.0)

            result = fly_many(self.eval_env, multiagent, policy_act(predict, multiagent), self.seeds)
            self.eval_curves["steps"].append(int(self.num_timesteps))
            for key in ("return", "rmse", "peak_swing_deg", "failed"):
                self.eval_curves[key].append(result[key])
            self.eval_curves["steps_per_episode"].append(result["steps"])

        def _report(self, row: dict[str, float]) -> None:
            ev = {k: v[-1] for k, v in self.eval_curves.items() if v}
            if self.bar is not None:
                self.bar.update(self.num_timesteps - self.bar.n)
                self.bar.set_postfix(rew=f"{row['ep_rew_mean']:.3g}", eval_rmse=f"{ev.get('rmse', math.nan):.3g}")
            elif progress:
                print(f"ppo: {self.num_timesteps}/{config.steps} steps, ep_rew_mean {row['ep_rew_mean']:.4g}, "
                      f"failure rate {row['failure_rate']:.2f}, eval rmse {ev.get('rmse', math.nan):.4g}", flush=True)

        def _on_training_end(self) -> None:
            if config.eval_every:
                if self.eval_curves["steps"][-1] != self.num_timesteps:
                    self._evaluate()
                self.eval_env.close()
            if self.bar is not None:
                self.bar.close()

    return Curves()


def _blank() -> dict[str, float]:
    return {"se": 0.0, "n": 0, "swing": -math.inf}  # squared error sum, steps, peak swing (deg)


def _mean(values: list[float]) -> float:
    values = [v for v in values if v is not None and not math.isnan(v)]
    return float(np.mean(values)) if values else math.nan


def _bar(total: int):
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None
    return tqdm(total=total, desc="ppo", unit="step")


def _freeze_actor(policy, frozen: bool) -> None:
    """Stop (or restart) gradients into the actor: its MLP, action net and log_std (Adam skips
    parameters without gradients, so only the critic learns meanwhile)."""
    for p in [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters(), policy.log_std]:
        p.requires_grad_(not frozen)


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
    task, rest = split_options(env_options)
    action = rest.get("action", "force")
    net = check_net(init.net if init is not None else (net or {}))
    t0 = time.perf_counter()
    if config.batched:
        if multiagent:
            raise ValidationError("batched", "the batched analytic env is centralised; drop --multiagent")

        vec = batched_vec_env(env_options, config.n_envs, config.batched, seed)
    else:
        vec = make_vec_env(env_options, config.n_envs, multiagent, seed)
    try:
        obs_shape, act_shape = vec.observation_space.shape, vec.action_space.shape
        assert obs_shape is not None and act_shape is not None  # Box spaces have shapes
        obs_size, act_size = int(obs_shape[0]), int(act_shape[0])
        if init is not None:
            check_init(init, multiagent, action, obs_size, act_size)
        model = PPO("MlpPolicy", vec, policy_kwargs=policy_kwargs(net), seed=seed, device="cpu", verbose=0,
                    n_steps=config.n_steps, batch_size=config.batch_size, n_epochs=config.n_epochs,
                    learning_rate=config.lr, gamma=config.gamma, gae_lambda=config.gae_lambda,
                    clip_range=config.clip_range, ent_coef=config.ent_coef, vf_coef=config.vf_coef,
                    max_grad_norm=config.max_grad_norm, target_kl=config.target_kl, use_sde=net["use_sde"],
                    sde_sample_freq=config.sde_sample_freq)
        start_policy(model.policy, init, env_options, multiagent, config, seed)
        model.set_logger(_logger(log_dir))
        callback = _callback(config, env_options, multiagent, progress)
        learn_t0 = time.perf_counter()
        model.learn(total_timesteps=config.steps, callback=callback, progress_bar=False)
        learn_s = time.perf_counter() - learn_t0
    finally:
        vec.close()
    _freeze_actor(model.policy, False)
    card = _card(config, net, env_options, task, multiagent, init, seed, callback, time.perf_counter() - t0,
                 model.num_timesteps, learn_s)
    env_config = EnvConfig(**{k: v for k, v in rest.items() if k in {f.name for f in fields(EnvConfig)}})
    kwargs = env_kwargs_of(task, rest.get("backend", "analytic"), action, env_config)
    return TrackingPolicy(model.policy, "ppo", multiagent, kwargs, net, card)


def _card(config: PPOConfig, net: dict[str, Any], env_options: dict[str, Any], task: str, multiagent: bool,
          init: TrackingPolicy | None, seed: int, callback, seconds: float, steps: int, learn_s: float) -> dict:
    curves, evals = callback.curves, callback.eval_curves
    metrics: dict[str, Any] = {"first_ep_rew_mean": curves["ep_rew_mean"][0] if curves["ep_rew_mean"] else None,
                               "final_ep_rew_mean": curves["ep_rew_mean"][-1] if curves["ep_rew_mean"] else None}
    if callback.expert_eval is not None:
        metrics["expert_eval"] = callback.expert_eval
        metrics["final_eval"] = {k: v[-1] for k, v in evals.items() if k != "steps"}
    return {"seed": seed, "hyperparameters": {**asdict(config), "net": net},
            "data": {"env": "slung.envs.parallel_env (PettingZoo, SuperSuit)" if multiagent else ENV_IDS[task],
                     "task": task, "solutions": env_options.get("solutions"), "scenario": env_options.get("scenario")},
            "train_env": dict(env_options),
            "init": {"algo": init.algo, "command": init.card.get("command")} if init is not None else None,
            "train_seconds": seconds, "curves": curves, "eval_curves": evals if evals["steps"] else {},
            "speed": f"{steps / max(learn_s, 1e-9):.0f} {'agent ' if multiagent else ''}steps/s "
                     f"({steps} steps in {learn_s:.0f} s, evaluations included)",
            "metrics": metrics}


def start_policy(policy, init: TrackingPolicy | None, env_options: dict[str, Any], multiagent: bool,
                 config: PPOConfig, seed: int) -> None:
    """Load ``init``, or fit the normaliser on expert flights (and in residual mode start as
    the expert: zero action-net output, small log_std)."""
    if init is not None:
        policy.load_state_dict(init.policy.state_dict())
        return
    policy.features_extractor.fit(expert_observations(env_options, multiagent, config.stats_steps, seed + 10_000))
    if env_options.get("action") in RESIDUAL:
        with torch.no_grad():
            policy.action_net.weight.zero_()
            policy.action_net.bias.zero_()
            policy.log_std.fill_(config.residual_log_std)


def _logger(log_dir: str | Path | None):
    from stable_baselines3.common.logger import Logger, configure

    if log_dir is None:
        return Logger(folder=None, output_formats=[])
    return configure(str(log_dir), ["csv"])


__all__ = ["EVAL_SEED", "PPOConfig", "check_init", "start_policy", "train_ppo"]
