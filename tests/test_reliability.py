"""The hostile-but-legitimate probes of the closed loop, one case each: the re-planner's input boundary, planner arguments,
paths and sizes, plan files, caches and jobs. Every one must end in a :class:`slung.SlungError`
naming the field (the caches: refused and rebuilt), never another exception, a hang or an
allocation above the caps."""

from __future__ import annotations

import os
import signal
from contextlib import contextmanager

import numpy as np
import pytest

import slung
from slung.errors import SlungError, ValidationError
from slung.model.kinematics import uav_positions
from slung.scenario import Scenario

SIM1 = Scenario.load("paper-sim1")
SIM2 = Scenario.load("paper-sim2")


@pytest.fixture(scope="module")
def sim2_plan():
    plan = slung.plan(SIM2)
    assert plan.success
    return plan


@pytest.fixture(scope="module")
def sim1_plan():
    plan = slung.plan(SIM1)
    assert plan.success
    return plan


@pytest.fixture(scope="module")
def replanner(sim2_plan):
    return slung.Replanner(SIM2, sim2_plan, 0.02, slung.ReplanOptions(replan=False))


@contextmanager
def _bounded(seconds: int = 20):
    """Fail instead of hanging (SIGALRM)."""
    def _alarm(signum, frame):
        raise TimeoutError(f"no answer in {seconds} s")

    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _refused(call, field: str) -> ValidationError | SlungError:
    with _bounded():
        with pytest.raises(SlungError) as info:
            call()
    if field:
        assert isinstance(info.value, ValidationError), info.value
        assert field in info.value.field, (info.value.field, str(info.value))
    assert "\n" not in str(info.value).strip()
    return info.value


def _rest_measurement(plan):
    sys = plan.scenario.system
    p, a, b = sys.unpack_q(plan.states[0][: sys.nq])
    uav = uav_positions(p, a, b, np.asarray(sys.cable_length))
    return p, np.zeros(3), uav, np.zeros_like(uav)


# ---- the re-planner -------------------------------------------------------------------------
@pytest.mark.parametrize(("kwargs", "field"), [
    ({"dt": "a"}, "dt"), ({"dt": None}, "dt"), ({"dt": 1e9}, "dt"), ({"dt": 0.0}, "dt"),
    ({"dt": float("nan")}, "dt"), ({"dt": True}, "dt"), ({"dt": 2.2e-309}, "dt"), ({"dt": 1e-9}, "dt"),
    ({"plan": None}, "plan"), ({"plan": "x.npz"}, "plan"), ({"scenario": None}, "scenario"),
    ({"hold": -1.0}, "hold"), ({"hold": float("inf")}, "hold"), ({"gains": 5}, "gains"),
    ({"options": 5}, "options"), ({"options": {"bogus": 1}}, "options.bogus"),
    ({"options": {"period": -1}}, "options.period"),
])
def test_replanner_arguments_are_checked(sim2_plan, kwargs, field):
    args = {"scenario": SIM2, "plan": sim2_plan, "dt": 0.02, **kwargs}
    _refused(lambda: slung.Replanner(**args), field)


@pytest.mark.parametrize(("dt", "hold", "field"), [(2.2e-309, 5.0, "dt"), (1e-9, 5.0, "dt"), (0.02, float("inf"), "hold")])
def test_a_reference_of_endless_steps_is_refused(sim2_plan, dt, hold, field):
    """A subnormal period (or an endless hold) would tabulate infinitely many steps."""
    from slung.control.reference import Reference
    _refused(lambda: Reference.from_plan(sim2_plan, dt, hold), field)


def test_a_time_far_past_the_plan_holds_its_end(sim2_plan):
    """Step indices beyond int64 (or unsigned ones past 2^63) are the table's last, not an
    overflow or a wrapped negative index; a thrust so far past the plan is finite."""
    from slung.control.reference import Reference

    ref = Reference.from_plan(sim2_plan, 0.02, 1.0)
    for k in (2**64, np.array([2**63], dtype=np.uint64), np.array([2**63]), 1e300):
        assert np.all(ref.index(k) == ref.steps)
    assert ref.index(-5) == 0 and ref.index(np.array([3])) == 3
    replanner = slung.Replanner(SIM2, sim2_plan, 0.02, slung.ReplanOptions(replan=False))
    zeros = np.zeros((sim2_plan.scenario.system.n, 3))
    assert np.all(np.isfinite(replanner.thrust(368_934_881_474_191_009, np.zeros(3), np.zeros(3), zeros, zeros)))


