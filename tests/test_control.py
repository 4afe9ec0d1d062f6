"""Cascade PID and the geometric attitude layer."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slung import Scenario, ValidationError
from slung.control import AttitudeController, CascadePID, PIDGains, Reference, frame_inertia
from slung.sim.mujoco_backend import _quat_to_mat


def make_pid(**kw) -> CascadePID:
    return CascadePID([1.2, 1.2], 9.81, 0.02, **kw)


def test_zero_error_gives_the_preloaded_bias():
    pid = make_pid()
    bias = np.array([[[0.5, -0.2, 14.0], [0.0, 0.3, 13.0]]])
    pid.reset(1, force_bias=bias)
    zeros = np.zeros((1, 2, 3))
    np.testing.assert_allclose(pid(zeros, zeros, zeros, zeros), bias, atol=1e-12)


def test_position_error_pushes_towards_the_setpoint():
    pid = make_pid()
    pid.reset(1)
    pos = np.zeros((1, 2, 3))
    sp = pos.copy()
    sp[0, 0, 0] = 0.5
    force = pid(pos, pos, sp, pos)
    assert force[0, 0, 0] > 0 and force[0, 1, 0] == 0.0
    assert force[0, 0, 2] == pytest.approx(1.2 * 9.81)


def test_tilt_and_magnitude_limits_hold():
    pid = make_pid(tilt_max=math.radians(30), thrust_max=20.0)
    force, saturated = pid.limit(np.array([[[30.0, 0.0, 10.0], [0.0, 0.0, 40.0]]]))
    tilt = np.degrees(np.arctan2(np.hypot(force[..., 0], force[..., 1]), force[..., 2]))
    assert np.all(tilt <= 30 + 1e-9)
    assert np.all(np.linalg.norm(force, axis=-1) <= 20 + 1e-9)
    assert saturated.all()


def test_integrator_holds_while_saturated():
    pid = make_pid(thrust_max=5.0)  # below the weight: always saturated
    pid.reset(1)
    pos = np.zeros((1, 2, 3))
    sp = pos + 1.0
    for _ in range(20):
        pid(pos, pos, sp, pos)
    np.testing.assert_allclose(pid.integral, 0.0)


def test_pid_tracks_a_point_mass_setpoint():
    pid = CascadePID([1.0], 9.81, 0.01, PIDGains())
    pid.reset(1)
    pos, vel = np.zeros((1, 1, 3)), np.zeros((1, 1, 3))
    sp = np.array([[[1.0, -0.5, 0.3]]])
    for _ in range(600):
        acc = pid(pos, vel, sp, np.zeros_like(sp)) / 1.0 - [0, 0, 9.81]
        vel = vel + 0.01 * acc
        pos = pos + 0.01 * vel
    np.testing.assert_allclose(pos, sp, atol=1e-2)


def test_bad_pid_arguments_name_the_field():
    with pytest.raises(ValidationError) as info:
        CascadePID([1.0, -1.0], 9.81, 0.02)
    assert info.value.field == "masses"
    with pytest.raises(ValidationError) as info:
        CascadePID([1.0], 9.81, 0.0)
    assert info.value.field == "dt"


def test_frame_inertia_of_a_330mm_quadrotor():
    inertia = frame_inertia(1.22)
    assert np.all(inertia > 0)
    assert inertia[2] > inertia[0] == pytest.approx(inertia[1], rel=1e-9)
    assert 0.003 < inertia[0] < 0.03  # a 1.2 kg, 330 mm frame: ~0.005 kg m^2


def _rotate(quat, omega, dt):
    w, x, y, z = quat
    ox, oy, oz = omega  # body rates
    dq = 0.5 * np.array([-x * ox - y * oy - z * oz, w * ox + y * oz - z * oy,
                         w * oy - x * oz + z * ox, w * oz + x * oy - y * ox])
    q = quat + dt * dq
    return q / np.linalg.norm(q)


def test_attitude_controller_turns_the_body_onto_the_thrust_direction():
    inertia = frame_inertia(1.22)
    ctrl = AttitudeController(inertia)
    quat, omega = np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3)
    target = np.array([3.0, -2.0, 12.0])
    dt = 0.001
    for _ in range(600):
        R = _quat_to_mat(quat[None])
        thrust, torque = ctrl(R, omega[None], target[None])
        omega = omega + dt * (torque[0] - np.cross(omega, inertia * omega)) / inertia
        quat = _rotate(quat, omega, dt)
    b3 = _quat_to_mat(quat[None])[0, :, 2]
    np.testing.assert_allclose(b3, target / np.linalg.norm(target), atol=1e-3)
    assert thrust[0] == pytest.approx(np.linalg.norm(target), rel=1e-3)


def test_reference_holds_the_final_state():
    class FakePlan:  # a straight constant-velocity move, enough for the table
        scenario = Scenario.load("paper-sim2")
        t_final = 1.0

        def sample(self, t):
            x = np.tile(np.concatenate([self.scenario.start.q(), np.zeros(self.scenario.system.nq)]), (len(t), 1))
            x[:, 1] += np.asarray(t)
            return x

    ref = Reference.from_plan(FakePlan(), 0.1, hold=0.5)
    assert ref.steps == 15
    np.testing.assert_allclose(ref.payload_pos(100), ref.payload_pos(15))
    np.testing.assert_allclose(ref.payload_pos(np.array([0, 5]))[:, 1], [-1.5, -1.0])
    assert ref.uav(3)[0].shape == (3, 3)
    k = np.array([0, 3, 14, 15, 40])
    np.testing.assert_array_equal(ref.payload_next(k), ref.payload_pos(k + 1))  # the integral's table
