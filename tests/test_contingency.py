"""The re-planner's safety layer (slung.closedloop.contingency): the dense check, the fallback, a cut
re-plan's flyable command, compute_slowdown and the push disturbance."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import slung
from slung.closedloop.contingency import GuardOptions, SafetyGuard, contingency_reference
from slung.control.reference import Reference
from slung.model.geometry import Cylinder
from slung.model.kinematics import uav_positions, uav_velocities


@pytest.fixture(scope="module")
def sim1_plan():
    plan = slung.plan(slung.Scenario.load("paper-sim1"))
    assert plan.success
    return plan


def _head_on(plan, speed: float, when: float):
    """The plan's world with a tall cylinder that meets the payload at ``when`` s, coming at it."""
    sc = plan.scenario
    x = plan.sample(np.array([when]))[0]
    direction = np.array([1.0, 0.0, 0.0])
    start = x[:3] + direction * speed * when
    crosser = Cylinder((float(start[0]), float(start[1])), 0.15, 8.0, velocity=(-speed, 0.0, 0.0))
    return sc.replace(obstacles=(*sc.obstacles, crosser))


def test_the_fallback_engages_when_the_obstacle_is_too_close_to_avoid(sim1_plan):
    """A plan whose next second meets an obstacle is not flown: the guard flies a contingency
    (brake or evade), counts the engagement, never a step on the unsafe plan; the contingency
    it picks is clearer than the plan."""
    world = _head_on(sim1_plan, 0.6, 1.5)
    guard = SafetyGuard(world, 0.02, GuardOptions(), known=True)
    reference = Reference.from_plan(sim1_plan, 0.02, 1.0)
    t = 0.8
    state = sim1_plan.sample(np.array([t]))[0]
    flown, origin = guard.step(t, world.obstacles_at(t), reference, 0.0, state, new_plan=False)
    assert flown is not reference and guard.engaged
    assert guard.counts["fallback_engagements"] == 1 and guard.counts["unsafe_plan_steps"] == 0
    assert guard.clearance(reference, 0.0, t) < 0.0
    assert guard.clearance(flown, origin, t) > guard.clearance(reference, 0.0, t)
    assert guard.engagements[0].kind in {"brake"} | {f"evade {a} deg" for a in range(0, 360, 45)}
    # the open loop's ablation only counts
    counting = SafetyGuard(world, 0.02, GuardOptions(), known=True, fallback=False)
    flown, _ = counting.step(t, world.obstacles_at(t), reference, 0.0, state, new_plan=False)
    assert flown is reference and counting.counts["unsafe_plan_steps"] == 1


def test_a_clear_plan_is_flown_and_a_safe_new_plan_ends_the_fallback(sim1_plan):
    sc = sim1_plan.scenario
    guard = SafetyGuard(sc, 0.02, GuardOptions(), known=True)
    reference = Reference.from_plan(sim1_plan, 0.02, 1.0)
    state = sim1_plan.states[0]
    assert guard.step(0.0, sc.obstacles, reference, 0.0, state, False)[0] is reference
    guard.contingency = (contingency_reference(sc.system, state, 0.02, 1.5, None, 3.0), 0.0, "brake")
    guard.engagements.append(slung.closedloop.contingency.Engagement(0.0, -1.0, "brake"))
    assert guard.step(0.02, sc.obstacles, reference, 0.0, state, False)[0] is not reference  # kept
    assert guard.step(0.04, sc.obstacles, reference, 0.0, state, True)[0] is reference  # a new clear plan
    assert not guard.engaged and guard.engagements[0].until == pytest.approx(0.04)


def test_the_brake_stops_the_payload(sim1_plan):
    sys = sim1_plan.scenario.system
    state = sim1_plan.sample(np.array([0.5 * sim1_plan.t_final]))[0]
    ref = contingency_reference(sys, state, 0.02, 1.5, None, 3.0)
    speed = np.linalg.norm(ref.states[:, sys.nq: sys.nq + 3], axis=1)
    assert speed[0] == pytest.approx(np.linalg.norm(state[sys.nq: sys.nq + 3]))
    assert speed[-1] < 1e-6 and np.all(np.diff(speed) <= 1e-9)
    assert np.all(np.isfinite(ref.thrust))