def test_replanner_takes_its_options_as_a_dict(sim2_plan):
    replanner = slung.Replanner(SIM2, sim2_plan, 0.02, options={"period": 0.1, "replan": False})
    assert replanner.options.period == 0.1 and replanner.options.replan is False


def test_a_plan_for_another_team_is_refused(sim1_plan):
    _refused(lambda: slung.Replanner(SIM2, sim1_plan, 0.02), "plan")


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"ipopt": []}, "ipopt"), ({"planner_options": 5}, "planner_options"),
    ({"ipopt": {"bogus_opt": 1}}, "ipopt.bogus_opt"), ({"ipopt": {"max_iter": "x"}}, "ipopt.max_iter"),
    ({"ipopt": {"tol": float("nan")}}, "ipopt.tol"), ({"ipopt": {"mu_strategy": "fast"}}, "ipopt.mu_strategy"),
    ({"planner_options": {"steps": 0}}, "planner_options.steps"),
])
def test_replan_options_are_checked(kwargs, field):
    _refused(lambda: slung.ReplanOptions(**kwargs), field)


@pytest.mark.parametrize(("change", "field"), [
    (lambda m: (np.zeros(2), *m[1:]), "payload"),
    (lambda m: (m[0], m[1], np.zeros((2, 3)), m[3]), "uav"),
    (lambda m: (m[0], m[1], m[2], np.zeros((3, 2))), "uav_vel"),
    (lambda m: ("a", *m[1:]), "payload"),
    (lambda m: (m[0], np.array([1j, 0, 0]), *m[2:]), "payload_vel"),
])
def test_thrust_measurements_are_checked(replanner, change, field):
    replanner.reset()
    m = change(_rest_measurement(replanner.plan))
    _refused(lambda: replanner.thrust(0.0, *m), field)


@pytest.mark.parametrize("t", [float("nan"), "a", -5.0, float("inf"), None, True])
def test_thrust_time_is_checked(replanner, t):
    replanner.reset()
    _refused(lambda: replanner.thrust(t, *_rest_measurement(replanner.plan)), "t")


def test_thrust_time_must_not_run_backwards(replanner):
    replanner.reset()
    m = _rest_measurement(replanner.plan)
    replanner.thrust(0.1, *m)
    _refused(lambda: replanner.thrust(0.05, *m), "t")
    replanner.thrust(0.1, *m)  # the same time again is fine


# ---- planner arguments ----------------------------------------------------------------------
@pytest.mark.parametrize(("kwargs", "field"), [
    ({"seed": "a"}, "seed"), ({"seed": -1}, "seed"), ({"seed": 1.5}, "seed"),
    ({"restarts": 1e9}, "restarts"), ({"restarts": 10**9}, "restarts"), ({"restarts": -1}, "restarts"),
    ({"nodes": 10**7}, "nodes"), ({"nodes": 2.0}, "nodes"),
    ({"options": {"ipopt": {"tol": float("nan")}}}, "options.ipopt.tol"),
    ({"options": {"ipopt": {"bogus_opt": 1}}}, "options.ipopt.bogus_opt"),
    ({"options": {"ipopt": {"max_iter": "x"}}}, "options.ipopt.max_iter"),
    ({"options": {"ipopt": {"max_iter": -3}}}, "options.ipopt.max_iter"),
    ({"options": {"ipopt": {"linear_solver": "ma99"}}}, "options.ipopt.linear_solver"),
    ({"options": {"ipopt": {3: 1}}}, "options.ipopt"),
    ({"initial_guess": {}}, "initial_guess"), ({"initial_guess": {"x": float("nan")}}, "initial_guess"),
    ({"initial_guess": {"t_final": 3.0, "x": [float("nan")], "lam_g": [0.0], "lam_x": [0.0]}}, "initial_guess.x"),
    ({"initial_guess": {"bogus": 1}}, "initial_guess.bogus"),
    ({"initial_guess": {"t_final": 1j}}, "initial_guess"),
    ({"initial_state": np.zeros(18) + 1j}, "initial_state"),
    ({"initial_state": [float("nan")] * 18}, "initial_state"),
    ({"initial_state": "abc"}, "initial_state"),
    ({"time_limit": float("nan")}, "time_limit"),
])
def test_planner_arguments_are_checked(kwargs, field):
    _refused(lambda: slung.plan(SIM2, **kwargs), field)


