"""The lock of an output folder in use: ``out/.cosim.lock``, held with ``fcntl.flock`` while a run
(or a sweep) writes into ``out``, so a second one into the same folder is refused at once, naming the
first (its PID and start time, written into the lock file).

The kernel drops a flock when its holder exits, however it ends (a SIGKILL too), so a lock is never
stale: a lock file left by a killed process is taken over by the next run. The holder removes the
file when it is done; a process that locked a file just removed that way notices (the path no
longer names its file) and locks the new one instead.
"""

from __future__ import annotations

import fcntl
import json
import os
import time
from pathlib import Path

from cosim.errors import CosimError

LOCK_FILE = ".cosim.lock"


class FolderLock:
    """A context manager holding the lock of the folder ``out`` for ``what`` ("a run", "a sweep");
    entering it raises a ``CosimError`` naming the holder when another process has it."""

    def __init__(self, out: Path, what: str):
        self.path, self.what = Path(out) / LOCK_FILE, what
        self.fd: int | None = None

    def __enter__(self) -> "FolderLock":
        while self.fd is None:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _holder(fd)
                os.close(fd)
                raise CosimError(
                    f"--out '{self.path.parent}' is in use by {holder}: wait for it to end, or choose another --out"
                ) from None
            if _same_file(fd, self.path):
                self.fd = fd
            else:  # its holder removed it after we opened it: lock the file now under that name
                os.close(fd)
        os.ftruncate(self.fd, 0)
        started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        holder = {"what": self.what, "pid": os.getpid(), "started": started}
        os.write(self.fd, json.dumps(holder).encode())
        return self

    def __exit__(self, *exc_info) -> None:
        if self.fd is not None:
            if _same_file(self.fd, self.path):
                os.unlink(self.path)
            os.close(self.fd)
            self.fd = None


def _same_file(fd: int, path: Path) -> bool:
    try:
        return os.path.samestat(os.fstat(fd), os.stat(path))
    except FileNotFoundError:
        return False


def _holder(fd: int) -> str:
    """Who holds the lock, as its file says: "a run (PID 123, started 2026-12-22T07:21:00+0000)"."""
    try:
        holder = json.loads(os.pread(fd, 4096, 0))
        return f"{holder['what']} (PID {holder['pid']}, started {holder['started']})"
    except (OSError, ValueError, KeyError, TypeError):  # it is writing its name just now
        return "another process (which has not written its PID yet)"
