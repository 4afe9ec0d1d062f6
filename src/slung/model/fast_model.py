"""The rigid-cable point-mass model (paper Section 2) in batched numpy: :class:`FastModel`.

The equations are those of :mod:`slung.model.dynamics` (n point-mass UAVs on rigid massless cables
to a point-mass payload), evaluated here in their Newton-Euler form so that many environments
step as one array operation (:class:`slung.sim.AnalyticSim` integrates it by RK4). With
``eta_i`` the cable directions and ``T_i`` the tensions,

    m_i xi_i'' = u_i - m_i g e3 - T_i eta_i,      m_p p'' = -m_p g e3 + sum_i T_i eta_i,

and the rigid-cable constraint ``|xi_i - p| = l_i`` (differentiated twice) gives the tensions
from ``(diag(1/m) + G / m_p) T = eta_i . u_i / m_i + l_i |eta_i'|^2`` with ``G_ij = eta_i . eta_j``.
The n x n solve is done by the Woodbury identity through one 3 x 3 matrix
``S = m_p I + sum_i m_i eta_i eta_i^T`` (explicit adjugate), so any n vectorises without LAPACK
calls. ``tests/test_sim_analytic.py`` checks ``qdd`` and the tensions against the symbolic
Euler-Lagrange model (:class:`slung.model.dynamics.Model`) to 1e-9 on random states: it is the same
model, written in the form that is fast in numpy (about 20x the throughput of the generic
translation of the symbolic graph).
"""

from __future__ import annotations

import numpy as np

from slung.model import kinematics
from slung.model.system import System


