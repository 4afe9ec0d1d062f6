"""The re-planner's options, :class:`ReplanOptions` (``slung.ReplanOptions``), and their checks:
given as plain data (env keywords, CLI ``KEY=VALUE`` pairs, JSON metadata) they are checked
into a ReplanOptions with errors naming ``replan_options.<field>``. The environments (``expert="replan"``) and ``slung dataset demos``
read them here."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

from slung.closedloop.estimation import ObserverNoise
from slung.control.integral import INTEGRAL_GAIN, INTEGRAL_LIMIT
from slung.errors import ValidationError
from slung.infra.untrusted import check_number
from slung.planner.options import check_options

ObstaclePrediction = Literal["known", "constant-velocity"]
SoftRanges = Literal["never", "outside", "always"]
SOFT_RANGES: tuple[str, ...] = get_args(SoftRanges)


@dataclass(frozen=True)
class ReplanOptions:
    """How :class:`~slung.closedloop.replanning.Replanner` re-plans (times in s).

    Attributes:
        period: time between re-plans (10 Hz by default).
        time_limit: wall-clock limit of one re-plan (:func:`slung.plan`'s ``time_limit``): 0.2 s
            keeps a re-plan's wall time under 250 ms, and cuts about one re-plan in five
            (forest-3uav closed loop; docs/replanning.md).
        delay: ``"measured"`` (a plan takes effect its solve's wall time after its
            measurement) or a fixed delay in s.
        min_remaining: no re-plan when the newest plan has less than this left.
        obstacles: what a re-plan assumes of the obstacles' future: ``"known"`` (their
            velocities) or ``"constant-velocity"`` (estimated from the last two measured poses).
        integral_gain: N per (m s) of integrated payload error, on every UAV.
        integral_limit: bound (N) of the integral term per axis and UAV.
        ipopt: IPOPT options of the re-plans, over the planner's (see :data:`~slung.closedloop.replanning.REPLAN_IPOPT`).
        planner_options: other :func:`slung.plan` options of the re-plans.
        soft_ranges: when a re-plan makes the swing ranges and the payload velocity limit soft
            (the planner option ``soft_ranges``: the least-violating plan from the state as
            measured): ``"never"`` (the measured state is brought 1 mm / mrad inside them
            first), ``"outside"`` (only a re-plan from a measured state past them) or
            ``"always"``.
        replan: False flies the first plan with the tracker and its integral term and never
            re-plans: the ablation that tells what the re-plans add.
        trigger: None re-plans every period; a distance (m) re-plans only when the measured
            payload is farther than that from where the plan in force puts it (event-triggered:
            a plan that is being flown well is left alone).
        observer: True re-plans from the estimate of a :class:`~slung.closedloop.estimation.StateObserver`
            updated every control step (the model's prediction corrected by the measurements),
            False from each raw measurement.
        observer_noise: :class:`~slung.closedloop.estimation.ObserverNoise` fields over its defaults
            (the environments' sensor noise, the model's error).
        resume: True warm-starts the re-plan after one its time limit cut from that one's last
            iterate (the work done carries over, as in real-time iteration schemes), False from
            the plan in force again.
        compute_slowdown: the re-plans as on a machine this many times slower: every re-plan's
            measured delay (``delay="measured"``) times it, and its solve's time limit divided by
            it (the iterations a slower machine does within ``time_limit``). 1: this machine.
            A fixed ``delay`` is left as it is.
        fallback: True flies a contingency (brake, hold or evade; :mod:`slung.closedloop.contingency`)
            whenever the plan in force meets the estimated world within ``guard["horizon"]``
            (2 s), until a plan that does not takes effect; False flies the plan in force
            whatever (the check still counts those steps: ``Replanner.safety``).
        fly_iterates: True flies the last iterate of a re-plan that did not succeed (its time
            limit cut it, or IPOPT gave up) when it is nearly feasible (constraint violation
            at most :data:`~slung.closedloop.replanning.ITERATE_VIOLATION`) and its next ``accept_horizon`` s pass the check against the
            estimated world: real-time iteration, the next re-plan continuing from it.
        accept_horizon: seconds of such an iterate that must be clear of the estimated world.
        fallback_time_limit: the time limit of a re-plan made while the fallback flies (the
            team braked or evading, safe for now: the re-plan may take longer to find the way
            on); None: ``time_limit``.
        fresh_guess: True warm-starts a re-plan made while the fallback flies (in a world with
            moving obstacles) not from the plan in force shifted but from the held state: hold
            until the rest of the first plan, from its point nearest the team, is clear of the
            obstacles as predicted, then fly it
            (:func:`slung.closedloop.contingency.wait_then_go_guess` with ``along``); with
            ``resume``, the held re-plan after one its time limit cut (the team held still)
            goes on from that one's last iterate instead, shifted by the time passed but no
            further than the wait it begins with. False: the shifted plan, as every other re-plan.
        guard: :class:`~slung.closedloop.contingency.GuardOptions` fields over its defaults.
        clock: what a re-plan's measured delay and its time limit count: ``"wall"`` (the wall
            clock: on a machine busy with other work the re-plans get less done and take
            effect later than on an idle one) or ``"cpu"`` (the re-planning thread's CPU time:
            what the solve costs on a core of its own, whatever else the machine runs).
    """

    period: float = 0.1
    time_limit: float = 0.2
    delay: float | Literal["measured"] = "measured"
    min_remaining: float = 0.4
    obstacles: ObstaclePrediction = "known"
    integral_gain: float = INTEGRAL_GAIN
    integral_limit: float = INTEGRAL_LIMIT
    ipopt: dict[str, Any] = field(default_factory=dict)
    planner_options: dict[str, Any] = field(default_factory=dict)
    soft_ranges: SoftRanges = "never"
    replan: bool = True
    trigger: float | None = None
    observer: bool = True
    observer_noise: dict[str, float] = field(default_factory=dict)
    resume: bool = True
    compute_slowdown: float = 1.0
    fallback: bool = True
    fly_iterates: bool = False
    accept_horizon: float = 2.0
    fallback_time_limit: float | None = 1.0
    fresh_guess: bool = True
    guard: dict[str, Any] = field(default_factory=dict)
    clock: Literal["wall", "cpu"] = "wall"

    def __post_init__(self) -> None:
        if self.clock not in ("wall", "cpu"):
            raise ValidationError("clock", f"must be 'wall' or 'cpu', got {self.clock!r}")
        if self.soft_ranges not in SOFT_RANGES:
            raise ValidationError("soft_ranges", f"must be one of {', '.join(SOFT_RANGES)}, got {self.soft_ranges!r}")
        for name in ("fallback", "fly_iterates", "fresh_guess", "observer", "resume", "replan"):
            if not isinstance(getattr(self, name), bool):
                raise ValidationError(name, f"must be True or False, got {getattr(self, name)!r}")
        check_number("fallback_time_limit", self.fallback_time_limit, low=0.0, low_open=True, allow_none=True,
                     what="None or seconds > 0")
        check_number("accept_horizon", self.accept_horizon, low=0.0, low_open=True, what="a number of seconds > 0")
        from slung.closedloop.contingency import GuardOptions

        check_nested("guard", self.guard, GuardOptions)
        check_number("compute_slowdown", self.compute_slowdown, low=0.0, low_open=True, what="a finite factor > 0")
        check_nested("observer_noise", self.observer_noise, ObserverNoise,
                     lambda nested: f"observer_noise.{nested.removeprefix('noise.')}")
        check_number("trigger", self.trigger, low=0.0, allow_none=True, what="None or a distance in m >= 0")
        for name in ("period", "time_limit", "min_remaining", "integral_gain", "integral_limit"):
            check_number(name, getattr(self, name), low=0.0, low_open=name in ("period", "time_limit"),
                         what="a finite number >= 0 (> 0 for period and time_limit)")
        if self.delay != "measured":
            check_number("delay", self.delay, low=0.0, what="'measured' or a number of seconds >= 0")
        if self.obstacles not in ("known", "constant-velocity"):
            raise ValidationError("obstacles", f"must be 'known' or 'constant-velocity', got {self.obstacles!r}")
        check_solver_options(self)  # ipopt against IPOPT's option list, planner_options as slung.plan's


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
    if "soft_ranges" in options.planner_options:
        raise ValidationError("planner_options.soft_ranges", "the re-plans' soft ranges are ReplanOptions.soft_ranges "
                              f"(one of {', '.join(SOFT_RANGES)})")
    try:
        check_options(options.planner_options)
    except ValidationError as exc:
        field = exc.field.removeprefix("options").lstrip(".")
        raise ValidationError(f"planner_options{'.' + field if field else ''}", exc.reason) from exc


#: s: the longest control period a re-planner accepts (its observer's gains iterate a model
#: step of this length; 10^9 s made its Riccati recursion overflow)
MAX_DT = 1.0
#: s: the shortest (10 kHz; a shorter one tabulates the plan in millions of steps, and a
#: subnormal one in infinitely many)
MIN_DT = 1e-4
MAX_HOLD = 3600.0


def check_replanner(scenario: Any, plan: Any, dt: Any, options: Any, gains: Any, hold: Any) -> tuple[float, ReplanOptions, float]:
    """The arguments of :class:`slung.Replanner`, checked before anything is built: ``(dt,
    options, hold)``. ``scenario`` a :class:`slung.Scenario`, ``plan`` a successful
    :class:`slung.Plan` for the same team (its system), ``dt`` a control period in s
    [:data:`MIN_DT`, :data:`MAX_DT`], ``options`` None, a :class:`ReplanOptions` or a dict of its fields,
    ``gains`` None or :class:`~slung.control.TrackerGains`, ``hold`` s in [0, :data:`MAX_HOLD`].

    Raises:
        ValidationError: naming the argument (``options.<field>`` for a field of a dict).
    """
    from slung.control.tracker import TrackerGains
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
    dt = check_number("dt", dt, low=MIN_DT, high=MAX_DT, what=f"a control period in s in [{MIN_DT:g}, {MAX_DT:g}]")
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


def check_nested(name: str, value: Any, options_class: type, rename: Callable[[str], str] | None = None) -> None:
    """``value``: a dict of some of ``options_class``'s fields that builds one, else a
    :class:`ValidationError` naming ``name`` (or the nested field the class names, through
    ``rename``)."""
    fields = options_class.__dataclass_fields__  # type: ignore[attr-defined]
    if not isinstance(value, dict) or set(value) - set(fields):
        raise ValidationError(name, f"must be a dict of {', '.join(fields)}, got {value!r}")
    try:
        options_class(**value)
    except ValidationError as exc:
        raise ValidationError(exc.field if rename is None else rename(exc.field), exc.reason) from exc
