"""The physical system: n quadrotors carrying one point-mass payload on rigid cables.

State layout (paper Section 2, kept for any n):

* generalised coordinates ``q = [p (3), a_1, b_1, ..., a_n, b_n]`` — payload position (m) and,
  per cable, the azimuth ``a_i`` and elevation ``b_i`` (rad) of the unit vector from the payload
  to UAV i, ``eta_i = [cos a cos b, sin a cos b, sin b]``;
* state ``x = [q, qdot]``, size ``2 (3 + 2n)``;
* control ``u = [u_1, ..., u_n]``, size ``3n``, ``u_i`` the thrust force of UAV i (N) in the
  world frame (gravity acts through the potential, not through ``u``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from slung.errors import ValidationError
from slung.model.blocks import Blocks
from slung.model.kinematics import cable_directions  # noqa: F401 - also read from here (slung.model.system)

STANDARD_GRAVITY = 9.81  # m/s^2, the value the paper's platform uses


# ---- the sizes of a team of n, defined once ------------------------------------------------
def coordinate_size(n: int) -> int:
    """Generalised coordinates ``nq = 3 + 2n``: payload position, then (azimuth, elevation) per cable."""
    return 3 + 2 * int(n)


def state_size(n: int) -> int:
    """State size ``nx = 2 nq``: coordinates, then their rates."""
    return 2 * coordinate_size(n)


def control_size(n: int) -> int:
    """Control size ``nu = 3n``: each UAV's thrust force (N, world frame)."""
    return 3 * int(n)


def parameter_blocks(n: int) -> Blocks:
    """The model parameters ``theta`` (2n + 2,) of a team of ``n`` (:meth:`System.parameters`),
    by name: ``payload_mass`` (kg), ``uav_mass`` (n, kg), ``cable_length`` (n, m), ``g`` (m/s^2)."""
    return Blocks(("payload_mass", (1,)), ("uav_mass", (int(n),)), ("cable_length", (int(n),)), ("g", (1,)))


