"""Write one benchmark's tables into its own section of docs/benchmarks.md.

Each benchmark script owns the text between ``<!-- NAME:begin -->`` and
``<!-- NAME:end -->``; other sections are left as they are.  Sections are
appended in the order benchmarks first run.
"""

from __future__ import annotations

import fcntl
import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path

BENCHMARKS_MD = Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md"

_PREAMBLE = """# Benchmarks

Each section below is written by the script it names; rerun that script to
refresh it.  Timings are medians over repeats on the machine named in the
section (2-core CPU unless stated), so compare ratios within one section
rather than absolute seconds across sections.
"""


def update_section(name: str, markdown: str, path: Path = BENCHMARKS_MD) -> None:
    """Replace (or append) the section ``name`` of ``path`` with ``markdown``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    block = f"{begin}\n{markdown.strip()}\n{end}"
    lock_path = path.with_suffix(".lock")
    with open(lock_path, "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        text = path.read_text() if path.exists() else _PREAMBLE
        if begin in text and end in text:
            head, rest = text.split(begin, 1)
            _, tail = rest.split(end, 1)
            text = head + block + tail
        else:
            text = text.rstrip() + "\n\n" + block + "\n"
        tmp = path.with_name(f".{path.name}.{os.getpid()}.partial")
        tmp.write_text(text)
        os.replace(tmp, path)
    lock_path.unlink(missing_ok=True)


def machine_line() -> str:
    """One line naming the machine, for the top of a section."""
    return (
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, {time.strftime('%Y-%m-%d')}."
    )


def median_seconds(action: Callable[[], object], repeats: int = 5) -> float:
    """Median wall-clock time of ``action()`` over ``repeats`` runs [s]."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        action()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def markdown_table(header: list[str], rows: list[list[object]]) -> str:
    """A GitHub-flavoured markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines)
