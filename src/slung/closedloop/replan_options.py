"""Re-planner options given as plain data (env keywords, CLI ``KEY=VALUE`` pairs, JSON
metadata), checked into a :class:`~slung.closedloop.replanning.ReplanOptions` with errors naming
``replan_options.<field>``. The environments (``expert="replan"``) and ``slung dataset demos``
read them here."""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Iterator
from typing import Any

from slung.closedloop.replanning import ReplanOptions
from slung.errors import ValidationError
from slung.planner.options import check_options

FIELDS = tuple(f.name for f in dataclasses.fields(ReplanOptions))


def check_replan_options(value: Any) -> ReplanOptions:
    """``value`` (None, a dict of :class:`~slung.ReplanOptions` fields or a ReplanOptions) as
    ReplanOptions; a ValidationError naming ``replan_options.<field>`` for a bad field."""
    if value is None:
        return ReplanOptions()
    if isinstance(value, ReplanOptions):
        options = value
    else:
        if not isinstance(value, dict):
            raise ValidationError("replan_options", f"must be a dict of ReplanOptions fields ({', '.join(FIELDS)}) "
                                  f"or None, got {type(value).__name__}")
        for key in value:
            if key not in FIELDS:
                raise ValidationError(f"replan_options.{key}", f"unknown field; ReplanOptions fields: {', '.join(FIELDS)}")
        for key in ("ipopt", "planner_options", "observer_noise"):
            if key in value and not isinstance(value[key], dict):
                raise ValidationError(f"replan_options.{key}", f"must be a dict, got {type(value[key]).__name__}")
        try:
            options = ReplanOptions(**value)
        except ValidationError as exc:
            raise ValidationError(f"replan_options.{exc.field}", exc.reason) from exc
    try:
        check_options(options.planner_options)
    except ValidationError as exc:
        field = exc.field.removeprefix("options").lstrip(".")
        raise ValidationError(f"replan_options.planner_options{'.' + field if field else ''}", exc.reason) from exc
    return options


def check_solver_options(options: ReplanOptions) -> None:
    """The ``ipopt`` and ``planner_options`` of ``options`` (run by ``ReplanOptions`` itself):
    ``ipopt`` a dict of IPOPT options checked against IPOPT's own list, ``planner_options`` a
    dict of :func:`slung.plan` options (its IPOPT options belong in ``ipopt``); a
    ValidationError naming ``ipopt.<option>`` / ``planner_options.<option>``."""
    from slung.planner.ipopt_options import check_ipopt

    check_ipopt(options.ipopt, "ipopt")
    if not isinstance(options.planner_options, dict):
        raise ValidationError("planner_options", f"must be a dict of slung.plan options, got "
                              f"{type(options.planner_options).__name__}")
    if "ipopt" in options.planner_options:
        raise ValidationError("planner_options.ipopt", "the re-plans' IPOPT options are ReplanOptions.ipopt")
    try:
        check_options(options.planner_options)
    except ValidationError as exc:
        field = exc.field.removeprefix("options").lstrip(".")
        raise ValidationError(f"planner_options{'.' + field if field else ''}", exc.reason) from exc


#: s: the longest control period a re-planner accepts (its observer's gains iterate a model
#: step of this length; 10^9 s made its Riccati recursion overflow)
MAX_DT = 1.0
MAX_HOLD = 3600.0


def check_replanner(scenario: Any, plan: Any, dt: Any, options: Any, gains: Any, hold: Any) -> tuple[float, ReplanOptions, float]:
    """The arguments of :class:`slung.Replanner`, checked before anything is built: ``(dt,
    options, hold)``. ``scenario`` a :class:`slung.Scenario`, ``plan`` a successful
    :class:`slung.Plan` for the same team (its system), ``dt`` a control period in s
    (0, :data:`MAX_DT`], ``options`` None, a :class:`ReplanOptions` or a dict of its fields,
    ``gains`` None or :class:`~slung.control.TrackerGains`, ``hold`` s in [0, :data:`MAX_HOLD`].

    Raises:
        ValidationError: naming the argument (``options.<field>`` for a field of a dict).
    """
    from slung.control.tracker import TrackerGains
    from slung.infra.untrusted import check_number
    from slung.planner.result import Plan
    from slung.scenario import Scenario

    if not isinstance(scenario, Scenario):
        raise ValidationError("scenario", f"must be a slung.Scenario, got {type(scenario).__name__}")
    if not isinstance(plan, Plan):
        raise ValidationError("plan", f"must be a slung.Plan (slung.plan(scenario), or slung.Plan.load(path)), "
                              f"got {type(plan).__name__}")
    if not plan.success:
        raise ValidationError("plan", f"a re-planner starts from a successful plan, got {plan.status.value}")
    if plan.scenario.system.to_dict() != scenario.system.to_dict():
        mine, theirs = scenario.system, plan.scenario.system
        what = (f"{theirs.n} UAVs, the scenario's team {mine.n}" if theirs.n != mine.n
                else "another team (masses, cables) than the scenario's")
        raise ValidationError("plan", f"is a plan for {what} ({plan.scenario.name!r} for {scenario.name!r})")
    dt = check_number("dt", dt, low=0.0, high=MAX_DT, low_open=True, what=f"a control period in s in (0, {MAX_DT:g}]")
    hold = check_number("hold", hold, low=0.0, high=MAX_HOLD)
    if gains is not None and not isinstance(gains, TrackerGains):
        raise ValidationError("gains", f"must be None or a slung.control.TrackerGains, got {type(gains).__name__}")
    if options is not None and not isinstance(options, (ReplanOptions, dict)):
        raise ValidationError("options", f"must be None, a slung.ReplanOptions or a dict of its fields "
                              f"({', '.join(FIELDS)}), got {type(options).__name__}")
    try:
        checked = check_replan_options(options)
    except ValidationError as exc:
        raise ValidationError(exc.field.replace("replan_options", "options", 1), exc.reason) from exc
    return dt, checked, hold


# ---- injected faults (benchmarks, tests) ---------------------------------------------------------
class InjectedSolverFault(RuntimeError):
    """What :func:`inject_solver_faults` raises inside a re-plan's solve."""


@contextlib.contextmanager
def inject_solver_faults(rate: float, seed: int = 0) -> Iterator[dict[str, int]]:
    """Within the block, a share ``rate`` of the re-plans (drawn with ``seed``) raise
    :class:`InjectedSolverFault` inside their solve (``slung.closedloop.replanning.solve_replan``), as a
    solver crash would: the re-planner must keep the plan in force and fly on. Yields counts
    ``{"replans": ..., "injected": ...}``."""
    import numpy as np

    import slung.closedloop.replanning as replanning
    from slung.infra.untrusted import check_number

    rate = check_number("rate", rate, low=0.0, high=1.0)
    rng, counts = np.random.default_rng(seed), {"replans": 0, "injected": 0}
    original = replanning.solve_replan

    def faulty(*args: Any, **kwargs: Any):
        counts["replans"] += 1
        if rng.random() < rate:
            counts["injected"] += 1
            raise InjectedSolverFault("injected solver fault")
        return original(*args, **kwargs)

    replanning.solve_replan = faulty
    try:
        yield counts
    finally:
        replanning.solve_replan = original
