"""Offscreen pictures of a transport state through MuJoCo (any backend).

The analytic backend has no scene of its own: its state is placed into a MuJoCo model of the
same scenario (:meth:`slung.sim.MujocoSim.set_state`) just for drawing. Rendering needs an
OpenGL context: ``MUJOCO_GL=egl`` (set by default here) or ``osmesa``; without one
:class:`Renderer` raises a :class:`~slung.SlungError` that says so.
"""

from __future__ import annotations

import os

import numpy as np

from slung.errors import SlungError


class Renderer:
    """Draws states of ``scenario`` into RGB arrays (height, width, 3) uint8.

    Args:
        scenario: the task.
        width, height: picture size in pixels.
        camera: a camera of the generated model ("overview" or "top").
    """

    def __init__(self, scenario, width: int = 640, height: int = 480, camera: str = "overview") -> None:
        os.environ.setdefault("MUJOCO_GL", "egl")
        import mujoco

        from slung.sim.mujoco_backend import MujocoSim

        self.display = MujocoSim(scenario)
        self.camera = camera
        try:
            self.renderer = mujoco.Renderer(self.display.model, height, width)
        except Exception as exc:  # the GL back-ends raise several types
            raise SlungError(f"rendering needs OpenGL (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): {exc}; "
                             "try MUJOCO_GL=egl or MUJOCO_GL=osmesa") from exc

    def draw_state(self, x: np.ndarray) -> np.ndarray:
        """Picture of the model state x (nx,)."""
        self.display.set_state(np.asarray(x, float)[None])
        return self.draw_data(self.display.data)

    def draw_data(self, data) -> np.ndarray:
        """Picture of a MuJoCo ``MjData`` of this scenario's model."""
        self.renderer.update_scene(data, camera=self.camera)
        return self.renderer.render().copy()

    def close(self) -> None:
        self.renderer.close()


def gl_available() -> bool:
    """Whether an offscreen OpenGL context can be made (tries MUJOCO_GL, default egl)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import mujoco

        ctx = mujoco.GLContext(16, 16)
        ctx.make_current()
        ctx.free()
        return True
    except Exception:
        return False
