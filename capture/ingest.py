"""Ingest a camera card: brackets -> merged HDR captures in a project folder.

:func:`ingest` walks a card (read-only), reads every image's EXIF and content
hash, groups the shots into brackets (:mod:`ndfield.capture.brackets`),
decodes and merges each bracket (:mod:`ndfield.capture.merge`), and writes::

    PROJECT/captures/<local time>.hdr            Radiance RGBE, VIEW= fisheye
    PROJECT/captures/<local time>.exr            float32 RGB + "overflow" plane
    PROJECT/captures/<local time>.overflow.png   8-bit mask (255 = saturated
                                                 in every exposure)
    PROJECT/responses/<camera body>.rsp          recovered camera response
    PROJECT/catalog.sqlite                       what was read and written

``<local time>`` is the bracket's first frame in the site's time zone, e.g.
``2026-03-01T08-00-00``.  Camera clocks carry no time zone: the camera time
plus ``clock_offset_s`` is taken as wall-clock time in ``tz``.

Robustness
----------
* The card is only read: files are opened read-only and nothing is written
  under the card folder (a project inside the card is refused).
* Every output is written under a temporary name and renamed into place; the
  catalog marks a bracket done in one transaction *after* its outputs are in
  place.  A run killed at any moment leaves no half-written output, and the
  next run removes stray temporary files and completes the work.
* Re-running is idempotent: a bracket whose outputs are recorded and still on
  disk with the recorded SHA-256 is not redone.
* Expected problems (unreadable file, missing tag, mixed aperture/ISO, lone
  shot, duplicate exposure time, failed merge) are named with the file and
  reason in :attr:`IngestSummary.problems`; everything valid is still ingested.

Speed
-----
A card holds many brackets, and decoding raw frames is the floor of the work
(LibRaw).  The brackets are pipelined: while bracket k is merged and written in
the calling thread, the frames of bracket k+1 are decoded in a thread pool
(LibRaw, libjpeg and hashlib release the GIL), one frame per core with LibRaw's
OpenMP threads shared out between the frames (:func:`decode_workers`,
:func:`openmp_threads_per_frame`).  At most two brackets are in memory, and of
the next one only :data:`_DECODE_AHEAD_MAX_BYTES` of frames decode before the
current one is written.  All catalog work stays in the calling
thread, in bracket order.  The captures' EXR files use lossless RLE compression
(:data:`EXR_COMPRESSION`).  The SHA-256 of the .hdr and the overflow PNG is taken
from the bytes as they are written (the .exr, written by OpenEXR to a path, is
read back in the thread that wrote it), and LibRaw's metadata is read only for
raw files whose EXIF lacks a value (rawpy unpacks the raw data to give it).

Absolute scale
--------------
Merged radiance is relative (``g(128) = 0`` at relative exposure
``H = t·(S/100)/N²``, see :mod:`ndfield.capture.debevec1997`).  It is scaled
by a nominal camera constant so values are roughly in W sr⁻¹ m⁻²: the
reflected-light meter equation ``L = K·N²/(t·S)`` with ``K = 12.5 cd/m²``
says a surface metered as mid-grey has luminance ``L = K/(100·H)``; a JPEG
mid-grey is code 118, a raw mid-grey is ``0.65·K/78 ≈ 0.104`` of sensor
saturation (ISO 12232 saturation-based speed, lens transmittance factor
q = 0.65).  Luminance is converted to radiance by ``L/179``.  This is only
nominal (±30 % between cameras); the grey-card calibration of the calibrate
stage fixes the absolute scale.

This module runs the ingest (options, the card, the brackets in a pipeline, the
catalog); its parts are in :mod:`ndfield.capture.pipeline`: the scheduler of threads,
OpenMP and memory (``scheduler``), one bracket's checked merge (``bracket_merge``)
and the writing of a capture (``outputs``).  Their public names used here are
re-exported.

Public objects
--------------
ingest, IngestSummary, IngestError, view_problem, nominal_scale, decode_workers,
openmp_threads_per_frame, DEFAULT_VIEW, METER_K_CDM2, EXR_COMPRESSION
"""

from __future__ import annotations

import dataclasses
import math
import os
import threading
import time
from collections import deque
from collections.abc import Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np

