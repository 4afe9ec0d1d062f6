"""Expert demonstrations as a Minari dataset (``slung dataset demos``).

The expert flown is the environment's (:meth:`slung.envs.TransportEnv.expert_action`): with
``expert="plan"`` (the default) the planner's plan flown by the cascade PID + swing damper,
with ``expert="replan"`` the re-planner (:class:`slung.Replanner`, started from that plan,
re-planning from the sensed state as it flies; ``replan_options``). For each scenario of a
suite's split with a solved plan, an episode of ``slung/Track-v0`` (or ``slung/Reach-v0``) is
flown and its observations, actions, rewards, terminations, truncations and numeric infos
recorded.

Plans come from a solutions folder (``--solutions``, or the default
``out/datasets/<suite>-<split>``, solved first and resumable like ``slung dataset solve``), so
a demonstration always matches a stored, verified record. Scenarios without a solved plan are
skipped and counted by status in the summary (they are in the solutions folder).

Each episode ran in an environment made with the scenario and the plan as files, so that it
can be replayed exactly: both files live in the dataset folder (``<dataset>/slung/``), named
in the episode's metadata (``scenario_file``, ``plan_file``, relative to the dataset folder)
with the reset ``seed``; :func:`replay` makes that environment again, resets it with the seed,
steps the recorded actions and returns how far the observations are from the recorded ones.
The dataset's own ``env_spec`` is episode 0's, so ``dataset.recover_environment()`` works.
Dataset metadata (``dataset.storage.metadata["slung"]``) names the env id and its keywords
(``env_kwargs``: backend, action mode, expert and re-planner options), suite, split, task,
expert (``"plan"`` or ``"replan"``, described in ``expert_description``, the re-planner's
options in full in ``replan_options``), planner options and the solutions folder's manifest
figures.
"""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
import tempfile
import time
import warnings
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slung.choices import EXPERTS, Action, Backend, Expert, Split, Task
from slung.data.loader import Solutions, load_solutions
from slung.data.shards import DatasetError
from slung.errors import ValidationError
from slung.infra.untrusted import check_seconds
from slung.registration import register_envs

ENV_IDS = {"track": "slung/Track-v0", "reach": "slung/Reach-v0"}
SIDECAR = "slung"  # folder inside the Minari dataset folder with each episode's scenario and plan
EXPERTS_DESCRIBED = {
    "plan": "slung.plan (+ slung.verify) flown by the environment's expert controller (cascade PID + swing damper)",
    "replan": "slung.Replanner started from slung.plan (+ slung.verify): re-planned from the sensed state as it "
              "flies, the newest plan flown by the plan tracker with an integral term",
}
EXPERT = EXPERTS_DESCRIBED["plan"]


@dataclass
class DemoSummary:
    """What :func:`make_demos` recorded. ``skipped``: scenarios without a solved plan, by status;
    ``endings``: how episodes ended (``time_limit`` = truncated at the end of the plan + hold)."""

    dataset_id: str
    path: Path
    episodes: int
    steps: int
    skipped: dict[str, int] = field(default_factory=dict)
    endings: dict[str, int] = field(default_factory=dict)
    wall_s: float = math.nan

    def format(self) -> str:
        lines = [f"Minari dataset {self.dataset_id}: {self.episodes} episodes, {self.steps} steps "
                 f"in {self.wall_s:.1f} s ({self.path})"]
        if self.endings:
            lines.append("  episodes ended by: " + ", ".join(f"{k} {v}" for k, v in sorted(self.endings.items())))
        if self.skipped:
            lines.append("  skipped (no solved plan): " + ", ".join(f"{k} {v}" for k, v in sorted(self.skipped.items())))
        return "\n".join(lines)


def default_dataset_id(suite: str, task: str, backend: str, split: str) -> str:
    """``slung/<suite>-<task>-<backend>-<split>-v0`` (a suite path is named by its file stem)."""
    return f"slung/{Path(suite).stem}-{task}-{backend}-{split}-v0"


