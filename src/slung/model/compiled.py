"""CasADi functions compiled to C: generated, compiled once per machine and cached on disk.

CasADi evaluates SX functions on its virtual machine; the same functions written as C by its
code generator and compiled run several times faster. The planner's derivative kernels
(:mod:`slung.planner.kernels`) and the model's numeric functions (:mod:`slung.model.dynamics`:
accelerations, tensions, RK4 steps) are compiled this way.

``SLUNG_COMPILE`` chooses: ``auto`` (default: compile when a C compiler is found, else evaluate
on CasADi's virtual machine), ``0`` (never), ``1`` (always; an error when it cannot). Either
way the values are the same, so no result depends on whether a compiler is installed. The
libraries are kept in :func:`cache_dir` (``$SLUNG_CACHE_DIR/kernels``, by default
``~/.cache/slung/kernels``), keyed by a hash of their source.

Loading a library runs its code, so the cache is trusted no further than it is checked
(:func:`load_compiled`): the folder is made owner-only, a folder or file in it that another
user could write is refused, and each library is loaded only when its sha256 is the one the
manifest beside it (``slung_<key>.json``) recorded when this code compiled it, for the same
source and compiler; anything else is compiled again. See docs/design-notes/input-boundary.md
("Caches") for the threat model.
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

from slung.infra.atomic import atomic_write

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
    shared read-only between machines of one owner; see :func:`load_compiled` for what is
    checked before a library is loaded)."""
    key = "\n".join([source, " ".join(CFLAGS), str(compiler), platform.system(), platform.machine()])
    return cache_dir() / f"slung_{hashlib.sha256(key.encode()).hexdigest()[:20]}.so"


def load_compiled(functions: list[ca.Function], options: dict | None = None) -> list[ca.Function]:
    """The same functions, from a shared library compiled from their C (cached, see
    :func:`library_path`), with ``options`` of :func:`casadi.external`.

    A cached library is loaded only after :func:`library_problem` finds nothing wrong with it
    (the cache folder owner-only, the library and its manifest not writable by others, the
    library's sha256 the one its manifest recorded when it was compiled, for this source and
    compiler); otherwise, or when it does not load (damaged), it is compiled again, once.

    Raises:
        CacheRefused: (a RuntimeError) the cache folder is writable by others or not the
        user's: nothing in it is loaded (:func:`compiled_or_vm` then evaluates on the VM).
    """
    source, compiler = kernel_source(functions), c_compiler()
    library = library_path(source, compiler)  # the compiler that keys the library also builds it
    check_cache_folder(library.parent)
    expected = _manifest_fields(source, compiler)
    for attempt in range(2):
        why = library_problem(library, expected)
        if why:
            if library.exists() or manifest_path(library).exists():
                warnings.warn(f"compiled library {library.name} refused ({why}); compiling it again", stacklevel=3)
            library.unlink(missing_ok=True)
            manifest_path(library).unlink(missing_ok=True)
            _compile(source, compiler, library)
        try:
            return [ca.external(f.name(), str(library), options or {}) for f in functions]
        except RuntimeError:
            if attempt:
                raise
            library.unlink(missing_ok=True)
    raise AssertionError("unreachable")


class CacheRefused(RuntimeError):
    """The kernel cache folder (or a file in it) may be written by someone else: nothing in it
    is loaded, since loading a library runs its code."""


def check_cache_folder(folder: Path) -> None:
    """Create ``folder`` (and missing parents) owner-only (0700); raise :class:`CacheRefused`
    when it, or the folder it is in, is writable by group or others, or is owned by another
    user than this one or root."""
    try:
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError as exc:
        raise CacheRefused(f"cannot create the kernel cache {folder}: {exc.strerror or exc}") from exc
    for path in (folder, folder.parent):
        problem = _unsafe(path)
        if problem:
            raise CacheRefused(f"kernel cache {folder} refused: {path} {problem} (chmod go-w, or set "
                               f"SLUNG_CACHE_DIR to a folder of your own)")


def _unsafe(path: Path) -> str:
    """Why ``path`` could be changed by someone other than this user (or root), or ``""``."""
    import stat

    try:
        info = path.lstat()
    except OSError as exc:
        return f"cannot be inspected ({exc.strerror or exc})"
    if not hasattr(os, "getuid"):  # no POSIX ownership (Windows): nothing to check
        return ""
    if info.st_uid not in (os.getuid(), 0):
        return f"is owned by another user (uid {info.st_uid})"
    if stat.S_ISDIR(info.st_mode) and info.st_mode & stat.S_ISVTX and info.st_uid == 0:
        return ""  # a sticky root folder such as /tmp: others cannot replace what is ours in it
    if info.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return "is writable by group or others"
    return ""


def _sha256(handle) -> str:
    digest = hashlib.sha256()
    for block in iter(lambda: handle.read(2**20), b""):
        digest.update(block)
    return digest.hexdigest()


def manifest_path(library: Path) -> Path:
    """The manifest of ``library``: its sha256, source hash and compiler, written when it was compiled."""
    return library.with_suffix(".json")


def _manifest_fields(source: str, compiler: list[str] | None) -> dict:
    return {"source_sha256": hashlib.sha256(source.encode()).hexdigest(), "compiler": compiler,
            "flags": list(CFLAGS), "machine": [platform.system(), platform.machine()]}


def library_problem(library: Path, expected: dict) -> str:
    """Why the cached ``library`` must not be loaded, or ``""``: missing, not a regular file of
    this user's, writable by others, no manifest, or a sha256, source hash or compiler other
    than its manifest records (a planted, replaced or damaged library)."""
    import json

    from slung.errors import SlungError
    from slung.infra.untrusted import open_regular, parse_json

    manifest = manifest_path(library)
    if not library.exists():
        return "not compiled yet"
    for path in (library, manifest):
        if not path.exists():
            return f"no {path.name}"
        problem = _unsafe(path)
        if problem:
            return f"{path.name} {problem}"
    try:
        with open_regular(manifest, "kernel manifest", 2**16) as handle:
            recorded = parse_json(handle.read(2**16 + 1), "manifest")
        with open_regular(library, "compiled library", 2**30) as handle:
            digest = _sha256(handle)
    except (SlungError, OSError, json.JSONDecodeError) as exc:
        return f"unreadable ({exc})"
    if not isinstance(recorded, dict):
        return "a damaged manifest"
    for key, value in expected.items():
        if recorded.get(key) != value:
            return f"its manifest's {key} differs"
    if recorded.get("sha256") != digest:
        return "its sha256 is not the one recorded when it was compiled"
    return ""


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
        with open(out, "rb") as built:
            digest = _sha256(built)
            built.seek(0)
            # slung.infra.atomic: another process sees all of it or none; the manifest last, so that a
            # library without one (a crash between) is compiled again
            atomic_write(library, lambda target: shutil.copyfileobj(built, target))
        import json

        fields = {**_manifest_fields(source, compiler), "sha256": digest}
        atomic_write(manifest_path(library), lambda target: target.write(json.dumps(fields, indent=1).encode()))
        for path in (library, manifest_path(library)):
            try:
                os.chmod(path, 0o600 if path.suffix == ".json" else 0o700)
            except OSError:
                pass