from ndfield.capture.brackets import DEFAULT_MAX_GAP_S, Bracket, Problem, group_brackets
from ndfield.capture.exif import ExifError, ShotInfo, file_kind, read_shot
from ndfield.capture.frame_checks import (
    Consistency,
    check_frames,
    consistency,
)
from ndfield.capture.pipeline.bracket_merge import (
    NON_PHOTOMETRIC,
    drift_warning,
    frame_thumbnails,
    jsonable_shifts,
    merge_frames,
    non_photometric_warning,
    response_for,
    unmergeable,
)
from ndfield.capture.pipeline.outputs import (
    DEFAULT_VIEW,
    EXR_COMPRESSION,
    METER_K_CDM2,
    camera_name,
    capture_meta,
    card_relative,
    nominal_scale,
    write_capture,
)
from ndfield.capture.pipeline.scheduler import (
    decode_workers,
    limit_openmp_threads,
    openmp_threads_per_frame,
)
from ndfield.capture.pipeline.scheduler import estimated_frame_bytes as _estimated_frame_bytes
from ndfield.capture.response import DRIFT_TOLERANCE, response_drift
from ndfield.catalog import Catalog
from ndfield.io.radiance_view import RadianceViewError, parse_view
from ndfield.provenance import sha256_file

_rel = card_relative

__all__ = [
    "ingest",
    "IngestSummary",
    "IngestError",
    "nominal_scale",
    "DEFAULT_VIEW",
    "METER_K_CDM2",
    "EXR_COMPRESSION",
    "decode_workers",
    "openmp_threads_per_frame",
    "view_problem",
]


class IngestError(ValueError):
    """A problem with the whole ingest (card missing, bad option): nothing was done."""


@dataclasses.dataclass
class IngestSummary:
    """What one :func:`ingest` run did.

    Attributes
    ----------
    card_dir, project_dir : Path
    run_id : int
        Catalog run id.
    files_seen : int
        Camera image files found on the card.
    files_ignored : int
        Other files (not camera images), left alone.
    brackets_found, brackets_merged, brackets_skipped, brackets_failed : int
        Brackets on the card; merged in this run; already done (skipped);
        not merged.
    outputs : list of Path
        Files written in this run.
    problems : list of Problem
        Everything that went wrong, with file and reason.
    consistency : list of (str, Consistency)
        Each capture merged in this run (output stem) and how well its frames agree.
    seconds : float
        Wall-clock duration [s].
    """

    card_dir: Path
    project_dir: Path
    run_id: int = 0
    files_seen: int = 0
    files_ignored: int = 0
    brackets_found: int = 0
    brackets_merged: int = 0
    brackets_skipped: int = 0
    brackets_failed: int = 0
    outputs: list[Path] = dataclasses.field(default_factory=list)
    problems: list[Problem] = dataclasses.field(default_factory=list)
    consistency: list[tuple[str, Consistency]] = dataclasses.field(default_factory=list)
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        """True if nothing failed (warnings allowed)."""
        return not any(p.fatal for p in self.problems)

    @property
    def nothing_done(self) -> bool:
        """True if the card gave no capture at all: no images, or every bracket failed."""
        if self.files_seen == 0:
            return True
        done = self.brackets_merged + self.brackets_skipped
        return self.brackets_found > 0 and done == 0

    @property
    def exit_code(self) -> int:
        """:data:`~ndfield.exit_status.OK`, ``PROBLEMS`` (some files) or ``FAILED`` (all)."""
        from ndfield import exit_status

        if self.ok:
            return exit_status.OK
        return exit_status.FAILED if self.nothing_done else exit_status.PROBLEMS

    @property
    def status(self) -> str:
        """``ok``, ``problems`` or ``failed``: the run's status in the catalog."""
        if self.ok:
            return "ok"
        return "failed" if self.nothing_done else "problems"

    def report(self) -> str:
        """Human-readable summary naming every problem with file and reason."""
        lines = [
            f"ingest {self.card_dir} -> {self.project_dir}",
            f"  files: {self.files_seen} camera images ({self.files_ignored} other files ignored)",
            f"  brackets: {self.brackets_found} found, {self.brackets_merged} merged, "
            f"{self.brackets_skipped} already done, {self.brackets_failed} failed",
            f"  outputs written: {len(self.outputs)}  ({self.seconds:.1f} s)",
        ]
        lines.extend(self._consistency_lines())

        def by_file(problem: Problem) -> str:
            return problem.path or ""

        fatal = sorted((p for p in self.problems if p.fatal), key=by_file)
        warn = sorted((p for p in self.problems if not p.fatal), key=by_file)
        if fatal:
            lines.append(f"  problems ({len(fatal)}):")
            lines.extend(f"    {self._show(p)}" for p in fatal)
        if warn:
            lines.append(f"  warnings ({len(warn)}):")
            lines.extend(f"    {self._show(p)}" for p in warn)
        lines.append(
            "  status: "
            + {
                "ok": "ok",
                "problems": "done, with PROBLEMS in some files (named above)",
                "failed": "FAILED: nothing ingested (see problems above)",
            }[self.status]
        )
        return "\n".join(lines)

    def _consistency_lines(self) -> list[str]:
        """How far to trust the captures: the frames' agreement, typical and worst."""
        measured = [(stem, q) for stem, q in self.consistency if q.pixels > 0]
        if not measured:
            return []
        medians = [q.median for _, q in measured]
        worst_stem, worst = max(measured, key=lambda item: item[1].median)
        return [
            f"  frames agree (self-consistency of {len(measured)} captures): median "
            f"{100 * float(np.median(medians)):.1f} %; least consistent {worst_stem}: "
            + worst.text()
        ]

    def _show(self, problem: Problem) -> str:
        where = _rel(problem.path, self.card_dir) if problem.path else "(run)"
        return f"{where}: {problem.reason}"

    def to_json(self) -> dict[str, Any]:
        return {
            "files_seen": self.files_seen,
            "files_ignored": self.files_ignored,
            "brackets_found": self.brackets_found,
            "brackets_merged": self.brackets_merged,
            "brackets_skipped": self.brackets_skipped,
            "brackets_failed": self.brackets_failed,
            "outputs": [str(p) for p in self.outputs],
            "problems": [self._show(p) for p in self.problems],
            "consistency": {stem: dataclasses.asdict(q) for stem, q in self.consistency},
        }


