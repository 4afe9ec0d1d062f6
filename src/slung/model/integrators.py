"""The explicit integration rules, written once for numpy arrays and CasADi expressions alike.

``rate`` maps a state to its derivative; the rules use only ``+`` and ``*`` on what it returns,
so the same function builds the planner's symbolic transcription
(:mod:`slung.planner.transcription`) and steps numpy states (:meth:`slung.model.dynamics.Model.rk4_step`).
:meth:`slung.model.fast_model.FastModel.rk4_stepped` is the one specialised RK4: it carries the cable
angles' cos/sin between stages, which a generic rule cannot.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

# states are np.ndarray or CasADi SX/MX expressions: typed Any
Rate = Callable[[Any], Any]


def euler_step(rate: Rate, x: Any, h: Any, k1: Any = None) -> Any:
    """One explicit Euler step ``x + h rate(x)`` of length ``h`` (s); ``k1``: ``rate(x)`` if
    the caller has it."""
    return x + h * (rate(x) if k1 is None else k1)


def rk4_step(rate: Rate, x: Any, h: Any, k1: Any = None) -> Any:
    """One classical Runge-Kutta step of length ``h`` (s):
    ``x + h / 6 (k1 + 2 k2 + 2 k3 + k4)``; ``k1``: ``rate(x)`` if the caller has it. The stages
    are evaluated in order k1, k2, k3, k4 (callers that record each stage rely on it)."""
    k1 = rate(x) if k1 is None else k1
    k2 = rate(x + 0.5 * h * k1)
    k3 = rate(x + 0.5 * h * k2)
    k4 = rate(x + h * k3)
    return x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
