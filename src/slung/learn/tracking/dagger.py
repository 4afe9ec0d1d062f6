"""DAgger with the re-planner as the expert: students that fly without an optimiser.

    run = DaggerConfig(solutions="out/datasets/forest-3uav-train", count=14, iterations=4,
                       action="residual-tracker-integral",
                       env_options={"observe_integral": True, "expert_integral": "base", "residual_in_hold": False})
    report = run_dagger(run, "runs/dagger-forest-3uav", workers=2)       # resumable
    report.policy.save("policies/track-dagger-forest-3uav.pt")

**The expert and its labels.** Every roll-out flies ``slung/Track-v0`` with ``expert="replan"``:
a :class:`~slung.Replanner` runs beside whatever flies the episode. At every step it is asked
for its action in the state the episode is in (``expert_action()``): its newest plan, re-planned
every ``period`` (0.1 s) from the sensed state *the flown controller reached*, warm-started,
tracked by the plan tracker with its integral term, i.e. exactly what the re-planner would
command there with the memory (plan, integral) it built along that flight. That is the label of
the step; the flown action is the student's (or, with probability ``beta``, the expert's own).
This is the closed-loop expert itself, not an approximation of it: a fresh re-plan from every
visited state would cost five solves per re-plan period (50 Hz steps, 10 Hz re-plans) and
label with a cold plan and no integral, which is not what the re-planner flies. A roll-out costs
what flying the re-planner costs (~25 re-plans of ~0.1-0.2 s per forest-3uav episode).

**Loop.** Iteration 0 flies the expert (``beta`` = 1): behaviour cloning of the re-planner's
roll-outs. Iteration k >= 1 flies the student of iteration k - 1 with ``beta = beta_decay ** k``
(0 by default: only the student flies), labels every visited state, aggregates the labels of all
iterations so far and trains the next student from scratch on them
(:func:`slung.learn.tracking.bc.train_bc`). With ``final_rollouts`` the last student is flown
once more (its labels are kept, so that a later run with more iterations resumes on them): the
success of iteration k's roll-outs is the success of student k - 1 on the training scenarios.

**Students.** ``action="residual-tracker"`` (default): the policy's output is a correction to the
plan tracker's thrusts (the label is the re-planner's thrust minus the tracker's, over
``residual_scale``), so a zero output is the plan tracker. ``"residual-tracker-integral"``: the
same over the plan tracker plus the re-planner's integral term on the payload error, kept by the
env along the student's own flight (:class:`~slung.control.PayloadIntegral`): a zero output is
"tracker + integral", and the label is the re-planner's thrust minus that base in the state
visited, with the base's own integral. The label of plain ``"residual-tracker"`` holds the
re-planner's integral, memory that its observation does not show; env option
``observe_integral`` adds the env's integral to the observation (docs/design-notes/dagger-students.md). ``multiagent``: one policy shared by
the UAVs, each acting on its own PettingZoo observation (``Episodes.agent_observations``, stored
with every step) and labelled with its own 3 thrust values.

**Data.** Each iteration's roll-outs are records (one per episode) in HDF5 shards
(:mod:`slung.data.shards`) in ``<run>/iter-KK/``, listed in its ``labels.json`` after each
shard is written, so an interrupted run labels only the missing episodes again; labelling runs on
the process pool (:class:`slung.data.pool.ProcessPool`) or Ray
(:class:`slung.data.ray_backend.RayBackend`), the backends of ``slung dataset solve``. Each
iteration is exported as a Minari dataset (:func:`write_minari`): observations, the flown
actions, and per step in ``infos`` the expert's label (``expert_action``), the student's action
(``student_action``), whether the expert flew it (``expert_flew``) and the per-UAV observations
(``agent_obs``); the dataset metadata names the expert that labelled them (the re-planner and its
options) and the iteration, ``beta`` and student of each episode.
"""

from __future__ import annotations

import json
import math
import shutil
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slung.errors import SlungError, ValidationError
from slung.infra.atomic import atomic_write_text

LABELS = "labels.json"  # per iteration: the shards written so far (the resume point)
SUMMARY = "summary.json"  # per iteration: roll-out figures and the training report
POLICY = "policy.pt"
CONFIG = "config.json"
EXPERT = "replan"
LABELLER = ("slung.Replanner beside the flown controller (expert='replan'): its action in every visited state, "
            "re-planned every period from the sensed state the flown controller reached, its newest plan tracked "
            "with its integral term")