def _check_positive(field: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValidationError(field, f"must be a number, got {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ValidationError(field, f"must be a finite number > 0, got {value!r}")
    return value


@dataclass(frozen=True)
class System:
    """Masses, cable lengths and gravity of a transport team.

    Args:
        uav_mass: mass of each UAV (kg), length n >= 2.
        payload_mass: payload mass (kg).
        cable_length: length of each cable (m), same length as ``uav_mass``.
        g: gravitational acceleration (m/s^2).
    """

    uav_mass: tuple[float, ...]
    payload_mass: float
    cable_length: tuple[float, ...]
    g: float = STANDARD_GRAVITY

    def __post_init__(self) -> None:
        masses = _as_tuple("uav_mass", self.uav_mass)
        lengths = _as_tuple("cable_length", self.cable_length)
        if len(masses) < 2:
            raise ValidationError("uav_mass", f"needs n >= 2 UAVs, got {len(masses)}")
        if len(lengths) != len(masses):
            raise ValidationError(
                "cable_length", f"needs one length per UAV ({len(masses)}), got {len(lengths)}"
            )
        object.__setattr__(
            self, "uav_mass", tuple(_check_positive(f"uav_mass[{i}]", m) for i, m in enumerate(masses))
        )
        object.__setattr__(
            self,
            "cable_length",
            tuple(_check_positive(f"cable_length[{i}]", v) for i, v in enumerate(lengths)),
        )
        object.__setattr__(self, "payload_mass", _check_positive("payload_mass", self.payload_mass))
        object.__setattr__(self, "g", _check_positive("g", self.g))

    @classmethod
    def uniform(
        cls, n: int, uav_mass: float, payload_mass: float, cable_length: float, g: float = STANDARD_GRAVITY
    ) -> System:
        """A team of ``n`` identical UAVs on cables of one length."""
        if isinstance(n, bool) or not isinstance(n, int):
            raise ValidationError("n", f"must be an integer, got {type(n).__name__}")
        if n < 2:
            raise ValidationError("n", f"needs n >= 2 UAVs, got {n}")
        return cls((uav_mass,) * n, payload_mass, (cable_length,) * n, g)

    # ---- sizes -------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of UAVs."""
        return len(self.uav_mass)

    @property
    def nq(self) -> int:
        """Number of generalised coordinates, ``3 + 2n``."""
        return coordinate_size(self.n)

    @property
    def nx(self) -> int:
        """State size, ``2 nq``."""
        return state_size(self.n)

    @property
    def nu(self) -> int:
        """Control size, ``3n``."""
        return control_size(self.n)

    @property
    def total_mass(self) -> float:
        """Payload plus all UAVs (kg)."""
        return self.payload_mass + sum(self.uav_mass)

    # ---- layout helpers ------------------------------------------------------------------
    @staticmethod
    def alpha_index(i: int) -> int:
        """Index of ``a_i`` (azimuth of cable i) in ``q``."""
        return 3 + 2 * i

    @staticmethod
    def beta_index(i: int) -> int:
        """Index of ``b_i`` (elevation of cable i) in ``q``."""
        return 4 + 2 * i

    def pack_q(self, payload: np.ndarray, alpha: np.ndarray, beta: np.ndarray) -> np.ndarray:
        """Build ``q`` (..., nq) from payload (..., 3), alpha (..., n), beta (..., n) in rad."""
        payload, alpha, beta = (np.asarray(a, dtype=float) for a in (payload, alpha, beta))
        angles = np.stack([alpha, beta], axis=-1).reshape(*alpha.shape[:-1], 2 * self.n)
        return np.concatenate([payload, angles], axis=-1)

    def unpack_q(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Split ``q`` (..., nq) into payload (..., 3), alpha (..., n), beta (..., n)."""
        q = np.asarray(q, dtype=float)
        return q[..., :3], q[..., 3::2], q[..., 4::2]

    def split_x(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Split a state (..., nx) into ``q`` and ``qdot`` (..., nq)."""
        x = np.asarray(x, dtype=float)
        return x[..., : self.nq], x[..., self.nq :]

    def hover_control(self, alpha: np.ndarray, beta: np.ndarray) -> np.ndarray:
        """Thrusts (nu,) that hold the system at rest with cable angles ``alpha, beta`` (n,).

        Each UAV balances its own weight plus its cable's tension; the tensions are the
        minimum-norm solution of ``sum_i T_i eta_i = m_p g e3`` (unique for n = 3 cables not in
        one plane; for n = 2 it needs the cables and e3 coplanar, which a balanced hover implies).
        """
        eta = cable_directions(np.asarray(alpha, float), np.asarray(beta, float))  # (n, 3)
        tensions, *_ = np.linalg.lstsq(eta.T, np.array([0.0, 0.0, self.payload_mass * self.g]), rcond=None)
        weights = np.outer(np.asarray(self.uav_mass), [0.0, 0.0, self.g])
        return (weights + tensions[:, None] * eta).reshape(-1)

    def parameters(self) -> np.ndarray:
        """Flat parameter vector ``theta = [m_p, m_1..m_n, l_1..l_n, g]`` (2n + 2,) used by the
        symbolic model, so one NLP can serve systems of the same n (:func:`parameter_blocks`)."""
        return parameter_blocks(self.n).pack(payload_mass=self.payload_mass, uav_mass=self.uav_mass,
                                             cable_length=self.cable_length, g=self.g)

    def to_dict(self) -> dict:
        """Plain-data form (for TOML/JSON)."""
        return {
            "uav_mass": list(self.uav_mass),
            "payload_mass": self.payload_mass,
            "cable_length": list(self.cable_length),
            "g": self.g,
        }


def _as_tuple(field: str, value: object) -> tuple:
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        raise ValidationError(field, f"must be a list of numbers, got {type(value).__name__}")
    return tuple(value)
