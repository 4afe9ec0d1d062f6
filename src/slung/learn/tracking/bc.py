"""Behaviour cloning of the expert from Minari demonstrations, into a :class:`TrackingPolicy`.

    demos = load_demos("slung/forest-3uav-track-mujoco-train-v0")                  # centralised
    demos = load_demos("slung/forest-3uav-track-mujoco-train-v0", multiagent=True) # per UAV
    tp, report = train_bc(demos, seed=0)
    tp.save("policies/track-bc-forest-3uav.pt")

Centralised: the demonstrations' observations -> actions of ``slung/Track-v0``. Decentralised
(``multiagent``): one policy shared by all UAVs, each acting on its own observation. Minari
stores only the centralised observation, so each episode is replayed in the PettingZoo env made
with the episode's scenario file, plan file and reset seed (Gymnasium's ``np_random(seed)`` and
numpy's ``default_rng(seed)`` are the same generator, so both envs start from the same state):
the recorded joint actions are stepped, every UAV's observation and its own 6 action values are
kept, and the replayed ``state()`` is checked against the recorded observation at every step
(:class:`ReplayError` if they part).

Written by hand in torch on the SB3 ``ActorCriticPolicy`` (not with ``imitation``): ``pip
install imitation`` downgrades gymnasium to 0.29 and stable-baselines3 to 2.2, and its BC is
~this loop anyway. The loss is the squared error of
the policy's mean action (``loss="mse"``; log_std is then set from the training residuals) or
the Gaussian negative log-likelihood (``loss="nll"``, log_std learned); the value head is fitted
to the demonstrations' discounted returns on the side so that PPO fine-tuning from the BC policy
starts with a sensible critic. Adam, minibatches, a validation split by episode, early stopping
on the validation action MSE (best weights kept).

Clone in ``action="setpoint"`` mode: the expert's setpoint action is close to a linear function
of the track observation (planned UAV position - UAV, planned velocity), so a small MLP can fit
it; the card reports a least-squares linear fit's validation MSE beside the policy's.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from slung.choices import BC_LOSSES, Action, Backend, BCLoss, Task
from slung.envs import parallel_env
from slung.envs.config import EnvConfig
from slung.envs.gym_env import make_config
from slung.errors import SlungError, ValidationError
from slung.learn.tracking.policy import TrackingPolicy, build_policy, check_net, env_kwargs_of

REPLAY_TOLERANCE = 1e-4  # largest |replayed state() - recorded observation| accepted (float32 obs)


class ReplayError(SlungError):
    """A demonstration replayed in the PettingZoo env did not follow its recording."""


@dataclass
class Demos:
    """Behaviour cloning data: N rows (per UAV when ``multiagent``).

    Attributes:
        obs: (N, obs_size) float32 observations.
        actions: (N, act_size) float32 expert actions in [-1, 1].
        returns: (N,) discounted returns from each step (``gamma``), for the value head.
        episode: (N,) index of the episode each row comes from (the validation split is by episode).
        env_kwargs: the env the demonstrations were flown in (:func:`env_kwargs_of`).
        multiagent: per-UAV rows from the PettingZoo replay.
        source: dataset id, episode and step counts, replay check figures.
    """

    obs: np.ndarray
    actions: np.ndarray
    returns: np.ndarray
    episode: np.ndarray
    env_kwargs: dict[str, Any]
    multiagent: bool
    source: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class BCReport:
    """What training did: epochs run, best epoch, validation action MSE of the policy and of a
    linear least-squares fit, action variance (for scale), seconds."""

    epochs: int
    best_epoch: int
    train_mse: float
    val_mse: float
    linear_val_mse: float
    action_var: float
    seconds: float


# ---- data ---------------------------------------------------------------------------------------
def load_demos(dataset_id: str, multiagent: bool = False, gamma: float = 0.99,
               tolerance: float = REPLAY_TOLERANCE, progress: bool = False) -> Demos:
    """Rows of a Minari dataset made by ``slung dataset demos`` (see the module docstring)."""
    import minari

    try:
        dataset = minari.load_dataset(dataset_id)
    except Exception as exc:  # noqa: BLE001 - minari raises FileNotFoundError, ValueError, ...
        raise SlungError(f"demos: cannot load Minari dataset {dataset_id!r} ({type(exc).__name__}: {exc}); "
                         "make it with `slung dataset demos`") from exc
    meta = dataset.storage.metadata.get("slung")
    if not isinstance(meta, dict) or "env_kwargs" not in meta:
        raise SlungError(f"demos: {dataset_id} is not a slung demonstrations dataset (no 'slung' metadata)")
    task, backend, action = meta["task"], meta["env_kwargs"]["backend"], meta["env_kwargs"]["action"]
    config_overrides = _config_overrides(dataset)

    env_kwargs = env_kwargs_of(task, backend, action, make_config(None, config_overrides))
    ids = list(range(dataset.total_episodes))
    if not ids:
        raise SlungError(f"demos: {dataset_id} holds no episodes")
    episodes = dataset.iterate_episodes(ids)
    metas = list(dataset.storage.get_episode_metadata(ids))
    root = Path(dataset.storage.data_path).parent
    parts, worst = [], 0.0
    for k, (ep, em) in enumerate(zip(_progress(episodes, len(ids), "replaying" if multiagent else "loading",
                                               progress), metas)):
        returns = discounted_returns(np.asarray(ep.rewards, dtype=np.float64), gamma)
        if multiagent:
            obs, act, err = replay_per_agent(ep, em, root, task, backend, action, config_overrides, tolerance)
            worst = max(worst, err)
            n = obs.shape[1]
            parts.append((obs.reshape(-1, obs.shape[-1]), act.reshape(-1, act.shape[-1]), np.repeat(returns, n),
                          np.full(len(returns) * n, k)))
        else:
            parts.append((np.asarray(ep.observations[:-1], np.float32), np.asarray(ep.actions, np.float32),
                          returns, np.full(len(returns), k)))
    obs, act, ret, epi = (np.concatenate(p) for p in zip(*parts))
    source = {"dataset": dataset_id, "episodes": len(ids), "steps": int(dataset.total_steps), "rows": len(obs),
              "suite": meta.get("suite"), "split": meta.get("split"), "expert": meta.get("expert"), "gamma": gamma}
    if multiagent:
        source["replay_max_state_error"] = worst
    return Demos(obs.astype(np.float32), act.astype(np.float32), ret.astype(np.float32), epi, env_kwargs,
                 multiagent, source)


def _config_overrides(dataset) -> dict[str, Any]:
    """EnvConfig fields in the dataset's env spec (none for datasets of default envs)."""
    from dataclasses import fields


    names = {f.name for f in fields(EnvConfig)}
    spec = dataset.spec.env_spec
    kwargs = dict(spec.kwargs) if spec is not None else {}
    return {k: v for k, v in kwargs.items() if k in names}


