"""What the ``scenario=`` option of the environments accepts, and the plans of track tasks.

``scenario`` is a :class:`~slung.Scenario`, a shipped name (``"paper-sim2"``), a path to a
TOML file, or a suite name (``"forest-3uav"``): a suite draws a new scenario of its ``split``
at every reset from the environment's seeded RNG. Track tasks need a plan for each scenario;
plans are computed on first use and kept in a process-wide cache keyed by the scenario.

``solutions`` (a ``slung dataset solve`` folder) instead draws one of its solved records at
every reset, scenario and plan together: training a tracking policy on many scenarios then
costs no planning.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from slung.errors import SlungError, ValidationError
from slung.scenario import Scenario, shipped_scenarios

_PLANS: dict[str, object] = {}


class ScenarioSource:
    """A fixed scenario or a suite to draw from.

    Args:
        scenario: see the module docstring (ignored when ``solutions`` is given).
        split: the suite split to draw from ("train", "val", "test").
        solutions: a solutions folder to draw solved (scenario, plan) records from.
    """

    def __init__(self, scenario: Scenario | str | os.PathLike = "paper-sim2", split: str = "train",
                 solutions: str | os.PathLike | None = None) -> None:
        self.suite = None
        self.split = split
        self.records: list[tuple[Scenario, object]] | None = None
        if solutions is not None:
            self.fixed = None
            self.records = _solved_records(solutions)
        elif isinstance(scenario, Scenario):
            self.fixed: Scenario | None = scenario
        elif isinstance(scenario, (str, os.PathLike)):
            self.fixed = None
            name = str(scenario)
            if name in shipped_scenarios() or Path(name).suffix == ".toml" or Path(name).exists():
                self.fixed = Scenario.load(scenario)
            else:
                from slung.families import Suite, shipped_suites

                if name not in shipped_suites():
                    raise ValidationError("scenario", f"{name!r} is neither a shipped scenario "
                                          f"({', '.join(shipped_scenarios())}), a scenario file, nor a suite "
                                          f"({', '.join(shipped_suites())})")
                self.suite = Suite.load(name)
                self.suite.indices(split)  # validates the split
        else:
            raise ValidationError("scenario", f"must be a Scenario, a name or a path, got {type(scenario).__name__}")

    @property
    def varies(self) -> bool:
        """Whether every reset draws a new scenario."""
        return self.fixed is None

    @property
    def first(self) -> tuple[Scenario, object]:
        """The scenario the spaces are built from (a suite's first of the split, the first
        record) and its plan (None: plan it, or the one the caller gave)."""
        if self.records is not None:
            return self.records[0]
        return (self.fixed if self.fixed is not None else self.suite.scenario(self.split, 0)), None

    def draw(self, rng: np.random.Generator) -> tuple[Scenario, object]:
        """The fixed scenario, a suite scenario or a solved record picked by ``rng``, and its
        plan (None where the environment plans it)."""
        if self.records is not None:
            return self.records[int(rng.integers(len(self.records)))]
        if self.fixed is not None:
            return self.fixed, None
        count = len(self.suite.indices(self.split))
        return self.suite.scenario(self.split, int(rng.integers(count))), None


def _solved_records(directory: str | os.PathLike) -> list[tuple[Scenario, object]]:
    """Every solved record of a solutions folder as (scenario, plan)."""
    from slung.data import load_solutions
    from slung.data.shards import DatasetError

    try:
        sols = load_solutions(directory)
    except (DatasetError, OSError) as exc:
        raise ValidationError("solutions", f"{directory}: {exc}") from exc
    records = [(sols.scenario(r), sols.plan(r)) for r in np.flatnonzero(sols.success)]
    if not records:
        raise ValidationError("solutions", f"{directory} holds no solved record")
    return records


def plan_for(scenario: Scenario, plan=None):
    """The plan to track in ``scenario``: ``plan`` (a Plan or a path to a saved one) if given,
    else a cached or new ``slung.plan(scenario)``. Raises SlungError if planning fails."""
    from slung.planner import Plan
    from slung.planner import plan as make_plan

    if plan is not None:
        plan = plan if isinstance(plan, Plan) else Plan.load(plan)
        if plan.scenario.system.n != scenario.system.n:
            raise ValidationError("plan", f"is for {plan.scenario.system.n} UAVs, the scenario has {scenario.system.n}")
        return plan
    key = scenario.to_toml()
    if key not in _PLANS:
        result = make_plan(scenario)
        if not result.success:
            raise SlungError(f"scenario {scenario.name!r}: the planner found no plan to track ({result.message})")
        _PLANS[key] = result
    return _PLANS[key]