def _absolute_datasets_path() -> None:
    """Make ``$MINARI_DATASETS_PATH`` absolute: Minari 0.5.4 joins a relative one onto itself
    when it measures the new dataset (``out/minari/.../data/out/minari/...``: FileNotFoundError)."""
    root = os.environ.get("MINARI_DATASETS_PATH")
    if root and not os.path.isabs(root):
        os.environ["MINARI_DATASETS_PATH"] = os.path.abspath(root)


def _check(task: str, backend: str, action: str, expert: str = "plan", replan_options: dict | None = None) -> None:
    if task not in ENV_IDS:
        raise ValidationError("task", f"must be one of {', '.join(ENV_IDS)}, got {task!r}")
    if backend not in ("analytic", "mujoco"):
        raise ValidationError("backend", f"must be 'analytic' or 'mujoco', got {backend!r}")
    if action not in ("force", "setpoint"):
        raise ValidationError("action", f"must be 'force' or 'setpoint', got {action!r}")
    if expert not in EXPERTS:
        raise ValidationError("expert", f"must be one of {', '.join(EXPERTS)}, got {expert!r}")
    if expert == "replan":
        if action != "force":
            raise ValidationError("expert", f"'replan' commands thrusts: use action 'force', not {action!r}")
        from slung.closedloop.replan_options import check_replan_options

        check_replan_options(replan_options)
    elif replan_options is not None:
        raise ValidationError("replan_options", "is read by expert='replan' only")


def _env_kwargs(backend: str, action: str, expert: str, replan_options: dict | None) -> dict[str, Any]:
    """The environment's keywords besides scenario and plan (JSON-ready)."""
    kwargs: dict[str, Any] = {"backend": backend, "action": action, "expert": expert}
    if expert == "replan" and replan_options is not None:
        kwargs["replan_options"] = dict(replan_options)
    return kwargs


def _solutions(suite: str, split: Split, count: int | None, start: int, solutions: Path | None,
               solve_kwargs: dict[str, Any]) -> Solutions:
    """Load (solving first when no folder is given) the solutions the demonstrations fly."""
    if solutions is None:
        from slung.data.generate import default_out, solve_dataset

        solutions = default_out(suite, split)
        solve_dataset(suite, solutions, split=split, count=count, start=start, **solve_kwargs)
    sols = load_solutions(solutions)
    job = sols.manifest["job"]
    from slung.families import Suite

    if job["suite"] != Suite.load(suite).name or job["split"] != split:
        raise DatasetError(f"{solutions} holds {job['suite']} / {job['split']} records, "
                           f"not {Suite.load(suite).name} / {split}")
    return sols


def _pick(sols: Solutions, start: int, count: int | None) -> tuple[list[int], dict[str, int]]:
    """Rows with a solved plan among indices [start, start + count); skipped ones by status."""
    stop = start + count if count is not None else int(sols.index.max()) + 1
    rows = [r for r in range(len(sols)) if start <= sols.index[r] < stop]
    if count is not None and len(rows) < count:
        raise DatasetError(f"{sols.directory} holds {len(rows)} of the {count} requested records "
                           f"(indices {start}..{stop - 1}); solve them first")
    keep = [r for r in rows if sols.status[r] == "solved"]
    skipped = Counter(str(sols.status[r]) for r in rows if sols.status[r] != "solved")
    return keep, dict(skipped)


def _numeric_infos(infos: list[dict[str, Any]]) -> dict[str, Any]:
    """Per-step infos (T+1 dicts) -> Minari's dict of arrays, numbers only (HDF5 stores no
    variable-length strings per step; the episode's ending is in its metadata instead)."""
    out: dict[str, Any] = {}
    for key, value in infos[0].items():
        if isinstance(value, dict):
            nested = _numeric_infos([info[key] for info in infos])
            if nested:
                out[key] = nested
        elif isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
            out[key] = np.array([float(info[key]) for info in infos], dtype=np.float64)
    return out


