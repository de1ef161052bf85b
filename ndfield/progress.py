"""Progress bars for long work: shown on a terminal, silent otherwise."""

from __future__ import annotations

import sys
from collections.abc import Iterable, Iterator
from typing import TypeVar

from tqdm import tqdm

__all__ = ["progress", "should_show_progress"]

T = TypeVar("T")


def should_show_progress(quiet: bool = False) -> bool:
    """True when a bar helps: not ``--quiet`` and stderr is a terminal."""
    return not quiet and sys.stderr.isatty()


def progress(
    items: Iterable[T],
    *,
    total: int | None = None,
    desc: str = "",
    unit: str = "it",
    quiet: bool = False,
) -> Iterator[T]:
    """Wrap ``items`` in a tqdm bar with counts and ETA (disabled off a terminal)."""
    return iter(
        tqdm(
            items,
            total=total,
            desc=desc,
            unit=unit,
            disable=not should_show_progress(quiet),
            dynamic_ncols=True,
            file=sys.stderr,
        )
    )
