"""Offscreen pictures of a transport state through MuJoCo (any backend).

The analytic backend has no scene of its own: its state is placed into a MuJoCo model of the
same scenario (:meth:`slung.sim.MujocoSim.set_state`) just for drawing. Rendering needs an
OpenGL context: ``MUJOCO_GL=egl`` (the default, :mod:`slung.infra.gl_backend`) or ``osmesa``; without one
:class:`Renderer` raises a :class:`~slung.SlungError` that says so. :func:`write_flight_gif`: a GIF
(Pillow) of a flown trajectory; without OpenGL it is skipped with a message instead of failing.
"""

from __future__ import annotations

import io
import math
import os
from pathlib import Path

import numpy as np

from slung.errors import SlungError
from slung.infra.atomic import atomic_write_bytes
from slung.infra.gl_backend import import_mujoco
from slung.sim.flight import Flight

CAMERAS = ("overview", "top")  # the generated model's cameras
GOAL_RGBA = (0.1, 0.8, 0.2, 0.6)
PATH_RGBA = (0.15, 0.35, 0.95, 0.8)
PATH_POINTS = 60  # segments of the drawn planned payload path


class Renderer:
    """Draws states of ``scenario`` into RGB arrays (height, width, 3) uint8.

    Args:
        scenario: the task.
        width, height: picture size in pixels.
        camera: a camera of the generated model ("overview" or "top"), or None (default) for a
            free camera looking at the middle of the task from the side, far enough to see the
            start, the goal and the UAVs above them.
        plan: the plan whose payload path is drawn (a blue line), or None. The goal is a green
            sphere of the goal tolerance's size (5 cm), drawn in every picture.
    """

    def __init__(self, scenario, width: int = 640, height: int = 480, camera: str | None = None,
                 plan=None) -> None:
        mujoco = import_mujoco()
        from slung.sim.mujoco_backend import MujocoSim

        self.display = MujocoSim(scenario)
        self.camera = camera if camera is not None else _free_camera(scenario)
        self.goal = np.asarray(scenario.goal.payload, dtype=float)
        self.path = None if plan is None else _path_points(plan)
        try:
            self.renderer = mujoco.Renderer(self.display.model, height, width)
        except Exception as exc:  # the GL back-ends raise several types
            raise SlungError(f"rendering needs OpenGL (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): {exc}; "
                             "try MUJOCO_GL=egl or MUJOCO_GL=osmesa") from exc

    def draw_state(self, x: np.ndarray, t: float = 0.0) -> np.ndarray:
        """Picture of the model state x (nx,) at time ``t`` (s; where moving obstacles are)."""
        self.display.set_state(np.asarray(x, float)[None])
        if t:
            self.display.set_time(t)
        return self.draw_data(self.display.data)

    def draw_data(self, data) -> np.ndarray:
        """Picture of a MuJoCo ``MjData`` of this scenario's model."""
        self.renderer.update_scene(data, camera=self.camera)
        self._add_markers(self.renderer.scene)
        return self.renderer.render().copy()

    def _add_markers(self, scene) -> None:
        """The goal sphere and the planned path's segments, as extra scene geoms."""
        import mujoco

        def new_geom():
            if scene.ngeom >= scene.maxgeom:
                return None
            geom = scene.geoms[scene.ngeom]
            scene.ngeom += 1
            return geom

        geom = new_geom()
        if geom is not None:
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_SPHERE, np.array([0.05, 0.0, 0.0]), self.goal,
                                np.eye(3).ravel(), np.asarray(GOAL_RGBA, dtype=np.float32))
        if self.path is None:
            return
        for a, b in zip(self.path[:-1], self.path[1:]):
            geom = new_geom()
            if geom is None:
                return
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                                np.asarray(PATH_RGBA, dtype=np.float32))
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, 0.01, a, b)

    def close(self) -> None:
        self.renderer.close()


def _path_points(plan) -> np.ndarray:
    """Payload positions (PATH_POINTS + 1, 3) m along the plan, evenly in time."""
    states = np.asarray(plan.states)
    rows = np.linspace(0, len(states) - 1, PATH_POINTS + 1).round().astype(int)
    return states[rows, :3].astype(float)


def _free_camera(scenario):
    mujoco = import_mujoco()

    start, goal = np.asarray(scenario.start.payload), np.asarray(scenario.goal.payload)
    reach = max(scenario.system.cable_length)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = [(start[0] + goal[0]) / 2, (start[1] + goal[1]) / 2, (start[2] + goal[2]) / 2 + 0.6 * reach]
    cam.distance = 1.1 * float(np.linalg.norm(goal - start)) + 2.2 * reach
    heading = math.degrees(math.atan2(goal[1] - start[1], goal[0] - start[0]))
    cam.azimuth, cam.elevation = heading - 60.0, -25.0  # from the side of the path, slightly above
    return cam


def gl_available() -> bool:
    """Whether an offscreen OpenGL context can be made (tries MUJOCO_GL, default egl)."""
    try:
        mujoco = import_mujoco()

        ctx = mujoco.GLContext(16, 16)
        ctx.make_current()
        ctx.free()
        return True
    except Exception:
        return False


def write_flight_gif(flight: Flight, scenario, path, fps: int = 10, width: int = 480, height: int = 360) -> Path | None:
    """A GIF of the flight at ``fps`` frames per second; None (with a printed reason) when no
    OpenGL context can be made."""
    from slung.model.kinematics import state_from_positions

    try:
        renderer = Renderer(scenario, width, height)
    except SlungError as exc:
        print(f"no GIF written: {exc}")
        return None
    from PIL import Image  # a dependency of matplotlib: no extra requirement for GIFs

    dt = float(flight.times[1] - flight.times[0])
    stride = max(1, int(round(1.0 / (fps * dt))))
    frames = []
    zeros = np.zeros_like(flight.payload[:1])
    alpha = None  # each frame's azimuths near the last frame's
    for k in range(0, len(flight.times), stride):
        x = state_from_positions(flight.payload[k:k + 1], zeros, flight.uav[k:k + 1], np.zeros_like(flight.uav[k:k + 1]),
                                 near_alpha=alpha)
        alpha = x[:, 3: scenario.system.nq: 2]
        force = flight.force[min(k, len(flight.force) - 1)]
        renderer.display.set_state(x, force=force)
        if scenario.moving:
            renderer.display.set_time(flight.times[k])
        frames.append(Image.fromarray(renderer.draw_data(renderer.display.data)))
    renderer.close()
    buffer = io.BytesIO()
    frames[0].save(buffer, format="GIF", save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0)
    return _write_bytes(Path(path), buffer.getvalue())


def _write_bytes(path: Path, data: bytes) -> Path:
    return atomic_write_bytes(path, data)

