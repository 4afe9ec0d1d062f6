"""Simulators of a transport team.

* :class:`AnalyticSim` — the paper's model (point-mass UAVs, rigid cables) integrated by RK4,
  batched over many copies;
* :class:`MujocoSim` — rigid-body quadrotors in MuJoCo, cables as tendons that go slack,
  obstacles and contacts (imported lazily: it needs ``mujoco``).

The two agree to a few mm over 1 s from one state and to a few cm over an expert's whole flight
(``tests/test_sim_mujoco.py``, figure ``backend_drift.png`` of ``slung demo``; the figures are in
docs/design-notes/backend-parity.md).
"""

from __future__ import annotations

from typing import Any

from slung.model.fast_model import FastModel
from slung.sim.analytic import AnalyticSim

__all__ = ["AnalyticSim", "FastModel", "MujocoSim", "build_mjcf"]


def __getattr__(name: str) -> Any:
    if name in ("MujocoSim", "build_mjcf"):
        from slung.sim import mujoco_backend

        return getattr(mujoco_backend, name)
    raise AttributeError(f"module 'slung.sim' has no attribute {name!r}")
