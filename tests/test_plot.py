"""slung.plot: every figure draws, saves a real file atomically, and shows what it claims.

The plans here are synthetic (the planner's straight-line guess wrapped in a Plan), so these
tests do not depend on IPOPT; tests/test_cli.py draws a solved plan end to end.
"""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from slung import plot
from slung.errors import ValidationError
from slung.model.dynamics import Model
from slung.model.geometry import Box
from slung.planner.guess import straight_line_guess
from slung.planner.result import Plan, PlanStatus
from slung.scenario import Scenario

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def synthetic_plan(scenario: Scenario, nodes: int = 12) -> Plan:
    """The straight-line guess of ``scenario`` as a Plan (not dynamically consistent: fine for drawing)."""
    guess = straight_line_guess(scenario, nodes)
    q, qd = scenario.system.split_x(guess["states"][:-1])
    tensions = Model(scenario.system).tension(q, qd, guess["controls"])
    t_final = float(guess["t_final"])
    return Plan(status=PlanStatus.SOLVED, message="synthetic", t_final=t_final,
                times=np.linspace(0.0, t_final, nodes + 1), states=guess["states"], controls=guess["controls"],
                tensions=tensions, scenario=scenario,
                options={"collision": "dual", "integrator": "rk4", "nodes": nodes, "steps": 1},
                stats={"iterations": 0, "solve_time_s": 0.0, "build_time_s": 0.0})


@pytest.fixture(scope="module")
def sim2() -> Scenario:
    return Scenario.load("paper-sim2")


@pytest.fixture(scope="module")
def plan(sim2) -> Plan:
    return synthetic_plan(sim2)


def assert_png(path) -> None:
    data = path.read_bytes()
    assert len(data) > 1000 and data.startswith(PNG_MAGIC)
    assert [p.name for p in path.parent.iterdir() if p.name.endswith(".tmp")] == []


SINGLE_FIGURES = [
    ("plot_paths_3d", 1), ("plot_top_view", 1), ("plot_uav_distances", 1), ("plot_clearance", 1),
    ("plot_goal_distance", 1), ("plot_payload_velocity", 1), ("plot_swing_angles", 2),
    ("plot_thrusts_tensions", 3),
]


@pytest.mark.parametrize(("name", "axes"), SINGLE_FIGURES)
def test_each_figure_returns_a_figure_and_writes_a_png(plan, tmp_path, name, axes):
    fig = getattr(plot, name)(plan, tmp_path / f"{name}.png")
    assert isinstance(fig, Figure)
    assert len([ax for ax in fig.axes if ax.get_visible()]) == axes
    assert_png(tmp_path / f"{name}.png")


