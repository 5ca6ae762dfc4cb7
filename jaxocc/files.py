"""Whole-file writes that a crash cannot tear."""
from __future__ import annotations

import os
import pathlib


def atomic_write(path, data: bytes | str) -> pathlib.Path:
    """Write `data` (str as UTF-8) to `path`, creating its folder: to PATH.PID.tmp, then renamed
    over `path`, so a reader sees the old file or the new one, never part of one (and processes
    writing the same file at once do not mix their bytes). Returns the path."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data.encode() if isinstance(data, str) else data)
    os.replace(tmp, path)
    return path
