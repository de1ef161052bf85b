"""Content hashes and timestamps that every stage records with what it makes.

* :func:`sha256_file` - the SHA-256 of a file, read in blocks (hex).
* :func:`sha256_bytes` - the SHA-256 of bytes in memory (hex).
* :func:`now_utc` - the current time, tz-aware UTC.
* :func:`now_utc_text` - the same as ISO 8601 text to the second, as the catalog stores it.

Public objects
--------------
sha256_file, sha256_bytes, now_utc, now_utc_text
"""

from __future__ import annotations

import hashlib
import os
from datetime import datetime, timezone

__all__ = ["sha256_file", "sha256_bytes", "now_utc", "now_utc_text"]

_BLOCK_BYTES = 1 << 20


def sha256_file(path: str | os.PathLike[str], *, missing_ok: bool = True) -> str:
    """SHA-256 of a file's content, as 64 hex digits.

    Parameters
    ----------
    path : path-like
        The file (read in 1 MiB blocks, never written).
    missing_ok : bool
        Return ``""`` for a file that cannot be read, instead of raising ``OSError``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "a"; _ = p.write_bytes(b"abc")
    >>> sha256_file(p)[:12]
    'ba7816bf8f01'
    >>> sha256_file(p.with_name("missing"))
    ''
    """
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as handle:
            for block in iter(lambda: handle.read(_BLOCK_BYTES), b""):
                digest.update(block)
    except OSError:
        if missing_ok:
            return ""
        raise
    return digest.hexdigest()


def sha256_bytes(data: bytes) -> str:
    """SHA-256 of bytes, as 64 hex digits.

    >>> sha256_bytes(b"abc")[:12]
    'ba7816bf8f01'
    """
    return hashlib.sha256(data).hexdigest()


def now_utc() -> datetime:
    """The current time, tz-aware, in UTC."""
    return datetime.now(timezone.utc)


def now_utc_text() -> str:
    """The current UTC time as ISO 8601 text to the second, e.g. ``2026-03-01T07:00:00+00:00``."""
    return now_utc().isoformat(timespec="seconds")