def test_an_evasion_comes_to_rest_at_its_target(sim1_plan):
    """An evasion 1.5 m sideways from the team in full flight ends at its target, at rest
    (exactly: a held team's re-plan starts where and when it holds still), well before the
    contingency's 6 s are out, and stays there."""
    from slung.closedloop.replanning import resting_from

    sys = sim1_plan.scenario.system
    state = sim1_plan.sample(np.array([0.5 * sim1_plan.t_final]))[0]
    v = state[sys.nq: sys.nq + 3]
    assert np.linalg.norm(v) > 0.3
    across = np.array([-v[1], v[0], 0.0]) / np.linalg.norm(v[:2])
    target = state[:3] + 1.5 * across
    ref = contingency_reference(sys, state, 0.02, 1.5, target, 6.0)
    rest = resting_from(ref, 0.0)
    assert rest < 4.0
    still = ref.states[int(round(rest / 0.02)):]
    np.testing.assert_allclose(still[:, :3], np.broadcast_to(target, (len(still), 3)), atol=1e-12)
    assert np.all(still[:, sys.nq:] == 0.0)


def test_a_cut_replan_yields_a_flyable_command(sim1_plan):
    """A re-plan its time limit cuts leaves a finite command every step (the plan in force, its
    iterate when it is nearly feasible and clear, or a contingency), and hands its iterate on."""
    options = slung.ReplanOptions(time_limit=1e-4, delay=0.0)
    replanner = slung.Replanner(sim1_plan.scenario, sim1_plan, 0.02, options)
    sys = sim1_plan.scenario.system
    lengths = np.asarray(sys.cable_length)
    for k in range(1, 16):
        t = 0.02 * k
        x = replanner.plan.sample(np.array([t - replanner.origin]))[0]
        p, a, b = sys.unpack_q(x[: sys.nq])
        v, ad, bd = sys.unpack_q(x[sys.nq:])
        force = replanner.thrust(t, p, v, uav_positions(p, a, b, lengths), uav_velocities(v, a, b, ad, bd, lengths))
        assert force.shape == (sys.n, 3) and np.all(np.isfinite(force))
    assert replanner.log and all(r.status == "time_limit" for r in replanner.log)
    assert replanner._unfinished is not None  # the next re-plan continues from the cut one
    assert replanner.safety["unsafe_plan_steps"] == 0


def test_compute_slowdown_and_clock_are_checked():
    assert slung.ReplanOptions(compute_slowdown=2).compute_slowdown == 2
    for bad in (0, -1.0, float("nan"), True):
        with pytest.raises(slung.ValidationError, match="compute_slowdown"):
            slung.ReplanOptions(compute_slowdown=bad)
    with pytest.raises(slung.ValidationError, match="clock"):
        slung.ReplanOptions(clock="gpu")
    with pytest.raises(slung.ValidationError, match="guard"):
        slung.ReplanOptions(guard={"horizon": 0})