#: the students' action modes: the re-planner commands thrusts
DAGGER_ACTIONS = ("residual-tracker", "residual-tracker-integral", "residual-force", "force")
# fields of DaggerConfig that change the data or the students (compared on resume)
RESUME_KEYS = ("solutions", "count", "seeds", "backend", "action", "multiagent", "disturbances", "beta_decay",
               "replan_options", "net", "max_epochs", "patience", "batch_size", "lr", "seed", "env_options")


@dataclass
class DaggerConfig:
    """A DAgger run (see the module docstring).

    Attributes:
        solutions: ``slung dataset solve`` folder of the training scenarios (scenarios + plans).
        count: training scenarios (the first ``count`` solved records).
        seeds: roll-outs per scenario and iteration (reset seeds differ per iteration).
        iterations: students trained (iteration 0 is BC of expert roll-outs).
        backend: simulation backend of the roll-outs.
        action: the students' action mode (:data:`DAGGER_ACTIONS`).
        multiagent: one shared per-UAV policy on the per-agent observations.
        disturbances: "default" (:data:`slung.envs.DISTURBANCES`) or "none".
        beta_decay: iteration k >= 1 lets the expert fly a step with probability beta_decay ** k.
        replan_options: :class:`~slung.ReplanOptions` fields of the expert.
        net: network spec (:func:`~slung.learn.tracking.policy.check_net`).
        max_epochs, patience, batch_size, lr: BC training of each student.
        seed: torch / split seed (the roll-out seeds are fixed by iteration, scenario and seed index).
        env_options: further env options (EnvConfig fields).
        final_rollouts: fly (and label) the last student once more, for its success.
    """

    solutions: str
    count: int = 16
    seeds: int = 1
    iterations: int = 4
    backend: str = "mujoco"
    action: str = "residual-tracker"
    multiagent: bool = False
    disturbances: str = "default"
    beta_decay: float = 0.0
    replan_options: dict[str, Any] = field(default_factory=dict)
    net: dict[str, Any] = field(default_factory=dict)
    max_epochs: int = 80
    patience: int = 15
    batch_size: int = 256
    lr: float = 1e-3
    seed: int = 0
    env_options: dict[str, Any] = field(default_factory=dict)
    final_rollouts: bool = True

    def __post_init__(self) -> None:
        self.solutions = str(self.solutions)
        for name in ("count", "seeds", "iterations", "max_epochs", "patience", "batch_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValidationError(name, f"must be an integer >= 1, got {value!r}")
        if self.action not in DAGGER_ACTIONS:
            raise ValidationError("action", f"the re-planner commands thrusts: one of {', '.join(DAGGER_ACTIONS)}, "
                                            f"got {self.action!r}")
        if self.disturbances not in ("default", "none"):
            raise ValidationError("disturbances", f"must be 'default' or 'none', got {self.disturbances!r}")
        if not 0.0 <= self.beta_decay <= 1.0:
            raise ValidationError("beta_decay", f"must lie in [0, 1], got {self.beta_decay!r}")

    def beta(self, iteration: int) -> float:
        """Probability that the expert flies a step of iteration ``iteration`` (1 at 0)."""
        return 1.0 if iteration == 0 else float(self.beta_decay ** iteration)

    def options(self) -> dict[str, Any]:
        """Env options of every roll-out (and of the students' evaluation)."""
        from slung.envs import DISTURBANCES

        return {**(dict(DISTURBANCES) if self.disturbances == "default" else {}), **self.env_options}

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(asdict(self), default=str))


# ---- labelling: one episode -----------------------------------------------------------------------
_SOLUTIONS: dict[str, Any] = {}
_POLICIES: dict[str, Any] = {}


def _solutions(directory: str):
    if directory not in _SOLUTIONS:
        from slung.data import load_solutions

        _SOLUTIONS.clear()
        _SOLUTIONS[directory] = load_solutions(directory)
    return _SOLUTIONS[directory]


def _student(path: str):
    if path not in _POLICIES:
        import torch

        from slung.learn.tracking.policy import TrackingPolicy

        torch.set_num_threads(1)
        _POLICIES.clear()
        _POLICIES[path] = TrackingPolicy.load(path)
    return _POLICIES[path]


