"""Exceptions raised by slung.

Every error caused by user input is a :class:`SlungError` (a ``ValueError``) that names the
offending field, so that a caller can catch one type and a reader sees what to fix.
"""

from __future__ import annotations


class SlungError(ValueError):
    """Base class of all slung input errors."""


class ValidationError(SlungError):
    """An input value is out of range, malformed or inconsistent.

    Attributes:
        field: dotted path of the offending field, e.g. ``"system.uav_mass[1]"``.
        reason: human-readable explanation including the allowed range.
    """

    def __init__(self, field: str, reason: str) -> None:
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}")