def test_compute_slowdown_multiplies_the_measured_delay(sim1_plan):
    """A re-plan's logged wall time (its delay) is its measured time x compute_slowdown; the next
    re-plan waits for it (one solver)."""
    sys = sim1_plan.scenario.system
    lengths = np.asarray(sys.cable_length)
    x = sim1_plan.sample(np.array([0.1]))[0]
    p, a, b = sys.unpack_q(x[: sys.nq])
    v, ad, bd = sys.unpack_q(x[sys.nq:])
    walls = {}
    for factor in (1.0, 1.0, 50.0):  # the first builds what the others find built
        # a limit that leaves the slowed re-plan (50 s / 50 = 1 s) the same work as the others
        replanner = slung.Replanner(sim1_plan.scenario, sim1_plan, 0.02,
                                    slung.ReplanOptions(compute_slowdown=factor, time_limit=50.0, clock="cpu"))
        replanner.thrust(0.1, p, v, uav_positions(p, a, b, lengths), uav_velocities(v, a, b, ad, bd, lengths))
        r = replanner.log[0]
        walls[factor] = r.wall_s
        assert replanner._next_replan >= 0.1 + r.wall_s - 1e-9
    assert walls[50.0] > 5.0 * walls[1.0]


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_a_push_kicks_the_pushed_body_once(sim1_plan, backend):
    import gymnasium

    import slung.envs  # noqa: F401
    from slung.envs import DISTURBANCES, PUSH

    speeds, at = {}, 4.0
    for name, opts in (("push", {**PUSH, "push_body": "payload", "push_impulse": 0.2}), ("calm", dict(DISTURBANCES))):
        env = gymnasium.make("slung/Track-v0", scenario=sim1_plan.scenario, plan=sim1_plan, backend=backend,
                             action="setpoint", **opts)
        env.reset(seed=5)
        core = env.unwrapped.episodes.core
        if name == "push":
            at = float(core.disturbances.push_at[0])
            assert 2.0 <= at <= 5.0
        else:
            assert np.isinf(core.disturbances.push_at[0])
        trace = []
        for _ in range(int(round((at + 0.5) / 0.02))):
            env.step(env.unwrapped.expert_action())
            trace.append(core.snapshot.payload_vel[0].copy())
        speeds[name] = np.array(trace)
        env.close()
    before = int(2.0 / 0.02) - 2  # no push before push_time_min: the same flight
    assert np.allclose(speeds["calm"][:before], speeds["push"][:before], atol=1e-9)
    kick = np.linalg.norm(speeds["push"][-1] - speeds["calm"][-1])
    assert kick > 0.05


def _crossing_the_line(plan, speed: float, fraction: float, when: float):
    """The plan's world with one tall cylinder (and nothing else) crossing the straight
    start-goal line at ``fraction`` of the way at ``when`` s, square to it."""
    sc = plan.scenario
    a, b = np.asarray(sc.start.payload[:2]), np.asarray(sc.goal.payload[:2])
    along = (b - a) / np.linalg.norm(b - a)
    across = np.array([-along[1], along[0]])
    centre = a + fraction * (b - a) - across * speed * when
    crosser = Cylinder((float(centre[0]), float(centre[1])), 0.15, 8.0,
                       velocity=(float(across[0] * speed), float(across[1] * speed), 0.0))
    return sc.replace(obstacles=(crosser,))


@pytest.fixture(scope="module")
def ambushed(sim1_plan):
    """(world, first plan): paper-sim1 with a crosser over the straight line at half way at 3 s,
    and the plan made in the world that believes it standing."""
    from slung.families import believed_world

    world = _crossing_the_line(sim1_plan, 0.5, 0.5, 3.0)
    first = slung.plan(believed_world(world, 0.0), search="straight")
    assert first.success
    return world, first


