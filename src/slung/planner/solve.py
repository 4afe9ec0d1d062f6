"""``plan(scenario, ...)``: guess, leave out unreachable obstacles, build (cached), solve, put
back any left-out obstacle the plan comes near and plan again, refine until verify passes
(:mod:`slung.planner.refine`), and from detour guesses where the straight line fails
(:mod:`slung.planner.search`); wrap.

Failures never raise: an invalid start/goal (possible with ``validate=False``), an infeasible or
unfinished solve, or an exception inside CasADi all return a :class:`Plan` whose ``status`` and
``message`` say why. Invalid *arguments* (unknown collision model, nodes < 2, ...) do raise a
:class:`slung.ValidationError`.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np

from slung.choices import Collision, Integrator, Search
from slung.errors import ValidationError
from slung.infra.untrusted import check_number, check_seconds, real_array, short_repr
from slung.model.kinematics import cable_directions, uav_positions
from slung.planner import collision as col
from slung.planner.assemble import assemble, failed_plan, initial_state, solve_message
from slung.planner.guess import (
    resample,
    start_state,
    straight_line_guess,
    time_lower_bound,
    warm_start,
)
from slung.planner.inputs import solve_inputs, triples_of
from slung.planner.options import PlannerOptions, check_options
from slung.planner.problem import Planner, ProblemShape
from slung.planner.refine import added_up, verified
from slung.planner.result import Plan, PlanStatus, map_status
from slung.planner.rounds import TimeBudget, solve_rounds
from slung.planner.search import check_search, search_plans
from slung.planner.transcription import check_integrator
from slung.scenario import Scenario, lift_shortfall

DEFAULT_COLLISION: Collision = "dual"
DEFAULT_INTEGRATOR: Integrator = "rk4"
DEFAULT_NODES = 25
#: the most intervals and random restarts one call accepts (as ``slung plan --nodes``): far above
#: any plan made (N = 25 .. 100), so that a slip does not build an NLP of 10^7 intervals
MAX_NODES = 10_000
MAX_RESTARTS = 1000


#: s: no plan is sought for a task whose straight-line time bound exceeds an hour (a battery's
#: flight many times over); such limits are unit slips, and their NLPs crawl (one IPOPT iteration
#: of a 1e-6 m/s limit takes ~0.3 s, past any time limit's slack)
MAX_FLIGHT_S = 3600.0

#: m/s an ``initial_state``'s payload velocity may exceed its limit by: a plan rides its limit,
#: held to IPOPT's tolerance between the nodes (paper-sim2's cold plan sampled at t = 0.2 s:
#: 1.6e-5 m/s over), and planning on from its own state must not be called infeasible
START_VELOCITY_SLACK_MPS = 1e-3

_CACHE: dict[ProblemShape, Planner] = {}
#: s one verify took, per (UAVs, obstacles, N, verify_substeps, verify): a time-limited call keeps it back
_VERIFY_S: dict[tuple, float] = {}


def plan(scenario: Scenario, *, collision: Collision = DEFAULT_COLLISION,
         integrator: Integrator = DEFAULT_INTEGRATOR, nodes: int = DEFAULT_NODES,
         solver: Literal["ipopt"] = "ipopt", initial_guess: Any = None,
         options: PlannerOptions | dict[str, Any] | None = None,
         time_limit: float | None = None, search: Search = "auto",
         restarts: int = 0, seed: int = 0, initial_state: Any = None) -> Plan:
    """Time-optimal, collision-free plan for ``scenario`` (paper problem (26)).

    A plan is a success only when it passes :func:`slung.verify` (:mod:`slung.planner.refine`
    re-solves a converged plan that fails it).

    Args:
        scenario: a :class:`slung.Scenario`.
        collision: ``"dual"`` (OBCA, the paper's method) or ``"distance"`` (its baseline).
        integrator: ``"rk4"`` (default: passes :func:`slung.verify.verify`) or ``"euler"`` (paper).
        nodes: N, the number of intervals.
        solver: only ``"ipopt"`` (with MUMPS).
        initial_guess: None (straight line), a previous :class:`Plan`, or a dict (see
            :mod:`slung.planner.guess`).
        options: planner options (see ``DEFAULT_OPTIONS``), ``"ipopt"`` for IPOPT's own.
        time_limit: wall-clock limit (s) from the start of the call to its end
            (:class:`TimeBudget`): the precheck and guess, the re-solves after putting back a
            left-out obstacle, switching on a pair or refining, the verify after each solve
            (whose last cost each solve's deadline keeps back), the other guesses of a search,
            and the NLP builds and IPOPT instances they need, count; building the first NLP does not.
            A later solve overruns it by at most the creation of its one-off IPOPT instance.
        search: which guesses (:mod:`slung.planner.search`) without an ``initial_guess``:
            ``"straight"`` only the straight line; ``"auto"`` (default) the straight line, and
            only if that fails the detours over / left / right of the obstacles, stopping at
            the first success; ``"best"`` every detour, keeping the fastest success.
        restarts: random detours tried after the others (``search`` "auto" or "best").
        seed: their seed.
        initial_state: the state (nx,) = ``[q, qdot]`` to plan from (a team in flight:
            payload position and velocity, cable angles and their rates; the layout of
            :attr:`slung.Plan.states`), or None for the scenario's start at rest. The goal is
            reached at rest either way; the swing ranges stay centred on the scenario's start
            angles. It is a bound of the built NLP, so planning from another state builds nothing.
    Returns:
        a :class:`Plan`; check ``plan.success``.
    """
    opts = check_options(options)
    col.check_collision(collision)
    check_integrator(integrator)
    nodes = check_number("nodes", nodes, low=2, high=MAX_NODES, integer=True)
    if solver != "ipopt":
        raise ValidationError("solver", f"only 'ipopt' is supported, got {short_repr(solver)}")
    time_limit = check_seconds("time_limit", time_limit)
    check_search(search, restarts)
    check_number("restarts", restarts, low=0, high=MAX_RESTARTS, integer=True)
    check_number("seed", seed, low=0, high=2**63 - 1, integer=True)
    if not isinstance(scenario, Scenario):
        raise ValidationError("scenario", f"must be a slung.Scenario (Scenario.load(name)), got {type(scenario).__name__}")
    start = check_initial_state(scenario, initial_state)
    t0, budget_start = time.perf_counter(), TimeBudget.clock()  # the call's start: wall, and the limits' clock
    record = {"collision": collision, "integrator": integrator, "nodes": nodes, "solver": solver,
              **{k: v for k, v in opts.items() if k != "ipopt"}, "ipopt": dict(opts["ipopt"])}
    if start is not None:
        record["initial_state"] = start.tolist()
    problem = precheck(scenario, start, soft_ranges=bool(opts["soft_ranges"]))
    if problem:
        return failed_plan(scenario, PlanStatus.INFEASIBLE, problem, nodes, record)
    # the clock runs from the call's start (precheck, guess and the checks after the solve
    # count; an NLP build does not), each solve stopping early by what verify took last time
    key = (scenario.system.n, len(scenario.obstacles), nodes, int(opts["verify_substeps"]), bool(opts["verify"]))
    reserve = 0.0 if time_limit is None or not opts["verify"] else min(_VERIFY_S.get(key, 0.0), 0.5 * time_limit)
    budget = TimeBudget(time_limit, started=budget_start, reserve=reserve)
    prepare = [time.perf_counter() - t0]  # counted once, by the first attempt

    def attempt(guess: dict[str, Any]) -> Plan:
        return plan_from(scenario, guess, opts, record, budget, prepare.pop() if prepare else 0.0)

    if initial_guess is not None or search == "straight":
        result = attempt(prepare_guess(scenario, nodes, initial_guess, start))
    else:
        result = search_plans(scenario, nodes, search, attempt, budget.spent,
                              lambda guess: choose_obstacles(scenario, guess, opts, collision), restarts, seed, start)
    verify_s = result.stats.get("verify_time_s") if isinstance(result.stats, dict) else None
    if isinstance(verify_s, float) and verify_s > 0:
        _VERIFY_S[key] = verify_s / max(1, 1 + int(result.stats.get("refinements", 0) or 0))
    return result


def check_initial_state(scenario, initial_state: Any) -> np.ndarray | None:
    """``initial_state`` as a finite float array (nx,), or None; a :class:`ValidationError`
    naming it otherwise."""
    if initial_state is None:
        return None
    return real_array("initial_state", initial_state, (scenario.system.nx,), what="[q, qdot]")


def plan_best(scenario: Scenario, **kwargs: Any) -> Plan:
    """:func:`plan` with ``search="best"``: the fastest successful plan over the straight line
    and the detours over / left / right of the obstacles (and ``restarts`` random ones)."""
    return plan(scenario, search="best", **kwargs)


def plan_from(scenario, guess: dict[str, Any], opts: dict[str, Any], record: dict[str, Any], budget: TimeBudget,
              prepare: float) -> Plan:
    """One guess through the whole pipeline: leave out unreachable obstacles, solve, put back
    the left-out ones the plan comes near, refine until it passes verify."""
    kept = choose_obstacles(scenario, guess, opts, record["collision"])
    result = solve_kept(scenario, kept, guess, opts, record, budget, prepare)
    result = put_back_left_out(scenario, result, kept, opts, record, budget)
    if not opts["verify"]:  # the caller's explicit choice: convergence alone, unchecked
        result.stats["verified"] = None
        return result

    def solve_again(kept_now: list[int], start: dict[str, Any], opts_now: dict[str, Any]) -> Plan:
        again = solve_kept(scenario, kept_now, start, opts_now, record, budget, 0.0,
                           required=bool(opts_now["refine_past_limit"]))
        return put_back_left_out(scenario, again, kept_now, opts_now, record, budget)

    kept_now = [int(k) for k in result.multipliers.get("kept_obstacles", kept)]
    return verified(result, kept_now, opts, solve_again, budget.spent, warm_start, guess)


def put_back_left_out(scenario, result: Plan, kept: list[int], opts: dict[str, Any], record: dict[str, Any],
                      budget: TimeBudget) -> Plan:
    """``result``, or, while its plan comes near obstacles left out of its NLP, the plan made
    again from it with them in (each round adds one at least, so this ends). Iterations and
    times add up every solve; a time limit reached with such an obstacle still hit is a
    ``time_limit`` plan, never a success."""
    added: list[int] = []
    while hit := left_out_hits(scenario, result, kept, opts):
        if budget.spent():
            if added:
                result.stats["obstacles_added"] = sorted(added)
            return dataclasses.replace(result, status=PlanStatus.TIME_LIMIT, message=(
                f"time limit reached with the plan within the clearance of obstacle(s) {hit}, "
                "left out of the NLP at the guess"))
        kept, added = sorted(kept + hit), added + hit
        again = solve_kept(scenario, kept, warm_start(result, duals=False), opts, record, budget, 0.0, required=True)
        result = added_up(again, result)
    if added:
        result.stats["obstacles_added"] = sorted(added)
    return result


def solve_kept(scenario, kept: list[int], guess: dict[str, Any], opts: dict[str, Any], record: dict[str, Any],
               budget: TimeBudget, prepare: float, required: bool = False) -> Plan:
    """Build (cached) the NLP with the obstacles ``kept`` and solve it from ``guess``. An NLP
    not built yet is built once a limited call has started solving only when it is
    ``required`` (an obstacle the plan meets put back; a refinement, unless the planner option
    ``refine_past_limit`` is off) or the time left covers the build (another guess of a search
    is not worth overrunning the limit)."""
    shape = problem_shape(scenario, len(kept), record["nodes"], record["collision"], record["integrator"], opts)
    if shape not in _CACHE and budget.solving and not required and not build_fits(budget):
        return failed_plan(scenario, PlanStatus.TIME_LIMIT, "time limit: the time left would not cover building "
                           "the NLP this guess needs", record["nodes"], record)
    built = time.perf_counter()
    try:
        planner = get_planner(shape)
    except Exception as exc:  # noqa: BLE001 - a failed build is reported, not raised
        return failed_plan(scenario, PlanStatus.ERROR, f"building the NLP failed: {exc}", record["nodes"], record)
    if planner.built_now:
        budget.exclude_build(time.perf_counter() - built)  # the call's first NLP build is outside the limit
    return planner_solve(planner, scenario, kept, guess, opts, record, budget, prepare)


def left_out_hits(scenario, result: Plan, kept: list[int], opts: dict[str, Any]) -> list[int]:
    """Obstacles left out of ``result``'s NLP that its plan brings within the clearance the NLP
    holds at a node (:func:`slung.planner.collision.clearance_needed`)."""
    left_out = [k for k in range(len(scenario.obstacles)) if k not in kept]
    if not result.success or not left_out:
        return []
    near = (col.node_clearances(scenario, result.states, left_out, 2.0, result.t_final)
            < col.clearance_needed(scenario, opts, left_out)).any(axis=(0, 2))
    return [k for k, hit in zip(left_out, np.atleast_1d(near), strict=True) if hit]


def problem_shape(scenario, kept_count: int, nodes: int, collision: str, integrator: str,
                  opts: dict[str, Any]) -> ProblemShape:
    """The NLP structure :func:`plan` builds for ``scenario`` with ``kept_count`` obstacles
    under the planner options ``opts`` (as :func:`check_options` returns them)."""
    return ProblemShape(scenario.system.n, int(kept_count), col.obstacle_rows(scenario.obstacles, opts["sides"]),
                        int(nodes), collision, integrator, int(opts["steps"]), int(opts["cable_samples"]),
                        int(opts["interior_points"]), bool(opts["angle_rate_rows"]), bool(scenario.moving),
                        bool(opts["soft_ranges"]))


def build_fits(budget: TimeBudget) -> bool:
    """Whether what is left of ``budget`` covers an NLP build (as long as the longest one
    built so far: a build cannot be stopped, and counts once a solve has started)."""
    left = budget.left()
    return left is None or left > max((p.build_time_s for p in _CACHE.values()), default=0.0)


def get_planner(shape: ProblemShape) -> Planner:
    """The cached :class:`Planner` for ``shape`` (built on first use)."""
    if shape not in _CACHE:
        _CACHE[shape] = Planner(shape)
    return _CACHE[shape]


def precheck(scenario, start: np.ndarray | None = None, soft_ranges: bool = False) -> str:
    """A readable reason why no plan can exist (the team cannot lift itself, or the state
    planned from (``start`` (nx,), else the scenario's start) or the goal violates a limit), or
    ``""``; with ``soft_ranges`` a ``start`` may lie past the swing ranges and the payload
    velocity limit. A scenario of the wrong sizes or types (made by ``replace()``, which skips
    validation) raises :class:`ValidationError` naming the field."""
    scenario.check_structure()
    lim, sys = scenario.limits, scenario.system
    reason = lift_shortfall(sys, lim)
    if reason:
        return f"limits.thrust_z_max_weight: {reason}"
    t_lb = time_lower_bound(scenario, start)
    if t_lb > MAX_FLIGHT_S:
        return (f"limits.payload_velocity_max: start to goal takes at least {t_lb:.3g} s at this velocity "
                f"limit, beyond any flight ({MAX_FLIGHT_S:g} s)")
    x0 = start_state(scenario, start)
    which_start = "start" if start is None else "initial_state"
    too_fast = np.any(np.abs(x0[sys.nq: sys.nq + 3]) > np.asarray(lim.payload_velocity_max) + START_VELOCITY_SLACK_MPS)
    if start is not None and too_fast and not soft_ranges:
        return "initial_state: the payload's velocity exceeds limits.payload_velocity_max"
    payload0, alpha0, beta0 = sys.unpack_q(x0[: sys.nq])
    ends = ((which_start, payload0, alpha0, beta0, False, soft_ranges and start is not None),
            ("goal", np.asarray(scenario.goal.payload), np.asarray(scenario.goal.alpha), np.asarray(scenario.goal.beta),
             True, False))
    for which, payload, alpha, beta, at_goal, outside_ranges in ends:
        problem = _end_problem(scenario, which, payload, alpha, beta, at_goal, outside_ranges)
        if problem:
            return problem
    return ""


def _end_problem(scenario, which: str, payload: np.ndarray, alpha: np.ndarray, beta: np.ndarray,
                 at_goal: bool, outside_ranges: bool = False) -> str:
    """Why the configuration (payload (3,), angles (n,)) an end of the plan is held at breaks a
    limit (swing ranges unless ``outside_ranges`` may be, UAV separation, clearance), or ``""``.
    At the goal the obstacles that move are left to the plan's own check (where they are at t_N
    depends on t_N)."""
    lim, sys = scenario.limits, scenario.system
    lo, hi = scenario.angle_bounds()
    angles = np.stack([alpha, beta], axis=1).reshape(-1)
    if not outside_ranges and (np.any(angles < lo - 1e-9) or np.any(angles > hi + 1e-9)):
        return f"{which} cable angles lie outside the swing ranges around the start angles"
    uav = uav_positions(np.asarray(payload, float), alpha, beta, np.asarray(sys.cable_length))
    for i in range(sys.n):
        for j in range(i + 1, sys.n):
            d = float(np.linalg.norm(uav[i] - uav[j]))
            if d < lim.uav_separation_min - 1e-9:
                return f"{which}: UAVs {i} and {j} are {d:.3f} m apart, below d_u = {lim.uav_separation_min} m"
    if scenario.obstacles:
        eta = cable_directions(alpha, beta)[None]
        dist = scenario.distance_engine().distances(np.asarray(payload)[None], eta)[0]
        if at_goal:
            dist[:, [k for k, o in enumerate(scenario.obstacles) if o.moving]] = np.inf
        i, k = (int(v) for v in np.unravel_index(np.argmin(dist), dist.shape))
        if dist[i, k] < lim.obstacle_clearance_min:
            where = "inside" if dist[i, k] < 0 else f"{dist[i, k]:.3f} m from"
            return (f"{which}: cable body {i} is {where} obstacle {k} "
                    f"(needs clearance >= d_s = {lim.obstacle_clearance_min} m)")
    return ""


def prepare_guess(scenario, nodes: int, initial_guess: Any, start: np.ndarray | None = None) -> dict[str, Any]:
    """The guess dict for ``initial_guess`` (None: the straight line from ``start``, a Plan, or a
    dict whose missing entries the straight line fills), resampled onto ``nodes`` intervals."""
    if initial_guess is None:
        return straight_line_guess(scenario, nodes, start)
    if isinstance(initial_guess, Plan):
        from slung.planner.guess import warm_start

        initial_guess = warm_start(initial_guess)
    if not isinstance(initial_guess, Mapping):
        raise ValidationError("initial_guess", f"must be None, a Plan or a dict, got {type(initial_guess).__name__}")
    guess = _check_guess_keys(scenario, initial_guess)
    missing = [k for k in ("t_final", "states", "controls") if k not in guess]
    if missing:
        base = straight_line_guess(scenario, nodes, start)
        guess.update({k: base[k] for k in missing})
    _check_guess_arrays(scenario, guess)
    if len(guess["controls"]) != nodes:
        guess = resample(guess, nodes)
    return guess


GUESS_KEYS = ("t_final", "states", "controls", "x", "lam_g", "lam_x", "kept_obstacles")


def _check_guess_keys(scenario, initial_guess: Mapping) -> dict[str, Any]:
    """A guess dict's keys known (:data:`GUESS_KEYS`), at least one of the trajectory's, and
    its solver vectors ``x`` / ``lam_g`` / ``lam_x`` (all three or none) finite 1-D arrays,
    ``kept_obstacles`` distinct obstacle indices."""
    for key in initial_guess:
        if key not in GUESS_KEYS:
            raise ValidationError(f"initial_guess.{key}" if isinstance(key, str) else "initial_guess",
                                  f"unknown entry {short_repr(key)}; a guess holds {', '.join(GUESS_KEYS)}")
    if not any(k in initial_guess for k in ("t_final", "states", "controls")):
        raise ValidationError("initial_guess", "holds none of t_final, states, controls (None plans from the "
                              "straight line)")
    guess = dict(initial_guess)
    vectors = [k for k in ("x", "lam_g", "lam_x") if guess.get(k) is not None]
    if vectors and len(vectors) != 3:
        raise ValidationError(f"initial_guess.{({'x', 'lam_g', 'lam_x'} - set(vectors)).pop()}",
                              "a primal-dual guess needs x, lam_g and lam_x together")
    for key in vectors:
        guess[key] = real_array(f"initial_guess.{key}", guess[key], (None,))
    if guess.get("kept_obstacles") is not None:
        kept = real_array("initial_guess.kept_obstacles", guess["kept_obstacles"], (None,))
        n = len(scenario.obstacles)
        if np.any(kept != np.round(kept)) or np.any(kept < 0) or np.any(kept >= n) or len(set(kept)) != len(kept):
            raise ValidationError("initial_guess.kept_obstacles", f"needs distinct obstacle indices in [0, {n})")
        guess["kept_obstacles"] = kept.astype(int)
    return guess


def _check_guess_arrays(scenario, guess: dict[str, Any]) -> None:
    """A guess's trajectory has the scenario's sizes (any number of intervals) and finite values."""
    sys = scenario.system
    t_final = check_number("initial_guess.t_final", guess["t_final"], low=0.0, low_open=True)
    states = real_array("initial_guess.states", guess["states"], finite=False)
    controls = real_array("initial_guess.controls", guess["controls"], finite=False)
    if states.ndim != 2 or states.shape[1] != sys.nx or controls.ndim != 2 or controls.shape[1] != sys.nu \
            or len(states) != len(controls) + 1 or len(controls) < 1:
        raise ValidationError("initial_guess", f"needs states (K+1, {sys.nx}) and controls (K, {sys.nu}), "
                              f"got {states.shape} and {controls.shape}")
    if not (t_final > 0 and np.isfinite(t_final) and np.all(np.isfinite(states)) and np.all(np.isfinite(controls))):
        raise ValidationError("initial_guess", "t_final must be > 0, and it, states and controls finite")


def choose_obstacles(scenario, guess: dict[str, Any], opts: dict[str, Any], collision: str) -> list[int]:
    """Obstacles in the NLP: the warm start's set if it has one, else those within
    ``prune_margin`` of the guess's cable cuboids (and, for the distance model, whose vertical
    extent overlaps the system's z-range along the guess, widened by the margin)."""
    if "kept_obstacles" in guess:
        return [int(k) for k in np.atleast_1d(guess["kept_obstacles"])]
    states = np.asarray(guess["states"])
    payload, alpha, beta = scenario.system.unpack_q(states[:, : scenario.system.nq])
    kept = col.reachable_obstacles(scenario, payload, alpha, beta, opts["prune_margin"])
    # where a moving obstacle will be depends on the plan's timing: always in the NLP
    kept = sorted(set(kept) | {k for k, o in enumerate(scenario.obstacles) if o.moving})
    if collision == "distance":
        from slung.model.system import cable_directions

        z = (payload[:, None, :] + np.asarray(scenario.system.cable_length)[:, None]
             * cable_directions(alpha, beta))[..., 2]
        margin = opts["prune_margin"] if opts["prune_margin"] is not None else 1.0
        z_lo, z_hi = min(payload[:, 2].min(), z.min()) - margin, max(payload[:, 2].max(), z.max()) + margin
        kept = [k for k in kept if _vertical_overlap(scenario.obstacles[k], z_lo, z_hi)]
    return kept


def _vertical_overlap(obstacle, z_lo: float, z_hi: float) -> bool:
    _, _, _, lo, hi = col.obstacle_cylinder(obstacle)
    return lo <= z_hi and hi >= z_lo


# ---- solve and wrap ---------------------------------------------------------------------------
def last_barrier(stats: Mapping[str, Any]) -> float:
    """IPOPT's barrier parameter at its last iterate (NaN when it recorded none): where a
    solve that was cut stopped, and so where one going on from its iterate starts."""
    mu = stats.get("iterations", {}).get("mu") or []
    return float(mu[-1]) if len(mu) else float("nan")


def planner_solve(planner: Planner, scenario, kept: list[int], guess: dict[str, Any],
                  opts: dict[str, Any], record: dict[str, Any], budget: TimeBudget,
                  prepare_time: float = 0.0) -> Plan:
    """Solve ``planner``'s NLP for ``scenario`` from ``guess``; never raises.

    With the dual model and ``node_prune_margin``, the pairs far from the guess are switched off
    and the solve repeated from its own solution while it brings any of them near
    (:func:`solve_rounds`); the statistics add up all rounds. ``budget`` bounds all rounds
    together; ``max_iter`` applies to each round."""
    t0 = time.perf_counter()
    nodes = planner.shape.nodes
    try:
        args, ipopt, warm = solve_inputs(planner, scenario, kept, guess, opts, initial_state(record))
        solved = solve_rounds(planner, scenario, kept, guess, opts, args, ipopt, budget)
    except Exception as exc:  # noqa: BLE001 - CasADi/IPOPT errors become a status
        return failed_plan(scenario, PlanStatus.ERROR, f"solver error: {exc}", nodes, record)
    w, g, stats = solved.out["x"], solved.out["g"], solved.rounds[-1]
    # measured against the bounds solved with: a switched-off pair's rows have none
    violation = float(max(np.max(solved.used["lbg"] - g, initial=0.0), np.max(g - solved.used["ubg"], initial=0.0)))
    status = map_status(stats.get("return_status", "unknown"))
    message = solve_message(status, stats.get("return_status", "unknown"), violation, kept, scenario)
    if solved.unresolved and status is PlanStatus.SOLVED:
        status, message = PlanStatus.TIME_LIMIT, (
            f"time limit reached with the plan within the clearance of {int(solved.unresolved)} switched-off "
            f"(node, obstacle, cuboid) pair(s) ({message})")
    built_now, planner.built_now = planner.built_now, False  # the first solve of a new build says so
    info = {
        "iterations": sum(int(r.get("iter_count", 0)) for r in solved.rounds),
        "solve_time_s": time.perf_counter() - t0 + prepare_time,
        "ipopt_time_s": sum(r["wall_s"] for r in solved.rounds),
        "prepare_time_s": prepare_time,
        "build_time_s": planner.build_time_s if built_now else 0.0,  # this call's build (0: the shape was built)
        "shape_build_time_s": planner.build_time_s,
        "built_now": built_now,
        "objective": float(solved.out["f"][0]),
        "constraint_violation": violation,
        "return_status": stats.get("return_status", "unknown"),
        "barrier": last_barrier(stats),
        "warm_start": bool(warm),
        "derivatives": "compiled" if planner.compiled else "virtual machine",
        "n_variables": planner.nw,
        "n_constraints": int(planner.g.numel()),
        "rounds": len(solved.rounds),
        "pairs_off": 0 if solved.off is None else int(solved.off.sum()),
    }
    multipliers = {"x": w, "lam_g": solved.out["lam_g"], "lam_x": solved.out["lam_x"],
                   "kept_obstacles": np.asarray(kept, int)}
    if planner.shape.soft_ranges:
        multipliers["range_slack"] = planner.layout.w.range_slack.view(w).copy()  # (N+1, 2): rad, m/s
    if planner.shape.collision == "dual" and planner.shape.n_obstacles:
        z = triples_of(planner, w)
        multipliers["obca_lambda"], multipliers["obca_mu"] = z[..., : planner.shape.rows], z[..., planner.shape.rows:]
    return assemble(planner, scenario, w, status, message, record, info, multipliers)