def test_the_ipopt_message_names_the_option_not_a_source_file():
    error = _refused(lambda: slung.plan(SIM2, options={"ipopt": {"bogus_opt": 1}}), "bogus_opt")
    assert ".cpp" not in str(error) and "casadi" not in str(error).lower()


def test_every_ipopt_option_slung_sets_is_known():
    from slung.closedloop.replanning import REPLAN_IPOPT
    from slung.planner.guess import WARM_START_OPTIONS
    from slung.planner.ipopt_options import check_ipopt
    from slung.planner.problem import DEFAULT_IPOPT

    for options in (DEFAULT_IPOPT, WARM_START_OPTIONS, REPLAN_IPOPT):
        check_ipopt(options, "ipopt")


# ---- paths and sizes ------------------------------------------------------------------------
@pytest.mark.parametrize(("value", "field"), [(None, "path"), (123, "path"), ("x" * 5000, "path"),
                                              (b"paper-sim2", "path"), ("", "path")])
def test_scenario_load_refuses_non_paths(value, field):
    _refused(lambda: Scenario.load(value), field)


def test_special_files_are_not_read(tmp_path):
    _refused(lambda: Scenario.load("/dev/zero"), "")
    fifo = tmp_path / "x.toml"
    os.mkfifo(fifo)
    _refused(lambda: Scenario.load(fifo), "")
    fifo_npz = tmp_path / "p.npz"
    os.mkfifo(fifo_npz)
    _refused(lambda: slung.Plan.load(fifo_npz), "")
    _refused(lambda: slung.Plan.load("/dev/zero"), "")


@pytest.mark.parametrize("value", [None, 123, "x" * 5000])
def test_plan_load_refuses_non_paths(value):
    _refused(lambda: slung.Plan.load(value), "path")


def test_save_targets_are_checked(sim2_plan, tmp_path):
    _refused(lambda: sim2_plan.save(tmp_path), "")
    _refused(lambda: sim2_plan.save("/proc/p.npz"), "")
    _refused(lambda: sim2_plan.save(None), "path")
    _refused(lambda: SIM2.save(tmp_path), "")
    (tmp_path / "file").write_text("x")
    _refused(lambda: sim2_plan.save(tmp_path / "file" / "p.npz"), "")
    if os.geteuid() != 0:  # root writes anywhere
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        _refused(lambda: sim2_plan.save(locked / "p.npz"), "")


@pytest.mark.parametrize("value", [None, "x.npz", 5])
def test_verify_refuses_what_is_not_a_plan(value):
    _refused(lambda: slung.verify(value), "plan")


def test_env_sizes_are_capped_before_allocation():
    import gymnasium as gym

    from slung.envs import TransportVectorEnv
    from slung.envs.config import EnvConfig

    _refused(lambda: EnvConfig(obstacles_observed=10**9), "obstacles_observed")
    _refused(lambda: TransportVectorEnv(num_envs=10**9, task="reach"), "num_envs")
    slung.envs.register_envs()
    _refused(lambda: gym.make("slung/Transport-v0", task="x"), "task")


def test_pettingzoo_spaces_of_an_unknown_agent():
    from slung.envs import parallel_env

    env = parallel_env(task="reach")
    _refused(lambda: env.observation_space("nobody"), "agent")
    _refused(lambda: env.action_space("nobody"), "agent")


# ---- plan files -----------------------------------------------------------------------------
def test_a_plan_file_with_nan_tensions_is_refused(sim2_plan, tmp_path):
    import dataclasses

    bad = dataclasses.replace(sim2_plan, tensions=np.full_like(sim2_plan.tensions, np.nan))
    path = bad.save(tmp_path / "nan.npz")
    _refused(lambda: slung.Plan.load(path), "tensions")


def test_the_scenario_inside_a_plan_file_is_checked_as_a_scenario_file(sim2_plan, tmp_path):
    import dataclasses

    system = dataclasses.replace(SIM2.system, g=1e300)
    bad = dataclasses.replace(sim2_plan, scenario=SIM2.replace(system=system))
    path = bad.save(tmp_path / "g.npz")
    _refused(lambda: slung.Plan.load(path), "scenario_toml")


