"""What every slung figure shares: the colours of limits, obstacles and the payload, and
saving a figure atomically in the format its suffix names."""

from __future__ import annotations

import os
from pathlib import Path

from matplotlib.figure import Figure

from slung.errors import ValidationError
from slung.infra.atomic import atomic_write

LIMIT_STYLE = {"color": "tab:red", "linestyle": "--", "linewidth": 1.0}
OBSTACLE_COLOR = "0.55"
PAYLOAD_COLOR = "black"


# ---- saving -------------------------------------------------------------------------------------
def check_figure_path(path: str | os.PathLike) -> Path:
    """Raise :class:`ValidationError` unless ``path``'s suffix is a format matplotlib can write."""
    path = Path(path)
    supported = Figure().canvas.get_supported_filetypes()
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in supported:
        raise ValidationError("path", f"{str(path)!r}: unsupported figure format {fmt!r}; "
                              f"use one of {', '.join(sorted(supported))}")
    return path


def save_figure(fig: Figure, path: str | os.PathLike, dpi: int = 120) -> Path:
    """Write ``fig`` to ``path`` atomically; the format follows the suffix."""
    path = check_figure_path(path)
    fmt = path.suffix.lstrip(".").lower()
    return atomic_write(path, lambda handle: fig.savefig(handle, format=fmt, dpi=dpi, bbox_inches="tight"))


def _finish(fig: Figure, path: str | os.PathLike | None) -> Figure:
    if path is not None:
        save_figure(fig, path)
    return fig