def discounted_returns(rewards: np.ndarray, gamma: float) -> np.ndarray:
    """G_t = sum_k gamma^k r_{t+k} (T,) for rewards (T,)."""
    out = np.empty_like(rewards)
    acc = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        acc = rewards[t] + gamma * acc
        out[t] = acc
    return out


def replay_per_agent(episode, meta: dict[str, Any], root: Path, task: Task, backend: Backend, action: Action,
                     config_overrides: dict[str, Any], tolerance: float = REPLAY_TOLERANCE):
    """Replay one episode in the PettingZoo env: per-agent observations (T, n, obs), per-agent
    actions (T, n, act) and the largest |state() - recorded observation| seen.

    Raises :class:`ReplayError` when the replayed centralised state leaves the recording by more
    than ``tolerance`` (the two envs did not start from, or did not follow, the same states)."""
    env = parallel_env(scenario=str(root / meta["scenario_file"]), plan=str(root / meta["plan_file"]), task=task,
                       backend=backend, action=action, **config_overrides)
    try:
        observations, _ = env.reset(seed=int(meta["seed"]))
        agents = list(env.possible_agents)
        n, T = len(agents), len(episode.actions)
        worst = _check_state(env.state(), episode.observations[0], episode.id, 0, tolerance)
        obs_rows, act_rows = [], []
        for t in range(T):
            joint = np.asarray(episode.actions[t], dtype=np.float32).reshape(n, -1)
            obs_rows.append(np.stack([observations[a] for a in agents]))
            act_rows.append(joint)
            observations, _, terms, truncs, _ = env.step({a: joint[i] for i, a in enumerate(agents)})
            worst = max(worst, _check_state(env.state(), episode.observations[t + 1], episode.id, t + 1, tolerance))
            if t < T - 1 and (any(terms.values()) or any(truncs.values())):
                raise ReplayError(f"demos episode {episode.id}: the PettingZoo replay ended at step {t + 1} "
                                  f"of {T}")
    finally:
        env.close()
    return np.asarray(obs_rows, np.float32), np.asarray(act_rows, np.float32), worst


