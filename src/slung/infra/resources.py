"""Where slung's shipped files live: the wheel's packaged copy, then the source tree's folder."""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def shipped_dirs(packaged: str, repo: str) -> list[Path]:
    """Existing folders for one kind of shipped file.

    Args:
        packaged: folder inside the installed ``slung`` package (``"_scenarios"``).
        repo: top-level folder of a source checkout (``"envs"``), used by editable installs.
    """
    dirs = []
    try:
        shipped = Path(str(resources.files("slung") / packaged))
        if shipped.is_dir():
            dirs.append(shipped)
    except (ModuleNotFoundError, TypeError):
        pass
    checkout = Path(__file__).resolve().parents[3] / repo  # src/slung/infra/resources.py -> the checkout
    if checkout.is_dir():
        dirs.append(checkout)
    return dirs