@dataclass(frozen=True)
class LabelJob:
    """One iteration's roll-outs, a job for :class:`~slung.data.pool.ProcessPool` and
    :class:`~slung.data.ray_backend.RayBackend`: index ``i`` flies ``cases[i]`` = (row of the
    solutions folder, reset seed).

    Attributes:
        solutions: solutions folder.
        cases: (row, seed) per index.
        iteration, beta: DAgger iteration and the expert's share of the steps.
        student: policy file flown (None: the expert flies every step).
        backend, action, multiagent: the students' env.
        options: env options (disturbances, ...).
        replan_options: the expert's :class:`~slung.ReplanOptions` fields.
    """

    solutions: str
    cases: tuple[tuple[int, int], ...]
    iteration: int
    beta: float
    student: str | None
    backend: str
    action: str
    multiagent: bool
    options: tuple[tuple[str, Any], ...] = ()
    replan_options: tuple[tuple[str, Any], ...] = ()

    def prepare(self) -> None:
        """Load the solutions (and the student) once per worker."""
        _solutions(self.solutions)
        if self.student:
            _student(self.student)

    def run_index(self, index: int) -> dict[str, Any]:
        """The record of roll-out ``index`` (status "ok", or "error" with the exception)."""
        row, seed = self.cases[index]
        start = time.perf_counter()
        try:
            return {**rollout(self, row, seed), "index": index, "wall_time_s": time.perf_counter() - start}
        except Exception as exc:  # noqa: BLE001 - a failed roll-out is recorded, not fatal
            last = traceback.format_exception_only(type(exc), exc)[-1].strip()
            return self.stopped(index, "error", f"roll-out raised {last}", time.perf_counter() - start)

    def stopped(self, index: int, status: str, message: str, wall_time_s: float = math.nan) -> dict[str, Any]:
        row, seed = self.cases[index]
        return {"index": index, "global_index": int(row), "row": int(row), "seed": int(seed), "status": status,
                "success": False, "message": message, "iteration": self.iteration, "wall_time_s": wall_time_s}


def make_env(job: LabelJob, scenario, plan):
    """slung/Track-v0 in the students' action mode with the re-planner as the expert."""
    import gymnasium

    import slung.envs  # noqa: F401 - registers the ids

    return gymnasium.make("slung/Track-v0", scenario=scenario, plan=plan, backend=job.backend, action=job.action,
                          expert=EXPERT, replan_options=dict(job.replan_options) or None, **dict(job.options))


def rollout(job: LabelJob, row: int, seed: int) -> dict[str, Any]:
    """Fly one episode (see the module docstring); every step labelled by the re-planner.

    Returns the record: ``obs`` (T+1, obs), ``agent_obs`` (T+1, n, agent obs), ``expert_action``,
    ``student_action``, ``action`` (flown) (T, A), ``expert_flew`` (T,), ``rewards`` (T,),
    ``terminated`` / ``truncated`` (how it ended), ``termination``, ``delivered``, ``success``,
    re-plan count and wall time, ``status`` "ok"."""
    sols = _solutions(job.solutions)
    scenario, plan = sols.scenario(row), sols.plan(row)
    policy = _student(job.student) if job.student else None
    env = make_env(job, scenario, plan)
    rng = np.random.default_rng([int(seed), 7])  # the expert/student draw of each step
    try:
        obs, _ = env.reset(seed=int(seed))
        episodes = env.unwrapped.episodes
        n = episodes.n
        observations, agent_obs = [obs], [episodes.agent_observations()[0]]
        labels, students, flown, expert_flew, rewards = [], [], [], [], []
        info: dict[str, Any] = {}
        terminated = truncated = False
        while not (terminated or truncated):
            label = np.asarray(env.unwrapped.expert_action(), np.float32)
            if policy is None:
                student = label
            elif policy.multiagent:
                student = policy.action(agent_obs[-1]).reshape(-1)
            else:
                student = policy.action(observations[-1])
            by_expert = policy is None or rng.random() < job.beta
            action = label if by_expert else student
            obs, reward, terminated, truncated, info = env.step(action)
            observations.append(obs)
            agent_obs.append(episodes.agent_observations()[0])
            labels.append(label)
            students.append(student)
            flown.append(action)
            expert_flew.append(by_expert)
            rewards.append(float(reward))
        log = episodes.replanners.replanners[0].log
        replan_wall = float(sum(float(getattr(entry, "wall_s", 0.0) or 0.0) for entry in log))
        termination = info.get("termination", "")
        delivered = bool(info.get("is_success", False)) and truncated and not terminated
    finally:
        env.close()
    return {"global_index": int(row), "row": int(row), "seed": int(seed), "status": "ok",
            "success": bool(delivered and termination in ("", "success")), "delivered": delivered,
            "termination": termination or ("time_limit" if truncated else ""), "iteration": job.iteration,
            "beta": float(job.beta), "student": job.student or "", "scenario": scenario.name, "n": int(n),
            "obs": np.asarray(observations, np.float32), "agent_obs": np.asarray(agent_obs, np.float32),
            "expert_action": np.asarray(labels, np.float32), "student_action": np.asarray(students, np.float32),
            "action": np.asarray(flown, np.float32), "expert_flew": np.asarray(expert_flew, np.float64),
            "rewards": np.asarray(rewards, np.float64), "terminated": bool(terminated), "truncated": bool(truncated),
            "steps": len(rewards), "replans": len(log), "replan_wall_s": replan_wall}