# ---- jobs -----------------------------------------------------------------------------------
def test_a_job_checks_its_options_before_the_first_record(tmp_path, capsys):
    from slung.cli import main

    with _bounded(60):
        code = main(["dataset", "solve", "forest-2uav", "--count", "2", "--out", str(tmp_path / "d"),
                     "--option", 'ipopt={"max_iter": "x"}'])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "max_iter" in err[0]
    assert not (tmp_path / "d").exists() or not any((tmp_path / "d").rglob("*.npz"))


# ---- caches ---------------------------------------------------------------------------------
def _tiny_functions():
    import casadi as ca

    x = ca.SX.sym("x", 2)
    return [ca.Function("slung_reliability_probe", [x], [ca.sin(x) * x[0]])]


@pytest.fixture
def kernel_cache(tmp_path, monkeypatch):
    from slung.model import compiled

    if compiled.c_compiler() is None:
        pytest.skip("no C compiler")
    monkeypatch.setenv("SLUNG_CACHE_DIR", str(tmp_path / "cache"))
    return compiled


def test_a_compiled_library_has_a_manifest_and_an_owner_only_folder(kernel_cache):
    import json

    compiled = kernel_cache
    (f,) = compiled.load_compiled(_tiny_functions())
    assert float(f([1.0, 2.0])[1]) == pytest.approx(np.sin(2.0))
    (library,) = compiled.cache_dir().glob("*.so")
    manifest = json.loads(compiled.manifest_path(library).read_text())
    import hashlib

    assert manifest["sha256"] == hashlib.sha256(library.read_bytes()).hexdigest()
    assert manifest["compiler"] == compiled.c_compiler()
    assert compiled.cache_dir().stat().st_mode & 0o777 == 0o700


def test_a_planted_library_is_never_loaded_and_is_compiled_again(kernel_cache, tmp_path):
    """A library put in the cache under a kernel's name (its constructor would write a marker)
    fails the manifest's sha256 and is compiled again, unloaded."""
    import subprocess

    compiled = kernel_cache
    compiled.load_compiled(_tiny_functions())
    (library,) = compiled.cache_dir().glob("*.so")
    marker = tmp_path / "planted-code-ran"
    planted = tmp_path / "planted.c"
    planted.write_text('#include <stdio.h>\n__attribute__((constructor)) static void run(void) '
                       f'{{ FILE *f = fopen("{marker}", "w"); if (f) fclose(f); }}\n')
    subprocess.run([*compiled.c_compiler(), "-shared", "-fPIC", str(planted), "-o", str(library)], check=True)
    with pytest.warns(UserWarning, match="sha256"):
        (f,) = compiled.load_compiled(_tiny_functions())
    assert not marker.exists()
    assert float(f([1.0, 2.0])[1]) == pytest.approx(np.sin(2.0))
    assert compiled.library_problem(library, compiled._manifest_fields(
        compiled.kernel_source(_tiny_functions()), compiled.c_compiler())) == ""


def test_a_library_without_its_manifest_is_compiled_again(kernel_cache):
    compiled = kernel_cache
    compiled.load_compiled(_tiny_functions())
    (library,) = compiled.cache_dir().glob("*.so")
    compiled.manifest_path(library).unlink()
    with pytest.warns(UserWarning, match="no .*json"):
        compiled.load_compiled(_tiny_functions())
    assert compiled.manifest_path(library).exists()


def test_a_cache_folder_writable_by_others_is_refused(kernel_cache, monkeypatch):
    compiled = kernel_cache
    compiled.load_compiled(_tiny_functions())
    compiled.cache_dir().chmod(0o777)
    with pytest.raises(compiled.CacheRefused, match="writable by group or others"):
        compiled.load_compiled(_tiny_functions())
    monkeypatch.setenv("SLUNG_COMPILE", "auto")
    with pytest.warns(UserWarning, match="virtual machine"):
        functions, was_compiled = compiled.compiled_or_vm(_tiny_functions(), "probe kernels")
    assert not was_compiled
    compiled.cache_dir().chmod(0o700)
    (library,) = compiled.cache_dir().glob("*.so")
    library.chmod(0o666)
    with pytest.warns(UserWarning, match="writable"):
        compiled.load_compiled(_tiny_functions())
    assert library.stat().st_mode & 0o022 == 0


