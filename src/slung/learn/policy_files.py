"""Shipped policy files: names, paths and loading (``slung.policies`` re-exports these).

A name is looked up as ``NAME.pt`` in the wheel's ``slung/_policies`` folder, then in the
source tree's ``policies/``; a path to a file is loaded as it is. What comes back follows the
``format`` key inside the file: warm-start models (``slung-warmstart``) as
:class:`slung.learn.warmstart.model.WarmStartModel`, tracking policies (``slung-tracking-policy``) as
:class:`slung.learn.tracking.policy.TrackingPolicy`.
"""

from __future__ import annotations

from pathlib import Path

from slung.errors import SlungError
from slung.infra.resources import shipped_dirs


def policy_dirs() -> list[Path]:
    """Folders that hold named policies (the wheel's copy, then the repository's)."""
    return shipped_dirs("_policies", "policies")


def available() -> list[str]:
    """Names of the shipped policies."""
    return sorted({p.stem for d in policy_dirs() for p in d.glob("*.pt")})


def resolve(name_or_path: str | Path) -> Path:
    """The file of a policy name or path; :class:`SlungError` lists the known names."""
    path = Path(name_or_path)
    if path.suffix == ".pt" or path.exists():
        if not path.is_file():
            raise SlungError(f"policy file {path} does not exist")
        return path
    for d in policy_dirs():
        candidate = d / f"{name_or_path}.pt"
        if candidate.is_file():
            return candidate
    raise SlungError(f"no policy named {name_or_path!r}; shipped: {', '.join(available()) or 'none'}")


def load(name_or_path: str | Path):
    """Load a policy by name or path, as the class its file's ``format`` names (see the module
    docstring); :class:`SlungError` for an unreadable file or an unknown format."""
    from slung.learn.tracking import policy as tracking_policy  # optional: torch, SB3
    from slung.learn.warmstart import model as warmstart

    path = resolve(name_or_path)
    blob = tracking_policy.read_blob(path)
    fmt = blob.get("format") if isinstance(blob, dict) else None
    if fmt == warmstart.FORMAT:
        return warmstart.WarmStartModel.load(path)
    if fmt == tracking_policy.FORMAT:
        return tracking_policy.TrackingPolicy.load(path)
    raise SlungError(f"{path}: unknown policy format {fmt!r}; this slung reads "
                     f"{warmstart.FORMAT!r} and {tracking_policy.FORMAT!r}")
