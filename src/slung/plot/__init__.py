"""slung's figures (matplotlib, rendered through Agg; no pyplot state), one module per subject.

    fig = slung.plot.plot_plan(plan, "plan.png")          # one multi-panel summary
    slung.plot.plot_top_view(plan, "top.png", compare=baseline_plan)   # like the paper's Fig. 15

* paths: :func:`plot_paths_3d` and :func:`plot_top_view` draw the obstacles (cylinders as
  cylinders, boxes as boxes), the payload and UAV paths and the cables at a few instants (the
  paper's Fig. 3, 4, 15; a second plan given as ``compare`` is drawn dashed, as the paper draws
  its baseline); a moving obstacle is drawn at its t = 0 pose with dotted outlines where it is
  at the plan's node times (3-D: at the cables' instants) and an arrow to its pose at t_N, and
  the clearances measure it where it is at each time;
* time series (the paper's Fig. 10, 16; limits as red dashed lines): :func:`plot_uav_distances`
  (d_u), :func:`plot_clearance` (cable cuboid to obstacle, exact geometry, d_s),
  :func:`plot_goal_distance`, :func:`plot_payload_velocity`, :func:`plot_swing_angles`
  (deviation from the start angles against the ranges), :func:`plot_thrusts_tensions` (thrust
  bounds, tilt, T_min);
* :func:`plot_benchmark_table`: a benchmark table (list of dicts) as bar charts.

Every ``plot_*`` function returns the :class:`matplotlib.figure.Figure` and, given ``path``,
also writes it atomically (temporary file in the same folder, then rename); the format follows
the suffix (``.png``, ``.pdf``, ``.svg``, ...). Time series are sampled densely with
:meth:`Plan.sample` (the plan's own transcription between nodes); thrusts and tensions are the
plan's piecewise-constant node values.

Submodules: :mod:`slung.plot.plan` (the paper's figures for a plan, all re-exported here),
:mod:`slung.plot.benchmark` (:func:`plot_benchmark_table`, re-exported), :mod:`slung.plot.common`
(colours, :func:`save_figure`, :func:`check_figure_path`, re-exported), :mod:`slung.plot.flight`
(a flown trajectory against its plan; GIFs) and :mod:`slung.plot.tracking` (tracking-policy
evaluations and training curves).
"""

from slung.plot.benchmark import PREFERRED_METRICS, plot_benchmark_table
from slung.plot.common import (
    LIMIT_STYLE,
    OBSTACLE_COLOR,
    PAYLOAD_COLOR,
    check_figure_path,
    save_figure,
)
from slung.plot.plan import (
    DEFAULT_SAMPLES,
    PlanCurves,
    clearances,
    curves_from_states,
    draw_clearance,
    draw_goal_distance,
    draw_paths_3d,
    draw_payload_velocity,
    draw_swing,
    draw_tensions,
    draw_thrusts,
    draw_tilt,
    draw_top_view,
    draw_uav_distances,
    plot_clearance,
    plot_goal_distance,
    plot_paths_3d,
    plot_payload_velocity,
    plot_plan,
    plot_swing_angles,
    plot_thrusts_tensions,
    plot_top_view,
    plot_uav_distances,
    replay_curves,
    sample_curves,
    uav_distances,
)

__all__ = [
    "DEFAULT_SAMPLES",
    "LIMIT_STYLE",
    "OBSTACLE_COLOR",
    "PAYLOAD_COLOR",
    "PREFERRED_METRICS",
    "PlanCurves",
    "check_figure_path",
    "clearances",
    "curves_from_states",
    "draw_clearance",
    "draw_goal_distance",
    "draw_paths_3d",
    "draw_payload_velocity",
    "draw_swing",
    "draw_tensions",
    "draw_thrusts",
    "draw_tilt",
    "draw_top_view",
    "draw_uav_distances",
    "plot_benchmark_table",
    "plot_clearance",
    "plot_goal_distance",
    "plot_paths_3d",
    "plot_payload_velocity",
    "plot_plan",
    "plot_swing_angles",
    "plot_thrusts_tensions",
    "plot_top_view",
    "plot_uav_distances",
    "replay_curves",
    "sample_curves",
    "save_figure",
    "uav_distances",
]
