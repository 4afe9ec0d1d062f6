"""MuJoCo backend: rigid quadrotors, a sphere payload, cables as tendons that can go slack.

The MJCF is generated from a :class:`~slung.Scenario` by :func:`build_mjcf`:

* each UAV a free body with the scenario's mass and the inertia of a 330 mm frame
  (:func:`slung.control.frame_inertia`), driven by a collective thrust along its body z axis
  and three body torques (motor actuators on a site), a disc (rotor envelope) as its contact
  geometry, a gyro as its rate sensor;
* the payload a small sphere of the payload mass (a point mass for the dynamics);
* cable i a spatial tendon UAV i -> payload with ``limited="true" range="0 l_i"``: it holds
  the payload when taut and goes slack freely; it never pushes;
* obstacles as cylinders / boxes, a floor (a plane at the scenario's ``floor`` height), contacts on;
  a moving obstacle is a mocap body (its geom collides as a static one does) placed at its pose
  at the simulation time before every physics step (the clock is 0 after :meth:`MujocoSim.set_state`).

A collision is a contact between a UAV or the payload and an obstacle, between two UAVs, of a
UAV with the floor, or a cable passing through an obstacle (cables are not MuJoCo geoms; their
segments are checked geometrically at every control step, see :mod:`slung.sim.geometry_checks`).
"""

from __future__ import annotations

import math

import numpy as np

from slung.control.attitude import AttitudeController, AttitudeGains, frame_inertia
from slung.errors import ValidationError
from slung.infra.gl_backend import import_mujoco
from slung.model.fast_model import FastModel
from slung.model.geometry import Box, Cylinder
from slung.model.kinematics import state_from_positions
from slung.scenario import Scenario
from slung.sim.geometry_checks import cable_obstacle_clearance

mujoco = import_mujoco()

UAV_RADIUS = 0.17  # m: 330 mm motor-to-motor plus propeller tips, the rotor disc envelope
UAV_HALF_HEIGHT = 0.03  # m
PAYLOAD_RADIUS = 0.04  # m
CABLE_RADIUS = 0.004  # m, drawn width and the collision margin of a cable segment

_COLOURS = ["0.85 0.2 0.2 1", "0.2 0.45 0.85 1", "0.2 0.7 0.3 1", "0.9 0.6 0.1 1", "0.6 0.3 0.8 1",
            "0.1 0.7 0.7 1"]


def _f(v) -> str:
    return " ".join(f"{float(c):.9g}" for c in np.atleast_1d(v))


