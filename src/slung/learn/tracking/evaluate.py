"""Tracking policies judged against the expert on held-out scenarios (``slung evaluate tracking``).

Every controller flies the same episodes: the same scenarios and plans (solved records of a
suite split, never seen in training), the same reset seeds and therefore the same start noise
and disturbances (they are drawn from the env's seeded RNG whatever the policy does; see
:mod:`slung.envs.disturbances`). The controllers are the expert (the plan flown by the cascade
PID + swing damper, in setpoint mode) and any learned :class:`TrackingPolicy`, each in the action
mode and observation setup it was trained with (a multiagent policy in the PettingZoo env).

Per episode (:class:`EpisodeResult`, SI units, angles in degrees):

* ``delivered``: the episode ran to its time limit and the payload's mean distance to the goal
  (the plan's end point, which the planner puts on the goal) over its last ``settle`` seconds
  is within ``goal_tolerance`` (5 cm); the mean over a second keeps gusts from deciding it in
  one sample. The test is :func:`slung.envs.task.delivered`, the one behind the environments'
  ``info["is_success"]``;
* ``success``: delivered, no contact, no lost tension (no other termination);
* ``rmse``: root mean square of the payload's distance to its planned place over the episode
  (the plan the episode was given: for the re-planner, whose re-plans replace it, how far they
  took the team from it, not how well it tracks its own);
* ``peak_swing``: the largest angle between a flown cable and its planned direction;
  ``residual_swing``: the same over the hold after the plan's t_N (what is left on arrival);
  ``flight_swing``: the same up to t_N; ``peak_swing_at``: when the peak came, relative to t_N
  (s; negative in flight, small and positive for an overshoot on arrival);
* ``time_to_deliver``: for a delivered episode, the time after which the payload stays within
  ``goal_tolerance`` of the goal (NaN if not delivered);
* ``contact``: the episode ended in a collision (``collision`` names what touched what).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slung.envs.task import DELIVERY_SETTLE, DELIVERY_TOLERANCE
from slung.envs.task import delivered as delivery_test
from slung.errors import ValidationError
from slung.infra.atomic import atomic_write_text
from slung.infra.provenance import with_machine

METRICS = ("rmse", "peak_swing", "residual_swing", "flight_swing", "peak_swing_at", "time_to_deliver", "final_error")
EXPERT = "expert"
TRACKER = "plan-tracker"
REPLAN = "replan"
INTEGRAL_TRACKER = "tracker+integral"
INTEGRAL_BASE = "tracker+integral-base"


@dataclass
class EpisodeResult:
    """One controller's flight of one scenario with one seed (see the module docstring)."""

    controller: str
    scenario: str
    index: int
    seed: int
    steps: int
    termination: str
    collision: str
    delivered: bool
    success: bool
    contact: bool
    tension_lost: bool
    rmse: float
    peak_swing: float
    residual_swing: float
    time_to_deliver: float
    final_error: float
    wall_s: float
    flight_swing: float = math.nan  # defaults: results written before these figures existed
    peak_swing_at: float = math.nan


@dataclass
class Controller:
    """A named way to fly an episode: ``make_env(scenario, plan, options)`` builds its env,
    ``act(env, obs)`` gives the action (a dict per agent for a PettingZoo env)."""

    name: str
    make_env: Callable[..., Any]
    act: Callable[[Any, Any], Any]
    multiagent: bool = False
    meta: dict[str, Any] = field(default_factory=dict)


def _track_env_maker(backend: str, action: str, **fixed: Any) -> Callable[[Any, Any, dict[str, Any]], Any]:
    """``make_env(scenario, plan, options)`` of the built-in controllers: slung/Track-v0 in ``action``
    mode, with the env options ``fixed`` (the controller's own) beside the episode's."""
    import gymnasium

    import slung.envs  # noqa: F401 - registers the ids

    def make_env(scenario, plan, options):
        return gymnasium.make("slung/Track-v0", scenario=scenario, plan=plan, backend=backend, action=action,
                              **fixed, **options)

    return make_env


def expert_controller(backend: str = "mujoco") -> Controller:
    """The expert: the plan's setpoints (+ swing damper) for the built-in cascade PID."""
    return Controller(EXPERT, _track_env_maker(backend, "setpoint"), lambda env, obs: env.unwrapped.expert_action(),
                      meta={"kind": "expert", "action": "setpoint"})