# ---- labelling: one iteration, resumable ---------------------------------------------------------
def _read_labels(directory: Path) -> dict[str, Any]:
    path = directory / LABELS
    return json.loads(path.read_text()) if path.exists() else {"shards": []}


def _clean(directory: Path, labels: dict[str, Any]) -> list[str]:
    """Remove shard files the iteration's list does not name (an interrupted write's leftovers)."""
    listed = {s["file"] for s in labels["shards"]}
    removed = []
    for path in directory.glob("shard-*.h5"):
        if path.name not in listed:
            path.unlink()
            removed.append(path.name)
    for path in directory.glob("*.tmp"):
        path.unlink()
    return removed


def label_iteration(job: LabelJob, directory: str | Path, *, workers: int = 2, backend: str = "process",
                    address: str | None = None, guard_s: float | None = 900.0, shard_size: int = 4,
                    progress: bool = True) -> dict[str, Any]:
    """Fly and label every index of ``job`` not yet stored in ``directory`` (resumable: a shard
    is written every ``shard_size`` roll-outs and listed in ``labels.json``). Returns the list."""
    from tqdm import tqdm

    from slung.data.shards import write_shard

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    labels = _read_labels(directory)
    _clean(directory, labels)
    have = {i for s in labels["shards"] for i in s["indices"]}
    missing = [i for i in range(len(job.cases)) if i not in have]
    if not missing:
        return labels
    buffer: list[dict[str, Any]] = []

    def flush() -> None:
        if not buffer:
            return
        records = list(buffer)
        buffer.clear()
        name = f"shard-{len(labels['shards']):05d}.h5"
        digest = write_shard(directory / name, records, attrs={"iteration": job.iteration})
        labels["shards"].append({"file": name, "sha256": digest, "indices": sorted(int(r["index"]) for r in records),
                                 "statuses": [str(r["status"]) for r in records]})
        atomic_write_text(directory / LABELS, json.dumps(labels, indent=1))

    bar = tqdm(total=len(job.cases), initial=len(have), desc=f"labelling iteration {job.iteration}",
               unit="episode", disable=not progress, dynamic_ncols=True)
    try:
        with _backend(backend, job, workers, address, guard_s) as runner:
            for record in runner.run(missing):
                buffer.append(record)
                bar.update(1)
                bar.set_postfix(delivered=sum(bool(r.get("success")) for r in buffer), refresh=False)
                if len(buffer) >= shard_size:
                    flush()
    finally:
        bar.close()
        flush()
    return labels


class SerialBackend:
    """The roll-outs one after the other in this process (tests, debugging, one core)."""

    def __init__(self, job: LabelJob) -> None:
        self.job = job

    def __enter__(self) -> SerialBackend:
        self.job.prepare()
        return self

    def __exit__(self, *exc: Any) -> None:
        return None

    def run(self, indices):
        for index in indices:
            yield self.job.run_index(index)


BACKENDS = ("process", "ray", "serial")


def _backend(name: str, job: LabelJob, workers: int, address: str | None, guard_s: float | None):
    if name == "serial":
        return SerialBackend(job)
    if name == "ray":
        from slung.data.ray_backend import RayBackend

        return RayBackend(job, workers, address=address, guard_s=guard_s)  # type: ignore[arg-type]
    if name != "process":
        raise ValidationError("backend", f"must be one of {', '.join(BACKENDS)}, got {name!r}")
    from slung.data.pool import ProcessPool

    return ProcessPool(job, workers, guard_s=guard_s)  # type: ignore[arg-type]


