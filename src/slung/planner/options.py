"""The planner's options (``slung.plan(..., options=...)``): their defaults, types and ranges.

:class:`PlannerOptions` types them; :func:`check_options` fills in the defaults and names the
option of any bad value. Why the defaults are what they are: ``docs/design-notes/``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Literal, TypedDict

import numpy as np

from slung.choices import FLOOR_MODES, MULTIPLIER_GUESSES, FloorMode, MultiplierGuess
from slung.errors import ValidationError
from slung.planner.layout import NLP_OPTIONS


class PlannerOptions(TypedDict, total=False):
    """Planner options; every key optional in a call (:data:`DEFAULT_OPTIONS` fills the rest).
    Lengths in m, speeds in m/s, forces in N, angles in rad."""

    steps: int
    sides: int
    prune_margin: float | None
    node_prune_margin: float | Literal["auto"] | None
    multiplier_guess: MultiplierGuess
    regularization: float
    t_final_max_factor: float
    cable_samples: int
    clearance_margin: float
    floor: FloorMode
    floor_margin: float
    separation_margin: float
    tension_margin: float
    velocity_margin: float
    angle_margin: float
    interior_points: int
    angle_rate_rows: bool
    soft_ranges: bool
    verify: bool
    verify_substeps: int
    refine_past_limit: bool
    ipopt: dict[str, Any]


# planner options (``options=``) and their defaults; "ipopt" holds raw IPOPT options
DEFAULT_OPTIONS: PlannerOptions = {
    "steps": 1,               # RK4/Euler sub-steps per interval
    "sides": 8,               # prism sides standing for a cylinder obstacle (dual model)
    "prune_margin": 1.0,      # m; obstacles farther than this from the guess are left out (None: keep all)
    "node_prune_margin": "auto",  # m; dual model: switch off (node, obstacle, cuboid) pairs this far apart (planner.pairs); "auto": 0.5 m for teams of 6 or more
    "multiplier_guess": "face",  # dual model: "face" (closed-form certificate) or "zero"
    "regularization": 0.1,    # weight of sum |u_{k+1} - u_k|^2 / N (thrusts in weights); see the note below
    "t_final_max_factor": 4.0,  # t_N <= factor x the straight-line lower bound
    "cable_samples": 1,       # distance model: cylinders inside each cable
    "clearance_margin": 0.04,  # m added to d_s at the nodes (clearance is held only there); see the note below
    "floor": "auto",          # "on": bound the payload above the floor at the nodes; "auto": once verify finds it below
    "floor_margin": 0.02,     # m added to the floor bound on the payload at the nodes (planner.floor)
    "separation_margin": 0.0,  # m added to d_u in the NLP
    "tension_margin": 0.0,    # N added to T_min in the NLP
    "velocity_margin": 0.0,   # m/s taken off the payload velocity limit in the NLP
    "angle_margin": 0.0,      # rad taken off both ends of every swing range away from start and goal
    "verify": True,           # False: success is IPOPT's convergence alone, unchecked (coarse plans for data)
    "verify_substeps": 20,    # RK4 steps per interval of the verify every converged plan passes (slung.verify's substeps)
    "interior_points": 3,     # Hermite points per interval with angle/velocity/separation limits
    "angle_rate_rows": False,  # True: the never-active angle-rate rows of older NLPs (ProblemShape)
    "soft_ranges": False,     # True: swing ranges as soft constraints (a plan from a state past them: the least-violating one)
    "refine_past_limit": True,  # a time-limited call builds the NLP a refinement needs even past its limit
    "ipopt": {},
}

# Smaller regularization weights let the thrusts chatter and find worse minima
# (docs/design-notes/regularization.md). Clearance is held at the nodes only, and a cuboid passing
# a corner comes closer between them (docs/design-notes/clearance-margin.md).

NUMBERS = (int, float, np.integer, np.floating)


# what each numeric option may be: (integer?, smallest allowed, whether the smallest is allowed)
_OPTION_RANGES: dict[str, tuple[bool, float, bool]] = {
    "steps": (True, 1, True), "sides": (True, 3, True), "cable_samples": (True, 0, True),
    "verify_substeps": (True, 2, True),
    "interior_points": (True, 0, True), "prune_margin": (False, 0.0, True), "node_prune_margin": (False, 0.0, True),
    "regularization": (False, 0.0, True), "t_final_max_factor": (False, 1.0, False),
    "clearance_margin": (False, 0.0, True), "floor_margin": (False, 0.0, True),
    "separation_margin": (False, 0.0, True), "tension_margin": (False, 0.0, True),
    "velocity_margin": (False, 0.0, True), "angle_margin": (False, 0.0, True),
}

# the options that the NLP's own declarations add (a scalar parameter's option, slung.planner.layout)
for _key, (_default, _range) in NLP_OPTIONS.items():
    DEFAULT_OPTIONS[_key], _OPTION_RANGES[_key] = _default, _range  # type: ignore[literal-required]

_KEEP_ALL = {"prune_margin": "obstacle", "node_prune_margin": "pair"}  # options where None keeps everything


def check_options(options: Mapping[str, Any] | None) -> dict[str, Any]:
    """The planner options with defaults filled in; a :class:`ValidationError` naming
    ``options.<key>`` for an unknown key or a value of the wrong type or range."""
    if options is not None and not isinstance(options, Mapping):
        raise ValidationError("options", f"must be a dict of planner options, got {type(options).__name__}")
    opts = dict(DEFAULT_OPTIONS)
    for key, value in (options or {}).items():
        if key not in DEFAULT_OPTIONS:
            raise ValidationError(f"options.{key}", f"unknown planner option; known: {', '.join(DEFAULT_OPTIONS)}")
        opts[key] = value
    for key, allowed in (("multiplier_guess", MULTIPLIER_GUESSES), ("floor", FLOOR_MODES)):
        if opts[key] not in allowed:
            raise ValidationError(f"options.{key}", f"must be one of {', '.join(allowed)}, got {opts[key]!r}")
    for key in ("angle_rate_rows", "soft_ranges", "verify", "refine_past_limit"):
        if not isinstance(opts[key], (bool, np.bool_)):
            raise ValidationError(f"options.{key}", f"must be True or False, got {opts[key]!r}")
    from slung.planner.ipopt_options import check_ipopt

    opts["ipopt"] = check_ipopt(opts["ipopt"], "options.ipopt")  # against IPOPT's own option list
    for key, (integer, low, inclusive) in _OPTION_RANGES.items():
        value = opts[key]
        if key == "node_prune_margin" and isinstance(value, str) and value == "auto":
            continue
        keep_all = key in _KEEP_ALL and (value is None or value == math.inf)  # keep every obstacle / pair
        if keep_all:
            continue
        kinds = (int, np.integer) if integer else NUMBERS
        ok = (not isinstance(value, bool) and isinstance(value, kinds) and math.isfinite(value)
              and (value >= low if inclusive else value > low))
        if not ok:
            what = "an integer" if integer else "a finite number"
            also = f" (or None / inf: keep every {_KEEP_ALL[key]})" if key in _KEEP_ALL else ""
            also += ' (or "auto")' if key == "node_prune_margin" else ""
            raise ValidationError(f"options.{key}",
                                  f"must be {what} {'>=' if inclusive else '>'} {low}{also}, got {value!r}")
    return opts