def ingest(
    card_dir: str | os.PathLike[str],
    project_dir: str | os.PathLike[str],
    *,
    tz: str,
    response_path: str | os.PathLike[str] | None = None,
    clock_offset_s: float = 0.0,
    quiet: bool = False,
    progress: bool = True,
    exact_times: bool = True,
    f_number: float | None = None,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
    view: str = DEFAULT_VIEW,
    align: bool = False,
    color: str = "srgb",
) -> IngestSummary:
    """Ingest every bracket of a camera card into a project folder.

    Parameters
    ----------
    card_dir : path-like
        The card (or a copy of it); only read.
    project_dir : path-like
        Project folder (created); must not lie inside ``card_dir``.
    response_path : path-like, optional
        Camera response ``.rsp`` for 8-bit frames.  Default: the stored
        ``PROJECT/responses/<body>.rsp`` of the camera body, else recovered
        from the first bracket of that body and stored there.
    tz : str
        IANA time zone of the site (camera clock = local wall-clock time);
        required, never guessed.
    clock_offset_s : float
        Seconds to add to the camera clock to get true local time [s].
    quiet : bool
        No progress bar.
    progress : bool
        Show a progress bar on a terminal (ignored when ``quiet``).
    exact_times : bool
        Map nominal 1/3-stop shutter labels to exact 2^(k/3) s times.
    f_number : float, optional
        Set-up f-number [-] for shots without one (manual lens).
    max_gap_s : float
        Largest pause between frames of one bracket [s].
    view : str
        Radiance ``VIEW=`` of the captures (equidistant 180° fisheye default).
    align : bool
        Align frames (translation, median threshold bitmaps of exposure-neighbour pairs;
        see :mod:`ndfield.capture.align`) before recovering the response and merging
        (handheld brackets).
    color : {"srgb"}
        Primaries of raw decoding.  Only linear sRGB is accepted: captures
        declare their primaries, and luminance needs known ones.

    Returns
    -------
    IngestSummary

    Raises
    ------
    IngestError
        Card missing, project inside the card, unknown time zone, unreadable
        response file.
    """
    started = time.monotonic()
    card, project = _checked_folders(card_dir, project_dir)
    zone = _zone(tz)
    _check_options(clock_offset_s, max_gap_s, view)
    show = progress and not quiet
    if color != "srgb":
        raise IngestError(f"color {color!r}: captures are written with sRGB primaries only")
    explicit_response = _explicit_response(response_path)

    from ndfield.io import remove_partials

    project.mkdir(parents=True, exist_ok=True)
    summary = IngestSummary(card_dir=card, project_dir=project)
    options = {
        "tz": tz,
        "clock_offset_s": clock_offset_s,
        "exact_times": exact_times,
        "f_number": f_number,
        "max_gap_s": max_gap_s,
        "view": view,
        "align": align,
        "color": color,
        "response": str(response_path) if response_path else None,
    }
    with Catalog(project) as cat:
        for sub in ("captures", "responses"):
            remove_partials(project / sub)
        killed = cat.mark_killed_runs()
        run_id = cat.start_run("ingest", str(card), options)
        summary.run_id = run_id
        summary.problems.extend(_killed_run_notes(killed))

        try:
            _ingest_card(cat, card, project, run_id, summary, show, exact_times, f_number,
                         max_gap_s, _BracketRun(
                cat, card, project, zone, clock_offset_s, view, align, color,
                explicit_response, response_path, run_id, summary, workers=decode_workers(),
            ))  # fmt: skip
        except BaseException as error:  # Ctrl-C or a bug: the run is not left "running"
            status = "interrupted" if isinstance(error, KeyboardInterrupt) else "crashed"
            cat.finish_run(run_id, status, summary.to_json())
            raise
        summary.seconds = time.monotonic() - started
        _record_problems(cat, run_id, card, summary.problems)
        cat.finish_run(run_id, summary.status, summary.to_json())
    return summary


