"""Worker processes that do not outlive the process that started them.

A parent stopped by SIGTERM or SIGKILL (a job scheduler, ``timeout``, a machine shutting a
session down) runs no clean-up, and the solver workers it spawned would go on solving for
nobody, holding the cores. On Linux the kernel can send a worker a signal when its parent
dies (``prctl(PR_SET_PDEATHSIG)``); elsewhere this is a no-op.
"""

from __future__ import annotations

import ctypes
import signal
import sys

PR_SET_PDEATHSIG = 1
PR_GET_PDEATHSIG = 2


def die_with_parent() -> bool:
    """Ask the kernel to SIGKILL this process when its parent exits; True if it was set."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
    except OSError:
        return False
    return libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL) == 0


def parent_death_signal() -> int:
    """The signal this process gets when its parent exits (0: none, or not Linux)."""
    if not sys.platform.startswith("linux"):
        return 0
    libc = ctypes.CDLL("libc.so.6", use_errno=True)
    value = ctypes.c_int(0)
    libc.prctl(PR_GET_PDEATHSIG, ctypes.byref(value))
    return value.value
