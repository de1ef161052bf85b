"""Step stamps: what a room's step was run on, and what it wrote.

After a step succeeds, ``PROJECT/.campaign/<step>.json`` records a digest of
its inputs (files and options) and the SHA-256 of every output file.  A step
is *done* when its stamp exists, the inputs' digest is unchanged and every
output still has its recorded content - so a rerun skips it, while a changed
site file, a new training set, another option or a damaged output runs it
again.

Public objects
--------------
* :func:`file_digests` - SHA-256 of a file or of every file below a folder
* :func:`inputs_digest` - one digest of files and options
* :func:`current_stamp`, :func:`step_done` - is a step's stamp current?
* :func:`write_stamp`, :func:`stamp_path`
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from ndfield.io.atomic import write_bytes_atomic

__all__ = [
    "file_digests",
    "inputs_digest",
    "current_stamp",
    "step_done",
    "write_stamp",
    "stamp_path",
]

STAMP_FOLDER = ".campaign"
_BLOCK = 1 << 20


def stamp_path(project: str | os.PathLike[str], step: str) -> Path:
    """``PROJECT/.campaign/<step>.json``."""
    return Path(project) / STAMP_FOLDER / f"{step}.json"


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while block := handle.read(_BLOCK):
            digest.update(block)
    return digest.hexdigest()


def file_digests(path: str | os.PathLike[str], relative_to: Path | None = None) -> dict[str, str]:
    """SHA-256 of a file, or of every file below a folder, by path.

    Parameters
    ----------
    path : path
        A file or a folder (hidden files below a folder count too).
    relative_to : Path, optional
        Keys are relative to this folder (default: absolute paths).

    Returns
    -------
    dict
        ``{path: hex digest}``; empty for a path that does not exist.
    """
    root = Path(path)
    files = [root] if root.is_file() else sorted(p for p in root.rglob("*") if p.is_file())
    out = {}
    for file in files:
        key = file.relative_to(relative_to) if relative_to is not None else file.resolve()
        out[str(key)] = _sha256(file)
    return out


def inputs_digest(files: Iterable[str | os.PathLike[str]], options: Mapping[str, Any]) -> str:
    """One SHA-256 over the contents of ``files`` (by name) and the JSON of ``options``."""
    digest = hashlib.sha256(json.dumps(options, sort_keys=True, default=str).encode())
    for path in files:
        for name, value in sorted(file_digests(path).items()):
            digest.update(f"{Path(name).name}:{value}\n".encode())
    return digest.hexdigest()


def _read_stamp(project: Path, step: str) -> dict[str, Any] | None:
    try:
        stamp = json.loads(stamp_path(project, step).read_text())
    except (OSError, ValueError):
        return None
    return stamp if isinstance(stamp, dict) else None


def current_stamp(project: str | os.PathLike[str], step: str, inputs: str) -> dict | None:
    """The stamp of ``step`` when it has these ``inputs`` and its outputs are intact, else None."""
    project = Path(project)
    stamp = _read_stamp(project, step)
    if stamp is None or stamp.get("inputs") != inputs:
        return None
    recorded = stamp.get("outputs")
    if not isinstance(recorded, dict) or not recorded:
        return None
    for name, digest in recorded.items():
        path = project / name
        if not path.is_file() or _sha256(path) != digest:
            return None
    return stamp


def step_done(project: str | os.PathLike[str], step: str, inputs: str) -> bool:
    """True when the stamp of ``step`` has these ``inputs`` and its outputs are intact."""
    return current_stamp(project, step, inputs) is not None


def write_stamp(
    project: str | os.PathLike[str],
    step: str,
    inputs: str,
    outputs: Iterable[str | os.PathLike[str]],
    info: Mapping[str, Any] | None = None,
) -> Path:
    """Record that ``step`` ran on ``inputs`` and wrote ``outputs`` (files or folders)."""
    project = Path(project)
    recorded: dict[str, str] = {}
    for path in outputs:
        recorded.update(file_digests(path, relative_to=project))
    stamp = {"step": step, "inputs": inputs, "outputs": recorded, "info": dict(info or {})}
    path = stamp_path(project, step)
    write_bytes_atomic(path, json.dumps(stamp, indent=1, default=str).encode())
    return path
