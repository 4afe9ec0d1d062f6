"""What every ``slung`` command shares: the ``KEY=VALUE`` option parser and how a command ends.

:func:`run_handler` is the one place where errors become exit statuses: bad input (a
:class:`~slung.errors.SlungError`, or an ``OSError`` on a path the user gave: an output under a
file, a folder where a file should go, no permission) is one line on stderr and status 2; a
reader that closed the pipe (``slung dataset info DIR | head -1``) ends the command quietly;
Ctrl-C is status 130.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable
from typing import Any

from slung.errors import SlungError, ValidationError
from slung.infra.untrusted import parse_json

BAD_INPUT = 2
INTERRUPTED = 130
PIPE_CLOSED = 141  # 128 + SIGPIPE, what a shell reports for a writer killed by it


def run_handler(handler: Callable[[argparse.Namespace], Any], args: argparse.Namespace) -> int:
    """``handler(args)``'s exit status (None counts as 0), with the errors above turned into
    statuses. stdout is flushed inside, so a closed pipe is caught here, not at exit."""
    try:
        status = int(handler(args) or 0)
        sys.stdout.flush()
        return status
    except SlungError as exc:
        return _fail(str(exc))
    except BrokenPipeError:
        _silence_stdout()
        return PIPE_CLOSED
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return INTERRUPTED
    except OSError as exc:
        if exc.filename is None:  # not about a path the user gave: a real fault, keep the traceback
            raise
        return _fail(describe_os_error(exc))


def describe_os_error(exc: OSError) -> str:
    """``"PATH: reason"`` for an OSError on a path (both paths for a failed rename)."""
    where = f"{exc.filename}" + (f" -> {exc.filename2}" if exc.filename2 is not None else "")
    return f"{where}: {exc.strerror or exc}"


def _fail(message: str) -> int:
    try:
        print(f"error: {message}", file=sys.stderr)
    except OSError:  # stderr closed too: the status still says it
        pass
    return BAD_INPUT


def _silence_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush does not fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # stdout without a descriptor (a test's capture)
        pass


def key_value(text: str) -> tuple[str, Any]:
    """argparse type of ``--option KEY=VALUE``: VALUE parsed as JSON (depth-bounded), else kept
    as a bare-word string. Non-finite numbers (``NaN``, ``Infinity``) are refused."""
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"needs KEY=VALUE, got {text!r}")
    try:
        parsed = parse_json(value, key)
    except ValidationError as exc:
        if "nested deeper" in exc.reason:
            raise argparse.ArgumentTypeError(f"{key}: {exc.reason}") from None
        return key, value  # a bare word: a string option
    if isinstance(parsed, float) and not math.isfinite(parsed):
        raise argparse.ArgumentTypeError(f"{key}: needs a finite number, got {value!r}")
    return key, parsed


def positive_seconds(text: str) -> float:
    """argparse type of a time in s: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"needs a number of seconds, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"needs a finite number of seconds > 0, got {text!r}")
    return value
