"""Seeded corruptions of files, for the bad-input suite.

Each mutator takes the original bytes and a :class:`numpy.random.Generator` and
returns corrupted bytes; :func:`mutations` yields ``(label, data)`` pairs, the
same for the same seed on every machine.  Text formats get line-level
corruptions as well (a field replaced by garbage, a line dropped, doubled or
cut), so that the parser, not just the framing, is exercised.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

__all__ = ["mutations", "text_mutations", "GARBAGE_FIELDS"]

#: Values a typing mistake, a spreadsheet or a broken sensor puts into a field.
GARBAGE_FIELDS = (
    "",
    "abc",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e400",
    "-1",
    "-9999",
    "5000",
    "1e30",
    "9" * 40,
    "0x1F",
    "1,5",
    "Ω",
    "\x00",
)


def _flip(data: bytes, rng: np.random.Generator) -> bytes:
    out = bytearray(data)
    at = int(rng.integers(len(out)))
    out[at] ^= 1 << int(rng.integers(8))
    return bytes(out)


def _overwrite(data: bytes, rng: np.random.Generator) -> bytes:
    out = bytearray(data)
    at = int(rng.integers(len(out)))
    out[at] = int(rng.integers(256))
    return bytes(out)


def _truncate(data: bytes, rng: np.random.Generator) -> bytes:
    return data[: int(rng.integers(len(data)))]


def _delete(data: bytes, rng: np.random.Generator) -> bytes:
    at = int(rng.integers(len(data)))
    return data[:at] + data[at + int(rng.integers(1, 64)) :]


def _insert(data: bytes, rng: np.random.Generator) -> bytes:
    at = int(rng.integers(len(data)))
    junk = rng.integers(0, 256, int(rng.integers(1, 32)), dtype=np.uint8).tobytes()
    return data[:at] + junk + data[at:]


def _zero_block(data: bytes, rng: np.random.Generator) -> bytes:
    at = int(rng.integers(len(data)))
    size = int(rng.integers(1, 256))
    return data[:at] + bytes(min(size, len(data) - at)) + data[at + size :]


_BYTE_MUTATORS: dict[str, Callable[[bytes, np.random.Generator], bytes]] = {
    "flip": _flip,
    "overwrite": _overwrite,
    "truncate": _truncate,
    "delete": _delete,
    "insert": _insert,
    "zeros": _zero_block,
}


def mutations(data: bytes, seed: int, count: int) -> Iterator[tuple[str, bytes]]:
    """``count`` byte-level corruptions of ``data`` (labels name mutator and index)."""
    rng = np.random.default_rng(seed)
    names = list(_BYTE_MUTATORS)
    for k in range(count):
        name = names[k % len(names)]
        yield f"{name}-{k}", _BYTE_MUTATORS[name](data, rng)


def text_mutations(
    text: str, seed: int, count: int, separator: str = ","
) -> Iterator[tuple[str, str]]:
    """``count`` line-level corruptions of ``text``: fields, lines, cuts."""
    rng = np.random.default_rng(seed)
    lines = text.splitlines(keepends=True)
    for k in range(count):
        kind = k % 5
        out = list(lines)
        i = int(rng.integers(len(out)))
        if kind == 0:  # one field replaced by garbage
            fields = out[i].rstrip("\r\n").split(separator)
            j = int(rng.integers(len(fields)))
            fields[j] = GARBAGE_FIELDS[int(rng.integers(len(GARBAGE_FIELDS)))]
            out[i] = separator.join(fields) + "\n"
            label = f"field-{k}-{i}-{j}"
        elif kind == 1:
            del out[i]
            label = f"drop-line-{k}-{i}"
        elif kind == 2:
            out.insert(i, out[i])
            label = f"double-line-{k}-{i}"
        elif kind == 3:
            out[i] = out[i][: int(rng.integers(max(len(out[i]), 1)))]
            out = out[: i + 1]
            label = f"cut-at-line-{k}-{i}"
        else:
            fields = out[i].rstrip("\r\n").split(separator)
            if len(fields) > 1:
                del fields[int(rng.integers(len(fields)))]
            out[i] = separator.join(fields) + "\n"
            label = f"drop-field-{k}-{i}"
        yield label, "".join(out)
