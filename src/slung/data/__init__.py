"""Expert data at scale: planner-solution datasets and Minari demonstrations.

* :func:`solve_dataset` (``slung dataset solve``): solve a suite's split in parallel (process
  pool or Ray) into HDF5 shards with a manifest; rerunning resumes.
* :func:`load_solutions`: the records as stacked arrays (:class:`Solutions`).
* :func:`make_demos` (``slung dataset demos``): fly expert plans in the environment and record
  a Minari dataset.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from slung.data.generate import Summary, solve_dataset
from slung.data.loader import Solutions, load_solutions
from slung.data.shards import DatasetError

_LAZY = {"make_demos": "slung.data.demos", "DemoSummary": "slung.data.demos"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'slung.data' has no attribute {name!r}")


__all__ = ["DatasetError", "DemoSummary", "Solutions", "Summary", "load_solutions", "make_demos",
           "solve_dataset"]