def test_figure_without_path_writes_nothing(plan, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    plot.plot_uav_distances(plan)
    assert list(tmp_path.iterdir()) == []


def test_plot_plan_summary_png_and_svg(plan, tmp_path):
    fig = plot.plot_plan(plan, tmp_path / "nested" / "plan.png")
    assert len(fig.axes) == 12  # 3-D, top, 9 time series, text panel
    assert_png(tmp_path / "nested" / "plan.png")
    plot.plot_plan(plan, tmp_path / "plan.svg")
    assert (tmp_path / "plan.svg").read_text().lstrip().startswith("<?xml")


def test_unsupported_format_is_a_validation_error(plan, tmp_path):
    with pytest.raises(ValidationError, match="unsupported figure format 'xyz'") as info:
        plot.plot_top_view(plan, tmp_path / "top.xyz")
    assert info.value.field == "path"
    assert list(tmp_path.iterdir()) == []


def test_top_view_draws_cylinders_as_discs_and_boxes_as_rectangles(sim2):
    fig = plot.plot_top_view(synthetic_plan(sim2))
    circles = [p for p in fig.axes[0].patches if isinstance(p, Circle)]
    assert len(circles) == len(sim2.obstacles)
    assert {tuple(c.center) for c in circles} == {o.center for o in sim2.obstacles}
    boxed = sim2.replace(obstacles=(Box((2.0, 0.0, 1.0), (0.2, 0.3, 1.0)),))
    rects = [p for p in plot.plot_top_view(synthetic_plan(boxed)).axes[0].patches if isinstance(p, Rectangle)]
    assert len(rects) == 1 and rects[0].get_width() == pytest.approx(0.4)


def test_compare_plan_is_drawn_dashed(plan):
    plain = plot.plot_top_view(plan).axes[0]
    both = plot.plot_top_view(plan, compare=plan).axes[0]
    n = plan.scenario.system.n
    dashed = [line for line in both.lines if line.get_linestyle() == "--" and len(line.get_xdata())]
    assert len(dashed) == n + 1  # the other plan's payload and UAV paths
    assert len(both.lines) == len(plain.lines) + n + 2  # and one legend entry
    assert "compared plan" in [t.get_text() for t in both.get_legend().get_texts()]


def shifted_replay(plan, dz: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """A stand-in for a flown trajectory: the plan's nodes lifted by ``dz`` (m)."""
    states = plan.states.copy()
    states[:, 2] += dz
    return plan.times, states


def test_replay_is_drawn_dotted_in_paths_and_series(plan):
    times, states = shifted_replay(plan)
    top = plot.plot_top_view(plan, replay=(times, states)).axes[0]
    dotted = [line for line in top.lines if line.get_linestyle() == ":" and len(line.get_xdata())]
    assert len(dotted) == plan.scenario.system.n + 1
    goal_ax = plot.plot_goal_distance(plan, replay=(times, states)).axes[0]
    solid, replayed = goal_ax.lines[0], [ln for ln in goal_ax.lines if ln.get_linestyle() == ":"][0]
    np.testing.assert_allclose(replayed.get_xdata(), times)
    expected = np.linalg.norm(states[:, :3] - np.asarray(plan.scenario.goal.payload), axis=1)
    np.testing.assert_allclose(replayed.get_ydata(), expected)
    assert len(solid.get_xdata()) > len(times)  # the plan itself is sampled densely


def test_replay_accepts_report_like_objects_and_checks_shapes(plan, tmp_path):
    class Flown:
        times, states = shifted_replay(plan)

    fig = plot.plot_plan(plan, tmp_path / "with_replay.png", replay=Flown())
    assert "dotted: replay" in fig.get_suptitle()
    assert_png(tmp_path / "with_replay.png")
    with pytest.raises(ValidationError, match="states") as info:
        plot.plot_swing_angles(plan, replay=(plan.times, plan.states[:, :5]))
    assert info.value.field == "replay"


def test_curves_start_at_the_start_configuration(plan, sim2):
    curves = plot.sample_curves(plan, samples=50)
    assert curves.times[0] == 0.0 and curves.times[-1] == pytest.approx(plan.t_final)
    assert np.isin(plan.times, curves.times).all()
    np.testing.assert_allclose(curves.payload[0], sim2.start.payload, atol=1e-12)
    np.testing.assert_allclose(curves.uav[0], sim2.start.uav_positions(sim2.system), atol=1e-12)
    dist, pairs = plot.uav_distances(curves)
    start_uav = sim2.start.uav_positions(sim2.system)
    expected = [np.linalg.norm(start_uav[i] - start_uav[j]) for i, j in pairs]
    np.testing.assert_allclose(dist[0], expected, atol=1e-12)


def test_clearance_panel_plots_nearest_obstacle_per_cable(plan, sim2):
    curves = plot.sample_curves(plan, samples=30)
    ax = plot.plot_clearance(plan, samples=30).axes[0]
    cables = [line for line in ax.lines if line.get_label().startswith("cable")]
    assert len(cables) == sim2.system.n
    expected = sim2.distance_engine().distances(curves.payload, curves.eta).min(axis=2)
    np.testing.assert_allclose(cables[0].get_ydata(), expected[:, 0])
    limits = [line for line in ax.lines if line.get_label() == "d_s"]
    assert limits and limits[0].get_ydata()[0] == sim2.limits.obstacle_clearance_min


def test_no_obstacles_still_draws(sim2, tmp_path):
    bare = synthetic_plan(sim2.replace(obstacles=()))
    plot.plot_plan(bare, tmp_path / "bare.png")
    assert_png(tmp_path / "bare.png")


def test_swing_panels_show_deviation_and_ranges(plan, sim2):
    fig = plot.plot_swing_angles(plan, samples=20)
    alpha_ax = fig.axes[0]
    first = alpha_ax.lines[0].get_ydata()
    assert first[0] == pytest.approx(0.0)
    limits = sorted({round(line.get_ydata()[0], 9) for line in alpha_ax.lines if line.get_linestyle() == "--"})
    assert limits == pytest.approx([-5.0, 5.0])  # +-5 deg around the start, as in the file


BENCH_ROWS = [
    {"scenario": "paper-sim1", "collision": "dual", "integrator": "rk4", "nodes": 40, "solve_time_s": 0.4,
     "paper_solve_time_s": 4.68, "iterations": 60, "t_final": 5.6, "paper_t_final": 5.56, "verify_ok": True},
    {"scenario": "paper-sim1", "collision": "distance", "integrator": "rk4", "nodes": 40, "solve_time_s": 0.2,
     "paper_solve_time_s": 95.84, "iterations": 30, "t_final": 5.7, "paper_t_final": 5.14, "verify_ok": False},
]


def test_benchmark_table_bars(tmp_path):
    fig = plot.plot_benchmark_table(BENCH_ROWS, tmp_path / "bench.png", log=["solve_time_s"])
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_ylabel() for ax in visible] == ["solve_time_s", "iterations", "t_final"]
    solve = visible[0]
    heights = sorted(round(p.get_height(), 6) for p in solve.patches)
    assert heights == [0.2, 0.4, 4.68, 95.84]  # ours and the paper's
    labels = [t.get_text() for t in solve.get_xticklabels()]
    assert labels[1] == "paper-sim1\ndistance\nrk4\n40"
    assert solve.get_yscale() == "log" and visible[1].get_yscale() == "linear"
    assert "verify failed" in " ".join(t.get_text() for t in fig.texts)  # row 2 failed verify
    assert_png(tmp_path / "bench.png")


def test_benchmark_table_explicit_metric_and_errors():
    fig = plot.plot_benchmark_table(BENCH_ROWS, metrics=["iterations"], label_keys=["collision"])
    assert [t.get_text() for t in fig.axes[0].get_xticklabels()] == ["dual", "distance"]
    with pytest.raises(ValidationError, match="rows"):
        plot.plot_benchmark_table([])
    with pytest.raises(ValidationError, match="no numeric value") as info:
        plot.plot_benchmark_table(BENCH_ROWS, metrics=["scenario"])
    assert info.value.field == "metrics[0]"
    with pytest.raises(ValidationError, match="not a plotted metric"):
        plot.plot_benchmark_table(BENCH_ROWS, metrics=["iterations"], log=["solve_time_s"])


def test_a_moving_obstacle_is_drawn_at_its_start_with_its_swept_positions_and_an_arrow(sim2, tmp_path):
    from slung.model.geometry import Cylinder

    mover = Cylinder((2.5, 0.0), 0.2, 2.0, velocity=(-0.5, 0.1, 0.0))
    moving = synthetic_plan(sim2.replace(obstacles=(*sim2.obstacles, mover)))
    ax = plot.plot_top_view(moving).axes[0]
    solid = [p for p in ax.patches if isinstance(p, Circle) and p.get_fill()]
    ghosts = [p for p in ax.patches if isinstance(p, Circle) and not p.get_fill()]
    assert {tuple(c.center) for c in solid} == {o.center for o in moving.scenario.obstacles}  # t = 0 poses
    node_times = plot.plan.ghost_times(moving.times)
    assert len(ghosts) == len(node_times) - 1
    np.testing.assert_allclose([g.center for g in ghosts], [mover.at(t).center for t in node_times[1:]])
    arrows = [t for t in ax.texts if getattr(t, "arrow_patch", None) is not None]
    assert len(arrows) == 1 and arrows[0].xy == pytest.approx(mover.at(moving.t_final).center)
    # static obstacles get neither
    static_ax = plot.plot_top_view(synthetic_plan(sim2)).axes[0]
    assert all(p.get_fill() for p in static_ax.patches) and not static_ax.texts
    plot.plot_plan(moving, tmp_path / "moving.png")
    assert_png(tmp_path / "moving.png")


def test_clearance_panel_measures_a_moving_obstacle_where_it_is(sim2):
    from slung.model.geometry import Cylinder

    mover = Cylinder((2.5, 0.0), 0.2, 2.0, velocity=(-0.5, 0.1, 0.0))
    scenario = sim2.replace(obstacles=(mover,))
    moving = synthetic_plan(scenario)
    curves = plot.sample_curves(moving, samples=30)
    ax = plot.plot_clearance(moving, samples=30).axes[0]
    cable = [line for line in ax.lines if line.get_label() == "cable 1"][0]
    expected = scenario.distance_engine().distances(curves.payload, curves.eta, times=curves.times).min(axis=2)
    np.testing.assert_allclose(cable.get_ydata(), expected[:, 0])
    standing = scenario.distance_engine().distances(curves.payload, curves.eta).min(axis=2)
    assert np.abs(expected[:, 0] - standing[:, 0]).max() > 0.1
