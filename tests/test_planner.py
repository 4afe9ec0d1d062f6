"""The planner: OBCA algebra against direct distances, plans that pass verify, failures as
statuses, persistence, and verify catching corrupted plans."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

import slung
from slung.model.geometry import Cylinder, cable_box_halfspaces, cable_rotation
from slung.model.system import cable_directions
from slung.planner import PlanStatus
from slung.planner import collision as col
from slung.planner.problem import hermite_state

# sim2, sim2_plan, sim1_plan: tests/conftest.py (planned once per session)


# ---- OBCA algebra ------------------------------------------------------------------------------
def _polytope_distance(A, b, G, g, R, p) -> float:
    """min |y - (R z + p)| over A y <= b, G z <= g (a small QP solved by IPOPT)."""
    y, z = ca.SX.sym("y", 3), ca.SX.sym("z", 3)
    d = y - (ca.DM(R) @ z + ca.DM(p))
    nlp = {"x": ca.vertcat(y, z), "f": ca.dot(d, d),
           "g": ca.vertcat(ca.DM(A) @ y - ca.DM(b), ca.DM(G) @ z - ca.DM(g))}
    solver = ca.nlpsol("dist", "ipopt", nlp, {"ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-12},
                                              "print_time": False})
    out = solver(x0=np.zeros(6), lbg=-np.inf, ubg=0.0)
    return float(np.sqrt(max(float(out["f"]), 0.0)))


def _dual_bound(A, b, p, eta, length, w, e) -> float:
    """max over (lam, mu) of the OBCA bound subject to its own constraints (eq. (20)-(22))."""
    m = A.shape[0]
    lam, mu = ca.SX.sym("lam", m), ca.SX.sym("mu", 6)
    bound, eq, norm = col.obca_constraints(ca.DM(p), ca.DM(eta), length, w, e, ca.DM(A), ca.DM(b),
                                           lam, mu, 0.0)
    nlp = {"x": ca.vertcat(lam, mu), "f": -bound, "g": ca.vertcat(eq, norm)}
    solver = ca.nlpsol("dual", "ipopt", nlp, {"ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-12},
                                              "print_time": False})
    lbg = np.concatenate([np.zeros(3), [0.0]])
    ubg = np.concatenate([np.zeros(3), [np.inf]])
    out = solver(x0=np.full(m + 6, 0.1), lbx=0.0, lbg=lbg, ubg=ubg)
    return -float(out["f"])


@pytest.mark.parametrize("seed", range(6))
def test_obca_dual_bound_equals_polytope_distance(seed):
    """Strong duality: the best multipliers certify exactly the cuboid-prism distance."""
    rng = np.random.default_rng(seed)
    obstacle = Cylinder(center=(0.0, 0.0), radius=0.3, height=2.0)
    poly = obstacle.polytope(8)
    alpha, beta = rng.uniform(-np.pi, np.pi), rng.uniform(0.6, 1.4)
    eta = cable_directions(np.array([alpha]), np.array([beta]))[0]
    length, w, e = 1.0, 0.2, 0.1
    direction = rng.normal(size=2)
    p = np.array([*(rng.uniform(0.6, 1.5) * direction / np.linalg.norm(direction)), rng.uniform(0.2, 1.0)])
    body = cable_box_halfspaces(length, w, e)
    direct = _polytope_distance(poly.A, poly.b, body.A, body.b, cable_rotation(eta), p)
    dual = _dual_bound(np.asarray(poly.A), np.asarray(poly.b), p, eta, length, w, e)
    assert direct > 0.0
    assert dual == pytest.approx(direct, abs=1e-5)


def test_face_certificate_is_feasible_and_a_lower_bound():
    rng = np.random.default_rng(7)
    obstacle = Cylinder(center=(0.0, 0.0), radius=0.3, height=2.0)
    par = col.polytope_parameters(obstacle, 8, 10)
    A, b = par[:30].reshape(10, 3), par[30:]
    K, n = 20, 3
    angles = rng.uniform(0.8, 1.3, size=(K, n)), rng.uniform(0.8, 1.3, size=(K, n))
    eta = cable_directions(rng.uniform(-3, 3, size=(K, n)), angles[1])
    payload = np.column_stack([rng.uniform(1.0, 2.0, K), rng.uniform(-1, 1, K), rng.uniform(0, 1, K)])
    lengths = np.full(n, 1.0)
    lam, mu, bound = col.obca_multiplier_guess(payload, eta, lengths, 0.2, 0.1, A[None], b[None])
    R = cable_rotation(eta)
    for k in range(K):
        for i in range(n):
            l_, m_ = lam[k, 0, i], mu[k, 0, i]
            assert np.all(l_ >= 0) and np.all(m_ >= 0)
            assert np.linalg.norm(A.T @ l_) <= 1 + 1e-12
            eq = m_[:3] - m_[3:] + R[k, i].T @ A.T @ l_
            np.testing.assert_allclose(eq, 0.0, atol=1e-12)
            body = cable_box_halfspaces(1.0, 0.2, 0.1)
            direct = _polytope_distance(A, b, body.A, body.b, R[k, i], payload[k])
            assert bound[k, 0, i] <= direct + 1e-6


def test_hermite_state_is_exact_for_cubic_positions():
    t = ca.SX.sym("t")
    c = np.array([0.3, -1.0, 0.5, 2.0])
    qf = ca.Function("q", [t], [c[0] + c[1] * t + c[2] * t**2 + c[3] * t**3])
    vf = ca.Function("v", [t], [ca.jacobian(qf(t), t)])
    af = ca.Function("a", [t], [ca.jacobian(vf(t), t)])
    h = 0.3
    x0 = ca.vertcat(qf(0.0), vf(0.0))
    x1 = ca.vertcat(qf(h), vf(h))
    mid = np.asarray(ca.evalf(hermite_state(x0, x1, af(0.0), af(h), h, 0.4))).ravel()
    assert mid[0] == pytest.approx(float(qf(0.4 * h)), abs=1e-12)
    assert mid[1] == pytest.approx(float(vf(0.4 * h)), abs=1e-3)  # velocity: cubic Hermite of a quadratic-in-a


# ---- plans -------------------------------------------------------------------------------------
def test_default_plans_pass_verify(sim2_plan, sim1_plan):
    for plan in (sim2_plan, sim1_plan):
        assert plan.success, plan.message
        report = slung.verify(plan)
        assert report.ok, report.table()
        assert report["payload_goal_error"].value <= 0.05


def test_plan_is_consistent_with_its_transcription(sim2_plan):
    np.testing.assert_allclose(sim2_plan.sample(sim2_plan.times), sim2_plan.states, atol=1e-9)
    np.testing.assert_allclose(sim2_plan.states[0, :sim2_plan.scenario.system.nq], sim2_plan.scenario.start.q())
    np.testing.assert_allclose(sim2_plan.states[-1, :sim2_plan.scenario.system.nq], sim2_plan.scenario.goal.q(),
                               atol=1e-9)
    pos, vel = sim2_plan.uav_setpoints(np.linspace(0, sim2_plan.t_final, 7))
    assert pos.shape == vel.shape == (7, 3, 3)
    assert sim2_plan.t_final >= 2.8 / 0.8 - 1e-6  # 2.8 m in y at 0.8 m/s per axis


def test_distance_baseline_solves(sim2):
    plan = slung.plan(sim2, collision="distance")
    assert plan.success, plan.message
    assert "obca_lambda" not in plan.multipliers


def _assert_same_plan(loaded, plan) -> None:
    for field in ("times", "states", "controls", "tensions"):
        np.testing.assert_array_equal(getattr(loaded, field), getattr(plan, field))
    assert loaded.t_final == plan.t_final and loaded.status is plan.status
    assert loaded.scenario.to_toml() == plan.scenario.to_toml()
    assert loaded.options == plan.options
    for key, value in plan.multipliers.items():
        np.testing.assert_array_equal(loaded.multipliers[key], value)


def test_save_load_identical(sim2_plan, tmp_path):
    path = sim2_plan.save(tmp_path / "plan.npz")
    _assert_same_plan(slung.Plan.load(path), sim2_plan)
    assert not list(tmp_path.glob(".*.tmp"))


def test_corrupt_plan_file_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(slung.SlungError, match="not a slung plan"):
        slung.Plan.load(bad)


def test_damaged_or_mismatched_plan_files_are_clear_errors(sim2_plan, tmp_path):
    raw = sim2_plan.save(tmp_path / "plan.npz").read_bytes()
    damaged = {"truncated": raw[: len(raw) // 2], "empty": b""}
    for at in np.linspace(0, len(raw) - 16, 150).astype(int):  # headers, deflate streams, CRCs
        damaged[f"flipped-{at}"] = raw[:at] + bytes(b ^ 0xFF for b in raw[at:at + 16]) + raw[at + 16:]
    errors = 0
    for name, data in damaged.items():
        (tmp_path / f"{name}.npz").write_bytes(data)
        try:
            loaded = slung.Plan.load(tmp_path / f"{name}.npz")
        except slung.SlungError as exc:
            assert "not a slung plan" in str(exc), name
            errors += 1
            continue
        # bytes no reader uses (a member's local header repeats what the central directory
        # says): the plan must then be the very same, never silently different
        _assert_same_plan(loaded, sim2_plan)
    assert errors >= len(damaged) - 5
    short = dataclasses.replace(sim2_plan, states=sim2_plan.states[:, :5])
    with pytest.raises(slung.SlungError, match="'states' has shape"):
        slung.Plan.load(short.save(tmp_path / "short.npz"))
    nan = dataclasses.replace(sim2_plan, states=np.full_like(sim2_plan.states, np.nan))
    with pytest.raises(slung.SlungError, match="non-finite"):
        slung.Plan.load(nan.save(tmp_path / "nan.npz"))
    # a failed plan keeps what the solver left, NaN included, and still loads for inspection
    failed = dataclasses.replace(nan, status=PlanStatus.ERROR)
    assert not slung.Plan.load(failed.save(tmp_path / "failed.npz")).success


# ---- verify catches what it must ----------------------------------------------------------------
def test_verify_catches_perturbed_controls(sim2_plan):
    rng = np.random.default_rng(0)
    noisy = dataclasses.replace(sim2_plan, controls=sim2_plan.controls + rng.normal(scale=1.0, size=sim2_plan.controls.shape))
    report = slung.verify(noisy)
    assert not report.ok
    assert not report["payload_node_error"].ok


def test_verify_catches_obstacle_in_the_path(sim2_plan):
    mid = sim2_plan.states[len(sim2_plan.states) // 2, :3]
    blocked = sim2_plan.scenario.replace(obstacles=(*sim2_plan.scenario.obstacles,
                                                    Cylinder(center=(mid[0], mid[1]), radius=0.2, height=3.0)))
    report = slung.verify(dataclasses.replace(sim2_plan, scenario=blocked))
    assert not report["obstacle_clearance_min"].ok
    assert report["obstacle_clearance_min"].value < 0  # the payload passes through it
    assert "obstacle_clearance_min" in report.table()


# ---- failures are statuses ----------------------------------------------------------------------
def test_goal_inside_obstacle_is_infeasible_not_raised(sim2):
    goal = sim2.goal.payload
    trapped = sim2.replace(obstacles=(*sim2.obstacles, Cylinder(center=(goal[0], goal[1]), radius=0.3, height=3.0)))
    plan = slung.plan(trapped, time_limit=5.0)
    assert plan.status is PlanStatus.INFEASIBLE
    assert "goal" in plan.message and "obstacle" in plan.message


def test_time_limit_gives_time_limit_status(sim2):
    plan = slung.plan(sim2, time_limit=0.05)
    assert plan.status is PlanStatus.TIME_LIMIT
    assert not plan.success


def test_a_team_too_weak_to_lift_fails_before_solving(sim2):
    # replace() skips validation; the planner's precheck still names the limit, without a solve
    stuck = sim2.replace(limits=dataclasses.replace(sim2.limits, thrust_z_max_weight=0.5))
    plan = slung.plan(stuck, time_limit=4.0)
    assert plan.status is PlanStatus.INFEASIBLE and not plan.success
    assert "thrust_z_max_weight" in plan.message and "cannot lift" in plan.message
    assert plan.stats["iterations"] == 0


def test_limits_too_tight_to_move_fail_with_a_status(sim2):
    # no horizontal thrust at all: only IPOPT can find out that the goal is out of reach
    stuck = sim2.replace(limits=dataclasses.replace(sim2.limits, thrust_xy_max_weight=1e-3))
    plan = slung.plan(stuck, time_limit=4.0)
    assert not plan.success
    assert plan.status in (PlanStatus.INFEASIBLE, PlanStatus.MAX_ITER, PlanStatus.TIME_LIMIT, PlanStatus.ERROR)
    assert plan.message and plan.stats["iterations"] > 0


def test_bad_arguments_raise_validation_errors(sim2):
    with pytest.raises(slung.ValidationError, match="collision"):
        slung.plan(sim2, collision="magic")
    with pytest.raises(slung.ValidationError, match="nodes"):
        slung.plan(sim2, nodes=1)
    with pytest.raises(slung.ValidationError, match="options.bogus"):
        slung.plan(sim2, options={"bogus": 1})


@pytest.mark.parametrize("kwargs, field", [
    ({"options": {"prune_margin": -1.0}}, "options.prune_margin"),  # would drop every obstacle
    ({"options": {"node_prune_margin": -0.1}}, "options.node_prune_margin"),
    ({"options": {"node_prune_margin": "far"}}, "options.node_prune_margin"),
    ({"options": {"regularization": -1}}, "options.regularization"),
    ({"options": {"steps": 1.7}}, "options.steps"),
    ({"options": {"interior_points": None}}, "options.interior_points"),
    ({"options": {"t_final_max_factor": -1}}, "options.t_final_max_factor"),
    ({"options": {"sides": 2}}, "options.sides"),
    ({"options": {"ipopt": 5}}, "options.ipopt"),
    ({"options": {"angle_rate_rows": "yes"}}, "options.angle_rate_rows"),
    ({"options": [1]}, "options"),
    ({"time_limit": float("nan")}, "time_limit"),
    ({"time_limit": 0}, "time_limit"),
    ({"initial_guess": [1, 2]}, "initial_guess"),
    ({"initial_guess": {"t_final": 3.0, "states": np.zeros((5, 3)), "controls": np.zeros((4, 9))}}, "initial_guess"),
])
def test_bad_option_values_name_the_field_before_any_build(sim2, kwargs, field):
    with pytest.raises(slung.ValidationError) as info:
        slung.plan(sim2, **kwargs)
    assert info.value.field == field, str(info.value)


def test_valid_option_values_of_numpy_types_and_keep_all_pass_the_checks():
    from types import MappingProxyType

    from slung.planner.solve import check_options

    opts = check_options(MappingProxyType({"steps": np.int64(2), "regularization": np.float32(0.1),
                                           "prune_margin": float("inf"), "cable_samples": 0}))
    assert opts["steps"] == 2 and opts["prune_margin"] == float("inf")
    assert check_options({"prune_margin": None})["prune_margin"] is None
    assert check_options({})["node_prune_margin"] == "auto" and check_options({"node_prune_margin": 0})["node_prune_margin"] == 0
    assert check_options({"node_prune_margin": None})["node_prune_margin"] is None


def test_angle_rates_are_free_so_their_rows_between_the_nodes_are_left_out(sim2):
    """The NLP drops the bound rows of the swing-angle rates between the nodes only because no
    limit ever bounds the rates; this fails first if a scenario limit starts to."""
    from slung.planner import ProblemShape, get_planner
    from slung.planner.inputs import state_bounds
    from slung.planner.options import check_options
    from slung.planner.problem import interior_taus

    n = sim2.system.n
    lo, hi = state_bounds(sim2, check_options({"floor": "on"}))
    assert np.all(np.isinf(lo[-2 * n:])) and np.all(np.isinf(hi[-2 * n:]))
    lean, full = (get_planner(ProblemShape(n, 1, 8, 4, "dual", "euler", angle_rate_rows=rows)) for rows in (False, True))
    assert full.lbg.size - lean.lbg.size == 4 * len(interior_taus(3, 1)) * 2 * (2 * n)
    assert lean.nw == full.nw and lean.np == full.np


def test_a_name_instead_of_a_scenario_says_how_to_load_one():
    with pytest.raises(slung.ValidationError, match="Scenario.load"):
        slung.plan("paper-sim2")


def test_a_plan_file_whose_array_header_numpy_cannot_parse_is_a_clear_error(tmp_path):
    """numpy parses an .npy header with ast, then tokenize: damaged bytes there raise
    SyntaxError or tokenize.TokenError, which must not escape Plan.load."""
    import struct
    import zipfile

    header = b"{'descr': '<f8', 'fortran_order': False, 'shape': (52\x00\x08\xbf"
    header += b" " * (-(len(header) + 11) % 64) + b"\n"
    with zipfile.ZipFile(tmp_path / "bad.npz", "w") as z:
        z.writestr("format_version.npy", b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header + b"\x00" * 8)
    with pytest.raises(slung.SlungError, match="not a slung plan"):
        slung.Plan.load(tmp_path / "bad.npz")


def test_the_free_variable_ipopt_sees_never_moves_and_is_not_in_the_plan(sim2, sim2_plan):
    """IPOPT solves the NLP with one free variable appended (``Planner.get_solver``: it makes
    IPOPT skip the unperturbed factorisation it would waste at nearly every iteration); its step
    is always 0 and the plan's vectors do not carry it."""
    from slung.planner import inputs as I
    from slung.planner import solve as S

    kept = [int(k) for k in sim2_plan.multipliers["kept_obstacles"]]
    opts = S.check_options(None)
    planner = S.get_planner(S.problem_shape(sim2, len(kept), sim2_plan.nodes, "dual", "rk4", opts))
    assert sim2_plan.multipliers["x"].size == sim2_plan.multipliers["lam_x"].size == planner.nw
    solver = planner.get_solver({"max_iter": 3})
    assert solver.size1_in("x0") == planner.nw + 1
    lbx, ubx = I.bounds(planner, sim2, opts)
    args = {"x0": np.clip(sim2_plan.multipliers["x"], lbx, ubx), "p": I.parameters(planner, sim2, kept, opts),
            "lbx": lbx, "ubx": ubx, "lbg": planner.lbg, "ubg": planner.ubg}
    # padded by hand here, to see the free variable that Planner.solve strips off
    out = solver(**{**args, "x0": np.append(args["x0"], 0.0), "lbx": np.append(lbx, -np.inf),
                    "ubx": np.append(ubx, np.inf)})
    assert float(out["x"][-1]) == 0.0
    stripped = planner.solve(solver, args)
    assert stripped["x"].size == stripped["lam_x"].size == planner.nw
