"""The planner's result: :class:`Plan` (trajectory, solver figures, provenance), saved as .npz."""

from __future__ import annotations

import enum
import io
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slung.errors import ValidationError
from slung.infra.atomic import atomic_write_bytes
from slung.infra.untrusted import NpzArchive, check_path, parse_json, save_error
from slung.planner.transcription import step_numeric

FORMAT_VERSION = 1


class PlanStatus(str, enum.Enum):
    """What the planner reached: IPOPT's return status, mapped, or ``unverified`` for a
    converged plan that fails :func:`slung.verify` (``success`` only for ``solved``, which is
    always verified)."""

    SOLVED = "solved"
    INFEASIBLE = "infeasible"
    MAX_ITER = "max_iter"
    TIME_LIMIT = "time_limit"
    ERROR = "error"
    UNVERIFIED = "unverified"  # IPOPT converged, but the plan fails verify (slung.planner.refine)


_IPOPT_STATUS = {
    "Solve_Succeeded": PlanStatus.SOLVED,
    "Solved_To_Acceptable_Level": PlanStatus.SOLVED,
    "Infeasible_Problem_Detected": PlanStatus.INFEASIBLE,
    "Restoration_Failed": PlanStatus.INFEASIBLE,
    "Not_Enough_Degrees_Of_Freedom": PlanStatus.INFEASIBLE,
    "Maximum_Iterations_Exceeded": PlanStatus.MAX_ITER,
    "Maximum_WallTime_Exceeded": PlanStatus.TIME_LIMIT,
    "Maximum_CpuTime_Exceeded": PlanStatus.TIME_LIMIT,
    "User_Requested_Stop": PlanStatus.TIME_LIMIT,  # only the planner's deadline asks IPOPT to stop
}


def map_status(return_status: str) -> PlanStatus:
    """IPOPT ``return_status`` -> :class:`PlanStatus` (anything unknown is an error)."""
    return _IPOPT_STATUS.get(return_status, PlanStatus.ERROR)


