"""A plan tracker in the task's own coordinates: the plan's thrusts fed forward, one PD on the
payload and one on each cable.

The expert (:class:`~slung.control.ExpertController`, the paper's cascade PID on UAV setpoints)
has no thrust feed-forward, and the time-optimal plan rides its thrust and tilt bounds, so the
PID lags it. Feeding the plan's thrusts forward removes that lag, but a PD on the UAV positions
alone leaves the payload free to swing under a gust: the UAVs hold their planned places while
the payload is pushed aside, which turns every cable. This tracker splits the correction:

* the payload's error (``p_ref - p``, ``v_ref - v``) is corrected by the whole team together
  (the same force on every UAV), which carries the payload back;
* each cable's error, the planned vector from the payload to its UAV minus the flown one (and
  its rate), is corrected by its own UAV, which keeps the cable at its planned direction.

With equal gains the two add up to a PD on the UAV positions; a stiffer cable PD holds the
cables to the plan (low swing) at little cost in payload tracking. The default gains were
chosen on 6 val scenarios of forest-3uav in MuJoCo with the disturbance preset (UAVs of about
1 kg); a sweep is in ``benchmarks/tracking_feedforward.py``. Two-UAV teams and teams of six
or more get gains of their own for one mode each (:meth:`TrackerGains.for_team`); three-UAV
teams fly exactly as before.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from slung.control.reference import Reference
from slung.errors import ValidationError

ACROSS = ("kp_payload_across", "kd_payload_across", "kp_cable_across", "kd_cable_across", "across_force_max")
RADIAL = ("kp_cable_radial", "kd_cable_radial")


@dataclass(frozen=True)
class TrackerGains:
    """PD gains of :class:`PlanTracker`: payload (common to the team) and cable (per UAV).

    A team of two UAVs leaves the payload free to swing across the line through them (a
    pendulum held only by gravity: ~2 N/m for a 0.3 kg payload on a 1.4 m drop), and the
    cable PD, which moves the UAVs towards the side the payload swung to, softens that
    mode further. The ``*_across`` gains, when set, replace the four gains above for that
    mode alone: the horizontal direction normal to the planned line through the two UAVs,
    the payload's error and the mean of the cable errors along it, one common force on both
    UAVs (``None``: the gains above; they are read for n = 2 only). ``across_force_max`` (N)
    bounds what they add to the base gains' force, so that a large error in flight does not
    drive the UAVs to their tilt bound (where the stiff gains ring).

    More than three cables over-constrain the payload: with the cable lengths a little off
    (the disturbance preset's 2 %, 3 cm), a cable PD that holds every cable's planned vector,
    its length included, pushes a UAV towards the payload by ``kp_cable`` times the length
    error (0.75 N for 3 cm), more than a light payload's share of tension (0.2-0.5 N), and that
    cable goes slack. The ``*_radial`` gains, when set, replace ``kp_cable`` and ``kd_cable`` for
    the component of each cable's error along its planned direction, so that the cable's
    tension, not its length, is what the UAV keeps there. :meth:`for_team` gives the defaults
    of a team size."""

    kp_payload: float = 15.0  # N/m
    kd_payload: float = 8.0  # N s/m
    kp_cable: float = 25.0  # N/m
    kd_cable: float = 9.0  # N s/m
    kp_payload_across: float | None = None
    kd_payload_across: float | None = None
    kp_cable_across: float | None = None
    kd_cable_across: float | None = None
    across_force_max: float | None = None
    kp_cable_radial: float | None = None
    kd_cable_radial: float | None = None

    def __post_init__(self) -> None:
        for name in ("kp_payload", "kd_payload", "kp_cable", "kd_cable", *ACROSS, *RADIAL):
            value = getattr(self, name)
            if value is None and name in ACROSS + RADIAL:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (np.isfinite(value) and value >= 0):
                raise ValidationError(name, f"must be a finite gain >= 0, got {value!r}")

    @classmethod
    def for_team(cls, n: int) -> TrackerGains:
        """The default gains for a team of ``n`` UAVs: for two, the swing mode's gains of
        :data:`TWO_UAV_ACROSS`; from :data:`RADIAL_FROM` UAVs on, the cables' radial gains of
        :data:`LARGE_TEAM_RADIAL`; otherwise (three UAVs) the four gains above alone."""
        if n == 2:
            return cls(**TWO_UAV_ACROSS)
        if n >= RADIAL_FROM:
            return cls(**LARGE_TEAM_RADIAL)
        return cls()

    @property
    def across(self) -> bool:
        """Whether any ``*_across`` gain is set."""
        return any(getattr(self, name) is not None for name in ACROSS)

    @property
    def radial(self) -> bool:
        """Whether any ``*_radial`` gain is set."""
        return any(getattr(self, name) is not None for name in RADIAL)


#: the swing mode's gains of a two-UAV team (N/m, N s/m; see docs/design-notes/team-size-gains.md)
TWO_UAV_ACROSS: dict[str, float] = {"kp_payload_across": 250.0, "kd_payload_across": 100.0,
                                    "kp_cable_across": 110.0, "kd_cable_across": 20.0, "across_force_max": 6.0}
#: the team size from which the cables' radial gains are softened, and those gains (N/m, N s/m)
RADIAL_FROM = 4
LARGE_TEAM_RADIAL: dict[str, float] = {"kp_cable_radial": 1.0}


class PlanTracker:
    """Batched thrusts (B, n, 3) N that track a :class:`Reference` (stateless: no integrators).

    Args:
        reference: the plan tabulated at the control rate.
        gains: :class:`TrackerGains`.

    Both are fixed at construction (:attr:`plan_terms` is tabulated from them once): make a new
    tracker for another plan or other gains.
    """

    def __init__(self, reference: Reference, gains: TrackerGains | None = None) -> None:
        self.reference = reference
        n = reference.uav_pos.shape[1]
        self.gains = gains or TrackerGains.for_team(n)
        self._across = n == 2 and self.gains.across
        self._radial = self.gains.radial

    def __call__(self, k: np.ndarray, uav_pos: np.ndarray, uav_vel: np.ndarray, payload: np.ndarray,
                 payload_vel: np.ndarray) -> np.ndarray:
        """Thrusts (B, n, 3) N at control steps k (B,) for the sensed UAV positions and
        velocities (B, n, 3) and payload position and velocity (B, 3); the targets are the
        plan's at the end of the step (k + 1), the feed-forward its thrust over the step (k)."""
        # the base gains' PD: its plan terms from a table, plus its state terms
        force = self.plan_terms[self.reference.index(k)] + self.state_terms(uav_pos, uav_vel, payload, payload_vel)
        if self.plain:
            return force
        pos_ref, vel_ref, p_ref, v_ref, _ = self.reference.targets(k)
        payload_err, payload_rate_err = p_ref - payload, v_ref - payload_vel  # (B, 3)
        cable_err = (pos_ref - p_ref[:, None]) - (uav_pos - payload[:, None])  # (B, n, 3)
        cable_rate_err = (vel_ref - v_ref[:, None]) - (uav_vel - payload_vel[:, None])
        if self._radial:
            force = force + self._radial_force(pos_ref - p_ref[:, None], cable_err, cable_rate_err)
        if self._across:
            force = force + self._across_force(pos_ref, payload_err, payload_rate_err, cable_err, cable_rate_err)
        return force

    @property
    def plain(self) -> bool:
        """Whether the thrusts are the PD of the four base gains alone (no ``*_radial`` or
        ``*_across`` gains apply): then they are :attr:`plan_terms` at the step plus
        :meth:`state_terms`, affine in the state."""
        return not (self._radial or self._across)

    def state_terms(self, uav_pos: np.ndarray, uav_vel: np.ndarray, payload: np.ndarray,
                    payload_vel: np.ndarray) -> np.ndarray:
        """The base gains' PD terms (B, n, 3) N of the sensed state alone (linear in it; shapes as
        for :meth:`__call__`; computed in float64)."""
        g = self.gains
        uav_pos, uav_vel, payload, payload_vel = (np.asarray(a, float) for a in (uav_pos, uav_vel, payload, payload_vel))
        force = -g.kp_cable * uav_pos
        force -= g.kd_cable * uav_vel
        force -= ((g.kp_payload - g.kp_cable) * payload + (g.kd_payload - g.kd_cable) * payload_vel)[:, None]
        return force

    @cached_property
    def plan_terms(self) -> np.ndarray:
        """(K+1, n, 3) N the base gains' PD terms of the plan alone at each step: its thrust plus
        the gains times its targets (tabulated once: a tracker's reference and gains are fixed
        at construction)."""
        g = self.gains
        pos_ref, vel_ref, p_ref, v_ref, thrust = self.reference.targets(np.arange(self.reference.steps + 1))
        if thrust is None:
            raise ValidationError("plan", "has no controls to tabulate thrusts from")
        common = (g.kp_payload - g.kp_cable) * p_ref + (g.kd_payload - g.kd_cable) * v_ref
        return thrust + g.kp_cable * pos_ref + g.kd_cable * vel_ref + common[:, None]

    def _radial_force(self, cable_ref, cable_err, cable_rate_err) -> np.ndarray:
        """The force (B, n, 3) that changes the cable gains to the ``*_radial`` ones for each
        cable's error along its planned direction ``cable_ref`` (B, n, 3)."""
        g = self.gains
        r = cable_ref / np.maximum(np.linalg.norm(cable_ref, axis=-1, keepdims=True), 1e-9)
        dkp = 0.0 if g.kp_cable_radial is None else g.kp_cable_radial - g.kp_cable
        dkd = 0.0 if g.kd_cable_radial is None else g.kd_cable_radial - g.kd_cable
        along = dkp * np.einsum("bni,bni->bn", cable_err, r) + dkd * np.einsum("bni,bni->bn", cable_rate_err, r)
        return along[..., None] * r

    def _across_force(self, pos_ref, payload_err, payload_rate_err, cable_err, cable_rate_err) -> np.ndarray:
        """Two UAVs: the common force (B, 1, 3) that changes the four gains to the ``*_across``
        ones for the mode across the planned line through the UAVs."""
        g = self.gains
        u = _across_unit(pos_ref)

        def delta(name: str, base: float) -> float:
            value = getattr(g, name)
            return 0.0 if value is None else value - base

        along = lambda vec: np.einsum("bi,bi->b", vec, u)  # noqa: E731
        extra = (delta("kp_payload_across", g.kp_payload) * along(payload_err)
                 + delta("kd_payload_across", g.kd_payload) * along(payload_rate_err)
                 + delta("kp_cable_across", g.kp_cable) * along(cable_err.mean(axis=1))
                 + delta("kd_cable_across", g.kd_cable) * along(cable_rate_err.mean(axis=1)))
        if g.across_force_max is not None:
            extra = np.clip(extra, -g.across_force_max, g.across_force_max)
        return extra[:, None, None] * u[:, None, :]


def _across_unit(pos_ref: np.ndarray) -> np.ndarray:
    """The horizontal unit vectors (B, 3) normal to the line through two UAVs at ``pos_ref``
    (B, 2, 3): the direction a two-cable payload swings in."""
    line = pos_ref[:, 1] - pos_ref[:, 0]
    u = np.stack([-line[:, 1], line[:, 0], np.zeros(len(line))], axis=-1)
    return u / np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-9)
