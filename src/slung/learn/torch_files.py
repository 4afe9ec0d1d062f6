"""Reading ``.pt`` files (warm-start models, tracking policies) without trusting them.

``torch.load`` does not check the zip archive's CRCs, so a file with flipped bytes can load with
silently changed weights. The archive is tested first; any failure is a :class:`SlungError`
naming the file.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path
from typing import Any

import torch

from slung.errors import SlungError


def read_torch_file(path: str | os.PathLike, what: str) -> Any:
    """The content of a ``torch.save`` file (tensors and plain types only, ``weights_only``).

    Args:
        path: the file.
        what: how to name it in errors ("policy file", "warm-start model file").
    Raises:
        SlungError: missing, not a zip archive, a damaged member, or not loadable.
    """
    path = Path(path)
    if not path.is_file():
        raise SlungError(f"{path}: no such {what}")
    try:
        with zipfile.ZipFile(path) as archive:
            damaged = archive.testzip()
        if damaged is not None:
            raise SlungError(f"{path}: not a readable {what}: member {damaged!r} fails its CRC check (damaged file)")
        return torch.load(path, map_location="cpu", weights_only=True)
    except SlungError:
        raise
    except Exception as exc:  # noqa: BLE001 - any unpickling or zip failure means a corrupt or truncated file
        first = str(exc).splitlines()[0] if str(exc) else ""
        raise SlungError(f"{path}: not a readable {what}, corrupt or truncated ({type(exc).__name__}: {first})") from exc