def read_iteration(directory: str | Path) -> list[dict[str, Any]]:
    """The roll-out records of one iteration folder (arrays cut to their true shapes), by index."""
    from slung.data.shards import read_shard, sha256

    directory = Path(directory)
    out = []
    for entry in _read_labels(directory)["shards"]:
        path = directory / entry["file"]
        if sha256(path) != entry["sha256"]:
            raise SlungError(f"{path}: checksum differs from {directory / LABELS}")
        fields, shapes = read_shard(path)
        for r in range(len(fields["index"])):
            rec: dict[str, Any] = {}
            for key, values in fields.items():
                value = values[r]
                if key in shapes:
                    value = value[tuple(slice(0, int(s)) for s in shapes[key][r])]
                elif isinstance(value, np.generic):
                    value = value.item()
                rec[key] = value
            out.append(rec)
    return sorted(out, key=lambda rec: rec["index"])


# ---- aggregation and training --------------------------------------------------------------------
def aggregate(records: list[dict[str, Any]], multiagent: bool, gamma: float = 0.99):
    """The rows of the roll-outs ``records`` (status "ok") as :class:`~slung.learn.tracking.bc.Demos`
    inputs: observations (centralised, or per UAV), the expert's labels, discounted returns of
    the flown rewards, and an episode id per row (the validation split is by episode)."""
    from slung.learn.tracking.bc import discounted_returns

    parts = []
    for k, rec in enumerate(r for r in records if r.get("status") == "ok" and r.get("steps", 0) > 0):
        labels = np.asarray(rec["expert_action"], np.float32)
        T = len(labels)
        returns = discounted_returns(np.asarray(rec["rewards"], np.float64), gamma)
        if multiagent:
            obs = np.asarray(rec["agent_obs"], np.float32)[:T]
            n = obs.shape[1]
            parts.append((obs.reshape(T * n, -1), labels.reshape(T * n, -1), np.repeat(returns, n),
                          np.full(T * n, k)))
        else:
            parts.append((np.asarray(rec["obs"], np.float32)[:T], labels, returns, np.full(T, k)))
    if not parts:
        raise SlungError("dagger: no labelled roll-out to train on")
    obs, act, ret, epi = (np.concatenate(p) for p in zip(*parts))
    return obs.astype(np.float32), act.astype(np.float32), ret.astype(np.float32), epi


def train_student(config: DaggerConfig, records: list[dict[str, Any]], iteration: int, progress: bool = False):
    """A student trained by :func:`~slung.learn.tracking.bc.train_bc` on the labels of ``records``
    (every iteration so far); algo "dagger". Returns (policy, BC report)."""
    from slung.envs.gym_env import make_config
    from slung.learn.tracking.bc import Demos, train_bc
    from slung.learn.tracking.policy import env_kwargs_of

    obs, act, ret, epi = aggregate(records, config.multiagent)
    env_kwargs = env_kwargs_of("track", config.backend, config.action, make_config(None, dict(config.env_options)))
    demos = Demos(obs, act, ret, epi, env_kwargs, config.multiagent,
                  {"rows": len(obs), "episodes": int(len(np.unique(epi))), "iterations": iteration + 1})
    tp, report = train_bc(demos, net=config.net or None, max_epochs=config.max_epochs, patience=config.patience,
                          batch_size=config.batch_size, lr=config.lr, seed=config.seed + iteration, progress=progress)
    tp.algo = "dagger"
    return tp, report


# ---- the loop ----------------------------------------------------------------------------------
@dataclass
class DaggerReport:
    """What :func:`run_dagger` did: the last student (None if no iteration trained), and per
    iteration (:attr:`curve`): the roll-outs' figures (who flew, beta, episodes, delivered rate,
    labels, re-plans) and the student trained after them."""

    policy: Any
    curve: list[dict[str, Any]]
    directory: Path
    wall_s: float

    def table(self) -> str:
        """Markdown table of :attr:`curve`."""
        lines = ["| iteration | flown by | beta | episodes | delivered | labels (aggregated) | "
                 "expert label s | student val MSE |", "|---|---|---|---|---|---|---|---|"]
        for c in self.curve:
            lines.append(f"| {c['iteration']} | {c['flown_by']} | {c['beta']:.2f} | {c['episodes']} | "
                         f"{100 * c['delivered_rate']:.1f}% | {c['labels']} ({c['aggregated_labels']}) | "
                         f"{c['label_seconds']:.0f} | {_fmt(c.get('val_mse'))} |")
        return "\n".join(lines)


