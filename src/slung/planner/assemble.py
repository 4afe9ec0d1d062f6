"""The solver's vectors wrapped as a :class:`~slung.planner.result.Plan` (controls back in
newtons, tensions at the nodes), and the plan that carries only a failure's reason."""

from __future__ import annotations

from typing import Any

import numpy as np

from slung.model.dynamics import Model
from slung.planner.guess import straight_line_guess
from slung.planner.inputs import control_weight, states_of
from slung.planner.problem import Planner
from slung.planner.result import Plan, PlanStatus


def assemble(planner: Planner, scenario, w: np.ndarray, status: PlanStatus, message: str,
             record: dict[str, Any], info: dict[str, Any], multipliers: dict[str, Any]) -> Plan:
    """The plan of the solution ``w`` (nw,) with its status, message, options and figures."""
    sys, N, blocks = scenario.system, planner.shape.nodes, planner.layout.w
    t_final = float(blocks.t_final.view(w)[0])
    states = states_of(planner, w)
    weight = control_weight(sys)
    controls = blocks.controls.view(w) * weight
    q, qd = sys.split_x(states[:-1])
    tensions = Model(sys).tension(q, qd, controls)
    return Plan(status=status, message=message, t_final=t_final, times=np.linspace(0.0, t_final, N + 1),
                states=states, controls=controls, tensions=tensions, scenario=scenario,
                options=record, stats=info, multipliers=multipliers)


def failed_plan(scenario, status: PlanStatus, message: str, nodes: int, record: dict[str, Any]) -> Plan:
    """A plan that carries only a reason (the straight-line guess as its trajectory)."""
    guess = straight_line_guess(scenario, nodes, initial_state(record))
    states, controls = np.asarray(guess["states"], float), np.asarray(guess["controls"], float)
    sys = scenario.system
    q, qd = sys.split_x(states[:-1])
    tensions = Model(sys).tension(q, qd, controls)
    return Plan(status=status, message=message, t_final=float(guess["t_final"]),
                times=np.linspace(0.0, float(guess["t_final"]), nodes + 1), states=states,
                controls=controls, tensions=tensions, scenario=scenario, options=record,
                stats={"iterations": 0, "solve_time_s": 0.0, "build_time_s": 0.0, "return_status": "not solved"},
                multipliers={})


def initial_state(record: dict[str, Any]) -> np.ndarray | None:
    """The state (nx,) a plan's options say it was planned from (``plan(initial_state=...)``),
    or None for the scenario's start at rest."""
    start = record.get("initial_state")
    return None if start is None else np.asarray(start, dtype=float)


def solve_message(status: PlanStatus, raw: str, violation: float, kept: list[int], scenario) -> str:
    left_out = len(scenario.obstacles) - len(kept)
    note = f"; {left_out} unreachable obstacle(s) left out of the NLP" if left_out else ""
    texts = {
        PlanStatus.SOLVED: "IPOPT converged",
        PlanStatus.INFEASIBLE: "IPOPT found no feasible plan (locally infeasible: check limits, "
                               "obstacles around start/goal)",
        PlanStatus.MAX_ITER: "IPOPT stopped at its iteration limit",
        PlanStatus.TIME_LIMIT: "IPOPT stopped at the time limit",
        PlanStatus.ERROR: "IPOPT failed",
    }
    return f"{texts[status]} ({raw}, max constraint violation {violation:.2e}){note}"