def _checked_folders(
    card_dir: str | os.PathLike[str], project_dir: str | os.PathLike[str]
) -> tuple[Path, Path]:
    """The card and project folders, resolved; a missing card or a project inside it refused."""
    card = Path(card_dir).resolve()
    project = Path(project_dir).resolve()
    if not card.exists():
        raise IngestError(f"{card_dir}: card folder does not exist")
    if not card.is_dir():
        raise IngestError(f"{card_dir}: not a folder (give the card's root folder)")
    if project == card or card in project.parents:
        raise IngestError(f"{project_dir}: the project must not be inside the card {card_dir}")
    return card, project


def _explicit_response(response_path: str | os.PathLike[str] | None) -> Any:
    """The camera response given with ``--response`` (None when not given)."""
    if response_path is None:
        return None
    from ndfield.capture.debevec1997 import CameraResponse, ResponseFormatError

    try:
        return CameraResponse.load(response_path)
    except ResponseFormatError as error:
        raise IngestError(str(error)) from None


def _killed_run_notes(killed: list[Any]) -> list[Problem]:
    """A note for each earlier run found killed (this run completes its work)."""
    return [
        Problem(
            None,
            f"{dead['command']} run {dead['run_id']} started {dead['started_utc']} did not "
            "finish (killed); marked killed, and this run completes its work",
            fatal=False,
        )
        for dead in killed
    ]


def _record_problems(cat: Catalog, run_id: int, card: Path, problems: list[Problem]) -> None:
    """Every problem of the run into the catalog, with its file relative to the card."""
    with cat.transaction():
        for problem in problems:
            cat.record_problem(
                run_id,
                _rel(problem.path, card) if problem.path else None,
                problem.reason,
                bracket_id=problem.bracket_id,
                fatal=problem.fatal,
            )


# --------------------------------------------------------------------------- steps


def _ingest_card(
    cat: Catalog,
    card: Path,
    project: Path,
    run_id: int,
    summary: IngestSummary,
    show: bool,
    exact_times: bool,
    f_number: float | None,
    max_gap_s: float,
    run: _BracketRun,
) -> None:
    """Read the card, group its brackets, and ingest each one."""
    from ndfield.progress import progress as bar

    shots = _read_card(card, summary, exact_times, f_number, show)
    if not shots:
        summary.problems.append(
            Problem(str(card), "no camera images (JPEG, TIFF or raw) found on the card")
        )
    brackets, problems = group_brackets(shots, max_gap_s=max_gap_s)
    summary.problems.extend(problems)
    summary.brackets_found = len(brackets)
    _record_sources(cat, card, shots, problems, run_id)
    with run:
        for _ in bar(run.ingest_all(brackets), total=len(brackets), desc="merging",
                     unit="bracket", quiet=not show):  # fmt: skip
            pass


def _library_errors() -> tuple[type[BaseException], ...]:
    """Errors that stop one bracket but not the card (disk full, memory, OpenCV)."""
    import cv2

    return (OSError, MemoryError, RuntimeError, ArithmeticError, cv2.error)


def _check_options(clock_offset_s: float, max_gap_s: float, view: str) -> None:
    """Refuse a non-finite clock offset, a bad bracket gap or a malformed view."""
    if not math.isfinite(clock_offset_s):
        raise IngestError(f"clock offset {clock_offset_s!r} s: give a finite number of seconds")
    if not (math.isfinite(max_gap_s) and max_gap_s > 0):
        raise IngestError(f"bracket gap {max_gap_s!r} s: give a positive number of seconds")
    problem = view_problem(view)
    if problem:
        raise IngestError(problem)


def view_problem(view: str) -> str | None:
    """What is wrong with a Radiance view string, or ``None`` if Radiance would accept it.

    The checks of :func:`ndfield.io.radiance_view.parse_view` (view types, option
    counts, finite numbers, fields of view the view type allows); an optional
    leading ``VIEW=`` or program name is allowed.

    >>> view_problem("-vta -vh 180 -vv 180") is None
    True
    >>> view_problem("-vta -vh abc")
    "view '-vta -vh abc': -vh needs 1 number(s)"
    """
    text = view.strip()
    text = text[len("VIEW=") :] if text.startswith("VIEW=") else text
    try:
        parse_view(text)
    except RadianceViewError as error:
        return str(error)
    return None


def _zone(tz: str) -> Any:
    from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

    try:
        return ZoneInfo(tz)
    except (ZoneInfoNotFoundError, ValueError):
        raise IngestError(
            f"unknown time zone {tz!r} (use an IANA name such as Europe/Zurich)"
        ) from None


def _walk(card: Path) -> tuple[list[Path], int]:
    """Camera images under ``card`` in sorted order, and the count of other files."""
    images: list[Path] = []
    ignored = 0
    for root, dirs, files in os.walk(card, followlinks=False):
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        for name in sorted(files):
            if name.startswith("."):
                continue
            path = Path(root) / name
            if file_kind(path) is None:
                ignored += 1
            else:
                images.append(path)
    return images, ignored