def _register() -> None:
    register_envs()  # idempotent; gymnasium's entry point does the same without slung imported


def make_env(task: str, scenario_file: Path, plan_file: Path, backend: str, action: str, **env_kwargs: Any) -> Any:
    """The environment of one episode: the scenario and plan given as files (JSON kwargs);
    ``env_kwargs``: further env options (``expert``, ``replan_options``)."""
    import gymnasium

    _register()
    return gymnasium.make(ENV_IDS[task], scenario=str(scenario_file), plan=str(plan_file),
                          backend=backend, action=action, **env_kwargs)


def fly(env: Any, seed: int) -> tuple[dict[str, Any], str]:
    """One expert episode: ``(episode arrays for an EpisodeBuffer, how it ended)``.

    Observations (T+1, obs) float32, actions (T, act) float32, rewards (T,), terminations and
    truncations (T,) bool; numeric infos (T+1,) per key.
    """
    obs, info = env.reset(seed=seed)
    observations, infos = [obs], [info]
    actions, rewards, terminations, truncations = [], [], [], []
    while True:
        action = env.unwrapped.expert_action()
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        actions.append(action)
        rewards.append(float(reward))
        terminations.append(bool(terminated))
        truncations.append(bool(truncated))
        infos.append(info)
        if terminated or truncated:
            break
    ending = "time_limit" if truncations[-1] and not terminations[-1] else (info.get("termination") or "terminated")
    episode = {"observations": np.asarray(observations, dtype=np.float32),
               "actions": np.asarray(actions, dtype=np.float32), "rewards": rewards,
               "terminations": terminations, "truncations": truncations, "infos": _numeric_infos(infos)}
    return episode, ending


