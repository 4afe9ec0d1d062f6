"""The old import paths of modules that moved into subpackages, kept for one release.

``import slung.geometry`` (or ``from slung import geometry``, or a pickle naming
``slung.geometry.Cylinder``) still works: a finder on ``sys.meta_path`` (installed by
``import slung``) answers the old name with the module at its new path, the same module object
(``slung.geometry.Cylinder is slung.model.geometry.Cylinder``), and issues one
DeprecationWarning that names the new path. Nothing is left at the old path in the source
tree, so the top level of ``src/slung`` holds only the public layers.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
import warnings
from types import ModuleType

# old dotted path -> new dotted path
MOVED: dict[str, str] = {
    **{f"slung.{name}": f"slung.model.{name}" for name in (
        "system", "kinematics", "dynamics", "fast_model", "integrators", "compiled", "geometry",
        "_sx_numpy", "blocks")},
    **{f"slung.{name}": f"slung.infra.{name}" for name in (
        "atomic", "console", "untrusted", "resources", "subprocesses", "_reduce", "gl_backend")},
    **{f"slung.{name}": f"slung.closedloop.{name}" for name in (
        "replanning", "replan_options", "estimation", "contingency")},
    "slung.layouts": "slung.families.obstacle_layouts",
}


def is_moved(attr: str) -> bool:
    """Whether ``slung.<attr>`` is a moved module's old path."""
    return f"slung.{attr}" in MOVED


def load(attr: str) -> ModuleType:
    """The module at ``slung.<attr>``'s new path, for ``slung.<attr>`` / ``from slung import
    <attr>`` (the package's ``__getattr__``); warns, on behalf of the caller's caller, the
    first time only."""
    old = f"slung.{attr}"
    if old not in sys.modules:
        _warn(old, stacklevel=3)
        _QUIET.add(old)
    try:
        return importlib.import_module(old)
    finally:
        _QUIET.discard(old)


_QUIET: set[str] = set()  # old paths being imported by load(), which has warned already


def _warn(old: str, stacklevel: int) -> None:
    warnings.warn(f"{old} is deprecated: it moved to {MOVED[old]}; the old path is kept for one release",
                  DeprecationWarning, stacklevel=stacklevel + 1)


def install() -> None:
    """Put the finder on ``sys.meta_path`` (once)."""
    if not any(isinstance(finder, _MovedFinder) for finder in sys.meta_path):
        sys.meta_path.append(_MovedFinder())


class _MovedFinder(importlib.abc.MetaPathFinder):
    """Finds only the old paths in :data:`MOVED`; every other name is left to the other finders."""

    def find_spec(self, fullname: str, path, target=None) -> importlib.machinery.ModuleSpec | None:
        new = MOVED.get(fullname)
        if new is None:
            return None
        return importlib.util.spec_from_loader(fullname, _AliasLoader(fullname, new))


class _AliasLoader(importlib.abc.Loader):
    """Loads an old path as the module at its new path, with one DeprecationWarning."""

    def __init__(self, old: str, new: str) -> None:
        self.old, self.new = old, new
        self._real_spec: importlib.machinery.ModuleSpec | None = None

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        if self.old not in _QUIET:
            # stacklevel 2 is the importing code: warnings skips the import machinery's frames
            _warn(self.old, stacklevel=2)
        module = importlib.import_module(self.new)
        self._real_spec = module.__spec__
        return module

    def exec_module(self, module: ModuleType) -> None:
        # the import system set __spec__ to the alias's spec: the module keeps its own
        if self._real_spec is not None:
            module.__spec__ = self._real_spec