class FastModel:
    """Batched accelerations, tensions and kinematics of a :class:`~slung.System` (numpy).

    All methods take a leading batch shape ``...``; SI units, radians.
    """

    def __init__(self, system: System) -> None:
        self.system = system
        self.n, self.nq, self.nx = system.n, system.nq, system.nx
        self.m = np.asarray(system.uav_mass, dtype=float)  # (n,)
        self.l = np.asarray(system.cable_length, dtype=float)  # (n,)
        # floats, or per-copy arrays once AnalyticSim.set_parameters flies other parameters
        self.m_p: float | np.ndarray = float(system.payload_mass)
        self.g = float(system.g)
        self.m_col, self.l_col = self.m[:, None], self.l[:, None]  # broadcast over the batch

    def accelerations_and_tensions(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``qdd (..., nq)`` and tensions ``T (..., n)`` (N) for states x (..., nx), thrusts u (..., nu)."""
        xt, ut, single = _columns_of(x, u)
        qdd, tension = self.columns(xt, ut)
        qdd, tension = np.moveaxis(qdd, 0, -1), np.moveaxis(tension, 0, -1)
        return (qdd[0], tension[0]) if single else (qdd, tension)

    def columns(self, x: np.ndarray, u: np.ndarray, payload_force: np.ndarray | None = None,
                trig: tuple[np.ndarray, ...] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The same on the transposed layout: x (nx, ...), u (nu, ...) -> qdd (nq, ...), T (n, ...).

        Rows of one quantity are contiguous here, which is what makes the batch fast.
        ``payload_force`` (3, ...) N is an external force on the payload (wind); an external
        force on a UAV is simply added to its thrust u. ``trig``: cos/sin of the angles
        (ca, sa, cb, sb), each (n, ...), if the caller has them.
        """
        trig = _trig_of(x, self.nq) if trig is None else trig
        return self._accelerations(trig, x[self.nq :], u, payload_force)

    def _accelerations(self, trig: tuple[np.ndarray, ...], v: np.ndarray, u: np.ndarray,
                       payload_force: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """qdd (nq, ...) and T (n, ...) from the angles' cos/sin and the velocities v (nq, ...).

        The payload position and velocity do not enter: only the cable angles and their rates do,
        which is what lets the RK4 stages skip forming the positions of their states.
        """
        ald, bed = v[3::2], v[4::2]
        ca, sa, cb, sb = trig
        m, l, m_p, g = self.m_col, self.l_col, self.m_p, self.g
        ex, ey, ez = kinematics.cable_components(trig)  # eta, rows (n, ...)
        ux, uy, uz = u[0::3], u[1::3], u[2::3]
        # |eta'|^2 = cb^2 ald^2 + bed^2: the partials of eta are orthogonal, of lengths cb and 1
        cald = cb * ald
        y = (ex * ux + ey * uy + ez * uz) + (m * l) * (cald * cald + bed * bed)
        wx, wy, wz = (y * ex).sum(0), (y * ey).sum(0), (y * ez).sum(0)
        if payload_force is not None:  # it enters the payload's equation beside the tensions
            wx, wy, wz = wx + payload_force[0], wy + payload_force[1], wz + payload_force[2]
        # Woodbury: (D^-1 + H H^T / m_p)^-1 with D = diag(m), H = eta (n x 3)
        me_x, me_y, me_z = m * ex, m * ey, m * ez
        s00 = m_p + (me_x * ex).sum(0)
        s11 = m_p + (me_y * ey).sum(0)
        s22 = m_p + (me_z * ez).sum(0)
        s01, s02, s12 = (me_x * ey).sum(0), (me_x * ez).sum(0), (me_y * ez).sum(0)
        c00 = s11 * s22 - s12 * s12
        c01 = s02 * s12 - s01 * s22
        c02 = s01 * s12 - s02 * s11
        c11 = s00 * s22 - s02 * s02
        c12 = s01 * s02 - s00 * s12
        c22 = s00 * s11 - s01 * s01
        inv_det = 1.0 / (s00 * c00 + s01 * c01 + s02 * c02)
        zx = (c00 * wx + c01 * wy + c02 * wz) * inv_det
        zy = (c01 * wx + c11 * wy + c12 * wz) * inv_det
        zz = (c02 * wx + c12 * wy + c22 * wz) * inv_det
        tension = y - (me_x * zx + me_y * zy + me_z * zz)
        fx, fy, fz = (0.0, 0.0, 0.0) if payload_force is None else payload_force
        pddx = ((tension * ex).sum(0) + fx) / m_p
        pddy = ((tension * ey).sum(0) + fy) / m_p
        pddz = ((tension * ez).sum(0) + fz) / m_p - g
        # eta'' = A - T eta / (m l), with A the UAV's acceleration relative to the payload less
        # its cable's pull, over l; the pull lies along eta, so it drops out of the
        # components of eta'' on the unit tangents (-sa, ca, 0) and (-ca sb, -sa sb, cb), which give
        # cb ald' - 2 sb ald bed and bed' + cb sb ald^2
        inv_m, inv_l = 1.0 / m, 1.0 / l
        ax = (ux * inv_m - pddx) * inv_l
        ay = (uy * inv_m - pddy) * inv_l
        az = (uz * inv_m - (pddz + g)) * inv_l
        qdd = np.empty((self.nq, *v.shape[1:]))
        qdd[0], qdd[1], qdd[2] = pddx, pddy, pddz
        qdd[3::2] = ((ca * ay - sa * ax) + 2.0 * sb * ald * bed) / cb
        qdd[4::2] = cb * az - sb * ((ca * ax + sa * ay) + cald * ald)
        return qdd, tension

    def f(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """State derivative (..., nx)."""
        out = np.empty_like(np.asarray(x, dtype=float))
        out[..., : self.nq] = x[..., self.nq :]
        out[..., self.nq :] = self.accelerations_and_tensions(x, u)[0]
        return out

    def rk4_step(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """One classical RK4 step of ``dt`` (s) with u held constant; x (..., nx), u (..., nu)."""
        xt, ut, single = _columns_of(x, u)
        out = np.moveaxis(self.rk4_columns(xt, ut, dt), 0, -1)
        return out[0] if single else out

    def rk4_columns(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """RK4 step on the transposed layout: x (nx, ...), u (nu, ...)."""
        return self.rk4_stepped(x, u, dt)[0]

    def rk4_stepped(self, x: np.ndarray, u: np.ndarray, dt: float, payload_force: np.ndarray | None = None,
                    trig: tuple[np.ndarray, ...] | None = None) -> tuple[np.ndarray, np.ndarray, tuple | None]:
        """RK4 step on the transposed layout, x (nx, ...), u (nu, ...), ``payload_force`` (3, ...) N
        held. Returns the new state, the tensions (n, ...) at the step's start (from the first
        stage, so they cost no extra model evaluation) and the cos/sin of the new state's angles
        (None after a large angle step). ``trig``: the cos/sin of x's angles (computed if None),
        so that a simulator stepping on needs no trig call of its own."""
        f, nq = payload_force, self.nq
        trig = _trig_of(x, nq) if trig is None else trig
        # Only the velocities of the stage states are formed: the model reads the angles
        # through their cos/sin, which are the step's rotated by the stage's angle increment
        # (float64 sin/cos are most of a batched model evaluation), and no positions at all.
        v1 = x[nq:]
        a1, tension = self._accelerations(trig, v1, u, f)
        v2 = v1 + (0.5 * dt) * a1
        a2 = self._accelerations(_stage_trig(x, trig, (0.5 * dt) * v1[3:]), v2, u, f)[0]
        v3 = v1 + (0.5 * dt) * a2
        a3 = self._accelerations(_stage_trig(x, trig, (0.5 * dt) * v2[3:]), v3, u, f)[0]
        v4 = v1 + dt * a3
        a4 = self._accelerations(_stage_trig(x, trig, dt * v3[3:]), v4, u, f)[0]
        out = np.empty_like(x)
        dq = (dt / 6.0) * ((v1 + v4) + 2.0 * (v2 + v3))
        out[:nq] = x[:nq] + dq
        out[nq:] = v1 + (dt / 6.0) * ((a1 + a4) + 2.0 * (a2 + a3))
        return out, tension, _rotated(trig, dq[3:])

    def eta(self, x: np.ndarray) -> np.ndarray:
        """Cable unit vectors payload -> UAV (..., n, 3)."""
        return kinematics.cable_directions(x[..., 3 : self.nq : 2], x[..., 4 : self.nq : 2])

    def uav_positions(self, x: np.ndarray) -> np.ndarray:
        """UAV positions (..., n, 3) in m."""
        return kinematics.uav_positions(x[..., :3], x[..., 3 : self.nq : 2], x[..., 4 : self.nq : 2], self.l)

    def uav_velocities(self, x: np.ndarray) -> np.ndarray:
        """UAV velocities (..., n, 3) in m/s."""
        nq = self.nq
        return kinematics.uav_velocities(x[..., nq : nq + 3], x[..., 3:nq:2], x[..., 4:nq:2],
                                         x[..., nq + 3 :: 2], x[..., nq + 4 :: 2], self.l)


def _trig_of(x: np.ndarray, nq: int) -> tuple[np.ndarray, ...]:
    """cos/sin of the cable angles of states x (nx, ...): (ca, sa, cb, sb), each (n, ...)."""
    al, be = x[3:nq:2], x[4:nq:2]
    return np.cos(al), np.sin(al), np.cos(be), np.sin(be)


# Taylor coefficients of cos h and of sin(h) / h in powers of h^2
_COS = (1.0, -1 / 2, 1 / 24, -1 / 720, 1 / 40320)
_SIN = (1.0, -1 / 6, 1 / 120, -1 / 5040, 1 / 362880)
# (largest |h|, highest power of h^2 kept): the first left-out terms are below 3e-17, 2e-17,
# 2e-16 there, so the short polynomials serve the common slow swing at no loss
_TAYLOR_TIERS = ((0.005, 2), (0.03, 3), (0.12, 4))
_SMALL_ANGLE = _TAYLOR_TIERS[-1][0]


def _cos_sin_small(h: np.ndarray, largest: float) -> tuple[np.ndarray, np.ndarray]:
    """cos h, sin h by their Taylor polynomials (Horner), for ``largest`` = max |h| <= _SMALL_ANGLE."""
    top = next(terms for limit, terms in _TAYLOR_TIERS if largest <= limit)
    h2 = h * h
    c, s = _COS[top] * h2, _SIN[top] * h2
    for i in range(top - 1, 0, -1):
        c, s = (c + _COS[i]) * h2, (s + _SIN[i]) * h2
    return c + 1.0, h * (s + 1.0)


def _rotated(trig: tuple[np.ndarray, ...], d_angles: np.ndarray) -> tuple[np.ndarray, ...] | None:
    """cos/sin of angles a + h, b + k from those of a, b (``trig``) and the increments
    ``d_angles`` (2n, ...), interleaved (h_0, k_0, h_1, ...) as in the state; None (the caller
    recomputes exactly) for a large increment."""
    ca, sa, cb, sb = trig
    largest = float(np.abs(d_angles).max(initial=0.0))
    if not largest <= _SMALL_ANGLE:
        return None  # a fast-spinning (diverging) copy, or NaN
    ch, sh = _cos_sin_small(d_angles[0::2], largest)
    ck, sk = _cos_sin_small(d_angles[1::2], largest)
    return ca * ch - sa * sh, sa * ch + ca * sh, cb * ck - sb * sk, sb * ck + cb * sk


def _stage_trig(x: np.ndarray, trig: tuple[np.ndarray, ...], d_angles: np.ndarray) -> tuple[np.ndarray, ...]:
    """cos/sin of the angles of x (nx, ...) plus ``d_angles`` (2n, ...): rotated from ``trig``,
    or computed exactly where the increment is too large to rotate."""
    rotated = _rotated(trig, d_angles)
    if rotated is not None:
        return rotated
    angles = x[3 : 3 + d_angles.shape[0]] + d_angles
    return np.cos(angles[0::2]), np.sin(angles[0::2]), np.cos(angles[1::2]), np.sin(angles[1::2])


def _columns_of(x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """Transposed contiguous copies x (nx, B...), u (nu, B...) of batched or single inputs; the
    flag says the input had no batch axis (one is added: the (n, 1) parameter columns of
    :class:`FastModel` need a batch axis to broadcast against)."""
    x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
    single = x.ndim == 1 and u.ndim == 1
    if single:
        x, u = x[None], u[None]
    xt = np.ascontiguousarray(np.moveaxis(x, -1, 0))
    ut = np.ascontiguousarray(np.moveaxis(u, -1, 0))
    return xt, ut, single