def _fmt(value: Any) -> str:
    return "-" if value is None else f"{value:.4g}"


def cases(config: DaggerConfig, iteration: int) -> tuple[tuple[int, int], ...]:
    """(solutions row, reset seed) of iteration ``iteration``'s roll-outs: the first ``count``
    solved records, ``seeds`` each, seed ``100000 (iteration + 1) + 1000 global index + s`` (never
    a seed of the held-out evaluation, whose scenarios are other ones anyway)."""
    sols = _solutions(config.solutions)
    rows = np.flatnonzero(np.asarray(sols.success))[:config.count]
    if len(rows) < config.count:
        raise SlungError(f"dagger: {config.solutions} holds {len(rows)} solved records, {config.count} asked")
    return tuple((int(r), 100_000 * (iteration + 1) + 1000 * int(sols.global_index[r]) + s)
                 for r in rows for s in range(config.seeds))


def _check_resume(config: DaggerConfig, out: Path) -> None:
    path = out / CONFIG
    mine = config.to_dict()
    if path.exists():
        theirs = json.loads(path.read_text())
        changed = [k for k in RESUME_KEYS if theirs.get(k) != mine.get(k)]
        if changed:
            raise SlungError(f"{out} holds a DAgger run with other {', '.join(changed)}; use another folder")
    atomic_write_text(path, json.dumps(mine, indent=1, sort_keys=True))


def iteration_dir(out: Path, k: int) -> Path:
    return Path(out) / f"iter-{k:02d}"


def run_dagger(config: DaggerConfig, out: str | Path, *, workers: int = 2, backend: str = "process",
               address: str | None = None, minari_prefix: str | None = None, progress: bool = True,
               log=print) -> DaggerReport:
    """Run (or resume) DAgger into ``out`` (see the module docstring). Each iteration k labels
    its roll-outs into ``out/iter-KK`` (resumable per shard), trains the student on the labels of
    iterations 0..k and writes ``policy.pt`` and ``summary.json`` there (a finished iteration is
    kept on resume). With ``minari_prefix`` each iteration is also written as the Minari dataset
    ``<prefix>-iterKK-v0``."""
    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _check_resume(config, out)
    records: list[dict[str, Any]] = []
    curve: list[dict[str, Any]] = []
    policy = None
    rounds = config.iterations + (1 if config.final_rollouts else 0)
    for k in range(rounds):
        directory = iteration_dir(out, k)
        student = str(iteration_dir(out, k - 1) / POLICY) if k > 0 else None
        job = LabelJob(config.solutions, cases(config, k), k, config.beta(k), student, config.backend,
                       config.action, config.multiagent, tuple(sorted(config.options().items())),
                       tuple(sorted(config.replan_options.items())))
        summary_path = directory / SUMMARY
        done = json.loads(summary_path.read_text()) if summary_path.exists() else None
        began = time.perf_counter()
        if done is None:
            label_iteration(job, directory, workers=workers, backend=backend, address=address, progress=progress)
        new = read_iteration(directory)
        if len(new) < len(job.cases):
            raise SlungError(f"{directory}: {len(new)} of {len(job.cases)} roll-outs stored")
        records += new
        if minari_prefix and not (done or {}).get("minari"):
            write_minari(new, f"{minari_prefix}-iter{k:02d}-v0", config, job)
        if done is None:
            done = _rollout_figures(new, job, time.perf_counter() - began)
            done["aggregated_labels"] = int(sum(len(r.get("expert_action", ())) for r in records
                                                 if r.get("status") == "ok"))
            if minari_prefix:
                done["minari"] = f"{minari_prefix}-iter{k:02d}-v0"
            if k < config.iterations:
                trained = time.perf_counter()
                tp, report = train_student(config, records, k, progress=False)
                done.update({"val_mse": report.val_mse, "train_mse": report.train_mse, "epochs": report.epochs,
                             "linear_val_mse": report.linear_val_mse, "train_seconds": time.perf_counter() - trained})
                tp.card.update({"dagger_iteration": k})
                tp.save(directory / POLICY)
            atomic_write_text(summary_path, json.dumps(done, indent=1, default=float))
        curve.append(done)
        log(f"dagger iteration {k}: {done['flown_by']} flew {done['episodes']} episodes, delivered "
            f"{100 * done['delivered_rate']:.1f}%, {done['labels']} labels ({done['aggregated_labels']} aggregated)"
            + (f", student val MSE {done['val_mse']:.4g}" if "val_mse" in done else ""))
    last = min(config.iterations, rounds) - 1
    if (iteration_dir(out, last) / POLICY).exists():
        from slung.learn.tracking.policy import TrackingPolicy

        policy = TrackingPolicy.load(iteration_dir(out, last) / POLICY)
        policy.card.update(_card(config, curve, out))
    return DaggerReport(policy, curve, out, time.perf_counter() - t0)


