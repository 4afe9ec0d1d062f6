"""What a benchmark JSON records about where its figures came from: the commit, the library
releases (CasADi and the IPOPT / MUMPS / OpenBLAS builds inside its wheel, which decide IPOPT's
path), the machine and its load. Scripts in this folder import it as ``provenance``.
"""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path
from typing import Any

from slung.infra.provenance import casadi_build, git


def git_commit(root: Path | None = None) -> str | None:
    """The source tree's commit (with ``+dirty`` for uncommitted changes), or None outside git."""
    root = root or Path(__file__).resolve().parent.parent
    rev = git("rev-parse", "HEAD", root=root)
    dirty = git("status", "--porcelain", "--untracked-files=no", root=root)
    return None if rev is None else rev + ("+dirty" if dirty else "")


def provenance() -> dict[str, Any]:
    """Commit, library versions, machine and load for a benchmark JSON's ``meta``."""
    import numpy

    meta: dict[str, Any] = {"commit": git_commit(), "python": platform.python_version(),
                            "numpy": numpy.__version__, **casadi_build(),
                            "machine": platform.machine(), "cpus": os.cpu_count(),
                            "load_average": [round(x, 2) for x in os.getloadavg()],
                            "slung_compile": os.environ.get("SLUNG_COMPILE", "auto"),
                            "argv": sys.argv[1:]}
    try:
        import mujoco
        meta["mujoco"] = mujoco.__version__
    except ImportError:
        pass
    return meta