def _check_state(state: np.ndarray, recorded: np.ndarray, episode_id: int, step: int, tolerance: float) -> float:
    err = float(np.max(np.abs(np.asarray(state, np.float64) - np.asarray(recorded, np.float64))))
    if not err <= tolerance:
        raise ReplayError(f"demos episode {episode_id}: the PettingZoo replay's state() differs from the recorded "
                          f"observation by {err:.3g} at step {step} (tolerance {tolerance:g}); the envs are not "
                          "made or seeded alike")
    return err


# ---- training -----------------------------------------------------------------------------------
def split_episodes(episode: np.ndarray, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Boolean masks (train, val) over rows, whole episodes on one side (seeded); no validation
    rows with a single episode."""
    if not 0 <= val_fraction < 1:
        raise ValidationError("val_fraction", f"must be in [0, 1), got {val_fraction!r}")
    ids = np.unique(episode)
    n_val = min(len(ids) - 1, max(1, int(round(val_fraction * len(ids))))) if val_fraction > 0 else 0
    val_ids = np.random.default_rng(seed).permutation(ids)[:n_val]
    val = np.isin(episode, val_ids)
    return ~val, val


def linear_fit_mse(obs: np.ndarray, actions: np.ndarray, train: np.ndarray, val: np.ndarray) -> float:
    """Validation MSE of a least-squares affine map obs -> actions fitted on the train rows
    (standardised inputs, small ridge): how linear the expert is."""
    mu, sd = obs[train].mean(0), np.maximum(obs[train].std(0), 1e-3)
    X = np.concatenate([(obs - mu) / sd, np.ones((len(obs), 1))], axis=1).astype(np.float64)
    A = X[train].T @ X[train] + 1e-6 * len(X[train]) * np.eye(X.shape[1])
    W = np.linalg.solve(A, X[train].T @ actions[train])
    rows = val if val.any() else train
    return float(np.mean((X[rows] @ W - actions[rows]) ** 2))


def _forward(policy, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean action (B, act) and value (B,) of an SB3 ActorCriticPolicy."""
    latent_pi, latent_vf = policy.mlp_extractor(policy.features_extractor(obs))
    return policy.action_net(latent_pi), policy.value_net(latent_vf).squeeze(-1)


def _action_loss(policy, mean: torch.Tensor, actions: torch.Tensor, loss: str) -> torch.Tensor:
    if loss == "mse":
        return torch.mean((mean - actions) ** 2)
    log_std = policy.log_std
    z = (actions - mean) / torch.exp(log_std)
    return torch.mean(torch.sum(0.5 * z ** 2 + log_std + 0.5 * math.log(2 * math.pi), dim=-1))


def train_bc(demos: Demos, *, net: dict[str, Any] | None = None, loss: BCLoss = "mse", max_epochs: int = 200,
             batch_size: int = 256, lr: float = 1e-3, weight_decay: float = 0.0, patience: int = 20,
             val_fraction: float = 0.2, value_coef: float = 0.5, seed: int = 0,
             progress: bool = True) -> tuple[TrackingPolicy, BCReport]:
    """Fit an SB3 policy to ``demos`` (see the module docstring); returns the policy (algo "bc",
    card filled with data, hyperparameters, curves, metrics, train_seconds) and a report."""
    if loss not in BC_LOSSES:
        raise ValidationError("loss", f"must be one of {', '.join(BC_LOSSES)}, got {loss!r}")
    for name, value in (("max_epochs", max_epochs), ("batch_size", batch_size), ("patience", patience)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValidationError(name, f"must be an integer >= 1, got {value!r}")
    if not lr > 0:
        raise ValidationError("lr", f"must be > 0, got {lr!r}")
    if len(demos.obs) == 0:
        raise SlungError("demos: no rows to train on")
    net = check_net(net or {})
    if net["use_sde"] and loss == "nll":
        raise ValidationError("loss", "'nll' needs a diagonal Gaussian; use 'mse' with use_sde")
    torch.set_num_threads(1)
    torch.manual_seed(seed)
    t0 = time.perf_counter()
    policy = build_policy(demos.obs.shape[1], demos.actions.shape[1], net)
    train, val = split_episodes(demos.episode, val_fraction, seed)
    policy.features_extractor.fit(demos.obs[train])  # type: ignore[operator]  # SB3 types the extractor as its base class
    data = [torch.as_tensor(a) for a in (demos.obs, demos.actions, demos.returns)]
    tr = [d[torch.as_tensor(train)] for d in data]
    va = [d[torch.as_tensor(val)] for d in data] if val.any() else tr
    opt = torch.optim.Adam(policy.parameters(), lr=lr, weight_decay=weight_decay)
    gen = torch.Generator().manual_seed(seed)
    curves: dict[str, list] = {"epoch": [], "train_mse": [], "val_mse": [], "val_value_mse": []}
    best, best_state, best_epoch, since, epoch = math.inf, copy.deepcopy(policy.state_dict()), 0, 0, 0
    bar = _Bar(max_epochs, "behaviour cloning", progress)
    for epoch in range(1, max_epochs + 1):
        train_mse = _epoch(policy, opt, tr, batch_size, loss, value_coef, gen)
        val_mse, val_value = _evaluate(policy, va)
        for key, point in zip(curves, (epoch, train_mse, val_mse, val_value)):
            curves[key].append(point)
        if val_mse < best * (1 - 1e-4):
            best, best_state, best_epoch, since = val_mse, copy.deepcopy(policy.state_dict()), epoch, 0
        else:
            since += 1
        bar.update(epoch, train=train_mse, val=val_mse, best=best)
        if since >= patience:
            break
    bar.close()
    policy.load_state_dict(best_state)
    if loss == "mse" and not net["use_sde"]:
        _set_log_std(policy, tr)
    seconds = time.perf_counter() - t0
    report = BCReport(epoch, best_epoch, _evaluate(policy, tr)[0], best,
                      linear_fit_mse(demos.obs, demos.actions, train, val), float(demos.actions[train].var()), seconds)
    hyper = {"loss": loss, "max_epochs": max_epochs, "batch_size": batch_size, "lr": lr, "weight_decay": weight_decay,
             "patience": patience, "val_fraction": val_fraction, "value_coef": value_coef,
             "gamma": demos.source.get("gamma")}
    card = {"seed": seed, "data": {**demos.source, "train_rows": int(train.sum()), "val_rows": int(val.sum()),
                                   "val_episodes": sorted({int(e) for e in demos.episode[val]})},
            "hyperparameters": hyper, "train_seconds": seconds, "curves": curves,
            "speed": f"{int(train.sum()) * epoch / max(seconds, 1e-9):.0f} rows/s over {epoch} epochs",
            "metrics": {"val_action_mse": report.val_mse, "train_action_mse": report.train_mse,
                        "linear_fit_val_mse": report.linear_val_mse, "action_variance": report.action_var,
                        "best_epoch": best_epoch, "epochs": epoch}}
    tp = TrackingPolicy(policy, "bc", demos.multiagent, dict(demos.env_kwargs), net, card)
    return tp, report


def _epoch(policy, opt, data: list[torch.Tensor], batch_size: int, loss: str, value_coef: float,
           gen: torch.Generator) -> float:
    """One pass over shuffled minibatches; returns the mean training action MSE."""
    policy.set_training_mode(True)
    obs, act, ret = data
    order = torch.randperm(len(obs), generator=gen)
    total = 0.0
    for start in range(0, len(obs), batch_size):
        idx = order[start: start + batch_size]
        mean, value = _forward(policy, obs[idx])
        action_loss = _action_loss(policy, mean, act[idx], loss)
        value_loss = torch.mean((value - ret[idx]) ** 2)
        opt.zero_grad()
        (action_loss + value_coef * value_loss).backward()
        opt.step()
        total += float(torch.mean((mean.detach() - act[idx]) ** 2)) * len(idx)
    policy.set_training_mode(False)
    return total / len(obs)


def _evaluate(policy, data: list[torch.Tensor], batch: int = 8192) -> tuple[float, float]:
    """Action MSE and value MSE over ``data`` (no gradients)."""
    obs, act, ret = data
    a_err = v_err = 0.0
    with torch.no_grad():
        for start in range(0, len(obs), batch):
            mean, value = _forward(policy, obs[start: start + batch])
            a_err += float(torch.sum(torch.mean((mean - act[start: start + batch]) ** 2, dim=-1)))
            v_err += float(torch.sum((value - ret[start: start + batch]) ** 2))
    return a_err / len(obs), v_err / len(obs)


def _set_log_std(policy, data: list[torch.Tensor], lo: float = -3.0, hi: float = 0.0) -> None:
    """log_std per action = log of the training residual's RMS, within [lo, hi]: the policy's
    spread is the expert's unexplained part (PPO from BC then explores at that scale)."""
    obs, act, _ = data
    with torch.no_grad():
        mean, _ = _forward(policy, obs)
        rms = torch.sqrt(torch.mean((mean - act) ** 2, dim=0)).clamp_min(1e-8)
        policy.log_std.copy_(torch.log(rms).clamp(lo, hi))


class _Bar:
    """tqdm progress bar if tqdm is installed, else a line every 10 %."""

    def __init__(self, total: int, desc: str, enabled: bool) -> None:
        self.enabled, self.total, self.desc, self.bar = enabled, total, desc, None
        if enabled:
            try:
                from tqdm.auto import tqdm

                self.bar = tqdm(total=total, desc=desc, unit="epoch")
            except ImportError:
                self.bar = None

    def update(self, step: int, **values: float) -> None:
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.update(step - self.bar.n)
            self.bar.set_postfix({k: f"{v:.4g}" for k, v in values.items()})
        elif step == 1 or step % max(1, self.total // 10) == 0:
            print(f"{self.desc}: {step}/{self.total} " + " ".join(f"{k}={v:.4g}" for k, v in values.items()), flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _progress(iterable, total: int, desc: str, enabled: bool):
    if not enabled:
        return iterable
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return iterable
    return tqdm(iterable, total=total, desc=desc, unit="episode")


__all__ = ["BCReport", "Demos", "ReplayError", "discounted_returns", "linear_fit_mse", "load_demos",
           "replay_per_agent", "split_episodes", "train_bc"]
