"""slung: collaborative cable-suspended payload transport by teams of quadrotors.

Quick tour::

    import slung
    scenario = slung.Scenario.load("paper-sim2")
    plan = slung.plan(scenario)               # time-optimal, collision-free (CasADi + IPOPT)
    report = slung.verify(plan)               # independent re-simulation and exact clearances
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

from slung.errors import SlungError, ValidationError
from slung.infra import moved as _moved
from slung.model.system import System
from slung.registration import register_when_gymnasium_loads
from slung.scenario import Scenario

if TYPE_CHECKING:
    from slung.closedloop.replan_options import ReplanOptions
    from slung.closedloop.replanning import Replanner
    from slung.model.dynamics import Model
    from slung.planner import Plan, plan
    from slung.verification import Report, verify

__version__ = "0.1.0"

# the old paths of moved modules (slung.geometry -> slung.model.geometry), one more release
_moved.install()

# gymnasium.make("slung/Track-v0") after `import slung`, without importing Gymnasium here
register_when_gymnasium_loads()

# heavier parts (CasADi, the planner) load on first use, so `import slung` stays light
# (tests/test_imports.py checks that it loads no Gymnasium, MuJoCo, torch or PettingZoo)
_LAZY = {
    "Model": "slung.model.dynamics",
    "plan": "slung.planner",
    "plan_best": "slung.planner",
    "Plan": "slung.planner",
    "verify": "slung.verification",
    "Report": "slung.verification",
    "Replanner": "slung.closedloop.replanning",
    "ReplanOptions": "slung.closedloop.replan_options",
}


# subpackages reachable as attributes (slung.envs.DISTURBANCES, slung.policies.load) without
# an import of their own
_SUBMODULES = ("envs", "policies", "plot", "sim", "control", "data", "learn", "families")


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    if name in _SUBMODULES:
        return import_module(f"slung.{name}")
    if _moved.is_moved(name):  # slung.geometry, not imported yet: the moved module, with a warning
        return _moved.load(name)
    raise AttributeError(f"module 'slung' has no attribute {name!r}")


__all__ = ["Model", "Plan", "ReplanOptions", "Replanner", "Report", "Scenario", "SlungError", "System", "ValidationError",
           "__version__", "plan", "plan_best", "verify"]
