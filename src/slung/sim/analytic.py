"""Analytic backend: the rigid-cable point-mass model (paper Section 2) integrated by RK4.

The model is :class:`slung.model.fast_model.FastModel` (batched numpy, checked against the symbolic
:class:`slung.model.dynamics.Model` by ``tests/test_sim_analytic.py``); :class:`AnalyticSim` steps
many copies of it at once.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np

from slung.errors import ValidationError
from slung.model import kinematics
from slung.model.fast_model import FastModel
from slung.model.system import System

__all__ = ["AnalyticSim", "FastModel"]

# RK4 steps after which a simulator recomputes the cos/sin it carries from step to step
_EXACT_EVERY = 64


class AnalyticSim:
    """Batched simulator of ``num`` copies of one system: RK4 of the model at a fixed step.

    The states are stored transposed, ``(nx, B)``, because the batched model is fastest on
    contiguous rows; the accessors return the usual ``(B, ...)`` layout.

    Args:
        system: the team.
        num: number of parallel copies (batch size B).
        dt: integration step (s); :meth:`step` advances ``substeps`` of them.
        substeps: RK4 steps per :meth:`step` call.

    Attributes:
        tension: cable tensions (B, n) at the start of the last step (N; negative = the rigid
            model would need the cable to push).
    """

    backend = "analytic"

    def __init__(self, system: System, num: int = 1, dt: float = 0.02, substeps: int = 1) -> None:
        if isinstance(num, bool) or not isinstance(num, (int, np.integer)) or num < 1:
            raise ValidationError("num", f"must be an integer >= 1, got {num!r}")
        if not dt > 0:
            raise ValidationError("dt", f"must be > 0, got {dt!r}")
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
            raise ValidationError("substeps", f"must be an integer >= 1, got {substeps!r}")
        self.system, self.num, self.dt, self.substeps = system, int(num), float(dt), int(substeps)
        self.model = FastModel(system)
        self._x = np.zeros((system.nx, self.num))
        self._trig: tuple[np.ndarray, ...] | None = None
        self._rotations = 0
        self.tension = np.zeros((self.num, system.n))
        self.time = np.zeros(self.num)
        # one copy: the compiled step (one C call per RK4 step instead of four numpy model
        # evaluations), where the model's functions compile (:func:`single_step_function`)
        self._single: Any = single_step_function(system.n) if self.num == 1 else None

    @property
    def control_dt(self) -> float:
        """Length (s) of one :meth:`step`."""
        return self.dt * self.substeps

    @property
    def x(self) -> np.ndarray:
        """States (B, nx) (a view)."""
        return self._x.T

    def set_state(self, x: np.ndarray, index: np.ndarray | slice | None = None) -> None:
        """Set states (B, nx) (or of the rows ``index``) and zero their clocks."""
        index = slice(None) if index is None else index
        self._x[:, index] = np.asarray(x, dtype=float).T
        self._trig = None  # cos/sin of the state's angles, kept while the simulator steps on
        self.time[index] = 0.0
        self.tension[index] = 0.0

    def set_parameters(self, payload_mass: np.ndarray, cable_length: np.ndarray) -> None:
        """Fly other physical parameters than the system's, per copy: payload masses (B,) kg and
        cable lengths (B, n) m (the disturbances "payload mass / cable length mismatch").
        Set the states afterwards: a UAV's position depends on its cable's length."""
        m_p = np.asarray(payload_mass, dtype=float).reshape(self.num)
        length = np.asarray(cable_length, dtype=float).reshape(self.num, self.system.n)
        if not (np.all(m_p > 0) and np.all(length > 0)):
            raise ValidationError("payload_mass" if not np.all(m_p > 0) else "cable_length", "must be > 0")
        model = self.model
        model.m_p, model.l, model.l_col = m_p, length, np.ascontiguousarray(length.T)

    def step(self, u: np.ndarray, payload_force: np.ndarray | None = None) -> None:
        """Advance every copy by ``control_dt`` with thrusts u (B, nu) (N, world frame) and an
        optional external payload force (B, 3) N held."""
        if self._single is not None and payload_force is None:
            self._step_single(np.asarray(u, dtype=float).reshape(-1))
            return
        ut = np.ascontiguousarray(np.asarray(u, dtype=float).T)
        ft = None if payload_force is None else np.ascontiguousarray(np.asarray(payload_force, dtype=float).T)
        for _ in range(self.substeps):
            self._rotations += 1
            if self._rotations > _EXACT_EVERY:  # bound the rounding that rotations accumulate
                self._trig, self._rotations = None, 0
            self._x, tension, self._trig = self.model.rk4_stepped(self._x, ut, self.dt, ft, self._trig)
            self.tension = tension.T
        self.time += self.control_dt

    def _step_single(self, u: np.ndarray) -> None:
        """:meth:`step` of the one copy by the compiled step: the same RK4 steps, the tensions at
        the start of the last (the numpy path's values to rounding)."""
        model, n = self.model, self.system.n
        theta = np.concatenate([np.ravel(model.m_p)[:1], model.m, np.ravel(model.l)[:n], [model.g]])
        x = self._x[:, 0]
        for _ in range(self.substeps):
            new, tension = self._single(x, u, theta, self.dt)
            x = np.asarray(new).reshape(-1)
        self._x = x.reshape(-1, 1).copy()
        self.tension = np.asarray(tension).reshape(1, n)
        self._trig, self._rotations = None, 0
        self.time += self.control_dt

    # kinematics of the current state, (B, ...) layout
    def payload_position(self) -> np.ndarray:
        """(B, 3) m."""
        return self._x[:3].T

    def payload_velocity(self) -> np.ndarray:
        """(B, 3) m/s."""
        nq = self.system.nq
        return self._x[nq : nq + 3].T

    def uav_positions(self) -> np.ndarray:
        """(B, n, 3) m."""
        return self.model.uav_positions(self.x)

    def uav_velocities(self) -> np.ndarray:
        """(B, n, 3) m/s."""
        return self.model.uav_velocities(self.x)

    def uav_kinematics(self) -> tuple[np.ndarray, np.ndarray]:
        """UAV positions (B, n, 3) m and velocities (B, n, 3) m/s in one pass over the
        contiguous state rows (what the environments read every step)."""
        nq, x = self.system.nq, self._x
        al, be = x[3:nq:2], x[4:nq:2]  # (n, B)
        ald, bed = x[nq + 3::2], x[nq + 4::2]
        if self._trig is None:
            self._trig = (np.cos(al), np.sin(al), np.cos(be), np.sin(be))
        ca, sa, cb, sb = self._trig
        ex, ey, ez = kinematics.cable_components(self._trig)  # the cable unit vectors, (n, B) each
        l = self.model.l_col
        pos = np.empty((self.num, self.system.n, 3))
        vel = np.empty_like(pos)
        pos[..., 0], pos[..., 1], pos[..., 2] = (x[0] + l * ex).T, (x[1] + l * ey).T, (x[2] + l * ez).T
        sbd = sb * bed
        vel[..., 0] = (x[nq] - l * (sa * cb * ald + ca * sbd)).T
        vel[..., 1] = (x[nq + 1] + l * (ca * cb * ald - sa * sbd)).T
        vel[..., 2] = (x[nq + 2] + l * cb * bed).T
        return pos, vel


@cache
def single_step_function(n: int) -> Any:
    """``(x (nx), u (nu), theta (2n+2), h) -> (x after one RK4 step of length h, tensions (n)
    at x)`` for ``n`` UAVs, compiled to C (:mod:`slung.model.compiled`); None where nothing is compiled
    (``SLUNG_COMPILE=0``, no C compiler, a failed compile): the numpy model steps then. The one
    copy of a single environment steps through it (a CasADi call costs less than the numpy
    model's per-call overhead at B = 1)."""
    from slung.model.compiled import compiled_or_vm, wanted

    if not wanted():
        return None
    import casadi as ca

    from slung.model.dynamics import rk4_step_function, symbolic_model

    model, nq = symbolic_model(n), 3 + 2 * n
    x, u = ca.SX.sym("x", 2 * nq), ca.SX.sym("u", 3 * n)
    theta, h = ca.SX.sym("theta", 2 * n + 2), ca.SX.sym("h")
    step = ca.Function("single_env_step", [x, u, theta, h],
                       [rk4_step_function(n)(x, u, theta, h), model.tension(x[:nq], x[nq:], u, theta)])
    functions, compiled = compiled_or_vm([step], "the single environment's step")
    return functions[0] if compiled else None