def tracker_controller(backend: str = "mujoco") -> Controller:
    """The plan tracker (:class:`~slung.control.PlanTracker`: the plan's thrusts fed forward,
    PDs on the payload and the cables) without a learned correction: the base that
    ``action="residual-tracker"`` policies correct, flown alone for comparison."""
    return Controller(TRACKER, _track_env_maker(backend, "residual-tracker"),
                      lambda env, obs: np.zeros(env.action_space.shape, np.float32),
                      meta={"kind": "tracker", "action": "residual-tracker (zero residual)"})


def integral_tracker_controller(backend: str = "mujoco") -> Controller:
    """The re-planner's ablation: its tracker and integral term flying the first plan, with no
    re-plan (``ReplanOptions(replan=False)``)."""
    from slung.closedloop.replan_options import ReplanOptions

    controller = replan_controller(backend, ReplanOptions(replan=False))
    return Controller(INTEGRAL_TRACKER, controller.make_env, controller.act,
                      meta={**controller.meta, "kind": "tracker+integral"})


def integral_base_controller(backend: str = "mujoco") -> Controller:
    """The base of ``action="residual-tracker-integral"`` students flown alone (zero residual):
    the plan tracker plus the re-planner's integral term, kept by the env, on the env's plan.
    The same control law as :func:`integral_tracker_controller` without a re-planner, which
    first solves the plan again under the re-plans' margins (unless it was made under them)."""
    return Controller(INTEGRAL_BASE, _track_env_maker(backend, "residual-tracker-integral"),
                      lambda env, obs: np.zeros(env.action_space.shape, np.float32),
                      meta={"kind": "tracker+integral", "action": "residual-tracker-integral (zero residual)"})


def replan_controller(backend: str = "mujoco", options=None) -> Controller:
    """The re-planner (:class:`~slung.closedloop.replanning.Replanner`): slung/Track-v0 in force mode with
    ``expert="replan"``, flown by its ``expert_action()`` (the planner re-run from the measured
    state every period, warm-started, the newest plan flown by the plan tracker with an
    integral term). ``meta["replans"]`` collects every episode's re-plan log."""
    from slung.closedloop.replan_options import ReplanOptions

    options = options or ReplanOptions()
    log: list[dict[str, Any]] = []

    def act(env, obs):
        episodes = env.unwrapped.episodes
        action = env.unwrapped.expert_action()  # makes the re-planners on the first call
        if int(episodes.core.step_index[0]) == 0:
            replanner = episodes.replanners.replanners[0]
            guard = replanner._guard
            log.append({"scenario": episodes.scenario.name, "replans": replanner.log,
                        "safety": guard.counts if guard is not None else {},
                        "engagements": guard.engagements if guard is not None else []})
        return action

    return Controller(REPLAN, _track_env_maker(backend, "force", expert="replan", replan_options=asdict(options)), act,
                      meta={"kind": "replan", "action": "force", "options": asdict(options), "replans": log})


def replan_log(controller: Controller) -> list[dict[str, Any]]:
    """The re-plans of every episode a :func:`replan_controller` flew, as JSON-ready rows: per
    episode the scenario and the :func:`slung.closedloop.replanning.replan_record` columns (their
    statistics: :func:`slung.closedloop.replanning.replan_statistics`)."""
    from slung.closedloop.replanning import replan_record

    return [{"scenario": episode["scenario"], **replan_record(episode["replans"]),
             "safety": dict(episode.get("safety", {})),
             "fallbacks": [[e.t, e.until, e.kind] for e in episode.get("engagements", [])]}
            for episode in controller.meta.get("replans", [])]


def safety_totals(controller: Controller) -> dict[str, int]:
    """The safety guard's counts (:attr:`slung.closedloop.contingency.SafetyGuard.counts`) summed over
    every episode a :func:`replan_controller` (or its ablation) flew: ``unsafe_plan_steps``
    (control steps flown on a plan whose next ``GuardOptions.horizon`` s meet the estimated
    world), fallback engagements and steps, cut re-plans' iterates flown; and
    ``held_to_the_end``: episodes that ended with the fallback still flying (no re-plan took
    the team on again)."""
    totals: dict[str, int] = {}
    held = 0
    for episode in controller.meta.get("replans", []):
        for key, value in episode.get("safety", {}).items():
            totals[key] = totals.get(key, 0) + int(value)
        engagements = episode.get("engagements", [])
        held += bool(engagements) and math.isnan(engagements[-1].until)
    if controller.meta.get("replans"):
        totals["held_to_the_end"] = held
    return totals


