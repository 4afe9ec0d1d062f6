"""CasADi functions compiled to C: generated, compiled once per machine and cached on disk.

CasADi evaluates SX functions on its virtual machine; the same functions written as C by its
code generator and compiled run several times faster. The planner's derivative kernels
(:mod:`slung.planner.kernels`) and the model's numeric functions (:mod:`slung.dynamics`:
accelerations, tensions, RK4 steps) are compiled this way.

``SLUNG_COMPILE`` chooses: ``auto`` (default: compile when a C compiler is found, else evaluate
on CasADi's virtual machine), ``0`` (never), ``1`` (always; an error when it cannot). Either
way the values are the same, so no result depends on whether a compiler is installed. The
libraries are kept in :func:`cache_dir` (``$SLUNG_CACHE_DIR/kernels``, by default
``~/.cache/slung/kernels``), keyed by a hash of their source.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shlex
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import casadi as ca

from slung.atomic import atomic_write

COMPILE_ENV = "SLUNG_COMPILE"
# -O1: the kernels are long straight-line code; -O2 took twice as long to compile and ran no faster
# (paper-sim2's interval Hessian: 33 us per evaluation at -O1, 43 us at -O2, 165 us on the VM).
CFLAGS = ("-O1", "-shared", "-fPIC")
COMPILE_TIMEOUT_S = 600


def compile_mode() -> str:
    """``"auto"``, ``"0"`` or ``"1"`` from ``SLUNG_COMPILE`` (a ValueError naming it otherwise)."""
    mode = os.environ.get(COMPILE_ENV, "auto").strip().lower() or "auto"
    if mode not in ("auto", "0", "1"):
        raise ValueError(f"{COMPILE_ENV} must be auto, 0 or 1, got {mode!r}")
    return mode


def c_compiler() -> list[str] | None:
    """The C compiler command (``$CC``, which may carry arguments such as ``ccache gcc``; else
    gcc, cc, clang), or None when none is found."""
    candidates = [shlex.split(os.environ["CC"])] if os.environ.get("CC", "").strip() else []
    candidates += [["gcc"], ["cc"], ["clang"]]
    for command in candidates:
        found = shutil.which(command[0])
        if found:
            return [found, *command[1:]]
    return None


def cache_dir() -> Path:
    """Where compiled libraries are kept: ``$SLUNG_CACHE_DIR/kernels``, else
    ``$XDG_CACHE_HOME/slung/kernels`` or ``~/.cache/slung/kernels``."""
    base = os.environ.get("SLUNG_CACHE_DIR") or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "slung"
    return Path(base) / "kernels"


def wanted() -> bool:
    """Whether functions made now should be compiled (``SLUNG_COMPILE`` and a C compiler)."""
    mode, found = compile_mode(), c_compiler() is not None
    if mode == "1" and not found:
        raise RuntimeError(f"{COMPILE_ENV}=1 but no C compiler was found (set CC)")
    return mode == "1" or (mode == "auto" and found)


def kernel_source(functions: list[ca.Function]) -> str:
    """The C of ``functions`` (CasADi's code generator, deterministic for the same expressions)."""
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator("slung_kernels.c", {"with_header": False})
        for f in functions:
            gen.add(f)
        return Path(gen.generate(tmp + os.sep)).read_text()


def library_path(source: str, compiler: list[str] | None) -> Path:
    """Where the library compiled from ``source`` by ``compiler`` (:func:`c_compiler`) is cached:
    keyed by a hash of the source, the flags, the compiler and the machine (a cache folder may be
    shared between machines)."""
    key = "\n".join([source, " ".join(CFLAGS), str(compiler), platform.system(), platform.machine()])
    return cache_dir() / f"slung_{hashlib.sha256(key.encode()).hexdigest()[:20]}.so"


def load_compiled(functions: list[ca.Function], options: dict | None = None) -> list[ca.Function]:
    """The same functions, from a shared library compiled from their C (cached, see
    :func:`library_path`), with ``options`` of :func:`casadi.external`. A cached library that
    does not load (damaged) is compiled again once."""
    source, compiler = kernel_source(functions), c_compiler()
    library = library_path(source, compiler)  # the compiler that keys the library also builds it
    for attempt in range(2):
        if not library.exists():
            _compile(source, compiler, library)
        try:
            return [ca.external(f.name(), str(library), options or {}) for f in functions]
        except RuntimeError:
            if attempt:
                raise
            library.unlink(missing_ok=True)
    raise AssertionError("unreachable")


def compiled_or_vm(functions: list[ca.Function], what: str, options: dict | None = None,
                   stacklevel: int = 2) -> tuple[list[ca.Function], bool]:
    """``(functions compiled, True)`` (:func:`load_compiled` with ``options``); when compiling
    fails under ``SLUNG_COMPILE=auto``, a warning naming ``what`` (``stacklevel`` as
    :func:`warnings.warn`'s, from the caller) and ``(functions, False)``: the same functions on
    CasADi's virtual machine. Under ``SLUNG_COMPILE=1`` the failure is raised."""
    try:
        return load_compiled(functions, options), True
    except (RuntimeError, OSError) as exc:
        if compile_mode() == "1":
            raise
        warnings.warn(f"{what} not compiled, evaluating them on CasADi's virtual machine: {exc}",
                      stacklevel=stacklevel + 1)
        return functions, False


def _compile(source: str, compiler: list[str] | None, library: Path) -> None:
    """Compile ``source`` into ``library``: in a private temporary folder, then written into the
    cache atomically (a temporary file beside it, fsync, rename)."""
    if compiler is None:
        raise RuntimeError(f"no C compiler found to compile CasADi functions (set CC, or {COMPILE_ENV}=0)")
    with tempfile.TemporaryDirectory() as tmp:
        src, out = Path(tmp) / "kernels.c", Path(tmp) / "kernels.so"
        src.write_text(source)
        try:
            done = subprocess.run([*compiler, *CFLAGS, str(src), "-o", str(out), "-lm"],
                                  capture_output=True, text=True, timeout=COMPILE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            raise RuntimeError(f"compiling CasADi functions took over {COMPILE_TIMEOUT_S} s") from None
        if done.returncode != 0:
            raise RuntimeError(f"compiling CasADi functions failed: {done.stderr[-2000:]}")
        with open(out, "rb") as built:  # slung.atomic: another process sees all of it or none
            atomic_write(library, lambda target: shutil.copyfileobj(built, target))
