"""Where the SUMO binaries and libsumo come from, with an error that says how to install them.

The binaries (`sumo`, `netconvert`) are looked up in $SUMO_HOME/bin, then in the `eclipse-sumo`
pip package, then on PATH.
"""
from __future__ import annotations

import os
import pathlib
import shutil

INSTALL_HINT = (
    "install SUMO with `pip install eclipse-sumo libsumo sumolib` (or `pip install -e .`, which "
    "pulls them in), or set SUMO_HOME to a SUMO installation whose bin/ holds sumo and netconvert"
)


class SumoNotFoundError(RuntimeError):
    """A SUMO binary or libsumo is not installed."""


def binary(name: str) -> str:
    """The path of SUMO binary `name` ("sumo" or "netconvert"); raises SumoNotFoundError."""
    candidates = []
    if os.environ.get("SUMO_HOME"):
        candidates.append(pathlib.Path(os.environ["SUMO_HOME"]) / "bin" / name)
    try:
        import sumo  # the eclipse-sumo wheel

        candidates.append(pathlib.Path(sumo.SUMO_HOME) / "bin" / name)
    except ImportError:
        pass
    for path in candidates:
        if path.is_file() and os.access(path, os.X_OK):
            return str(path)
    found = shutil.which(name)
    if found:
        return found
    raise SumoNotFoundError(f"the SUMO binary {name!r} was not found: {INSTALL_HINT}")


def libsumo():
    """The libsumo module; raises SumoNotFoundError if it is not installed."""
    try:
        import libsumo as module
    except ImportError as e:
        raise SumoNotFoundError(f"libsumo cannot be imported ({e}): {INSTALL_HINT}") from e
    return module


def sumo_home() -> str:
    """The SUMO_HOME to give SUMO's tools: the folder above bin/ of the `sumo` binary."""
    return str(pathlib.Path(binary("sumo")).resolve().parent.parent)