def policy_controller(name: str, policy, backend: str = "mujoco") -> Controller:
    """A learned :class:`~slung.learn.tracking.policy.TrackingPolicy` in its own action mode."""
    if policy.env_kwargs.get("task", "track") != "track":
        raise ValidationError("policy", f"{name}: trained on the {policy.env_kwargs.get('task')!r} task, not track")

    def make_env(scenario, plan, options):
        return policy.make_env(scenario=scenario, plan=plan, backend=backend, **options)

    act = (lambda env, obs: policy.act(obs)) if policy.multiagent else (lambda env, obs: policy.action(obs))
    return Controller(name, make_env, act, multiagent=policy.multiagent,
                      meta={"kind": policy.algo, "multiagent": policy.multiagent,
                            "action": policy.env_kwargs.get("action"), "card": policy.card.get("command", "")})


# ---- flying ----------------------------------------------------------------------------------
def fly(controller: Controller, scenario, plan, seed: int, options: dict[str, Any], *, index: int = 0,
        goal_tolerance: float = DELIVERY_TOLERANCE, settle: float = DELIVERY_SETTLE) -> EpisodeResult:
    """One episode of ``controller`` on (scenario, plan) reset with ``seed``; ``options`` are
    env options (disturbances, hold, ...)."""
    t0 = time.perf_counter()
    env = controller.make_env(scenario, plan, options)
    try:
        episodes = env.unwrapped.episodes
        goal = np.asarray(episodes.plan.states[-1, :3])
        trace = _run(env, controller, seed, lambda: float(np.linalg.norm(episodes.core.snapshot.payload[0] - goal)))
        t_final = float(episodes.plan.t_final)
        dt = float(episodes.config.control_dt)
    finally:
        env.close()
    return _result(controller.name, scenario.name, index, seed, trace, t_final, dt, goal_tolerance, settle,
                   time.perf_counter() - t0)


def _run(env, controller: Controller, seed: int, goal_distance: Callable[[], float]) -> dict[str, list]:
    """Per-step figures of one episode; ``payload_error`` is ``goal_distance()`` after each step."""
    from slung.learn.tracking.flights import fly_episode

    trace: dict[str, list] = {"tracking_error": [], "swing_deg": [], "payload_error": [], "t": []}
    last: dict[str, Any] = {}

    def on_step(info: dict[str, Any]) -> None:
        _record(trace, info, goal_distance())
        last.update(info)

    ended = fly_episode(env, controller.multiagent, controller.act, seed, on_step=on_step)
    trace["terminated"], trace["truncated"] = [bool(ended["terminated"])], [bool(ended["truncated"])]
    trace["termination"], trace["collision"] = [last["termination"]], [last["collision"]]
    return trace


def _record(trace: dict[str, list], info: dict[str, Any], goal_distance: float) -> None:
    for key in ("tracking_error", "swing_deg", "t"):
        trace[key].append(float(info[key]))
    trace["payload_error"].append(goal_distance)


def _result(name: str, scenario: str, index: int, seed: int, trace: dict[str, list], t_final: float, dt: float,
            tol: float, settle: float, wall: float) -> EpisodeResult:
    err = np.asarray(trace["tracking_error"])
    swing = np.asarray(trace["swing_deg"])
    goal = np.asarray(trace["payload_error"])
    t = np.asarray(trace["t"])
    tail = max(1, int(round(settle / dt)))
    final = float(goal[-tail:].mean())
    termination = trace["termination"][0]
    delivered = bool(delivery_test(final, trace["truncated"][0] and not trace["terminated"][0], tol))
    contact = termination == "collision"
    tension_lost = termination == "tension_lost"
    away = np.flatnonzero(goal > tol)
    settled_at = (0.0 if away.size == 0 else float(t[away[-1]])) if delivered else math.nan
    hold, flight = swing[t > t_final], swing[t <= t_final]
    return EpisodeResult(name, scenario, index, seed, len(t), termination, trace["collision"][0], delivered,
                         delivered and termination == "", contact, tension_lost,
                         float(np.sqrt(np.mean(err ** 2))), float(swing.max()),
                         float(hold.max()) if hold.size else math.nan, settled_at, final, wall,
                         float(flight.max()) if flight.size else math.nan, float(t[np.argmax(swing)] - t_final))


def evaluate(controllers: Sequence[Controller], cases: Sequence[tuple[int, Any, Any]], seeds: Sequence[int],
             options: dict[str, Any], *, progress: bool = True) -> list[EpisodeResult]:
    """Every controller on every (index, scenario, plan) case and reset seed. The seed of case
    i and seed s is ``1000 * i + s`` so that every controller meets the same disturbances."""
    from tqdm import tqdm

    jobs = [(c, case, s) for case in cases for s in seeds for c in controllers]
    results = []
    for controller, (index, scenario, plan), s in tqdm(jobs, desc="episodes", unit="episode", disable=not progress):
        results.append(fly(controller, scenario, plan, 1000 * index + s, options, index=index))
    return results


