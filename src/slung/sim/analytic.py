"""Analytic backend: the rigid-cable point-mass model (paper Section 2) integrated by RK4.

The model is :class:`slung.fast_model.FastModel` (batched numpy, checked against the symbolic
:class:`slung.dynamics.Model` by ``tests/test_sim_analytic.py``); :class:`AnalyticSim` steps
many copies of it at once.
"""

from __future__ import annotations

import numpy as np

from slung import kinematics
from slung.errors import ValidationError
from slung.fast_model import FastModel
from slung.system import System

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
        ut = np.ascontiguousarray(np.asarray(u, dtype=float).T)
        ft = None if payload_force is None else np.ascontiguousarray(np.asarray(payload_force, dtype=float).T)
        for _ in range(self.substeps):
            self._rotations += 1
            if self._rotations > _EXACT_EVERY:  # bound the rounding that rotations accumulate
                self._trig, self._rotations = None, 0
            self._x, tension, self._trig = self.model.rk4_stepped(self._x, ut, self.dt, ft, self._trig)
            self.tension = tension.T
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
