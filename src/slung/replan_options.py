"""Re-planner options given as plain data (env keywords, CLI ``KEY=VALUE`` pairs, JSON
metadata), checked into a :class:`~slung.replanning.ReplanOptions` with errors naming
``replan_options.<field>``. The environments (``expert="replan"``) and ``slung dataset demos``
read them here."""

from __future__ import annotations

import dataclasses
from typing import Any

from slung.errors import ValidationError
from slung.planner.options import check_options
from slung.replanning import ReplanOptions

FIELDS = tuple(f.name for f in dataclasses.fields(ReplanOptions))


def check_replan_options(value: Any) -> ReplanOptions:
    """``value`` (None, a dict of :class:`~slung.ReplanOptions` fields or a ReplanOptions) as
    ReplanOptions; a ValidationError naming ``replan_options.<field>`` for a bad field."""
    if value is None:
        return ReplanOptions()
    if isinstance(value, ReplanOptions):
        options = value
    else:
        if not isinstance(value, dict):
            raise ValidationError("replan_options", f"must be a dict of ReplanOptions fields ({', '.join(FIELDS)}) "
                                  f"or None, got {type(value).__name__}")
        for key in value:
            if key not in FIELDS:
                raise ValidationError(f"replan_options.{key}", f"unknown field; ReplanOptions fields: {', '.join(FIELDS)}")
        for key in ("ipopt", "planner_options", "observer_noise"):
            if key in value and not isinstance(value[key], dict):
                raise ValidationError(f"replan_options.{key}", f"must be a dict, got {type(value[key]).__name__}")
        try:
            options = ReplanOptions(**value)
        except ValidationError as exc:
            raise ValidationError(f"replan_options.{exc.field}", exc.reason) from exc
    try:
        check_options(options.planner_options)
    except ValidationError as exc:
        field = exc.field.removeprefix("options").lstrip(".")
        raise ValidationError(f"replan_options.planner_options{'.' + field if field else ''}", exc.reason) from exc
    return options