def test_the_wait_then_go_guess_waits_for_a_crosser_to_pass(sim1_plan):
    """From a held state the guess holds until the straight line is clear of the crosser as it
    moves, then flies it: its first node is the start, its path keeps the clearance asked
    for at every node, and it waits only when the straight line would meet the crosser."""
    from slung.closedloop.clearance import BodyCheck, ObstacleTrack
    from slung.closedloop.contingency import wait_then_go_guess
    from slung.planner.guess import straight_line_guess

    start = np.concatenate([sim1_plan.scenario.start.q(), np.zeros(sim1_plan.scenario.system.nq)])
    nq, nodes = sim1_plan.scenario.system.nq, sim1_plan.nodes
    t_go = straight_line_guess(sim1_plan.scenario, nodes, start)["t_final"]
    world = _crossing_the_line(sim1_plan, 0.5, 0.5, 0.5 * t_go)
    guess, wait = wait_then_go_guess(world, nodes, start, 0.3)
    assert wait > 0.0 and guess["t_final"] == pytest.approx(wait + t_go)
    assert guess["states"].shape == (nodes + 1, 2 * nq) and guess["controls"].shape == (nodes, 3 * world.system.n)
    np.testing.assert_allclose(guess["states"][0], start)
    np.testing.assert_allclose(guess["states"][-1, :nq], world.goal.q())
    track = ObstacleTrack(world.obstacles, np.array([o.velocity for o in world.obstacles]), known=True)
    check = BodyCheck(world.system, world.body, world.obstacles)
    times = np.linspace(0.0, guess["t_final"], nodes + 1)
    assert check(track, times, guess["states"][:, :nq]).min() >= 0.3 - 0.05
    # the straight line flown at once would meet it
    straight = straight_line_guess(world, nodes, start)
    times = np.linspace(0.0, straight["t_final"], nodes + 1)
    assert check(track, times, straight["states"][:, :nq]).min() < 0.3
    # a crosser that has passed already: no wait, the straight line itself
    gone, wait = wait_then_go_guess(_crossing_the_line(sim1_plan, 0.5, 0.5, -6.0), nodes, start, 0.3)
    assert wait == 0.0
    np.testing.assert_allclose(gone["states"], straight["states"])


def test_the_wait_then_follow_guess_joins_the_plan_and_ends_on_it(sim1_plan):
    """With a plan to follow the guess holds, then flies the rest of that plan from its point
    nearest the team, the team's offset blended out: it starts at the start, ends at the plan's
    end, lies on the plan once the blend is over, and waits for a crosser on the plan's path."""
    from slung.closedloop.contingency import JOIN_SHARE, wait_then_go_guess
    from slung.planner.shift import nearest_time

    sc, nodes = sim1_plan.scenario, sim1_plan.nodes
    nq = sc.system.nq
    held = sim1_plan.sample(np.array([0.3 * sim1_plan.t_final]))[0]
    held[:2] += 0.4  # evaded off the plan's path
    held[nq:] = 0.0
    t0 = nearest_time(sim1_plan, held[:3])
    rest = sim1_plan.t_final - t0
    guess, wait = wait_then_go_guess(sc, nodes, held, 0.3, along=sim1_plan)
    assert wait == 0.0 and guess["t_final"] == pytest.approx(rest)
    np.testing.assert_allclose(guess["states"][0], held)
    np.testing.assert_allclose(guess["states"][-1, :nq], sim1_plan.states[-1, :nq], atol=1e-9)
    tau = np.linspace(0.0, guess["t_final"], nodes + 1)
    joined = tau > JOIN_SHARE * rest + 1e-9
    on_plan = np.asarray(sim1_plan.sample(t0 + tau[joined]))
    np.testing.assert_allclose(guess["states"][joined], on_plan, atol=1e-9)
    # a crosser on the plan's path where the team would meet it: the guess waits for it
    p = sim1_plan.sample(np.array([t0 + 0.5 * rest]))[0]
    v = p[nq:nq + 2] / np.linalg.norm(p[nq:nq + 2])
    across = np.array([-v[1], v[0]])
    centre = p[:2] - across * 0.5 * 0.5 * rest
    crosser = Cylinder((float(centre[0]), float(centre[1])), 0.15, 8.0,
                       velocity=(float(across[0] * 0.5), float(across[1] * 0.5), 0.0))
    crossed = sc.replace(obstacles=sc.obstacles + (crosser,))
    guess, wait = wait_then_go_guess(crossed, nodes, held, 0.3, along=sim1_plan)
    assert wait > 0.0 and guess["t_final"] == pytest.approx(wait + rest)
    assert np.allclose(guess["states"][_in_wait(guess, wait), nq:], 0.0)


def _in_wait(guess, wait: float) -> np.ndarray:
    """The nodes of ``guess`` that lie in its wait."""
    tau = np.linspace(0.0, guess["t_final"], len(guess["states"]))
    return tau < wait