def _read_card(
    card: Path,
    summary: IngestSummary,
    exact_times: bool,
    f_number: float | None,
    show: bool,
) -> list[ShotInfo | ExifError]:
    from ndfield.progress import progress as bar

    paths, summary.files_ignored = _walk(card)
    summary.files_seen = len(paths)

    def read(path: Path) -> ShotInfo | ExifError:
        try:
            return read_shot(path, exact_times=exact_times, f_number=f_number)
        except ExifError as error:
            return error

    # reading and hashing release the GIL: a few files in flight hide the card's latency
    with ThreadPoolExecutor(max_workers=max(1, min(os.cpu_count() or 1, 4))) as pool:
        return list(
            bar(pool.map(read, paths), total=len(paths), desc="reading", unit="file",
                quiet=not show)
        )  # fmt: skip


def _record_sources(
    cat: Catalog,
    card: Path,
    shots: Sequence[ShotInfo | ExifError],
    problems: Sequence[Problem],
    run_id: int,
) -> None:
    reasons: dict[str, list[str]] = {}
    skipped: dict[str, list[str]] = {}
    for problem in problems:
        if problem.path:
            into = reasons if problem.fatal else skipped
            into.setdefault(str(problem.path), []).append(problem.reason)
    with cat.transaction() as conn:
        for item in shots:
            if isinstance(item, ExifError):
                size = item.path.stat().st_size if item.path.exists() else 0
                cat.record_source(
                    _rel(item.path, card), size_bytes=size, sha256=sha256_file(item.path),
                    kind=file_kind(item.path), exif={}, status="problem", reason=item.reason,
                    run_id=run_id, conn=conn,
                )  # fmt: skip
                continue
            why = reasons.get(str(item.path))
            note = skipped.get(str(item.path))
            status = "problem" if why else ("skipped" if note else "pending")
            cat.record_source(
                _rel(item.path, card), size_bytes=item.size_bytes, sha256=item.sha256,
                kind=item.kind, exif=item.to_json(), status=status,
                reason="; ".join(why or note or []) or None, run_id=run_id, conn=conn,
            )  # fmt: skip


#: The SHA-256 of a file (hex; "" if unreadable): kept under its old name for callers.
_sha256_file = sha256_file


def _local_time(camera_time: datetime, zone: Any, clock_offset_s: float) -> datetime:
    return (camera_time + timedelta(seconds=clock_offset_s)).replace(tzinfo=zone)


def _clock_ambiguity(local: datetime) -> str | None:
    """A warning if the wall-clock time is repeated or skipped by a DST change."""
    from datetime import timezone

    if local.replace(fold=1).utcoffset() != local.utcoffset():
        return (
            f"camera time {local.replace(tzinfo=None).isoformat()} occurs twice in "
            f"{local.tzinfo} (daylight saving ends); the first (summer) time is used"
        )
    if local.astimezone(timezone.utc).astimezone(local.tzinfo).replace(tzinfo=None) != (
        local.replace(tzinfo=None)
    ):
        return (
            f"camera time {local.replace(tzinfo=None).isoformat()} does not exist in "
            f"{local.tzinfo} (daylight saving starts); is the camera clock right?"
        )
    return None


def _outputs_intact(cat: Catalog, project: Path, bracket_id: str) -> bool:
    rows = cat.outputs(bracket_id)
    if not rows:
        return False
    for row in rows:
        path = project / row["path"]
        if row["status"] != "done" or not path.is_file() or sha256_file(path) != row["sha256"]:
            return False
    return True


#: Brackets decoded ahead of the one being merged (0: decode, merge, write in turn).
_DECODE_AHEAD = 1
#: Decoded frames held ahead of the bracket being merged [bytes].  Frames of the next
#: bracket decode while the current one merges until they reach this; the rest wait
#: for the current bracket to be written.  A 4 MP bracket (7 x 24 MB) decodes
#: wholly ahead; of a 7 x 24 MP bracket (144 MB a frame) three frames do, so the
#: cores stay busy while the 1 GB bracket before it merges within its 2 GB.
_DECODE_AHEAD_MAX_BYTES = 512 * 2**20


@dataclasses.dataclass
class _Job:
    """A bracket recorded in the catalog whose frames are being decoded."""

    bracket: Bracket
    local: datetime
    stem: str
    members: list[tuple[str, str]]
    decoding: list[Future[Any]]
    #: Set once this bracket's frames are dropped: the next bracket's held-back frames go.
    released: threading.Event = dataclasses.field(default_factory=threading.Event)


