"""IPOPT's own options, checked before a solver is built: a name IPOPT does not know, a value
of the wrong type or outside IPOPT's range is a :class:`~slung.errors.ValidationError` naming
``<field>.<option>`` (CasADi would report it at the first solve, as a status ``error`` whose
message names one of its source files, or not at all: IPOPT takes ``tol = nan``).

The table (``ipopt_options.json`` beside this module: each option's type, range and allowed
strings) is IPOPT's own documentation (``print_options_documentation``, advanced options
included) of the IPOPT inside the installed CasADi, parsed by :func:`generate_table`;
``python -m slung.planner.ipopt_options`` writes it again. When the installed CasADi is not
the version the shipped table was made from, the table is made once per process from the
installed one (a subprocess, about a second).
"""

from __future__ import annotations

import functools
import html
import json
import math
import re
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from slung.errors import ValidationError
from slung.infra.untrusted import short_repr

TABLE = Path(__file__).with_name("ipopt_options.json")

#: options IPOPT takes that its documentation leaves out ("sb": no banner)
UNDOCUMENTED: dict[str, dict[str, Any]] = {"sb": {"type": "string", "values": ["yes", "no"]}}

_DOC_SCRIPT = r"""
import casadi as ca
x = ca.SX.sym("x")
s = ca.nlpsol("s", "ipopt", {"x": x, "f": x**2}, {"print_time": False, "ipopt": {
    "print_options_documentation": "yes", "print_advanced_options": "yes", "print_options_mode": "doxygen",
    "max_iter": 0, "sb": "yes"}})
s(x0=1)
"""


def check_ipopt(options: Any, field: str = "ipopt") -> dict[str, Any]:
    """``options`` (a dict of IPOPT options) checked against IPOPT's option list: every key a
    documented option, every value of its type (a string option a ``str`` of its values, an
    integer option an ``int``, a real option a finite number) within its range. Returns a copy.

    Raises:
        ValidationError: naming ``<field>`` (not a dict) or ``<field>.<option>``.
    """
    if not isinstance(options, Mapping):
        raise ValidationError(field, f"must be a dict of IPOPT options, got {type(options).__name__}")
    table = option_table()
    for name, value in options.items():
        if not isinstance(name, str):
            raise ValidationError(field, f"IPOPT option names are strings, got {short_repr(name)}")
        spec = table.get(name)
        if spec is None:
            near = _near(name, table)
            raise ValidationError(f"{field}.{name}", "not an IPOPT option" + (f" (did you mean {near}?)" if near else ""))
        _check_value(f"{field}.{name}", value, spec)
    return dict(options)


def _check_value(where: str, value: Any, spec: dict[str, Any]) -> None:
    kind = spec["type"]
    if kind == "string":
        values = spec.get("values") or ["*"]
        if not isinstance(value, str) or ("*" not in values and value not in values):
            allowed = "any text" if "*" in values else ", ".join(repr(v) for v in values)
            raise ValidationError(where, f"IPOPT string option: must be one of {allowed}, got {short_repr(value)}")
        return
    import numpy as np

    integer = kind == "integer"
    kinds: tuple[type, ...] = (int, np.integer) if integer else (int, float, np.integer, np.floating)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, kinds):
        raise ValidationError(where, f"IPOPT {'integer' if integer else 'real'} option: must be "
                              f"{'an integer' if integer else 'a number'}, got {short_repr(value)}")
    try:
        real = float(value)  # type: ignore[arg-type]  # an int or float: checked above
    except OverflowError:
        real = math.inf
    lo, hi = spec.get("low"), spec.get("high")
    ok = math.isfinite(real) and (lo is None or (real > lo if spec.get("low_open") else real >= lo)) \
        and (hi is None or (real < hi if spec.get("high_open") else real <= hi))
    if not ok:
        raise ValidationError(where, f"IPOPT {kind} option: must be {_range_text(spec)}, got {short_repr(value)}")


