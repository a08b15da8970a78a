"""Exclusive folder locks: ``fcntl.flock`` on a lock file, released (and the file removed) on exit.

A run holds ``<run folder>/.lock`` for as long as it writes the folder; a second run on the same folder gets
:class:`~pipeline.errors.RunBusyError` at once. The swap of an artifact folder holds a lock beside it
(``.<name>.lock``), waiting its turn, so that concurrent saves of one folder replace it one after the other.

The lock file is opened without following links, and after the lock is taken the path is checked to
still name the locked file (another holder may have removed it on release); otherwise the lock is retried.
The holder's pid is written into the file so that the error can say who holds it.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

from pipeline.errors import OutputError, RunBusyError

_FLAGS = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC


def _holder(fd: int) -> str:
    with contextlib.suppress(OSError):
        text = os.pread(fd, 32, 0).decode(errors="replace").strip()
        if text.isdigit():
            return f" (pid {text})"
    return ""


@contextlib.contextmanager
def folder_lock(lock_path: Path, *, wait: bool, what: str) -> Iterator[None]:
    """Hold an exclusive lock on ``lock_path``; ``wait=False`` raises RunBusyError if it is taken.

    ``what`` names the locked thing in the error (e.g. ``run folder runs/demo``). OS errors (a read-only
    folder, a link planted as the lock file) become one-line OutputErrors naming the path.
    """
    lock_path = Path(lock_path)
    while True:
        try:
            fd = os.open(lock_path, _FLAGS, 0o644)
        except OSError as exc:
            raise OutputError.from_os(exc, lock_path, "lock") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            raise RunBusyError(f"{what} is being written by another synergy process{holder}; wait for it to "
                               "finish (or stop it) and run again", path=str(lock_path)) from None
        try:
            same = os.stat(lock_path, follow_symlinks=False).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)  # the previous holder removed the file on release: lock the new one
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock_path)
        os.close(fd)