def make_demos(suite: str, *, split: Split = "train", count: int | None = None, start: int = 0,
               task: Task = "track", backend: Backend = "mujoco", action: Action = "force",
               dataset_id: str | None = None, solutions: str | Path | None = None,
               options: dict[str, Any] | None = None, time_limit: float | None = 120.0,
               workers: int = 2, overwrite: bool = False, progress: bool = True,
               expert: Expert = "plan", replan_options: dict[str, Any] | None = None,
               solver_expert: str | None = None) -> DemoSummary:
    """Record expert demonstrations of a suite's split as a Minari dataset.

    Args:
        suite: suite name or TOML path.
        split, count, start: which scenarios (indices ``start .. start + count - 1`` of the split).
        task: ``"track"`` (slung/Track-v0) or ``"reach"`` (slung/Reach-v0, the plan drives only
            the expert).
        backend: ``"analytic"`` or ``"mujoco"`` simulation in the environment.
        action: the environment's action mode, ``"force"`` or ``"setpoint"``.
        expert: what is flown: ``"plan"`` (the plan by the cascade PID) or ``"replan"`` (the
            re-planner, force actions only); the env option ``expert``.
        replan_options: expert ``"replan"``: a dict of :class:`~slung.ReplanOptions` fields
            (e.g. ``{"delay": 0.05}`` for runs that do not depend on the machine's speed).
        dataset_id: Minari id (default :func:`default_dataset_id`).
        solutions: a solutions folder to take the plans from; None solves (or resumes) the
            default folder ``out/datasets/<suite>-<split>`` with ``options``, ``time_limit``,
            ``workers`` first.
        overwrite: replace an existing Minari dataset of that id.
        progress: progress bars (stderr).
        solver_expert: dotted expert factory for solving (default: the planner).

    Returns:
        a :class:`DemoSummary`.

    Raises:
        DatasetError: the dataset exists (without ``overwrite``), the solutions folder belongs to
            another suite/split or lacks requested records, or no scenario has a solved plan.
    """
    import minari
    from minari.data_collector import EpisodeBuffer
    from minari.storage import get_dataset_path
    from tqdm import tqdm

    _check(task, backend, action, expert, replan_options)
    check_seconds("time_limit", time_limit)
    _absolute_datasets_path()
    dataset_id = dataset_id or default_dataset_id(suite, task, backend, split)
    root = Path(get_dataset_path(dataset_id))
    if root.exists() and not overwrite:
        raise DatasetError(f"Minari dataset {dataset_id} exists at {root}; pass overwrite to replace it")
    from slung.data.expert import DEFAULT_EXPERT

    solve_kwargs = {"workers": workers, "options": dict(options or {}), "time_limit": time_limit,
                    "progress": progress, "expert": solver_expert or DEFAULT_EXPERT}
    began = time.monotonic()
    sols = _solutions(suite, split, count, start, Path(solutions) if solutions else None, solve_kwargs)
    rows, skipped = _pick(sols, start, count)
    if not rows:
        raise DatasetError(f"no scenario among the requested ones has a solved plan ({skipped})")

    env_kwargs = _env_kwargs(backend, action, expert, replan_options)
    staging = Path(tempfile.mkdtemp(prefix="slung-demos-"))
    try:
        buffers: list[EpisodeBuffer] = []
        metas: list[dict[str, Any]] = []
        endings: Counter[str] = Counter()
        for episode_id, r in enumerate(tqdm(rows, desc="flying", unit="episode", disable=not progress)):
            index = int(sols.index[r])
            files = {"scenario_file": f"{SIDECAR}/scenario-{index:05d}.toml",
                     "plan_file": f"{SIDECAR}/plan-{index:05d}.npz"}
            (staging / SIDECAR).mkdir(exist_ok=True)
            sols.scenario(r).save(staging / files["scenario_file"])
            sols.plan(r).save(staging / files["plan_file"])
            env = make_env(task, staging / files["scenario_file"], staging / files["plan_file"], **env_kwargs)
            seed = int(sols.global_index[r])
            episode, ending = fly(env, seed)
            env.close()
            endings[ending] += 1
            buffers.append(EpisodeBuffer(id=episode_id, seed=seed, **episode))
            metas.append({**files, "suite_index": index, "global_index": seed, "ending": ending,
                          "planner_status": str(sols.status[r]), "planner_t_final": float(sols.t_final[r]),
                          "verify_ok": bool(sols["verify/ok"][r])})
        if overwrite and root.exists():
            minari.delete_dataset(dataset_id)
        # Minari takes the env spec from an Env instance without making it again (from an
        # EnvSpec it would make it, before episode 0's files are at their final place)
        first = make_env(task, staging / metas[0]["scenario_file"], staging / metas[0]["plan_file"],
                         **env_kwargs).unwrapped
        first.spec = _spec(task, root, metas[0], env_kwargs)
        with warnings.catch_warnings():
            # Minari asks for a code link, an e-mail and an eval env; the metadata says what there is
            warnings.filterwarnings("ignore", message=r"`(code_permalink|author_email|eval_env)`",
                                    category=UserWarning)
            dataset = minari.create_dataset_from_buffers(
                dataset_id, buffers, env=first, algorithm_name=EXPERTS_DESCRIBED[expert], author="slung",
                description=_description(sols, suite, split, task, backend, action, expert), data_format="hdf5",
                requirements=[f"slung=={_version()}"])
        first.close()
        shutil.move(str(staging / SIDECAR), str(root / SIDECAR))
        dataset.storage.update_metadata({"slung": _metadata(sols, suite, split, task, env_kwargs)})
        dataset.storage.update_episode_metadata(metas, range(len(metas)))
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    steps = sum(len(b.rewards) for b in buffers)
    return DemoSummary(dataset_id, root, len(buffers), steps, skipped, dict(endings), time.monotonic() - began)