def _range_text(spec: dict[str, Any]) -> str:
    lo, hi = spec.get("low"), spec.get("high")
    parts = []
    if lo is not None:
        parts.append(f"{'>' if spec.get('low_open') else '>='} {lo:g}")
    if hi is not None:
        parts.append(f"{'<' if spec.get('high_open') else '<='} {hi:g}")
    return "finite" + ("" if not parts else " and " + " and ".join(parts))


def _near(name: str, table: dict[str, Any]) -> str:
    import difflib

    close = difflib.get_close_matches(name, list(table), n=3, cutoff=0.75)
    return ", ".join(close)


@functools.cache
def option_table() -> dict[str, dict[str, Any]]:
    """IPOPT's options: name -> ``{"type": "string" | "integer" | "real", "values": [...]}`` or
    ``{"type", "low", "high", "low_open", "high_open"}`` (None: unbounded)."""
    import casadi as ca

    try:
        shipped = json.loads(TABLE.read_text())
    except (OSError, ValueError):
        shipped = {}
    if shipped.get("casadi") == getattr(ca, "__version__", None) and shipped.get("options"):
        options = shipped["options"]
    else:
        try:
            options = generate_table()
        except (OSError, RuntimeError, subprocess.SubprocessError):
            options = shipped.get("options") or {}
    return {**options, **UNDOCUMENTED}


def generate_table() -> dict[str, dict[str, Any]]:
    """The option table of the IPOPT inside the installed CasADi, from its own documentation."""
    done = subprocess.run([sys.executable, "-c", _DOC_SCRIPT], capture_output=True, text=True, timeout=120)
    if done.returncode != 0 or "anchor OPT_" not in done.stdout:
        raise RuntimeError(f"IPOPT printed no option documentation: {done.stderr[-500:]}")
    return parse_documentation(done.stdout)


_NUMBER = r"[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?|[-+]?inf"


def parse_documentation(text: str) -> dict[str, dict[str, Any]]:
    """Parse IPOPT's doxygen option documentation into the table :func:`option_table` holds."""
    table: dict[str, dict[str, Any]] = {}
    for block in text.split("\\anchor OPT_")[1:]:
        name = block.split(None, 1)[0].strip()
        body = html.unescape(re.sub(r"<sup>([^<]*)</sup>", r"e\1", block)).replace("≤", "<=")
        kind = re.search(r"this (real|integer|string) option", body)
        if not kind:
            continue
        spec: dict[str, Any] = {"type": kind.group(1)}
        if spec["type"] == "string":
            spec["values"] = re.findall(r"^ - (\S+?):", body, flags=re.M)
        else:
            found = re.search(r"option is (.*?) and its default", body, flags=re.S)
            bounds = found.group(1) if found else ""
            spec.update(low=None, high=None, low_open=False, high_open=False)
            low = re.match(rf"\s*({_NUMBER})\s*(<=|<)\s*{re.escape(name)}", bounds)
            high = re.search(rf"{re.escape(name)}\s*(<=|<)\s*({_NUMBER})", bounds)
            if low and "inf" not in low.group(1):
                spec.update(low=_value(low.group(1)), low_open=low.group(2) == "<")
            if high and "inf" not in high.group(2):
                spec.update(high=_value(high.group(2)), high_open=high.group(1) == "<")
        table[name] = spec
    return table


def _value(text: str) -> float:
    return float(text.replace("10e", "1e")) if text.startswith("10e") else float(text)


def main() -> int:
    """Write the table of the installed CasADi's IPOPT into ``ipopt_options.json``."""
    import casadi as ca

    options = generate_table()
    version = getattr(ca, "__version__", None)
    TABLE.write_text(json.dumps({"casadi": version, "options": options}, indent=1, sort_keys=True) + "\n")
    print(f"{TABLE}: {len(options)} IPOPT options of CasADi {version}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
