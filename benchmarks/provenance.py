"""What a benchmark JSON records about where its figures came from: the commit, the library
releases (CasADi and the IPOPT / MUMPS / OpenBLAS builds inside its wheel, which decide IPOPT's
path), the machine and its load. Scripts in this folder import it as ``provenance``.
"""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any


def git_commit(root: Path | None = None) -> str | None:
    """The source tree's commit (with ``+dirty`` for uncommitted changes), or None outside git."""
    root = root or Path(__file__).resolve().parent.parent
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                             check=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, check=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return rev + ("+dirty" if dirty else "")


def casadi_build() -> dict[str, Any]:
    """CasADi's release and the builds its wheel ships: IPOPT's and MUMPS' library versions (from
    their file names) and a short hash of its OpenBLAS (two 3.8 wheels ship OpenBLAS 0.3.24 builds
    that send IPOPT down different paths)."""
    import casadi

    folder = Path(casadi.__file__).parent
    found: dict[str, Any] = {"casadi": casadi.__version__}
    for key, stem in (("ipopt_lib", "libipopt.so."), ("mumps_lib", "libcoinmumps.so.")):
        names = sorted(p.name[len(stem):] for p in folder.glob(stem + "*"))
        found[key] = max(names, key=len) if names else None
    blas = sorted(folder.glob("libcasadi-tp-openblas.so*"))
    found["openblas_sha256"] = hashlib.sha256(blas[0].read_bytes()).hexdigest()[:12] if blas else None
    return found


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