def _held_then_measured(replanner, contingency: Reference, since: float, t: float, state: np.ndarray) -> None:
    """The fallback flying ``contingency`` since ``since`` s, then one control step at ``t`` with
    the team measured at ``state`` (nx,), a re-plan due."""
    sys = replanner.scenario.system
    replanner._guard.contingency = (contingency, since, "brake")
    replanner._guard.engagements.append(slung.closedloop.contingency.Engagement(since, -1.0, "brake"))
    replanner._next_replan = t
    p, a, b = sys.unpack_q(state[: sys.nq])
    v, ad, bd = sys.unpack_q(state[sys.nq:])
    lengths = np.asarray(sys.cable_length)
    replanner.thrust(t, p, v, uav_positions(p, a, b, lengths), uav_velocities(v, a, b, ad, bd, lengths),
                     replanner.scenario.obstacles_at(t))


@pytest.fixture
def solved_with(monkeypatch) -> list[dict]:
    """The IPOPT options of every re-plan solved while the test runs, in order."""
    from slung.closedloop import replanning

    seen: list[dict] = []
    solve = replanning.solve_replan
    monkeypatch.setattr(replanning, "solve_replan",
                        lambda problem, options, ipopt, *a: seen.append(ipopt) or solve(problem, options, ipopt, *a))
    return seen


@pytest.mark.parametrize("fresh", [True, False])
def test_a_held_team_replans_from_where_the_contingency_puts_it(ambushed, fresh, solved_with):
    """While the fallback flies, re-plans go on after the plan in force's clock has run out
    (min_remaining counts a plan that is flown); with ``fresh_guess`` each starts from the
    wait-then-go guess out of the contingency's state one delay ahead, and its plan's clock
    starts there, taking effect no earlier, its barrier from FRESH_GUESS_IPOPT's start; without
    it, from the plan in force shifted to where along it the team is held, the re-plans' IPOPT
    options unchanged."""
    from slung.closedloop.replanning import FRESH_GUESS_IPOPT, REPLAN_IPOPT, WAIT_CLEARANCE

    world, first = ambushed
    options = slung.ReplanOptions(delay=0.3, fallback_time_limit=0.3, fresh_guess=fresh, obstacles="known")
    replanner = slung.Replanner(world, first, 0.02, options)
    sys = world.system
    t = first.t_final + 1.0  # the first plan's clock has run out
    state = first.sample(np.array([0.3 * first.t_final]))[0]
    brake = contingency_reference(sys, state, 0.02, 1.5, None, 3.0)
    _held_then_measured(replanner, brake, t - 0.5, t, state)
    assert len(replanner.log) == 1
    problem = replanner.log[0].problem
    assert solved_with[-1]["mu_init"] == (FRESH_GUESS_IPOPT if fresh else REPLAN_IPOPT)["mu_init"]
    assert FRESH_GUESS_IPOPT["mu_init"] != REPLAN_IPOPT["mu_init"]
    if not fresh:  # the shifted plan, from where along it the team is held (not t - its origin)
        from slung.planner.shift import nearest_time

        assert problem.guess is None
        assert problem.shift == nearest_time(problem.warm_from, problem.start[:3]) < 0.5 * first.t_final
        return
    ahead = brake.states[brake.index(int(round((t + 0.3 - (t - 0.5)) / 0.02)))]
    np.testing.assert_allclose(problem.start[:3], ahead[:3], atol=1e-9)
    assert problem.guess is not None and problem.guess["t_final"] > 0
    np.testing.assert_allclose(problem.guess["states"][0], problem.start)
    assert WAIT_CLEARANCE > 0
    if replanner._pending is not None:
        _, origin, effective = replanner._pending
        assert origin == pytest.approx(t + 0.3) and effective >= origin - 1e-9


def _held_at_half_a_second(ambushed):
    """(a re-planner of the ambushed world with 1 s held re-plans and measured delays, its
    options, the first plan's state at 0.5 s): a team about to be held there."""
    world, first = ambushed
    options = slung.ReplanOptions(fallback_time_limit=1.0, obstacles="known")  # delay: measured
    return slung.Replanner(world, first, 0.02, options), options, first.sample(np.array([0.5]))[0]