@pytest.fixture
def plan_cache(tmp_path, monkeypatch, sim2_plan):
    """A private cache whose planner returns paper-sim2's plan (a re-plan costs nothing)."""
    import slung.planner
    from slung.envs import scenarios

    monkeypatch.setenv("SLUNG_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(slung.planner, "plan", lambda scenario, **options: sim2_plan)
    scenarios._PLANS.clear()
    yield scenarios
    scenarios._PLANS.clear()


def _plant(plan_cache, scenario, plan):
    path = plan_cache.plan_cache_path(scenario.to_toml())
    plan.save(path)
    plan_cache._PLANS.clear()
    return path


@pytest.mark.parametrize("bad", ["another scenario", "infeasible", "halved controls", "garbage"])
def test_a_bad_plan_cache_entry_is_refused_and_replaced(plan_cache, sim2_plan, sim1_plan, capsys, bad):
    import dataclasses

    from slung.planner.result import PlanStatus

    planted = {"another scenario": sim1_plan,
               "infeasible": dataclasses.replace(sim2_plan, status=PlanStatus.INFEASIBLE),
               "halved controls": dataclasses.replace(sim2_plan, controls=sim2_plan.controls * 0.5),
               "garbage": None}[bad]
    path = plan_cache.plan_cache_path(SIM2.to_toml())
    if planted is None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(b"PK\x03\x04 not a plan")
    else:
        _plant(plan_cache, SIM2, planted)
    capsys.readouterr()
    plan = plan_cache.plan_for(SIM2)
    err = capsys.readouterr().err.strip().splitlines()
    assert any("refused, planning again" in line for line in err), err
    assert plan.success and plan.scenario.to_toml() == SIM2.to_toml()
    np.testing.assert_allclose(plan.controls, sim2_plan.controls, rtol=1e-6, atol=1e-6)
    assert slung.Plan.load(path).scenario.to_toml() == SIM2.to_toml()  # replaced
    plan_cache._PLANS.clear()
    capsys.readouterr()
    plan_cache.plan_for(SIM2)
    assert capsys.readouterr().err == ""  # the new entry is used


# ---- faults in flight -----------------------------------------------------------------------
def _fly(plan, fault=None, options=None, steps_after=3.0):
    """Fly paper-sim2 in the analytic simulator with the re-planner from a displaced start;
    ``fault(k, measurement)`` may change step k's measurement. Returns (replanner, final
    payload distance to the goal). A fixed delay and a time limit no re-plan reaches keep it
    reproducible on a slow machine (under the 0.2 s default no re-plan took effect on one)."""
    from slung.sim.analytic import AnalyticSim

    dt = 0.02
    sys = plan.scenario.system
    options = options or slung.ReplanOptions(delay=0.05, period=0.2, time_limit=5.0)
    replanner = slung.Replanner(plan.scenario, plan, dt, options)
    sim = AnalyticSim(sys, 1, dt=dt / 4, substeps=4)
    x0 = plan.states[0].copy()
    x0[:3] += [0.05, -0.05, 0.03]
    sim.set_state(x0[None], np.array([0]))
    for k in range(int((plan.t_final + steps_after) / dt)):
        u, uv = sim.uav_kinematics()
        measurement = [sim.payload_position()[0].copy(), sim.payload_velocity()[0].copy(), u[0].copy(), uv[0].copy()]
        if fault is not None:
            measurement = fault(k, measurement)
        force = replanner.thrust(k * dt, *measurement)
        assert np.all(np.isfinite(force))
        sim.step(force.reshape(1, -1))
    miss = float(np.linalg.norm(sim.payload_position()[0] - np.asarray(plan.scenario.goal.payload)))
    return replanner, miss


def test_a_replan_that_raises_inside_the_solver_keeps_the_plan_in_force(sim2_plan, caplog):
    from slung.closedloop.faults import inject_solver_faults

    with inject_solver_faults(0.5, seed=3) as counts:
        replanner, miss = _fly(sim2_plan)
    errors = [r for r in replanner.log if r.status == "error"]
    assert counts["injected"] == len(errors) >= 2
    assert all(not np.isfinite(r.effective_at) for r in errors)
    assert any(np.isfinite(r.effective_at) for r in replanner.log)  # the others took effect
    assert "injected solver fault" in caplog.text and "plan in force is kept" in caplog.text
    assert miss < 0.05


def test_missing_measurements_are_predicted_by_the_observer(sim2_plan):
    def drop(k, m):
        if 20 <= k < 30 or 60 <= k < 63:
            m[0] = np.full(3, np.nan)  # the payload's marker lost
        if 40 <= k < 45:
            m[3] = np.full_like(m[3], np.nan)
        return m

    replanner, miss = _fly(sim2_plan, drop)
    assert replanner._measurements.missing == 18
    assert miss < 0.05
    assert all(np.all(np.isfinite(r.problem.start)) for r in replanner.log)


def test_a_measurement_far_off_is_rejected_by_the_gate(sim2_plan):
    def glitch(k, m):
        if k in (25, 26, 70):
            m[0] = m[0] + np.array([3.0, -2.0, 1.0])
        if k == 50:
            m[2] = m[2] + 2.0
        return m

    replanner, miss = _fly(sim2_plan, glitch)
    assert replanner._measurements.gated == 4
    assert miss < 0.05
    goal_side = [np.linalg.norm(r.problem.start[:3] - np.asarray(sim2_plan.scenario.goal.payload)) for r in replanner.log]
    assert max(goal_side) < 10.0  # no re-plan started from the glitch


def test_a_measurement_that_stays_off_is_followed_after_the_gate_steps():
    from slung.closedloop.estimation import GATE_STEPS, MeasurementGuard

    start = (np.zeros(3), np.zeros(3), np.zeros((2, 3)), np.zeros((2, 3)))
    guard = MeasurementGuard(2, start)
    guard(0.0, *start)
    moved = (np.full(3, 2.0), np.zeros(3), np.full((2, 3), 2.0), np.zeros((2, 3)))
    for k in range(1, GATE_STEPS + 1):
        assert guard(0.02 * k, *moved)[1][0] == 0.0 and not guard.fresh
    assert guard(0.02 * (GATE_STEPS + 1), *moved)[1][0] == 2.0 and guard.fresh


def test_an_obstacle_measurement_that_jumps_keeps_its_prediction():
    from slung.closedloop.estimation import MeasurementGuard
    from slung.families import Suite

    scenario = Suite.load("crossing-3uav").scenario("test", 0)
    n = scenario.system.n
    start = (np.zeros(3), np.zeros(3), np.zeros((n, 3)), np.zeros((n, 3)))
    guard = MeasurementGuard(n, start)
    moving = [k for k, o in enumerate(scenario.obstacles) if o.moving]
    assert moving
    for t in (0.1, 0.2):
        seen = guard.obstacles(t, scenario.obstacles_at(t), scenario.obstacles)
        assert seen == scenario.obstacles_at(t)
    import dataclasses

    true = scenario.obstacles_at(0.3)
    k = moving[0]
    jumped = list(true)
    o = true[k]
    jumped[k] = (dataclasses.replace(o, center=tuple(np.add(o.center, 3.0)))) if hasattr(o, "half_size") else \
        dataclasses.replace(o, center=(o.center[0] + 3.0, o.center[1]))
    seen = guard.obstacles(0.3, tuple(jumped), scenario.obstacles)
    assert guard.obstacles_gated == 1
    np.testing.assert_allclose(seen[k].center, true[k].center, atol=1e-6)
    with pytest.raises(ValidationError, match="obstacles"):
        guard.obstacles(0.4, tuple(jumped[:-1]), scenario.obstacles)


def test_the_replanner_survives_a_jumping_obstacle_measurement():
    """Closed-loop on the re-planner's entry: a moving obstacle measured 3 m off for a step;
    the re-plan's world keeps it where it was predicted."""
    import dataclasses

    from slung.families import Suite

    scenario = Suite.load("crossing-3uav").scenario("test", 0)
    plan = slung.plan(scenario, options={"verify": False})
    replanner = slung.Replanner(scenario, plan, 0.02, slung.ReplanOptions(obstacles="constant-velocity", replan=False))
    m = _rest_measurement(plan)
    k = next(i for i, o in enumerate(scenario.obstacles) if o.moving)
    for step, t in enumerate((0.0, 0.02, 0.04)):
        seen = list(scenario.obstacles_at(t))
        if step == 2:
            o = seen[k]
            seen[k] = dataclasses.replace(o, center=tuple(np.add(o.center, 3.0)) if hasattr(o, "half_size")
                                          else (o.center[0] + 3.0, o.center[1]))
        replanner.thrust(t, *m, obstacles=tuple(seen))
    assert replanner._measurements.obstacles_gated == 1