@dataclass(frozen=True)
class Plan:
    """A planned transport: node trajectory, solver figures and where it came from.

    Attributes:
        status, success, message: outcome; ``message`` is a readable reason.
        t_final: t_N (s).
        times: (N+1,) node times (s).
        states: (N+1, nx) node states ``[q, qdot]``.
        controls: (N, nu) thrusts (N), held constant on each interval.
        tensions: (N, n) cable tensions (N) at each node under its control.
        multipliers: solver vectors for warm starts: ``x`` (primal), ``lam_g``, ``lam_x`` (IPOPT),
            ``obca_lambda`` (N-1, O, n, m) and ``obca_mu`` (N-1, O, n, 6) for the dual model,
            ``kept_obstacles`` (indices in the NLP).
        stats: ``iterations``, ``solve_time_s``, ``build_time_s``, ``prepare_time_s``,
            ``objective``, ``constraint_violation``, ``return_status``; ``build_time_s`` is this call's
            build (0 when the problem shape was built before; ``shape_build_time_s`` its build);
            ``rounds`` (IPOPT solves
            of the last NLP) and ``pairs_off`` (pairs left switched off, :mod:`slung.planner.pairs`);
            ``obstacles_added`` when obstacles left out at the guess were put back (iterations and
            times then add up every solve).
        scenario: the :class:`~slung.Scenario` planned for.
        options: ``collision``, ``integrator``, ``nodes``, ``steps``, ``solver`` and the rest.
    """

    status: PlanStatus
    message: str
    t_final: float
    times: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    tensions: np.ndarray
    scenario: Any
    options: dict[str, Any] = field(default_factory=dict)
    stats: dict[str, Any] = field(default_factory=dict)
    multipliers: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status is PlanStatus.SOLVED

    @property
    def nodes(self) -> int:
        return len(self.controls)

    # ---- evaluation between nodes -----------------------------------------------------------
    def sample(self, t: np.ndarray | float) -> np.ndarray:
        """States (..., nx) at times t (...) in s, re-integrated from the preceding node with its
        control by the plan's own transcription (Euler or RK4 sub-steps), so values at nodes are
        the node states and in between what the solver assumed. Times are clipped to [0, t_N]."""
        from slung.model.dynamics import Model

        integrator, steps = sample_settings(self.options)
        if self.nodes < 1 or not (math.isfinite(self.t_final) and self.t_final >= 0):
            raise ValidationError("plan", f"cannot sample a plan of {self.nodes} intervals and t_final = "
                                  f"{self.t_final} s (needs >= 1 interval and a finite t_final >= 0)")
        try:
            t = np.asarray(t, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValidationError("t", f"needs times in s, got {type(t).__name__} ({exc})") from None
        if not np.all(np.isfinite(t)):
            raise ValidationError("t", "times must be finite")
        t = np.clip(t, 0.0, self.t_final)
        flat = t.reshape(-1)
        dt = self.t_final / self.nodes
        if dt > 0:
            pos = flat / dt
            near = np.round(pos)
            # a time within rounding of a node is that node (tau = 0), not the end of the interval before
            pos = np.where(np.abs(pos - near) < 1e-9, near, pos)
            k = np.minimum(np.floor(pos).astype(int), self.nodes - 1)
        else:
            k = np.zeros(len(flat), int)
        tau = np.maximum(flat - k * dt, 0.0)
        model = Model(self.scenario.system)
        x = step_numeric(model.f, self.states[k], self.controls[k], tau, integrator, steps)
        at_end = flat >= self.t_final
        x[at_end] = self.states[-1]
        return x.reshape(*t.shape, -1)

    def payload(self, times: np.ndarray) -> np.ndarray:
        """Payload positions (T, 3) in m at ``times`` (T,)."""
        return self.sample(times)[..., :3]

    def uav_setpoints(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """UAV position and velocity setpoints ((T, n, 3) m, (T, n, 3) m/s) at ``times`` (T,):
        what the paper streamed to each UAV's Pixhawk."""
        from slung.model.dynamics import Model

        model = Model(self.scenario.system)
        x = self.sample(times)
        q, qd = self.scenario.system.split_x(x)
        return model.uav_positions(q), model.uav_velocities(q, qd)

    # ---- persistence --------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> Path:
        """Write one versioned ``.npz`` atomically (temporary file + rename).

        Raises:
            SaveError: (a SlungError and an OSError) a folder stands at ``path``, its folder
            cannot be made or written.
        """
        path = check_path(path)
        arrays: dict[str, np.ndarray] = {
            "format_version": np.array(FORMAT_VERSION),
            "times": self.times, "states": self.states, "controls": self.controls,
            "tensions": self.tensions, "t_final": np.array(self.t_final),
        }
        for key, value in self.multipliers.items():
            if value is not None:
                arrays[f"mult_{key}"] = np.asarray(value)
        meta = {"status": self.status.value, "message": self.message, "options": self.options,
                "stats": self.stats, "scenario_toml": self.scenario.to_toml()}
        arrays["meta_json"] = np.array(json.dumps(meta, default=_jsonable))
        buffer = io.BytesIO()
        np.savez_compressed(buffer, **arrays)  # type: ignore[arg-type]  # numpy's stub: allow_pickle
        try:
            atomic_write_bytes(path, buffer.getvalue())
        except OSError as exc:
            raise save_error(path, "plan", exc) from exc
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Plan:
        """Read a plan written by :meth:`save`.

        The file is untrusted: every array's dtype and shape is checked against the plan's
        scenario before it is read (at most ``MAX_PLAN_BYTES`` in all, ``MAX_NODES``
        intervals), the metadata's nesting is bounded, and the values are checked as
        :func:`check_plan` does.

        Raises:
            SlungError: the file cannot be read; ValidationError naming the field when it is not
            a slung plan file (its reason says so).
        """
        from slung.scenario import Scenario

        with NpzArchive(path, "plan", max_bytes=MAX_PLAN_BYTES) as npz:
            version = npz.array("format_version", "iu", ()).item()
            if version != FORMAT_VERSION:
                raise ValidationError("format_version", f"{path}: plan format version {version}, "
                                      f"this slung reads {FORMAT_VERSION}")
            meta = _load_meta(npz.array("meta_json", "U", ()).item(), path)
            # through the same checks as a scenario file (ranges included)
            scenario = _field(path, "scenario_toml", lambda: Scenario.from_toml(
                meta["scenario_toml"], validate=True, origin=f"{path}:scenario_toml"))
            sys, N = scenario.system, _intervals(npz, path)
            arrays = {name: npz.array(name, "f", shape) for name, shape in (
                ("times", (N + 1,)), ("states", (N + 1, sys.nx)), ("controls", (N, sys.nu)),
                ("tensions", (N, sys.n)), ("t_final", ()))}
            multipliers = _load_multipliers(npz, path, N, scenario)
        t_final = float(arrays.pop("t_final"))
        plan = cls(status=PlanStatus(meta["status"]), message=meta["message"], t_final=t_final,
                   scenario=scenario, options=meta["options"], stats=meta["stats"],
                   multipliers=multipliers, **arrays)
        check_plan(plan, path)
        return plan

    def summary(self) -> str:
        """One line: status, t_N, iterations and times."""
        s = self.stats if isinstance(self.stats, dict) else {}
        return (f"{self.status.value}: t_N = {self.t_final:.3f} s, {s.get('iterations', '?')} iterations, "
                f"build {_seconds(s.get('build_time_s'), 2)}, solve {_seconds(s.get('solve_time_s'), 3)}"
                f" — {self.message}")


MAX_PLAN_BYTES = 512 * 2**20  # uncompressed arrays of one plan file (a forest-4uav plan: ~1 MB)
MAX_NODES = 100_000  # intervals of a loaded plan
MAX_STEPS = 1000  # integrator sub-steps per interval that sample() re-integrates
_META_KEYS = {"status": str, "message": str, "options": dict, "stats": dict, "scenario_toml": str}
_MULTIPLIERS = ("x", "lam_g", "lam_x", "kept_obstacles", "obca_lambda", "obca_mu")


def _not_plan(path: Any) -> str:
    return f"{path} is not a slung plan file"


def _field(path: Any, name: str, make: Any) -> Any:
    """``make()``, with a ValidationError of another field renamed to ``name`` (and saying so)."""
    try:
        return make()
    except ValidationError as exc:
        raise ValidationError(name, f"{_not_plan(path)}: {exc}") from exc


def _load_meta(text: str, path: Any) -> dict[str, Any]:
    meta = _field(path, "meta_json", lambda: parse_json(text, "meta_json"))
    if not isinstance(meta, dict):
        raise ValidationError("meta_json", f"{_not_plan(path)}: meta_json is a {type(meta).__name__}, not an object")
    for key, kind in _META_KEYS.items():
        if not isinstance(meta.get(key), kind):
            raise ValidationError(f"meta_json.{key}", f"{_not_plan(path)}: needs a {kind.__name__}, "
                                  f"got {type(meta.get(key)).__name__}")
    if meta["status"] not in {s.value for s in PlanStatus}:
        raise ValidationError("meta_json.status", f"{_not_plan(path)}: unknown status {meta['status']!r}")
    return meta


def _intervals(npz: NpzArchive, path: Any) -> int:
    """N from the header of ``controls`` (nothing is read yet)."""
    shape = npz.shape("controls")
    if not shape or not 1 <= shape[0] <= MAX_NODES:
        raise ValidationError("controls", f"{_not_plan(path)}: plan array 'controls' has shape {shape}, "
                              f"needs (N, nu) with 1 <= N <= {MAX_NODES}")
    return shape[0]


def _load_multipliers(npz: NpzArchive, path: Any, N: int, scenario: Any) -> dict[str, np.ndarray]:
    """The solver vectors (1-D floats), ``kept_obstacles`` (distinct obstacle indices) and the
    dual model's ``obca_lambda`` (N-1, K, n, m) / ``obca_mu`` (N-1, K, n, 6), K kept obstacles."""
    names = [k[5:] for k in npz.names if k.startswith("mult_")]
    for name in names:
        if name not in _MULTIPLIERS:
            raise ValidationError(f"mult_{name}", f"{_not_plan(path)}: unknown multiplier {name!r}")
    n, n_obs = scenario.system.n, len(scenario.obstacles)
    mult: dict[str, np.ndarray] = {}
    K = None
    if "kept_obstacles" in names:
        kept = npz.array("mult_kept_obstacles", "iu", (None,))
        if len(set(kept.tolist())) != len(kept) or np.any(kept < 0) or np.any(kept >= n_obs):
            raise ValidationError("mult_kept_obstacles", f"{_not_plan(path)}: needs distinct obstacle indices "
                                  f"in [0, {n_obs}), got {kept.tolist()[:10]}")
        mult["kept_obstacles"] = kept.astype(np.int64)
        K = len(kept)
    for name in names:
        if name in ("x", "lam_g", "lam_x"):
            mult[name] = npz.array(f"mult_{name}", "f", (None,))
        elif name in ("obca_lambda", "obca_mu"):
            mult[name] = npz.array(f"mult_{name}", "f", (N - 1, K, n, 6 if name == "obca_mu" else None))
    if ("x" in mult) != ("lam_x" in mult) or ("x" in mult and mult["x"].shape != mult["lam_x"].shape):
        raise ValidationError("mult_lam_x", f"{_not_plan(path)}: x and lam_x need the same size")
    return mult


def check_plan(plan: Plan, path: Any = "plan") -> None:
    """The arrays of a plan fit its scenario and one another, its times run forward from 0 to
    t_final, and its options are ones :meth:`Plan.sample` can follow (a damaged or hand-edited
    file would otherwise fail later, inside verify or an env). A failed plan may carry what the
    solver left (NaN included): it is kept for inspection.

    Raises:
        ValidationError: naming the field.
    """
    sys, N = plan.scenario.system, len(plan.controls)
    expected = {"times": (N + 1,), "states": (N + 1, sys.nx), "controls": (N, sys.nu), "tensions": (N, sys.n)}
    for name, shape in expected.items():
        if np.shape(getattr(plan, name)) != shape:
            raise ValidationError(name, f"{_not_plan(path)}: plan array {name!r} has shape "
                                  f"{np.shape(getattr(plan, name))}, its scenario and {N} intervals need {shape}")
    if plan.success:  # every array of a solved plan finite: it is flown, verified, warm-started from
        arrays = {"t_final": plan.t_final, "times": plan.times, "states": plan.states, "controls": plan.controls,
                  "tensions": plan.tensions,
                  **{f"mult_{k}": v for k, v in (plan.multipliers or {}).items() if v is not None}}
        for name, value in arrays.items():
            try:
                finite = bool(np.all(np.isfinite(np.asarray(value, dtype=float))))
            except (TypeError, ValueError):
                finite = False
            if not finite:
                raise ValidationError(name, f"{_not_plan(path)}: a solved plan holding non-finite values in "
                                      f"{name!r}")
    if plan.t_final < 0 or math.isinf(plan.t_final):
        raise ValidationError("t_final", f"{_not_plan(path)}: t_final = {plan.t_final} s, needs a finite time >= 0")
    times = plan.times
    if np.all(np.isfinite(times)) and math.isfinite(plan.t_final):
        tol = 1e-6 * max(1.0, plan.t_final)
        if abs(times[0]) > tol or abs(times[-1] - plan.t_final) > tol or np.any(np.diff(times) < 0):
            raise ValidationError("times", f"{_not_plan(path)}: node times must rise from 0 to t_final = "
                                  f"{plan.t_final} s, got {times[0]} .. {times[-1]}")
    sample_settings(plan.options, path)


def sample_settings(options: Any, path: Any = "plan") -> tuple[str, int]:
    """``(integrator, steps)`` of a plan's options, checked: ``"euler"`` or ``"rk4"`` and an
    integer 1 .. ``MAX_STEPS``."""
    if not isinstance(options, dict):
        raise ValidationError("options", f"{_not_plan(path)}: options must be a dict, got {type(options).__name__}")
    integrator, steps = options.get("integrator", "rk4"), options.get("steps", 1)
    if integrator not in ("euler", "rk4"):
        raise ValidationError("options.integrator", f"{_not_plan(path)}: must be 'euler' or 'rk4', got {integrator!r}")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or not 1 <= steps <= MAX_STEPS:
        raise ValidationError("options.steps", f"{_not_plan(path)}: must be an integer 1 .. {MAX_STEPS}, got {steps!r}")
    return integrator, int(steps)


def _seconds(value: Any, digits: int) -> str:
    return f"{value:.{digits}f} s" if isinstance(value, (int, float)) and not isinstance(value, bool) else "? s"


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return str(value)
