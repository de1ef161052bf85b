"""Share the cores and the memory between the frames an ingest decodes at once.

* :func:`decode_workers` - frames decoded at once (one per core, at most 4).
* :func:`openmp_threads_per_frame` - LibRaw's OpenMP threads for one frame, so the
  frames together fill the cores without oversubscribing them.
* :func:`limit_openmp_threads` - set that limit for the calling (worker) thread.
* :func:`estimated_frame_bytes` - a bracket's largest decoded frame, judged from file
  sizes before any is decoded (how many of the next bracket's frames may decode ahead).

Public objects
--------------
decode_workers, openmp_threads_per_frame, limit_openmp_threads, estimated_frame_bytes
"""

from __future__ import annotations

import os

from ndfield.capture.brackets import Bracket

__all__ = [
    "decode_workers",
    "openmp_threads_per_frame",
    "limit_openmp_threads",
    "estimated_frame_bytes",
]


def decode_workers() -> int:
    """Frames :func:`ingest` decodes at once (threads of its decode pool).

    Returns
    -------
    int
        One frame per core, at most 4.  Each raw frame is decoded with
        :func:`openmp_threads_per_frame` OpenMP threads, so the frames together
        fill the cores without oversubscribing them.
    """
    return max(1, min(os.cpu_count() or 1, 4))


def openmp_threads_per_frame(workers: int, waiting: int | None = None) -> int:
    """OpenMP threads LibRaw may use for one frame when ``workers`` frames decode at once.

    LibRaw (where built with OpenMP) spreads parts of a frame over the cores.  On two
    cores that makes one frame 25 % faster for 18 % more CPU: its threads spin at the
    barriers between parallel parts, and spin against the merge running beside them.
    Frames decoded side by side on one thread each do the same work with no spinning,
    so the cores are shared out between the frames: ``cores // workers``, at least 1.

    ``waiting`` is the number of frames queued behind this one.  With fewer than
    ``workers - 1``, no frame will start beside this one once the frames now running
    end, so it takes the cores of the workers that will stand idle (the last frame
    of a card's last bracket: on two cores, both).
    """
    beside = max(1, workers) if waiting is None else max(1, min(workers, 1 + waiting))
    return max(1, (os.cpu_count() or 1) // beside)


def limit_openmp_threads(threads: int) -> None:
    """At most ``threads`` OpenMP threads for the calling thread's work.

    OpenMP's thread count is a per-thread setting (``omp_set_num_threads`` in the
    calling thread), so this limits only the decode worker that runs it.
    """
    try:
        import rawpy  # noqa: F401  (loads LibRaw's OpenMP runtime so it can be limited)
        from threadpoolctl import ThreadpoolController
    except ImportError:  # pragma: no cover - both are dependencies
        return
    ThreadpoolController().select(user_api="openmp").limit(limits=threads)


#: Decoded bytes per file byte, to judge a frame before any is decoded
#: (generous: 16-bit RGB from a compressed raw, 8-bit RGB from a JPEG).
_DECODED_PER_FILE_BYTE = {"raw": 6.0, "jpeg": 30.0, "tiff": 2.0}


def estimated_frame_bytes(bracket: Bracket) -> float:
    """Memory the largest decoded frame of a bracket will take [bytes], from file sizes."""
    return max(
        shot.size_bytes * _DECODED_PER_FILE_BYTE.get(shot.kind, 6.0) for shot in bracket.shots
    )
