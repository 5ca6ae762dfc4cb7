"""Whole-file writes that a crash cannot tear."""
from __future__ import annotations

import errno
import os
import pathlib


def check_writable(folder) -> pathlib.Path:
    """Check, before any work starts, that `folder` can be made and written to: its nearest
    existing ancestor is a folder a file can be written in. Leaves nothing behind; raises
    ValueError saying what is wrong otherwise. Returns the folder."""
    folder = pathlib.Path(folder)
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    try:
        if not existing.is_dir():
            raise NotADirectoryError(errno.ENOTDIR, f"{existing} is not a folder")
        probe = existing / f".jaxocc-write-check-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise ValueError(f"cannot write to {folder}: {e.strerror or e}; choose another output place") from None
    return folder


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