def _rollout_figures(records: list[dict[str, Any]], job: LabelJob, seconds: float) -> dict[str, Any]:
    ok = [r for r in records if r.get("status") == "ok"]
    flown_by = "expert (re-planner)" if job.student is None else ("student" if job.beta == 0 else "mixture")
    endings: dict[str, int] = {}
    for r in ok:
        endings[str(r.get("termination") or "time_limit")] = endings.get(str(r.get("termination") or "time_limit"), 0) + 1
    return {"iteration": job.iteration, "flown_by": flown_by, "beta": job.beta, "student": job.student,
            "episodes": len(records), "errors": len(records) - len(ok),
            "delivered_rate": float(np.mean([bool(r.get("success")) for r in records])) if records else 0.0,
            "endings": endings, "labels": int(sum(len(r["expert_action"]) for r in ok)),
            "student_share": float(np.mean(np.concatenate([1.0 - np.asarray(r["expert_flew"]) for r in ok])))
            if ok else 0.0,
            "replans": int(sum(int(r.get("replans", 0)) for r in ok)),
            "replan_wall_s": float(sum(float(r.get("replan_wall_s", 0.0)) for r in ok)),
            "label_seconds": seconds}


def _card(config: DaggerConfig, curve: list[dict[str, Any]], out: Path) -> dict[str, Any]:
    trained = [c for c in curve if "val_mse" in c]
    expert = LABELLER + ("; its integral term replaced by the base's (expert_integral='base')"
                         if config.env_options.get("expert_integral") == "base" else "")
    return {"data": {"expert": expert, "replan_options": config.replan_options or "defaults",
                     "solutions": config.solutions, "scenarios": config.count, "seeds_per_iteration": config.seeds,
                     "iterations": config.iterations, "beta_decay": config.beta_decay,
                     "disturbances": config.disturbances, "labels": trained[-1]["aggregated_labels"] if trained else 0,
                     "expert_replans": int(sum(c["replans"] for c in curve)),
                     "run_folder": str(out)},
            "hyperparameters": {"net": config.net or "default", "max_epochs": config.max_epochs,
                                "patience": config.patience, "batch_size": config.batch_size, "lr": config.lr},
            "train_seconds": float(sum(c.get("label_seconds", 0.0) + c.get("train_seconds", 0.0) for c in curve)),
            "seed": config.seed, "train_env": config.options(),
            "curves": {"iteration": [c["iteration"] for c in curve],
                       "rollout_delivered": [c["delivered_rate"] for c in curve],
                       "aggregated_labels": [c["aggregated_labels"] for c in curve]},
            "dagger_curve": curve}


