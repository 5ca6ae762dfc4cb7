"""Output places: a check that one is writable, whole-file writes that a crash cannot tear, and
one writer per output folder (`FolderLock`)."""
from __future__ import annotations

import errno
import os
import pathlib
import socket
import sys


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


LOCK_NAME = ".jaxocc.lock"


class FolderLockedError(ValueError):
    """Another live process writes the folder."""


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, owned by another user
        return True
    return True


class FolderLock:
    """One writer per output folder: `with FolderLock(folder, command):` holds FOLDER/.jaxocc.lock
    (the owner's pid, host and command) while the block runs, and removes it after.

    A second writer raises FolderLockedError naming the first. A lock left by a process that is
    gone (killed hard) is stale: it is taken over, with a message on stderr. A lock from another
    host cannot be checked and is refused (remove the file by hand if that host's job is over).
    """

    def __init__(self, folder, command: str = ""):
        self.folder = pathlib.Path(folder)
        self.path = self.folder / LOCK_NAME
        self.command = command
        self.held = False

    def _owner(self) -> dict:
        try:
            text = self.path.read_text()
        except OSError:
            return {}
        owner = {}
        for line in text.splitlines():
            key, _, value = line.partition("=")
            owner[key] = value
        return owner

    def acquire(self) -> "FolderLock":
        self.folder.mkdir(parents=True, exist_ok=True)
        body = f"pid={os.getpid()}\nhost={socket.gethostname()}\ncommand={self.command}\n".encode()
        for _ in range(3):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                owner = self._owner()
                pid = int(owner["pid"]) if owner.get("pid", "").isdigit() else None
                here = owner.get("host") == socket.gethostname()
                if pid is not None and (not here or _pid_alive(pid)) and pid != os.getpid():
                    where = "" if here else f" on host {owner.get('host')}"
                    raise FolderLockedError(
                        f"{self.folder} is being written by another process (pid {pid}{where}: "
                        f"{owner.get('command') or 'unknown command'}); wait for it to end or choose another "
                        f"output folder (if that process is gone, delete {self.path})") from None
                print(f"note: taking over the stale lock {self.path} (its owner, pid {pid}, is gone)",
                      file=sys.stderr)
                self.path.unlink(missing_ok=True)
                continue
            with os.fdopen(fd, "wb") as f:
                f.write(body)
            self.held = True
            return self
        raise FolderLockedError(f"could not take the lock {self.path}: it keeps reappearing; another process "
                                "is starting in this folder")

    def release(self) -> None:
        if self.held and self._owner().get("pid") == str(os.getpid()):
            self.path.unlink(missing_ok=True)
        self.held = False

    def __enter__(self) -> "FolderLock":
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