def test_a_held_team_at_rest_takes_its_plan_as_soon_as_it_is_solved(ambushed):
    """A team the fallback holds still does not wait out the fallback's time limit: its re-plan
    starts from the held state, one re-plan's compute ahead (the last one's, at first the time
    limit), and its plan's clock starts when it takes effect, the team still at rest there."""
    from slung.closedloop.replanning import resting_from

    replanner, options, state = _held_at_half_a_second(ambushed)
    sys = replanner.scenario.system
    t = 2.0
    brake = contingency_reference(sys, state, 0.02, 1.5, None, 3.0)
    rest = resting_from(brake, t - 2.5)
    assert t - 2.5 < rest < t  # braked to a stop before t
    assert np.allclose(brake.states[brake.index(int(round((rest - (t - 2.5)) / 0.02))), sys.nq:], 0.0)
    _held_then_measured(replanner, brake, t - 2.5, t, state)
    record = replanner.log[0]
    np.testing.assert_allclose(record.problem.start[:3], brake.states[-1, :3], atol=1e-9)
    if replanner._pending is not None:
        _, origin, effective = replanner._pending
        assert origin == effective == pytest.approx(t + max(record.wall_s, options.time_limit))
        assert effective < t + options.fallback_time_limit or record.wall_s >= options.fallback_time_limit


def test_a_held_team_still_moving_is_planned_from_where_it_comes_to_rest(ambushed):
    """An evasion that comes to rest later than the held re-plan's time limit: the re-plan starts
    from the state the evasion rests in, and its plan (if any) starts when the team rests there."""
    from slung.closedloop.replanning import resting_from

    replanner, options, state = _held_at_half_a_second(ambushed)
    sys = replanner.scenario.system
    t = 2.0
    v = state[sys.nq: sys.nq + 3]
    target = state[:3] + 1.5 * np.array([-v[1], v[0], 0.0]) / np.linalg.norm(v[:2])
    evade = contingency_reference(sys, state, 0.02, 1.5, target, 6.0)
    rest = resting_from(evade, t - 0.1)
    assert rest > t + options.fallback_time_limit
    _held_then_measured(replanner, evade, t - 0.1, t, state)
    record = replanner.log[0]
    np.testing.assert_allclose(record.problem.start[:3], target, atol=1e-9)
    assert replanner._next_replan == pytest.approx(t + record.wall_s) or replanner._pending is not None
    if replanner._pending is not None:
        _, origin, effective = replanner._pending
        assert origin == effective == pytest.approx(rest)


def test_a_held_replan_goes_on_from_the_last_cut_one(ambushed, solved_with):
    """A team held still whose re-plan was cut: the next held re-plan is warm-started from that
    re-plan's last iterate (no fresh guess), shifted by the time passed, no further than its
    wait, and from the barrier parameter the cut one stopped at (never below the re-plans'
    own start); with ``resume=False`` it starts from a fresh guess again."""
    from slung.closedloop import replanning
    from slung.planner.shift import departure_time

    world, first = ambushed
    for resume in (True, False):
        options = slung.ReplanOptions(fallback_time_limit=1e-3, obstacles="known", fly_iterates=False,
                                      delay=0.2, resume=resume)
        replanner = slung.Replanner(world, first, 0.02, options)
        state = first.sample(np.array([0.5]))[0]
        brake = contingency_reference(world.system, state, 0.02, 1.5, None, 3.0)
        _held_then_measured(replanner, brake, -0.5, 2.0, state)
        cut = replanner.log[0]
        assert cut.status == "time_limit" and replanner._pending is None
        _held_then_measured(replanner, brake, -0.5, 3.0, state)
        again = replanner.log[1].problem
        if not resume:
            assert again.guess is not None
            continue
        assert again.guess is None and again.warm_from is cut.plan
        np.testing.assert_allclose(again.start, cut.problem.start)
        assert again.shift == pytest.approx(min(1.0, departure_time(cut.plan, again.start[:3])))
        # cut before IPOPT started: no barrier recorded, the re-plans' own start
        assert math.isnan(cut.plan.stats["barrier"])
        assert solved_with[-1]["mu_init"] == replanning.REPLAN_IPOPT["mu_init"]
        # a cut one's barrier is where the next starts, never below the re-plans' own start
        for barrier, expected in ((3e-4, 3e-4), (1e-8, replanning.REPLAN_IPOPT["mu_init"])):
            cut.plan.stats["barrier"] = barrier
            assert replanner._ipopt_for(again)["mu_init"] == pytest.approx(expected)
        assert replanner._ipopt_for(dataclasses.replace(again, warm_from=first))["mu_init"] == \
            replanning.REPLAN_IPOPT["mu_init"]  # a solved plan: nothing to go on with
        assert math.isfinite(first.stats["barrier"]) and first.stats["barrier"] > 0