def build_mjcf(scenario: Scenario, *, timestep: float = 0.002, x0: np.ndarray | None = None,
               width: int = 640, height: int = 480) -> str:
    """MJCF text of the scenario (see the module docstring). ``x0`` (nx,) places the bodies
    (default: the start configuration at rest)."""
    sys = scenario.system
    model = FastModel(sys)
    if x0 is None:
        x0 = np.concatenate([scenario.start.q(), np.zeros(sys.nq)])
    x0 = np.asarray(x0, dtype=float)
    uav = model.uav_positions(x0)
    payload = x0[:3]
    g = sys.g
    lo, hi = scenario.thrust_bounds()
    thrust_max = hi.reshape(sys.n, 3)[:, 2]
    parts = [
        f'<mujoco model="slung-{scenario.name}">',
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{timestep:.9g}" gravity="0 0 {-g:.9g}"/>',
        f'  <visual><global offwidth="{width}" offheight="{height}"/><quality shadowsize="2048"/></visual>',
        '  <asset>',
        '    <texture name="grid" type="2d" builtin="checker" rgb1=".92 .92 .92" rgb2=".8 .8 .8" width="300" height="300"/>',
        '    <material name="grid" texture="grid" texrepeat="8 8" reflectance=".05"/>',
        '  </asset>',
        '  <worldbody>',
        '    <light pos="0 0 8" dir="0 0 -1" directional="true" diffuse=".7 .7 .7"/>',
        f'    <geom name="floor" type="plane" pos="0 0 {scenario.floor:.9g}" size="8 8 .1" material="grid"/>',
        '    <camera name="overview" pos="4.5 -5.5 4.5" xyaxes="0.77 0.64 0 -0.35 0.42 0.84" fovy="45"/>',
        '    <camera name="top" pos="0 0 9" xyaxes="1 0 0 0 1 0" fovy="45"/>',
    ]
    for k, obs in enumerate(scenario.obstacles):
        parts += _obstacle_mjcf(k, obs)
    inertia = frame_inertia
    for i in range(sys.n):
        m = sys.uav_mass[i]
        colour = _COLOURS[i % len(_COLOURS)]
        arm = [f'      <geom name="uav_{i}_arm{j}" type="box" size="0.165 0.008 0.008" euler="0 0 {math.pi / 4 + j * math.pi / 2:.9g}" '
               f'contype="0" conaffinity="0" mass="0" rgba="{colour}"/>' for j in range(2)]
        parts += [
            f'    <body name="uav_{i}" pos="{_f(uav[i])}">',
            f'      <freejoint name="uav_{i}"/>',
            f'      <inertial pos="0 0 0" mass="{m:.9g}" diaginertia="{_f(inertia(m))}"/>',
            f'      <geom name="uav_{i}_disc" type="cylinder" size="{UAV_RADIUS} {UAV_HALF_HEIGHT}" mass="0" rgba="{colour[:-1]} 0.25"/>',
            *arm,
            f'      <geom name="uav_{i}_hub" type="box" size="0.05 0.05 0.03" contype="0" conaffinity="0" mass="0" rgba=".2 .2 .2 1"/>',
            f'      <site name="uav_{i}_anchor" pos="0 0 0" size="0.01"/>',
            '    </body>',
        ]
    parts += [
        f'    <body name="payload" pos="{_f(payload)}">',
        '      <freejoint name="payload"/>',
        f'      <geom name="payload" type="sphere" size="{PAYLOAD_RADIUS}" mass="{sys.payload_mass:.9g}" rgba=".95 .75 .1 1"/>',
        '      <site name="payload_anchor" pos="0 0 0" size="0.01"/>',
        '    </body>',
        '  </worldbody>',
        '  <tendon>',
    ]
    for i in range(sys.n):
        parts += [
            f'    <spatial name="cable_{i}" limited="true" range="0 {sys.cable_length[i]:.9g}" width="{CABLE_RADIUS}" rgba=".1 .1 .1 1">',
            f'      <site site="uav_{i}_anchor"/><site site="payload_anchor"/>',
            '    </spatial>',
        ]
    parts += ['  </tendon>', '  <actuator>']
    for i in range(sys.n):
        parts += [
            f'    <motor name="uav_{i}_thrust" site="uav_{i}_anchor" gear="0 0 1 0 0 0" ctrlrange="0 {thrust_max[i]:.9g}"/>',
            f'    <motor name="uav_{i}_roll" site="uav_{i}_anchor" gear="0 0 0 1 0 0" ctrlrange="-1 1"/>',
            f'    <motor name="uav_{i}_pitch" site="uav_{i}_anchor" gear="0 0 0 0 1 0" ctrlrange="-1 1"/>',
            f'    <motor name="uav_{i}_yaw" site="uav_{i}_anchor" gear="0 0 0 0 0 1" ctrlrange="-0.3 0.3"/>',
        ]
    parts += ['  </actuator>', '  <sensor>']
    parts += [f'    <gyro name="uav_{i}_gyro" site="uav_{i}_anchor"/>' for i in range(sys.n)]
    parts += ['  </sensor>', '</mujoco>']
    return "\n".join(parts) + "\n"


def _obstacle_mjcf(k: int, obs) -> list[str]:
    """MJCF lines of obstacle k: a world geom, or for a moving one a mocap body ``obstacle_k``
    holding the geom (at its t = 0 pose)."""
    if isinstance(obs, Cylinder):
        shape = f'type="cylinder" size="{_f([obs.radius, 0.5 * obs.height])}"'
    elif isinstance(obs, Box):
        shape = f'type="box" size="{_f(obs.half_size)}"'
    else:  # pragma: no cover - validation admits only the two kinds
        raise TypeError(f"unknown obstacle {obs!r}")
    if not obs.moving:
        return [f'    <geom name="obstacle_{k}" {shape} pos="{_f(obs.geom_center)}" rgba=".45 .45 .5 1"/>']
    return [f'    <body name="obstacle_{k}" mocap="true" pos="{_f(obs.geom_center)}">',
            f'      <geom name="obstacle_{k}" {shape} rgba=".55 .4 .4 1"/>',
            '    </body>']


