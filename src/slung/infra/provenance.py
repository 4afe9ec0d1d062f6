"""Where a figure was measured: the commit, the library releases, the machine and its load.

Every JSON that a figure in the docs comes from records :func:`machine` beside its results
(``slung evaluate``'s ``meta["machine"]``, the benchmark harness's ``"machine"``), so a figure
can be traced to the code and the CasADi / IPOPT build that made it.
"""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
import sys
import time
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

#: the libraries whose releases decide the figures
LIBRARIES = ("numpy", "casadi", "mujoco", "gymnasium", "pettingzoo", "torch", "stable_baselines3", "minari")
#: the thread settings of the numerical libraries
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
_PACKAGE = Path(__file__).resolve().parents[1]


def git(*args: str, root: Path | None = None) -> str | None:
    """``git args`` run in ``root`` (default: the folder of this package), stripped, or None."""
    try:
        done = subprocess.run(["git", "-C", str(root or _PACKAGE), *args], capture_output=True, text=True,
                              timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def library_versions() -> dict[str, str]:
    """The installed releases of :data:`LIBRARIES` (the imported module's own when loaded)."""
    found = {}
    for name in LIBRARIES:
        module = sys.modules.get(name)
        if module is not None and getattr(module, "__version__", None):
            found[name] = str(module.__version__)
            continue
        try:
            found[name] = version(name.replace("_", "-"))
        except PackageNotFoundError:
            continue
    return found


def casadi_build() -> dict[str, Any]:
    """CasADi's release and the builds its wheel ships: IPOPT's and MUMPS' library versions (from
    their file names) and a short hash of its OpenBLAS (two 3.8 wheels ship OpenBLAS 0.3.24 builds
    that send IPOPT down different paths)."""
    import casadi

    folder = Path(casadi.__file__).parent
    found: dict[str, Any] = {"casadi": getattr(casadi, "__version__", None)}
    for key, stem in (("ipopt_lib", "libipopt.so."), ("mumps_lib", "libcoinmumps.so.")):
        names = sorted(p.name[len(stem):] for p in folder.glob(stem + "*"))
        found[key] = max(names, key=len) if names else None
    blas = sorted(folder.glob("libcasadi-tp-openblas.so*"))
    found["openblas_sha256"] = hashlib.sha256(blas[0].read_bytes()).hexdigest()[:12] if blas else None
    return found


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine(root: Path | None = None) -> dict[str, Any]:
    """CPU, cores, OS, Python, the commit of ``root``'s tree (default: this package's; None
    outside git) and whether it had local changes, the library releases and CasADi's build,
    the thread settings, the load and the date."""
    status = git("status", "--porcelain", "--untracked-files=no", root=root)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    return {"cpu": _cpu(), "cores": os.cpu_count(), "os": platform.platform(),
            "python": platform.python_version(), "commit": git("rev-parse", "--short=7", "HEAD", root=root),
            "dirty": bool(status) if status is not None else None, "libraries": library_versions(),
            "casadi_build": casadi_build(), "threads": {k: os.environ.get(k) for k in THREAD_VARS},
            "load_1min": load, "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}


def with_machine(meta: dict[str, Any]) -> dict[str, Any]:
    """``meta`` with ``"machine"`` first: its own if it has one (taken when the run started),
    else :func:`machine` now."""
    return {"machine": meta["machine"] if "machine" in meta else machine(), **meta}