def test_the_replans_tension_margin_stays_under_the_hover_tensions():
    """A plan ends hovering at the goal: a tension margin over the hover tensions there makes
    every re-plan infeasible (ambush-3uav test 2 hovers a cable at 0.36 N, T_min 0.2 N), so the
    re-planner's default margin is cut down to them, and only there."""
    from slung.closedloop.replanning import (
        REPLAN_PLANNER_OPTIONS,
        TENSION_SLACK,
        endpoint_tensions,
        feasible_tension_margin,
    )
    from slung.families import Suite

    default = REPLAN_PLANNER_OPTIONS["tension_margin"]
    tight = Suite.load("ambush-3uav").scenario("test", 2)
    hover = endpoint_tensions(tight)
    assert hover.shape == (2, tight.system.n) and hover.min() < tight.limits.tension_min + default
    margin = feasible_tension_margin(tight, default)
    assert 0.0 < margin < default
    assert margin == pytest.approx(hover.min() - tight.limits.tension_min - TENSION_SLACK)
    roomy = slung.Scenario.load("paper-sim2")
    assert feasible_tension_margin(roomy, default) == default


def test_a_crosser_from_behind_is_evaded_across_its_path_not_along_it(sim1_plan):
    """A cylinder coming up behind the team at about its pace: the contingency flown stays
    clear of it over the whole comparison (6 s by default), and it is not the evasion straight
    along the cylinder's heading (which it would catch up with where it holds)."""
    sc = sim1_plan.scenario
    t = 0.5 * sim1_plan.t_final
    state = sim1_plan.sample(np.array([t]))[0]
    nq = sc.system.nq
    heading = state[nq: nq + 2] / np.linalg.norm(state[nq: nq + 2])
    behind = state[:2] - 2.6 * heading
    crosser = Cylinder((float(behind[0]), float(behind[1])), 0.15, 8.0,
                       velocity=(float(0.55 * heading[0]), float(0.55 * heading[1]), 0.0))
    world = sc.replace(obstacles=(crosser,))
    guard = SafetyGuard(world, 0.02, GuardOptions(), known=True)
    guard.track.observe(t, world.obstacles_at(t))
    reference, origin, kind = guard.best_contingency(t, state)
    assert GuardOptions().contingency_horizon >= 6.0
    assert guard.clearance(reference, origin, t, GuardOptions().contingency_horizon) > 0.0
    if kind.startswith("evade"):
        angle = np.radians(float(kind.split()[1]))
        along = float(np.dot([np.cos(angle), np.sin(angle)], heading))
        assert along < 0.9, kind  # not the heading straight along the crosser's