class _BracketRun:
    """Decode, merge and write the brackets of one run, overlapping the stages.

    The frames of bracket k+1 are decoded in a thread pool (LibRaw, libjpeg and
    hashlib release the GIL) while bracket k is merged and written in the calling
    thread; at most ``1 + _DECODE_AHEAD`` brackets are in memory, the next one's
    frames up to :data:`_DECODE_AHEAD_MAX_BYTES` before this one is written.  Everything that
    touches the catalog (skip check, bracket record, completion, failure) runs in
    the calling thread, in bracket order, and a bracket is marked done only after
    its outputs are in place, so the guarantees of a serial run hold.
    """

    def __init__(
        self,
        cat: Catalog,
        card: Path,
        project: Path,
        zone: Any,
        clock_offset_s: float,
        view: str,
        align: bool,
        color: str,
        explicit_response: Any,
        response_path: Any,
        run_id: int,
        summary: IngestSummary,
        workers: int = 1,
    ) -> None:
        self.cat, self.card, self.project, self.zone = cat, card, project, zone
        self.clock_offset_s, self.view, self.align, self.color = clock_offset_s, view, align, color
        self.explicit_response, self.response_path = explicit_response, response_path
        self.run_id, self.summary = run_id, summary
        self.used_stems: set[str] = set()
        self.workers = max(1, workers)
        self.pool = ThreadPoolExecutor(max_workers=self.workers)
        self.not_started = 0  # frames submitted whose decode has not begun
        self.counting = threading.Lock()
        self.largest_frame_bytes = 0  # decoded size of the largest frame so far
        self.closing = False
        self.gates: list[threading.Event] = []
        self.non_photometric: set[str] = set()  # cameras already warned about

    def __enter__(self) -> _BracketRun:
        return self

    def __exit__(self, *exc: object) -> None:
        self.closing = True  # held-back frames then return without decoding
        for gate in self.gates:
            gate.set()
        self.pool.shutdown(wait=True, cancel_futures=True)

    def ingest_all(self, brackets: Sequence[Bracket]) -> Iterator[Bracket]:
        """Ingest every bracket; yields each one when it is finished (for the progress bar)."""
        pending: deque[_Job] = deque()
        for bracket in brackets:
            job = self._guarded(bracket, self._prepare, (bracket, pending[-1] if pending else None))
            if job is None:
                yield bracket
            else:
                pending.append(job)
            while len(pending) > _DECODE_AHEAD:
                yield self._finish_next(pending)
        while pending:
            yield self._finish_next(pending)

    def _finish_next(self, pending: deque[_Job]) -> Bracket:
        job = pending.popleft()
        self._guarded(job.bracket, self._finish, job)
        # a failed bracket's frames are not needed; those cancelled never start
        cancelled = sum(future.cancel() for future in job.decoding)
        with self.counting:
            self.not_started -= cancelled
        job.decoding.clear()  # drop the frames before the next bracket's held-back ones
        job.released.set()
        return job.bracket

    def _guarded(self, bracket: Bracket, step: Any, arg: Any) -> Any:
        """Run one step of a bracket; a library error fails that bracket, not the card."""
        try:
            return step(arg)
        except _library_errors() as error:
            # disk full, out of memory, a library error: name it, go on with the card
            reason = f"not ingested: {type(error).__name__}: {error}"
            self.summary.problems.append(
                Problem(str(bracket.shots[0].path), reason, bracket_id=bracket.bracket_id)
            )
            self.summary.brackets_failed += 1
            self.cat.fail_bracket(bracket.bracket_id, reason, self.run_id)
            return None

    def _prepare(self, args: tuple[Bracket, _Job | None]) -> _Job | None:
        """Skip a finished bracket, else record it and start decoding its frames.

        ``args`` is the bracket and the job still to be merged before it, if any: of
        this bracket's frames, those beyond :data:`_DECODE_AHEAD_MAX_BYTES` wait for
        that job's frames to be dropped.
        """
        bracket, before = args
        cat, summary = self.cat, self.summary
        bid = bracket.bracket_id
        first = bracket.shots[0].path
        for note in bracket.notes:
            summary.problems.append(Problem(str(first), note, bracket_id=bid, fatal=False))
        row = cat.bracket(bid)
        if row is not None and row["status"] == "done" and _outputs_intact(cat, self.project, bid):
            summary.brackets_skipped += 1
            self.used_stems.add(row["output_stem"])
            return None

        local = _local_time(bracket.start_time, self.zone, self.clock_offset_s)
        clock_note = _clock_ambiguity(local)
        if clock_note:
            summary.problems.append(Problem(str(first), clock_note, bracket_id=bid, fatal=False))
        replaced = [] if row is not None else self._replaced(bracket)
        if row is not None and row["output_stem"]:
            stem = row["output_stem"]
        elif replaced and replaced[0]["output_stem"]:
            stem = replaced[0]["output_stem"]  # the card's bracket changed: same capture
        else:
            stem = local.strftime("%Y-%m-%dT%H-%M-%S")
            if stem in self.used_stems or cat.stem_taken(stem, bid):
                stem = f"{stem}_{bid[:8]}"
        self.used_stems.add(stem)
        members = [(_rel(s.path, self.card), s.sha256) for s in bracket.shots]
        with cat.transaction() as conn:
            for old in replaced:
                cat.supersede(old["bracket_id"], bid, self.run_id, conn)
            cat.record_bracket(
                bid, camera_body=bracket.camera_body, lens_model=bracket.shots[0].lens_model,
                f_number=bracket.f_number, iso=bracket.iso,
                camera_time=bracket.start_time.isoformat(), capture_time=local.isoformat(),
                exposures_s=bracket.exposures_s, output_stem=stem, members=members,
                run_id=self.run_id, conn=conn,
            )  # fmt: skip
        ahead = len(bracket.shots)
        if before is not None:
            frame_bytes = self.largest_frame_bytes or _estimated_frame_bytes(bracket)
            ahead = int(_DECODE_AHEAD_MAX_BYTES // max(frame_bytes, 1.0))
            self.gates.append(before.released)
        with self.counting:
            self.not_started += len(bracket.shots)
        decoding = [
            self.pool.submit(self._decode, shot, before.released if i >= ahead else None)
            for i, shot in enumerate(bracket.shots)
        ]  # fmt: skip
        return _Job(bracket=bracket, local=local, stem=stem, members=members, decoding=decoding)

    def _replaced(self, bracket: Bracket) -> list[Any]:
        """Earlier brackets this one replaces (frames changed on the card), each named."""
        shas = [s.sha256 for s in bracket.shots]
        replaced = self.cat.superseding(bracket.bracket_id, bracket.camera_body, shas)
        for old in replaced:
            note = (
                f"the card's bracket of {old['capture_time']} changed (a frame deleted, "
                f"replaced or grouped anew): capture {old['output_stem'] or '(none)'} is "
                f"updated in place from {len(bracket.shots)} frames"
            )
            self._problem(bracket.shots[0].path, note, bracket, fatal=False)
        return replaced

    def _decode(self, shot: ShotInfo, gate: threading.Event | None) -> Any:
        """Decode one frame in a worker thread, once ``gate`` (if any) is set."""
        if gate is not None:
            gate.wait()
        with self.counting:
            self.not_started -= 1
            waiting = self.not_started
        if self.closing:
            return None
        if shot.kind == "raw":
            limit_openmp_threads(openmp_threads_per_frame(self.workers, waiting))
        return _decode_shot(shot, self.color)

    def _finish(self, job: _Job) -> None:
        """Merge a decoded bracket, write its outputs and mark it done."""
        bracket, stem = job.bracket, job.stem
        frames, shots, left_out = self._decoded(job)
        reason = unmergeable(bracket, frames)
        if reason:
            self._fail(bracket, reason)
            return
        is_linear = frames[0].linear
        exposures = [float(s.relative_exposure or 0.0) for s in shots]
        names = [Path(s.path).name for s in shots]
        response, response_source, check = None, "linear raw", None
        if not is_linear:
            try:
                response, response_source, check = response_for(
                    self.cat, self.project, bracket, frames, exposures, names,
                    self.explicit_response, self.response_path, self.run_id, self.summary.problems,
                    align=self.align,
                )  # fmt: skip
            except ValueError as error:
                self._fail(bracket, f"camera response could not be recovered: {error}")
                return
        if check is None:
            check = check_frames(frame_thumbnails(frames, None), exposures, names)
        thumbs = frame_thumbnails(frames, response)
        for index, why in sorted(check.dropped.items()):
            self._problem(shots[index].path, why, bracket)
            left_out[_rel(shots[index].path, self.card)] = why
        keep = check.keep
        frames, shots = [frames[i] for i in keep], [shots[i] for i in keep]
        exposures, thumbs = [exposures[i] for i in keep], [thumbs[i] for i in keep]
        if len(frames) < 2:
            self._fail(bracket, f"only {len(frames)} of {len(bracket.shots)} frames agree; "
                       "not merged")  # fmt: skip
            return

        from ndfield.capture.merge import merge_bracket

        try:
            result = merge_frames(merge_bracket, frames, exposures, response, self.align)
        except ValueError as error:
            self._fail(bracket, f"merge failed: {error}")
            return
        del frames  # the merged result is all that is needed from here on
        job.decoding.clear()
        quality = consistency([thumbs[i] for i in result.order], result.exposures_used)
        self._judge(bracket, stem, shots, response, response_source, result, quality)
        self._write(job, shots, result, response, response_source, quality, left_out)

    def _problem(self, path: Any, reason: str, bracket: Bracket, fatal: bool = True) -> None:
        """Name a problem of a file (``path``), or of the bracket's camera (``None``)."""
        where = str(path) if path is not None else None
        self.summary.problems.append(
            Problem(where, reason, bracket_id=bracket.bracket_id, fatal=fatal)
        )

    def _fail(self, bracket: Bracket, reason: str) -> None:
        """Name a bracket that is not merged, and mark it failed."""
        self._problem(bracket.shots[0].path, reason, bracket)
        self.summary.brackets_failed += 1
        self.cat.fail_bracket(bracket.bracket_id, reason, self.run_id)

    def _decoded(self, job: _Job) -> tuple[list[Any], list[ShotInfo], dict[str, str]]:
        """The frames that decoded, their shots, and the card paths of those that did not."""
        from ndfield.capture.decode import DecodeError

        frames, shots = [], []
        left_out: dict[str, str] = {}
        for shot, future in zip(job.bracket.shots, job.decoding, strict=True):
            item = future.result()
            if isinstance(item, DecodeError):
                self._problem(shot.path, item.reason, job.bracket)
                left_out[_rel(shot.path, self.card)] = item.reason
            else:
                frames.append(item)
                shots.append(shot)
        self.largest_frame_bytes = max(
            [self.largest_frame_bytes] + [f.pixels.nbytes for f in frames]
        )
        return frames, shots, left_out

    def _judge(
        self,
        bracket: Bracket,
        stem: str,
        shots: list[ShotInfo],
        response: Any,
        response_source: str,
        result: Any,
        quality: Consistency,
    ) -> None:
        """Warnings of a merge: its own, a stored response's drift, non-photometric JPEGs."""
        first = bracket.shots[0].path
        for warning in result.warnings or []:
            self._problem(first, f"bracket {stem}: {warning}", bracket, fatal=False)
        if response is not None and not response_source.startswith("recovered"):
            drift = response_drift(result.exposures_nominal, result.exposures_measured)
            if drift is not None and abs(drift) > DRIFT_TOLERANCE:
                self._problem(first, drift_warning(stem, response_source, drift), bracket,
                              fatal=False)  # fmt: skip
        self.summary.consistency.append((stem, quality))
        camera = camera_name(shots[0])
        if (
            response is not None
            and quality.median > NON_PHOTOMETRIC
            and camera not in self.non_photometric
        ):
            self.non_photometric.add(camera)
            self._problem(None, non_photometric_warning(camera, stem, quality), bracket,
                          fatal=False)  # fmt: skip

    def _write(
        self,
        job: _Job,
        shots: list[ShotInfo],
        result: Any,
        response: Any,
        response_source: str,
        quality: Consistency,
        left_out: dict[str, str],
    ) -> None:
        """Scale and write a merged bracket, then mark it done in one transaction."""
        bracket, stem, project, card = job.bracket, job.stem, self.project, self.card
        is_linear = response is None
        scale = nominal_scale(response, is_linear)
        radiance = np.asarray(result.radiance, dtype=np.float32)
        radiance *= np.float32(scale)  # in place: the result is ours
        if not np.isfinite(radiance).all():
            self._fail(bracket, "merge produced NaN or infinite values; not written")
            return
        overflow = np.asarray(result.overflow_mask, dtype=bool)
        measured = result.exposures_measured
        meta = capture_meta(bracket, shots, card, job.local, self.view, scale, response_source,
                     is_linear, self.color, quality)  # fmt: skip
        written = write_capture(project, stem, radiance, overflow, meta)
        used = {_rel(s.path, card) for s in shots}
        merge_info = {
            "frames": [m[0] for m in job.members if m[0] in used],
            "exposures_rel": [float(s.relative_exposure or 0.0) for s in shots],
            "measured_exposures_rel": (
                [float(v) for v in measured] if measured is not None else None
            ),
            "response": response_source,
            "nominal_scale": scale,
            "overflow_pixels": int(overflow.sum()),
            "warnings": [str(w) for w in result.warnings or []],
            "align": self.align,
            "shifts": jsonable_shifts(result.shifts),
            "consistency": dataclasses.asdict(quality),
            "frames_left_out": left_out,
        }
        outputs = [(p.relative_to(project).as_posix(), kind, sha) for p, kind, sha in written]
        with self.cat.transaction() as conn:
            self.cat.complete_bracket(
                bracket.bracket_id, outputs=outputs, merge_info=merge_info, run_id=self.run_id,
                conn=conn, left_out=left_out, consistency=(quality.median, quality.p95),
            )  # fmt: skip
        self.summary.outputs.extend(p for p, _, _ in written)
        self.summary.brackets_merged += 1


def _decode_shot(shot: ShotInfo, color: str) -> Any:
    """Decode one frame (in a worker thread); an expected problem is returned, not raised."""
    from ndfield.capture.decode import DecodeError, load_frame

    try:
        return load_frame(shot.path, shot, color=color, raw_dtype="uint16")
    except DecodeError as error:
        return error