# ---- summary ---------------------------------------------------------------------------------
def _stats(values: np.ndarray) -> dict[str, float]:
    v = values[np.isfinite(values)]
    if not v.size:
        return {"median": math.nan, "p90": math.nan, "max": math.nan, "mean": math.nan, "n": 0}
    return {"median": float(np.median(v)), "p90": float(np.percentile(v, 90)), "max": float(v.max()),
            "mean": float(v.mean()), "n": int(v.size)}


def summarise(results: Sequence[EpisodeResult]) -> dict[str, dict[str, Any]]:
    """Per controller: episodes, success/delivery/contact rates, and the statistics of
    :data:`METRICS` (median, p90, max, mean over episodes; NaNs left out)."""
    out: dict[str, dict[str, Any]] = {}
    for name in dict.fromkeys(r.controller for r in results):
        rows = [r for r in results if r.controller == name]
        entry: dict[str, Any] = {"episodes": len(rows),
                                 "success_rate": float(np.mean([r.success for r in rows])),
                                 "delivered_rate": float(np.mean([r.delivered for r in rows])),
                                 "contacts": int(sum(r.contact for r in rows)),
                                 "tension_lost": int(sum(r.tension_lost for r in rows)),
                                 # the peak is the overshoot on stopping: within 1 s after t_N
                                 "peak_on_arrival_rate": float(np.mean([0.0 < r.peak_swing_at <= 1.0 for r in rows]))}
        for metric in METRICS:
            entry[metric] = _stats(np.array([getattr(r, metric) for r in rows], dtype=float))
        out[name] = entry
    return out


def bars(summary: dict[str, dict[str, Any]], policy: str, reduction: float = 0.2) -> dict[str, Any]:
    """The learned-tracking bars for ``policy`` against the expert: success rate >= the
    expert's, median peak swing and median RMSE each >= ``reduction`` lower."""
    e, p = summary[EXPERT], summary[policy]

    def lower(metric: str) -> dict[str, Any]:
        value = 1.0 - p[metric]["median"] / e[metric]["median"]
        return {"ok": bool(value >= reduction), "reduction": value}

    return {"success_at_least_expert": {"ok": p["success_rate"] >= e["success_rate"],
                                        "value": p["success_rate"], "expert": e["success_rate"]},
            "peak_swing_20pct_lower": lower("peak_swing"), "rmse_20pct_lower": lower("rmse")}


def table(summary: dict[str, dict[str, Any]]) -> str:
    """Markdown table: one row per controller."""
    head = ("| controller | episodes | success | delivered | contacts | tension lost | RMSE m med / p90 | "
            "peak swing deg med / p90 | flight swing deg med / p90 | residual swing deg med / p90 | "
            "peak on arrival | time to deliver s med / p90 | final error m med |")
    lines = [head, "|" + "---|" * 13]
    def mp(s: dict[str, Any], metric: str, digits: int) -> str:
        return f"{s[metric]['median']:.{digits}f} / {s[metric]['p90']:.{digits}f}"

    for name, s in summary.items():
        lines.append(f"| {name} | {s['episodes']} | {100 * s['success_rate']:.0f}% | {100 * s['delivered_rate']:.0f}% | "
                     f"{s['contacts']} | {s['tension_lost']} | {mp(s, 'rmse', 3)} | {mp(s, 'peak_swing', 2)} | "
                     f"{mp(s, 'flight_swing', 2)} | {mp(s, 'residual_swing', 2)} | "
                     f"{100 * s['peak_on_arrival_rate']:.0f}% | {mp(s, 'time_to_deliver', 2)} | "
                     f"{s['final_error']['median']:.3f} |")
    return "\n".join(lines)


def write_json(path: str | Path, results: Sequence[EpisodeResult], summary: dict[str, Any],
               meta: dict[str, Any]) -> Path:
    """Rows, summary and run metadata (with :func:`slung.infra.provenance.machine`: the commit,
    the library releases) as one JSON file (written atomically)."""
    text = json.dumps({"meta": with_machine(meta), "summary": summary, "rows": [asdict(r) for r in results]}, indent=1,
                      default=float)
    return atomic_write_text(path, text)


def read_json(path: str | Path) -> tuple[list[EpisodeResult], dict[str, Any]]:
    """The rows and metadata of :func:`write_json`."""
    data = json.loads(Path(path).read_text())
    return [EpisodeResult(**row) for row in data["rows"]], data["meta"]