@pytest.mark.parametrize("brake_clearance", [0.1, None])
def test_the_brake_is_flown_when_it_keeps_room_enough(sim1_plan, brake_clearance):
    """A crosser closing in slowly from the side: braking keeps well over the margin from it,
    an evasion away from it more. By default the brake is flown (an evasion costs the way out
    and back); with ``brake_clearance=None`` the clearest contingency, an evasion."""
    sc = sim1_plan.scenario
    t = 0.5 * sim1_plan.t_final
    state = sim1_plan.sample(np.array([t]))[0]
    nq = sc.system.nq
    heading = state[nq: nq + 2] / np.linalg.norm(state[nq: nq + 2])
    side = np.array([-heading[1], heading[0]])
    centre = state[:2] + 3.0 * side
    crosser = Cylinder((float(centre[0]), float(centre[1])), 0.15, 8.0,
                       velocity=(float(-0.1 * side[0]), float(-0.1 * side[1]), 0.0))
    world = sc.replace(obstacles=(crosser,))
    guard = SafetyGuard(world, 0.02, GuardOptions(brake_clearance=brake_clearance), known=True)
    guard.track.observe(t, world.obstacles_at(t))
    reference, origin, kind = guard.best_contingency(t, state)
    horizon = GuardOptions().contingency_horizon
    brake = contingency_reference(sc.system, state, 0.02, GuardOptions().decel, None, horizon)
    assert guard.clearance(brake, t, t, horizon) >= guard.margin + 0.1
    if brake_clearance is None:
        assert kind.startswith("evade")
        assert guard.clearance(reference, origin, t, horizon) > guard.clearance(brake, t, t, horizon) + 0.05
    else:
        assert kind == "brake"


def test_a_plan_verify_passes_never_trips_the_guard_by_default():
    """The guard's default margin is what verify asks of a plan (obstacle_clearance_min less
    verify's 5 mm): a verified plan among obstacles, flown as planned, meets no obstacle."""
    from slung.verification import TOLERANCES

    sc = slung.Scenario.load("paper-sim2")
    plan = slung.plan(sc)
    assert plan.success and slung.verify(plan).ok
    guard = SafetyGuard(sc, 0.02, GuardOptions(), known=True)
    assert guard.margin == pytest.approx(sc.limits.obstacle_clearance_min - TOLERANCES["distance_m"])
    reference = Reference.from_plan(plan, 0.02, 1.0)
    clear = guard.clearance(reference, 0.0, 0.0, horizon=plan.t_final)
    assert guard.margin <= clear < guard.margin + 0.2  # it passes, and it is the plan's tight spot


@pytest.mark.parametrize("most", [4, 0])
def test_the_replans_hold_every_obstacle_a_detour_may_reach(ambushed, monkeypatch, most):
    """In a moving world the first plan is made again with the standing obstacles within
    REPLAN_REACH of its path in its NLP (a re-plan that meets one later would wait for a new
    problem shape to be built in flight), but not those beyond, nor more than REPLAN_REACH_MAX."""
    import slung.closedloop.replanning as replanning
    from slung.closedloop.replanning import REPLAN_REACH

    monkeypatch.setattr(replanning, "REPLAN_REACH_MAX", most)

    world, first = ambushed
    a, b = np.asarray(world.start.payload[:2]), np.asarray(world.goal.payload[:2])
    along = (b - a) / np.linalg.norm(b - a)
    across = np.array([-along[1], along[0]])
    # 1.7 m from the first plan's cable cuboids (its path bends towards +across), and 5.7 m
    beside, far = a + 0.5 * (b - a) + 4.0 * across, a + 0.5 * (b - a) + (REPLAN_REACH + 5.5) * across
    standing = tuple(Cylinder((float(p[0]), float(p[1])), 0.15, 8.0) for p in (beside, far))
    world2, believed = world.replace(obstacles=world.obstacles + standing), first.scenario
    first2 = slung.plan(believed.replace(obstacles=believed.obstacles + standing), search="straight")
    assert first2.success and 1 not in set(np.atleast_1d(first2.multipliers["kept_obstacles"]))  # pruned
    replanner = slung.Replanner(world2, first2, 0.02, slung.ReplanOptions(obstacles="known"))
    kept = {int(k) for k in np.atleast_1d(replanner.plan.multipliers["kept_obstacles"])}
    assert kept == ({0, 1} if most else {0})
