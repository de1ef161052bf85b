"""One writer per project: the lock file ``PROJECT/.ndfield.lock``.

Every command that writes a project (``ingest``, ``log``, ``calibrate``, ``train``,
``predict``, ``glare``, ``report``, ``export``) holds this lock while it runs, so a
second command started on the same project cannot delete the first one's
temporary files or interleave its outputs with them.  The second command exits
with a message naming the holder, or with ``--wait`` waits until the lock is free.

The file holds one JSON object, for people and for the stale-lock check::

    {"pid": 4242, "host": "field-laptop", "started_utc": "2026-03-01T08:00:00+00:00",
     "command": "ndfield ingest /media/card --out site-a"}

Mutual exclusion itself comes from an exclusive ``flock`` on the file, which the
kernel drops when its holder dies (even on ``kill -9``): a lock file left by a dead
process is therefore free, and the next command takes it over with a message
naming the dead holder.  Where ``flock`` is not available the process id is checked
instead (a lock of a process that no longer runs on this host is stale).

Public objects
--------------
* :class:`ProjectLock` - context manager holding the lock
* :class:`ProjectLockedError` - the project is in use by another live process
* :data:`LOCK_NAME`
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import sys
import time
from collections.abc import Callable
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

__all__ = ["ProjectLock", "ProjectLockedError", "LOCK_NAME"]

#: Name of the lock file inside the project folder.
LOCK_NAME = ".ndfield.lock"


class ProjectLockedError(OSError):
    """The project is locked by another running command (the message names it)."""


class ProjectLock:
    """Hold ``PROJECT/.ndfield.lock`` for the duration of a ``with`` block.

    Parameters
    ----------
    project : path-like
        Project folder; created (with parents) when ``create`` is true.
    command : str
        What holds the lock, as shown to a second command (e.g. ``"ndfield ingest"``).
    wait_s : float or None
        Seconds to wait for a busy lock: 0 (default) fails at once, ``None`` waits
        without limit [s].
    create : bool
        Create the project folder if it does not exist (``ingest``).
    notify : callable, optional
        Receives one-line messages (a stale lock taken over, waiting); default
        prints to stderr.

    Raises
    ------
    ProjectLockedError
        When another live process holds the lock and the wait ran out.
    """

    def __init__(
        self,
        project: str | os.PathLike[str],
        command: str,
        *,
        wait_s: float | None = 0.0,
        create: bool = False,
        notify: Callable[[str], None] | None = None,
    ) -> None:
        self.project = Path(project)
        self.path = self.project / LOCK_NAME
        self.command = command
        self.wait_s = wait_s
        self.create = create
        self.notify = notify or (lambda message: print(message, file=sys.stderr))
        self._fd: int | None = None

    def __enter__(self) -> ProjectLock:
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    def acquire(self) -> None:
        """Take the lock, waiting up to ``wait_s`` [s] for a live holder to finish."""
        if self.create:
            self.project.mkdir(parents=True, exist_ok=True)
        deadline = None if self.wait_s is None else time.monotonic() + self.wait_s
        announced = False
        while True:
            holder = self._try_acquire()
            if holder is None:
                return
            if deadline is not None and time.monotonic() >= deadline:
                raise ProjectLockedError(self._busy_message(holder))
            if not announced:
                self.notify(f"{self.project}: waiting for {_describe(holder)} to finish")
                announced = True
            time.sleep(0.2)

    def release(self) -> None:
        """Remove the lock file and drop the lock (no-op when not held)."""
        if self._fd is None:
            return
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()
        os.close(self._fd)
        self._fd = None

    # ----------------------------------------------------------------- internals
    def _try_acquire(self) -> dict[str, Any] | None:
        """Take the lock and return None, or return what the live holder wrote."""
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            if not self._lock_fd(fd):
                holder = _read_holder(fd) or {"command": "another ndfield command"}
                os.close(fd)
                return holder
            if not _same_file(fd, self.path):  # removed by a holder that just released
                os.close(fd)
                return self._try_acquire()
            previous = _read_holder(fd)
            if previous and fcntl is None and _alive_here(previous):
                os.close(fd)
                return previous
            if previous:
                self.notify(
                    f"{self.project}: taking over the stale lock of {_describe(previous)}, "
                    "which is no longer running"
                )
            _write_holder(fd, self._holder())
        except BaseException:
            with contextlib.suppress(OSError):
                os.close(fd)
            raise
        self._fd = fd
        return None

    @staticmethod
    def _lock_fd(fd: int) -> bool:
        if fcntl is None:  # pragma: no cover - Windows: the pid check decides
            return True
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        return True

    def _holder(self) -> dict[str, Any]:
        return {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "started_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "command": self.command,
        }

    def _busy_message(self, holder: dict[str, Any]) -> str:
        return (
            f"{self.project} is in use by {_describe(holder)}; wait for it to finish or "
            f"rerun with --wait (lock file {self.path})"
        )


def _describe(holder: dict[str, Any]) -> str:
    command = holder.get("command") or "an ndfield command"
    where = f"process {holder['pid']}" if "pid" in holder else "a process"
    if holder.get("host"):
        where += f" on {holder['host']}"
    since = f", started {holder['started_utc']}" if holder.get("started_utc") else ""
    return f"'{command}' ({where}{since})"


def _read_holder(fd: int) -> dict[str, Any] | None:
    os.lseek(fd, 0, os.SEEK_SET)
    data = os.read(fd, 4096)
    if not data.strip():
        return None
    try:
        holder = json.loads(data)
    except ValueError:
        return {"command": "an unknown writer (unreadable lock file)"}
    return holder if isinstance(holder, dict) else None


def _write_holder(fd: int, holder: dict[str, Any]) -> None:
    os.ftruncate(fd, 0)
    os.lseek(fd, 0, os.SEEK_SET)
    os.write(fd, (json.dumps(holder) + "\n").encode())
    os.fsync(fd)


def _same_file(fd: int, path: Path) -> bool:
    try:
        on_disk = path.stat()
    except FileNotFoundError:
        return False
    opened = os.fstat(fd)
    return (on_disk.st_dev, on_disk.st_ino) == (opened.st_dev, opened.st_ino)


def _alive_here(holder: dict[str, Any]) -> bool:
    """Whether the holder is a running process on this host (unknown hosts count as alive)."""
    if holder.get("host") != socket.gethostname():
        return True
    try:
        os.kill(int(holder["pid"]), 0)
    except (KeyError, ValueError, ProcessLookupError):
        return False
    except PermissionError:
        return True
    return True
