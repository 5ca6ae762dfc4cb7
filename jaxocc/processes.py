"""Child processes that end with their parent: a study supervisor that dies takes its runs with it."""
from __future__ import annotations

import ctypes
import os
import signal
import sys

PARENT_ENV = "JAXOCC_PARENT_PID"  # set by a supervisor (benchmarks.study) for the runs it starts
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def child_env() -> dict:
    """The environment for a child that should end with this process (`end_with_parent`)."""
    return {**os.environ, PARENT_ENV: str(os.getpid())}


def end_with_parent() -> None:
    """Where $JAXOCC_PARENT_PID names this process's parent: have Linux send this process
    SIGTERM when the parent dies (prctl PR_SET_PDEATHSIG), and exit at once if it has died
    already. A run stopped so resumes from its last checkpoint. No-op elsewhere."""
    parent = os.environ.get(PARENT_ENV)
    if not parent or not sys.platform.startswith("linux"):
        return
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):
        return
    if str(os.getppid()) != parent:  # the parent died before the prctl took effect
        sys.exit(f"stopped: the supervisor (pid {parent}) that started this run is gone")