def _spec(task: str, root: Path, meta: dict[str, Any], env_kwargs: dict[str, Any]) -> Any:
    """The dataset's env spec: episode 0's environment, its files at their final place."""
    import gymnasium

    _register()
    spec = gymnasium.spec(ENV_IDS[task])
    kwargs = {**spec.kwargs, **env_kwargs, "scenario": str(root / meta["scenario_file"]),
              "plan": str(root / meta["plan_file"])}
    return dataclasses.replace(spec, kwargs=kwargs)


def _version() -> str:
    from slung import __version__

    return __version__


def _metadata(sols: Solutions, suite: str, split: str, task: str, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    job = sols.manifest["job"]
    expert = env_kwargs["expert"]
    replan = {}
    if expert == "replan":
        from slung.closedloop.replan_options import check_replan_options

        replan = {"replan_options": dataclasses.asdict(check_replan_options(env_kwargs.get("replan_options")))}
    return {"env_id": ENV_IDS[task], "env_kwargs": env_kwargs, "task": task, "suite": job["suite"],
            "suite_seed": job["suite_seed"], "split": split, "expert": expert,
            "expert_description": EXPERTS_DESCRIBED[expert], **replan,
            "solver_expert": job["expert"], "planner_options": job["options"],
            "time_limit_s": job["time_limit_s"], "solutions": str(Path(sols.directory).resolve()),
            "solutions_statuses": sols.manifest["statuses"], "slung_version": _version()}


def _description(sols: Solutions, suite: str, split: str, task: str, backend: str, action: str,
                 expert: str = "plan") -> str:
    return (f"Expert demonstrations of the {task} task ({ENV_IDS[task]}, {backend} backend, {action} "
            f"actions) on the {sols.manifest['job']['suite']} suite, {split} split: each episode flies "
            f"the solved plan of one scenario with {EXPERTS_DESCRIBED[expert]}. Scenario and plan of each episode are in "
            f"the dataset folder ({SIDECAR}/); slung.data.demos.replay re-runs an episode.")


def replay(dataset_id: str, episodes: Iterable[int] | None = None) -> list[dict[str, float]]:
    """Re-run episodes in their environment and compare with the recorded data.

    Each episode's environment is made again from its scenario and plan files, reset with its
    seed, and stepped with the recorded actions.

    Returns:
        per episode ``{"id", "max_obs_error", "max_reward_error", "same_endings"}``: the largest
        absolute observation and reward differences and whether terminations and truncations
        matched step by step (1.0 if they did).
    """
    import minari

    dataset = minari.load_dataset(dataset_id)
    root = Path(dataset.storage.data_path).parent
    info = dataset.storage.metadata["slung"]
    ids = list(range(dataset.total_episodes)) if episodes is None else list(episodes)
    metas = list(dataset.storage.get_episode_metadata(ids))
    results = []
    for episode, meta in zip(dataset.iterate_episodes(ids), metas, strict=True):
        env = make_env(info["task"], root / meta["scenario_file"], root / meta["plan_file"], **info["env_kwargs"])
        obs, _ = env.reset(seed=int(meta["seed"]))
        obs_err, rew_err, same = float(np.max(np.abs(obs - episode.observations[0]))), 0.0, True
        for t, a in enumerate(episode.actions):
            obs, reward, terminated, truncated, _ = env.step(a)
            obs_err = max(obs_err, float(np.max(np.abs(obs - episode.observations[t + 1]))))
            rew_err = max(rew_err, abs(float(reward) - float(episode.rewards[t])))
            same &= bool(terminated) == bool(episode.terminations[t]) and bool(truncated) == bool(episode.truncations[t])
        env.close()
        results.append({"id": int(episode.id), "max_obs_error": obs_err, "max_reward_error": rew_err,
                        "same_endings": 1.0 if same else 0.0})
    return results


__all__ = ["DemoSummary", "default_dataset_id", "fly", "make_demos", "make_env", "replay"]
