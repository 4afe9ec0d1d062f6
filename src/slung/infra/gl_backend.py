"""MuJoCo's OpenGL back-end, chosen in one place.

MuJoCo fixes its GL back-end (the ``MUJOCO_GL`` environment variable) when it is first
imported; without a display only the offscreen back-ends (egl, osmesa) work, so slung defaults
to egl unless the user set one. Every slung module imports MuJoCo through :func:`import_mujoco`.
"""

from __future__ import annotations

import os
import subprocess
import sys
from types import ModuleType


def default_gl_backend() -> str:
    """Set ``MUJOCO_GL`` to egl unless it is set; returns its value."""
    return os.environ.setdefault("MUJOCO_GL", "egl")


def import_mujoco() -> ModuleType:
    """The ``mujoco`` module, imported after :func:`default_gl_backend`."""
    default_gl_backend()
    import mujoco  # optional: only the MuJoCo backend and rendering need it

    return mujoco


def choose_gl_backend() -> str | None:
    """Set ``MUJOCO_GL`` to the first of (its current value,) egl, osmesa that can make an
    offscreen context, probed in a subprocess (MuJoCo fixes its GL back-end when first
    imported, so this must run before); returns it, or None (and sets "disable") if none can."""
    probe = "import mujoco; c = mujoco.GLContext(8, 8); c.make_current(); c.free()"
    for backend in dict.fromkeys([os.environ.get("MUJOCO_GL"), "egl", "osmesa"]):
        if not backend or backend == "disable":
            continue
        env = {**os.environ, "MUJOCO_GL": backend}
        try:
            done = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, timeout=60)
        except (OSError, subprocess.TimeoutExpired):
            continue
        if done.returncode == 0:
            os.environ["MUJOCO_GL"] = backend
            return backend
    os.environ["MUJOCO_GL"] = "disable"
    return None
