"""What the ``scenario=`` option of the environments accepts, and the plans of track tasks.

``scenario`` is a :class:`~slung.Scenario`, a shipped name (``"paper-sim2"``), a path to a
TOML file, or a suite name (``"forest-3uav"``): a suite draws a new scenario of its ``split``
at every reset from the environment's seeded RNG. Track tasks need a plan for each scenario;
plans are computed on first use and kept in a process-wide cache keyed by the scenario.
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
        scenario: see the module docstring.
        split: the suite split to draw from ("train", "val", "test").
    """

    def __init__(self, scenario: Scenario | str | os.PathLike = "paper-sim2", split: str = "train") -> None:
        self.suite = None
        self.split = split
        if isinstance(scenario, Scenario):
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
    def first(self) -> Scenario:
        """The scenario the spaces are built from (a suite's first of the split)."""
        return self.fixed if self.fixed is not None else self.suite.scenario(self.split, 0)

    def draw(self, rng: np.random.Generator) -> Scenario:
        """The fixed scenario, or a suite scenario picked by ``rng``."""
        if self.fixed is not None:
            return self.fixed
        count = len(self.suite.indices(self.split))
        return self.suite.scenario(self.split, int(rng.integers(count)))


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