# ---- Minari -------------------------------------------------------------------------------------
def write_minari(records: list[dict[str, Any]], dataset_id: str, config: DaggerConfig, job: LabelJob,
                 overwrite: bool = True):
    """One iteration's roll-outs as a Minari dataset (see the module docstring); returns it."""
    import warnings

    import minari
    from gymnasium import spaces
    from minari.data_collector import EpisodeBuffer
    from minari.storage import get_dataset_path

    from slung.data.demos import _absolute_datasets_path

    _absolute_datasets_path()
    ok = [r for r in records if r.get("status") == "ok" and r.get("steps", 0) > 0]
    if not ok:
        raise SlungError(f"{dataset_id}: no roll-out to write")
    if Path(get_dataset_path(dataset_id)).exists():
        if not overwrite:
            raise SlungError(f"Minari dataset {dataset_id} exists")
        minari.delete_dataset(dataset_id)
    buffers, metas = [], []
    for episode_id, r in enumerate(ok):
        T = len(r["action"])
        infos = {"expert_action": _padded(r["expert_action"], T), "student_action": _padded(r["student_action"], T),
                 "expert_flew": _padded(r["expert_flew"], T)[:, 0],
                 "agent_obs": np.asarray(r["agent_obs"], np.float64).reshape(T + 1, -1)}
        terminations = [False] * T
        truncations = [False] * T
        terminations[-1], truncations[-1] = bool(r["terminated"]), bool(r["truncated"])
        buffers.append(EpisodeBuffer(id=episode_id, seed=int(r["seed"]),
                                     observations=np.asarray(r["obs"], np.float32),
                                     actions=np.asarray(r["action"], np.float32),
                                     rewards=list(np.asarray(r["rewards"], float)), terminations=terminations,
                                     truncations=truncations, infos=infos))
        metas.append({"iteration": int(r["iteration"]), "beta": float(r["beta"]), "student": str(r["student"]),
                      "scenario": str(r["scenario"]), "solutions_row": int(r["row"]), "seed": int(r["seed"]),
                      "delivered": bool(r["delivered"]), "termination": str(r["termination"]),
                      "replans": int(r["replans"])})
    obs_dim, act_dim = ok[0]["obs"].shape[1], ok[0]["action"].shape[1]
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"`(code_permalink|author_email|eval_env)`", category=UserWarning)
        # no env spec: the episodes' scenarios differ (each episode's scenario is in its metadata)
        warnings.filterwarnings("ignore", message="env_spec is None", category=UserWarning)
        dataset = minari.create_dataset_from_buffers(
            dataset_id, buffers, observation_space=spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32),
            action_space=spaces.Box(-1.0, 1.0, (act_dim,), np.float32), algorithm_name=f"DAgger ({LABELLER})",
            author="slung", description=(f"DAgger iteration {job.iteration} on {config.solutions}: roll-outs flown by "
                                         f"{'the expert' if job.student is None else 'the student'} (beta {job.beta:g}), "
                                         "every step labelled by the re-planner (infos['expert_action'])."),
            data_format="hdf5")
    from slung.closedloop.replan_options import check_replan_options

    dataset.storage.update_metadata({"slung": {
        "kind": "dagger", "expert": EXPERT, "labeller": LABELLER,
        "replan_options": asdict(check_replan_options(config.replan_options or None)),
        "env_kwargs": {"task": "track", "backend": config.backend, "action": config.action, "expert": EXPERT,
                       **config.options()},
        "multiagent": config.multiagent, "iteration": job.iteration, "beta": job.beta, "student": job.student or "",
        "solutions": str(Path(config.solutions).resolve()), "infos": ["expert_action", "student_action",
                                                                      "expert_flew", "agent_obs"]}})
    dataset.storage.update_episode_metadata(metas, range(len(metas)))
    return dataset


def _padded(a: np.ndarray, T: int) -> np.ndarray:
    """(T, ...) per-step values as Minari's per-observation infos (T + 1, k): no action at T (NaN)."""
    a = np.asarray(a, np.float64).reshape(T, -1)
    return np.concatenate([a, np.full((1, a.shape[1]), np.nan)])


def load_minari(dataset_ids: list[str], multiagent: bool = False, gamma: float = 0.99):
    """The DAgger Minari datasets ``dataset_ids`` (e.g. every iteration of a run) aggregated as
    (obs, expert labels, returns, episode id) rows, as :func:`aggregate` makes them."""
    import minari

    records = []
    for dataset_id in dataset_ids:
        dataset = minari.load_dataset(dataset_id)
        meta = dataset.storage.metadata.get("slung", {})
        if meta.get("kind") != "dagger":
            raise SlungError(f"{dataset_id} is not a slung DAgger dataset")
        for ep in dataset.iterate_episodes():
            T = len(ep.actions)
            n = int(meta.get("n", 0)) or None
            agent = np.asarray(ep.infos["agent_obs"], np.float32)
            records.append({"status": "ok", "steps": T, "obs": np.asarray(ep.observations, np.float32),
                            "expert_action": np.asarray(ep.infos["expert_action"][:T], np.float32),
                            "rewards": np.asarray(ep.rewards, np.float64),
                            "agent_obs": agent.reshape(T + 1, n or _agents(ep), -1)})
    return aggregate(records, multiagent, gamma)


def _agents(ep) -> int:
    """UAVs of an episode: the label has 3 thrust values per UAV."""
    return int(np.asarray(ep.infos["expert_action"]).shape[1] // 3)


def clear_run(out: str | Path) -> None:
    """Delete a run folder (tests)."""
    shutil.rmtree(out, ignore_errors=True)


__all__ = ["DaggerConfig", "DaggerReport", "LabelJob", "aggregate", "cases", "label_iteration", "load_minari",
           "read_iteration", "rollout", "run_dagger", "train_student", "write_minari"]
