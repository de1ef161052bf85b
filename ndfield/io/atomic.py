"""Write files so that a reader never sees half of one.

Every output is written under a temporary name in the destination folder,
flushed to disk and then renamed over the final name (``os.replace`` is atomic
on POSIX and Windows).  A process killed at any moment leaves either the old
file, the new file, or a stray ``.*.partial`` file that :func:`remove_partials`
cleans up - never a truncated output under the real name.

The temporary file is created private (mode 0600); before the rename it is given
the mode a plain ``open()`` would have given the final file (0666 less the
process umask), so colleagues reading a shared project drive see outputs as
readable as any other file the user writes.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path

__all__ = [
    "atomic_path",
    "write_bytes_atomic",
    "remove_partials",
    "file_mode",
    "fsync_dir",
    "PARTIAL_SUFFIX",
]

PARTIAL_SUFFIX = ".partial"
_UMASK_LOCK = threading.Lock()


def file_mode() -> int:
    """Mode of a new file under the current umask: ``0o666 & ~umask``.

    Read from ``/proc/self/status`` where the kernel reports it (no change to the
    process state, safe in threads); elsewhere the umask is set and restored
    under a lock.
    """
    try:
        with open("/proc/self/status") as handle:
            for line in handle:
                if line.startswith("Umask:"):
                    return 0o666 & ~int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    with _UMASK_LOCK:
        umask = os.umask(0o022)
        os.umask(umask)
    return 0o666 & ~umask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it to ``path`` on success.

    The caller writes the complete file to the yielded path.  If the block
    raises, the temporary file is removed and ``path`` is left untouched.
    """
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(
        prefix=f".{final.name}.", suffix=PARTIAL_SUFFIX, dir=final.parent
    )
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.chmod(tmp, file_mode())
        with open(tmp, "rb+") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, final)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    fsync_dir(final.parent)


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def remove_partials(folder: str | os.PathLike[str]) -> int:
    """Delete temporary files left by a killed writer under ``folder``.

    Returns the number of files removed.
    """
    removed = 0
    root = Path(folder)
    if not root.exists():
        return 0
    for stray in root.rglob(f".*{PARTIAL_SUFFIX}"):
        with contextlib.suppress(FileNotFoundError):
            stray.unlink()
            removed += 1
    return removed


def fsync_dir(folder: Path) -> None:
    """Make a rename durable (no-op where directories cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