def _quat_to_mat(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) from unit quaternions (n, 4) [w, x, y, z]."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], axis=-2)


def _quat_from_z(b3: np.ndarray) -> np.ndarray:
    """Quaternions (n, 4) of zero-yaw-ish attitudes whose body z axis is ``b3`` (n, 3)."""
    z = np.array([0.0, 0.0, 1.0])
    b3 = b3 / np.linalg.norm(b3, axis=-1, keepdims=True)
    axis = np.cross(z, b3)
    s = np.linalg.norm(axis, axis=-1)
    c = b3 @ z
    angle = np.arctan2(s, c)
    axis = np.where(s[:, None] > 1e-12, axis / np.maximum(s, 1e-12)[:, None], np.array([1.0, 0, 0]))
    return np.concatenate([np.cos(angle / 2)[:, None], np.sin(angle / 2)[:, None] * axis], axis=-1)


class MujocoSim:
    """One MuJoCo copy of a scenario with the same interface as :class:`AnalyticSim` (B = 1).

    :meth:`step` takes desired thrust force vectors (world frame, as the analytic model's ``u``)
    and flies them through the attitude controller, which runs at every physics step.

    Args:
        scenario: the task.
        control_dt: length of one :meth:`step` (s); a multiple of ``timestep``.
        timestep: MuJoCo physics step (s).
        attitude_gains: gains of the attitude loop.
    """

    backend = "mujoco"
    num = 1

    def __init__(self, scenario: Scenario, control_dt: float = 0.02, timestep: float = 0.002,
                 attitude_gains: AttitudeGains | None = None) -> None:
        substeps = control_dt / timestep
        if not (control_dt > 0 and timestep > 0) or abs(substeps - round(substeps)) > 1e-9:
            raise ValidationError("control_dt", f"must be a positive multiple of timestep={timestep}, got {control_dt}")
        self.scenario, self.system = scenario, scenario.system
        self.substeps, self.timestep = int(round(substeps)), float(timestep)
        self.xml = build_mjcf(scenario, timestep=timestep)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self.fast = FastModel(self.system)
        n = self.system.n
        m = self.model
        name = mujoco.mj_name2id
        self.uav_body = np.array([name(m, mujoco.mjtObj.mjOBJ_BODY, f"uav_{i}") for i in range(n)])
        self.payload_body = name(m, mujoco.mjtObj.mjOBJ_BODY, "payload")
        jnt = [name(m, mujoco.mjtObj.mjOBJ_JOINT, f"uav_{i}") for i in range(n)]
        self.uav_qpos = np.array([m.jnt_qposadr[j] for j in jnt])
        self.uav_dof = np.array([m.jnt_dofadr[j] for j in jnt])
        pj = name(m, mujoco.mjtObj.mjOBJ_JOINT, "payload")
        self.payload_qpos, self.payload_dof = m.jnt_qposadr[pj], m.jnt_dofadr[pj]
        self._lin = (self.uav_dof[:, None] + np.arange(3)).reshape(-1)
        self._quat = (self.uav_qpos[:, None] + 3 + np.arange(4)).reshape(-1)
        self._pos = (self.uav_qpos[:, None] + np.arange(3)).reshape(-1)
        gyro = [name(m, mujoco.mjtObj.mjOBJ_SENSOR, f"uav_{i}_gyro") for i in range(n)]
        self._gyro = (np.array([m.sensor_adr[s] for s in gyro])[:, None] + np.arange(3)).reshape(-1)
        self.tendon = np.array([name(m, mujoco.mjtObj.mjOBJ_TENDON, f"cable_{i}") for i in range(n)])
        # moving obstacles: their mocap rows, t = 0 centres (m) and velocities (m/s)
        moving = [k for k, o in enumerate(scenario.obstacles) if o.moving]
        self._mocap = np.array([m.body_mocapid[name(m, mujoco.mjtObj.mjOBJ_BODY, f"obstacle_{k}")] for k in moving],
                               dtype=int)
        self._mocap_pos0 = np.array([scenario.obstacles[k].geom_center for k in moving], float).reshape(-1, 3)
        self._mocap_vel = np.array([scenario.obstacles[k].velocity for k in moving], float).reshape(-1, 3)
        self.lengths = np.asarray(self.system.cable_length)
        # which geom pairs count as collisions
        geom_names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(m.ngeom)]
        kind = np.array(["uav" if s.endswith("_disc") else "payload" if s == "payload" else
                         "obstacle" if s.startswith("obstacle_") else "floor" if s == "floor" else "other"
                         for s in geom_names])
        self.geom_kind = kind
        self.geom_uav = np.array([int(s.split("_")[1]) if s.endswith("_disc") else -1 for s in geom_names])
        bad = np.zeros((m.ngeom, m.ngeom), dtype=bool)
        for a in range(m.ngeom):
            for b in range(m.ngeom):
                ka, kb = kind[a], kind[b]
                pair = {ka, kb}
                if pair in ({"uav", "obstacle"}, {"payload", "obstacle"}, {"uav"}, {"uav", "floor"}):
                    bad[a, b] = True
        self.collision_pairs = bad
        inertia = np.stack([frame_inertia(mi) for mi in self.system.uav_mass])
        self.attitude = AttitudeController(inertia, attitude_gains)
        self.attitude_every = 2 if self.substeps % 2 == 0 else 1
        self._att_params = [(tuple(self.attitude.J[i]), tuple(self.attitude.kR[i]), tuple(self.attitude.kw[i]),
                             tuple(self.attitude.torque_max)) for i in range(n)]
        self.yaw = np.zeros(n)
        self.force = np.zeros((1, n, 3))
        self.time = np.zeros(1)
        self.tension = np.zeros((1, n))
        self.collided = np.zeros(1, dtype=bool)
        self.collision_reason = ""
        self.clearance = np.zeros((1, n, 0))  # (1, n, k) cable-obstacle distances after the last step
        self.contact_ground = np.zeros(1, dtype=bool)
        self.set_state(np.concatenate([scenario.start.q(), np.zeros(self.system.nq)])[None])

    @property
    def control_dt(self) -> float:
        """Length (s) of one :meth:`step`."""
        return self.substeps * self.timestep

    # ---- state ------------------------------------------------------------------------------
    def set_state(self, x: np.ndarray, index=None, force: np.ndarray | None = None) -> None:
        """Place the bodies at the analytic state x (1, nx) or (nx,): payload, UAVs on taut
        cables, their velocities; each UAV tilted along ``force`` (n, 3) (default: the hover
        thrusts of the configuration), at rest in rotation. ``index`` is accepted for interface
        compatibility (B = 1)."""
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.shape[0] != self.system.nx:
            raise ValidationError("x", f"needs {self.system.nx} values, got {x.shape[0]}")
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        n = self.system.n
        uav = self.fast.uav_positions(x)
        uav_v = self.fast.uav_velocities(x)
        if force is None:
            _, alpha, beta = self.system.unpack_q(x[: self.system.nq])
            force = self.system.hover_control(alpha, beta).reshape(n, 3)
        force = np.asarray(force, float).reshape(n, 3)
        d.qpos[self._pos] = uav.reshape(-1)
        d.qpos[self._quat] = _quat_from_z(force).reshape(-1)
        d.qvel[self._lin] = uav_v.reshape(-1)
        d.qpos[self.payload_qpos:self.payload_qpos + 3] = x[:3]
        d.qpos[self.payload_qpos + 3:self.payload_qpos + 7] = [1.0, 0.0, 0.0, 0.0]
        d.qvel[self.payload_dof:self.payload_dof + 3] = x[self.system.nq:self.system.nq + 3]
        mujoco.mj_forward(m, d)
        self._alpha = x[3: self.system.nq: 2][None].copy()  # azimuths the state reads stay near
        self.force = force[None].copy()
        self.time[:] = 0.0
        self.collided[:] = False
        self.collision_reason = ""
        self.contact_ground[:] = False
        self.tension = self._tensions()[None]
        self.clearance = self._clearance()

    @property
    def sim_time(self) -> float:
        """The simulation clock (s): 0 at :meth:`set_state`; where the moving obstacles are."""
        return float(self.data.time)

    def obstacles_now(self) -> tuple:
        """The scenario's obstacles where they are at :attr:`sim_time`."""
        return self.scenario.obstacles_at(self.sim_time)

    def set_time(self, t: float) -> None:
        """Set the simulation clock to ``t`` (s) and the moving obstacles to their pose then,
        keeping the bodies' state (to draw a recorded state at its time)."""
        self.data.time = float(t)
        self._place_obstacles()
        mujoco.mj_kinematics(self.model, self.data)
        self.clearance = self._clearance()

    def _clearance(self) -> np.ndarray:
        """Cable-obstacle distances (1, n, k) now (moving obstacles at the simulation time)."""
        times = np.array([self.sim_time]) if len(self._mocap) else None
        return cable_obstacle_clearance(self.payload_position(), self.uav_positions(), self.scenario.obstacles,
                                        times=times)

    def _place_obstacles(self) -> None:
        """Put the moving obstacles' mocap bodies at their pose at the simulation time."""
        self.data.mocap_pos[self._mocap] = self._mocap_pos0 + self.data.time * self._mocap_vel

    def set_parameters(self, payload_mass: float | np.ndarray, cable_length: np.ndarray) -> None:
        """Fly another payload mass (kg) and cable lengths (n,) m than the scenario's (the
        disturbances "payload mass / cable length mismatch"); set the state afterwards."""
        m_p = float(np.asarray(payload_mass).reshape(-1)[0])
        length = np.asarray(cable_length, dtype=float).reshape(self.system.n)
        if not m_p > 0:
            raise ValidationError("payload_mass", f"must be > 0, got {m_p!r}")
        if not np.all(length > 0):
            raise ValidationError("cable_length", f"must be > 0, got {length!r}")
        m, b = self.model, self.payload_body
        m.body_inertia[b] *= m_p / m.body_mass[b]  # a sphere of the same size
        m.body_mass[b] = m_p
        m.tendon_range[self.tendon, 1] = length
        self.lengths = length
        self.fast.l, self.fast.l_col = length, length[:, None]

    def set_wind(self, uav_force: np.ndarray | None, payload_force: np.ndarray | None) -> None:
        """External forces (N, world frame) held until changed: (n, 3) on the UAVs, (3,) on the
        payload (None = none)."""
        xfrc = self.data.xfrc_applied
        xfrc[self.uav_body, :3] = 0.0 if uav_force is None else np.asarray(uav_force).reshape(-1, 3)
        xfrc[self.payload_body, :3] = 0.0 if payload_force is None else np.asarray(payload_force).reshape(3)

    def step(self, force: np.ndarray) -> None:
        """Advance ``control_dt`` tracking desired thrust vectors force (1, n, 3) or (n, 3) in N.

        The attitude loop runs every ``attitude_every`` physics steps (default 2: 250 Hz at the
        default 2 ms step, the rate of PX4's attitude controller); in between, MuJoCo steps in C.
        """
        m, d = self.model, self.data
        n = self.system.n
        force = np.asarray(force, dtype=float).reshape(n, 3)
        if not np.all(np.isfinite(force)):
            raise ValidationError("force", "must be finite")
        self.force = force[None]
        f = force.tolist()
        quat_idx, gyro_idx, every = self._quat, self._gyro, self.attitude_every
        controls = self._attitude_controls
        yaw = [(math.cos(y), math.sin(y)) for y in self.yaw.tolist()]
        moving = len(self._mocap) > 0
        for _ in range(self.substeps // every):
            d.ctrl[:] = controls(d.qpos[quat_idx].tolist(), d.sensordata[gyro_idx].tolist(), f, yaw)
            if moving:  # one physics step at a time, each with the obstacles where they are
                for _ in range(every):
                    self._place_obstacles()
                    mujoco.mj_step(m, d)
                    if d.ncon:
                        self._check_contacts()
            else:
                mujoco.mj_step(m, d, every)
                if d.ncon:
                    self._check_contacts()
        if moving:  # where the renderer and the next step see them (the dynamics are not recomputed)
            self._place_obstacles()
            mujoco.mj_kinematics(m, d)
        self.time += self.control_dt
        self.tension = self._tensions()[None]
        clearance = self._clearance()
        self.clearance = clearance
        if clearance.size and clearance.min() < CABLE_RADIUS:
            if not self.collided[0]:
                self.collision_reason = "cable-obstacle"
            self.collided[0] = True

    def _attitude_law(self, i: int, q: list, w: list, f: list) -> list:
        """The geometric attitude law of :class:`AttitudeController` for UAV i in scalar form
        (plain floats: ~20x faster than numpy on 3-element arrays). Returns [thrust, tx, ty, tz]."""
        qw, qx, qy, qz = q
        # columns r1, r2, r3 of the body-to-world rotation
        r1 = (1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy + qw * qz), 2 * (qx * qz - qw * qy))
        r2 = (2 * (qx * qy - qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz + qw * qx))
        r3 = (2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy))
        fx, fy, fz = f
        norm = math.sqrt(fx * fx + fy * fy + fz * fz)
        if norm > 1e-6:
            b3 = (fx / norm, fy / norm, fz / norm)
        else:
            b3 = (0.0, 0.0, 1.0)
        yaw = self.yaw[i]
        c1 = (math.cos(yaw), math.sin(yaw), 0.0)
        b2 = (b3[1] * c1[2] - b3[2] * c1[1], b3[2] * c1[0] - b3[0] * c1[2], b3[0] * c1[1] - b3[1] * c1[0])
        nb2 = math.sqrt(b2[0] ** 2 + b2[1] ** 2 + b2[2] ** 2)
        b2 = (b2[0] / nb2, b2[1] / nb2, b2[2] / nb2)
        b1 = (b2[1] * b3[2] - b2[2] * b3[1], b2[2] * b3[0] - b2[0] * b3[2], b2[0] * b3[1] - b2[1] * b3[0])

        def dot(a, b):
            return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]

        # e_R = 1/2 vee(Rd^T R - R^T Rd), (Rd^T R)_jk = b_j . r_k
        e = (0.5 * (dot(b3, r2) - dot(b2, r3)), 0.5 * (dot(b1, r3) - dot(b3, r1)), 0.5 * (dot(b2, r1) - dot(b1, r2)))
        J, kR, kw, tmax = self._att_params[i]
        wx, wy, wz = w
        jw = (J[0] * wx, J[1] * wy, J[2] * wz)
        gyro_term = (wy * jw[2] - wz * jw[1], wz * jw[0] - wx * jw[2], wx * jw[1] - wy * jw[0])
        out = [max(dot(f, r3), 0.0)]
        for a in range(3):
            t = -kR[a] * e[a] - kw[a] * w[a] + gyro_term[a]
            out.append(min(max(t, -tmax[a]), tmax[a]))
        return out

    def _attitude_controls(self, quat: list, gyro: list, f: list, yaw: list) -> list:
        """:meth:`_attitude_law` of every UAV in one call (the same arithmetic, inlined: the
        control step's Python overhead): quaternions (4n,), body rates (3n,), desired thrust
        vectors [n][3] and (cos, sin) of each yaw -> ctrl (4n,) [thrust, tx, ty, tz] per UAV."""
        out = []
        params = self._att_params
        for i in range(len(f)):
            qw, qx, qy, qz = quat[4 * i:4 * i + 4]
            r1x, r1y, r1z = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy + qw * qz), 2 * (qx * qz - qw * qy)
            r2x, r2y, r2z = 2 * (qx * qy - qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz + qw * qx)
            r3x, r3y, r3z = 2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy)
            fx, fy, fz = f[i]
            norm = math.sqrt(fx * fx + fy * fy + fz * fz)
            if norm > 1e-6:
                b3x, b3y, b3z = fx / norm, fy / norm, fz / norm
            else:
                b3x, b3y, b3z = 0.0, 0.0, 1.0
            cy, sy = yaw[i]
            b2x, b2y, b2z = b3y * 0.0 - b3z * sy, b3z * cy - b3x * 0.0, b3x * sy - b3y * cy
            nb2 = math.sqrt(b2x ** 2 + b2y ** 2 + b2z ** 2)
            b2x, b2y, b2z = b2x / nb2, b2y / nb2, b2z / nb2
            b1x, b1y, b1z = b2y * b3z - b2z * b3y, b2z * b3x - b2x * b3z, b2x * b3y - b2y * b3x
            e0 = 0.5 * ((b3x * r2x + b3y * r2y + b3z * r2z) - (b2x * r3x + b2y * r3y + b2z * r3z))
            e1 = 0.5 * ((b1x * r3x + b1y * r3y + b1z * r3z) - (b3x * r1x + b3y * r1y + b3z * r1z))
            e2 = 0.5 * ((b2x * r1x + b2y * r1y + b2z * r1z) - (b1x * r2x + b1y * r2y + b1z * r2z))
            (jx, jy, jz), (k0, k1, k2), (w0, w1, w2), (m0, m1, m2) = params[i]
            wx, wy, wz = gyro[3 * i:3 * i + 3]
            jwx, jwy, jwz = jx * wx, jy * wy, jz * wz
            t0 = -k0 * e0 - w0 * wx + (wy * jwz - wz * jwy)
            t1 = -k1 * e1 - w1 * wy + (wz * jwx - wx * jwz)
            t2 = -k2 * e2 - w2 * wz + (wx * jwy - wy * jwx)
            out += [max(fx * r3x + fy * r3y + fz * r3z, 0.0),
                    min(max(t0, -m0), m0), min(max(t1, -m1), m1), min(max(t2, -m2), m2)]
        return out

    def _check_contacts(self) -> None:
        d = self.data
        geom = d.contact.geom[: d.ncon]
        dist = d.contact.dist[: d.ncon]
        hit = self.collision_pairs[geom[:, 0], geom[:, 1]] & (dist <= 0)
        if hit.any():
            if not self.collided[0]:
                a, b = geom[np.argmax(hit)]
                self.collision_reason = f"{self.geom_kind[a]}-{self.geom_kind[b]}"
            self.collided[0] = True
        kinds = self.geom_kind[geom]
        if np.any((kinds == "payload") & (kinds[:, ::-1] == "floor")):
            self.contact_ground[0] = True

    def _tensions(self) -> np.ndarray:
        # the tendon-limit constraint force of each cable; cables are the model's only tendons,
        # so a row's efc_id is the cable index
        d = self.data
        out = np.zeros(self.system.n)
        if d.nefc:
            sel = d.efc_type == mujoco.mjtConstraint.mjCNSTR_LIMIT_TENDON
            out[d.efc_id[sel]] = d.efc_force[sel]
        return out

    # ---- kinematics, (B = 1, ...) layout ----------------------------------------------------------
    def payload_position(self) -> np.ndarray:
        """(1, 3) m."""
        return self.data.qpos[self.payload_qpos:self.payload_qpos + 3][None].copy()

    def payload_velocity(self) -> np.ndarray:
        """(1, 3) m/s."""
        return self.data.qvel[self.payload_dof:self.payload_dof + 3][None].copy()

    def uav_positions(self) -> np.ndarray:
        """(1, n, 3) m."""
        return self.data.qpos[self._pos].reshape(1, -1, 3).copy()

    def uav_velocities(self) -> np.ndarray:
        """(1, n, 3) m/s."""
        return self.data.qvel[self._lin].reshape(1, -1, 3).copy()

    def cable_lengths(self) -> np.ndarray:
        """Current UAV-payload distances (1, n) in m (a slack cable is shorter than l_i)."""
        return self.data.ten_length[self.tendon][None].copy()

    @property
    def x(self) -> np.ndarray:
        """The analytic state (1, nx) closest to the MuJoCo state (angles of the actual
        UAV-payload directions, rates from their relative velocity; each azimuth within pi of
        the last one read or set, as the analytic model's, :func:`slung.model.kinematics.state_from_positions`)."""
        x = state_from_positions(self.payload_position(), self.payload_velocity(), self.uav_positions(),
                                 self.uav_velocities(), near_alpha=getattr(self, "_alpha", None))
        self._alpha = x[:, 3: self.system.nq: 2].copy()
        return x


def state_from_bodies(p: np.ndarray, pd: np.ndarray, xi: np.ndarray, xid: np.ndarray) -> np.ndarray:
    """Deprecated alias of :func:`slung.model.kinematics.state_from_positions` (kept for one release)."""
    import warnings

    warnings.warn("slung.sim.mujoco_backend.state_from_bodies is deprecated: use slung.model.kinematics.state_from_positions",
                  DeprecationWarning, stacklevel=2)
    return state_from_positions(p, pd, xi, xid)
