"""Group camera shots into exposure brackets.

A bracket is a run of shots of the same scene: same camera body and lens,
same aperture and ISO speed, consecutive capture times, differing exposure
times.  Frames inside a bracket are ordered by their photographic exposure
``t·(S/100)/N²`` (darkest first), never by file name or capture order.

Every shot that does not end up in a bracket is named in a :class:`Problem`
with its file and the reason (unreadable file, missing tag, aperture or ISO
different from the rest of its bracket, duplicate exposure time, a group of
one shot).  A valid frame is never dropped silently.

Public objects
--------------
Bracket, Problem, group_brackets, DEFAULT_MAX_GAP_S
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections import Counter
from collections.abc import Iterable
from datetime import datetime
from pathlib import Path

from ndfield.capture.exif import ExifError, ShotInfo

__all__ = ["Bracket", "Problem", "group_brackets", "DEFAULT_MAX_GAP_S", "format_exposure"]

#: Largest pause between the end of one frame and the start of the next [s].
DEFAULT_MAX_GAP_S = 10.0


@dataclasses.dataclass(frozen=True)
class Problem:
    """One thing that went wrong, named by file.

    Attributes
    ----------
    path : str or None
        The file concerned (``None`` for problems of a whole run).
    reason : str
        What is wrong, in words a field researcher can act on.
    bracket_id : str or None
        The bracket concerned, if any.
    fatal : bool
        True if the file (or bracket) was not ingested because of it.
    """

    path: str | None
    reason: str
    bracket_id: str | None = None
    fatal: bool = True

    def __str__(self) -> str:
        where = self.path if self.path else "(run)"
        return f"{where}: {self.reason}"


@dataclasses.dataclass
class Bracket:
    """Shots of one scene at different exposure times.

    Attributes
    ----------
    shots : list of ShotInfo
        Ordered by relative exposure ``t·(S/100)/N²``, darkest first.
    notes : list of str
        Remarks that did not stop the bracket (capture order differed ...).
    """

    shots: list[ShotInfo]
    notes: list[str] = dataclasses.field(default_factory=list)

    @property
    def bracket_id(self) -> str:
        """Stable id: a hash of the members' content hashes (independent of paths)."""
        digest = hashlib.sha256("".join(sorted(s.sha256 for s in self.shots)).encode())
        return digest.hexdigest()[:16]

    @property
    def start_time(self) -> datetime:
        """Camera-clock time of the first frame taken (naive)."""
        return min(s.capture_time for s in self.shots if s.capture_time is not None)

    @property
    def camera_body(self) -> str:
        return self.shots[0].camera_body

    @property
    def f_number(self) -> float:
        """Aperture f-number of every frame [-]."""
        return float(self.shots[0].f_number or 0.0)

    @property
    def iso(self) -> float:
        """ISO speed of every frame [-]."""
        return float(self.shots[0].iso or 0.0)

    @property
    def exposures_s(self) -> list[float]:
        """Exposure times in frame order [s]."""
        return [float(s.exposure_s or 0.0) for s in self.shots]

    @property
    def relative_exposures(self) -> list[float]:
        """``t·(S/100)/N²`` in frame order [s]."""
        return [float(s.relative_exposure or 0.0) for s in self.shots]


def format_exposure(seconds: float) -> str:
    """``"1/125 s"`` style text for an exposure time [s]."""
    if seconds <= 0 or not math.isfinite(seconds):
        return f"{seconds} s"
    if seconds < 0.5:
        return f"1/{1.0 / seconds:.4g} s"
    return f"{seconds:.4g} s"


def _setting_key(shot: ShotInfo) -> tuple[float, float]:
    return (round(float(shot.f_number or 0.0), 3), round(float(shot.iso or 0.0), 1))


def _same_exposure(a: ShotInfo, b: ShotInfo) -> bool:
    """Relative exposures within 1 % (the merge refuses closer pairs as duplicates)."""
    ea, eb = a.relative_exposure or 0.0, b.relative_exposure or 0.0
    return math.isclose(ea, eb, rel_tol=0.01)


def group_brackets(
    shots: Iterable[ShotInfo | ExifError],
    *,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
    min_frames: int = 2,
    prefer_raw: bool = True,
) -> tuple[list[Bracket], list[Problem]]:
    """Group shots into brackets.

    Parameters
    ----------
    shots : iterable of ShotInfo or ExifError
        What :func:`~ndfield.capture.exif.read_shot` returned for each file;
        an ``ExifError`` stands for an unreadable file.
    max_gap_s : float
        Largest pause between the end of one frame (capture time + exposure
        time) and the start of the next inside a bracket [s].
    min_frames : int
        Fewest distinct exposures that make a bracket.
    prefer_raw : bool
        On a RAW+JPEG card (``IMG_0001.DNG`` and ``IMG_0001.JPG`` of one shot),
        merge the raw files and leave their JPEG twins out (a non-fatal note).

    Returns
    -------
    brackets : list of Bracket
        In order of start time; frames ordered by relative exposure.
    problems : list of Problem
        Every shot left out, with its file and reason.
    """
    problems: list[Problem] = []
    valid: list[ShotInfo] = []
    for item in shots:
        if isinstance(item, ExifError):
            problems.append(Problem(str(item.path), item.reason))
        elif item.problems:
            for reason in item.problems:
                problems.append(Problem(str(item.path), reason))
        else:
            valid.append(item)
    valid, twins = _drop_jpeg_twins(valid, prefer_raw)
    problems.extend(twins)

    by_camera: dict[tuple[str, str], list[ShotInfo]] = {}
    for shot in valid:
        by_camera.setdefault((shot.camera_body, shot.lens_model or ""), []).append(shot)

    brackets: list[Bracket] = []
    for members in by_camera.values():
        members.sort(key=lambda s: (s.capture_time, Path(s.path).name))
        for run in _split_runs(members, max_gap_s):
            bracket, run_problems = _check_run(run, min_frames, max_gap_s)
            problems.extend(run_problems)
            if bracket is not None:
                brackets.append(bracket)
    brackets.sort(key=lambda b: (b.start_time, b.camera_body))
    return brackets, problems


def _drop_jpeg_twins(
    shots: list[ShotInfo], prefer_raw: bool
) -> tuple[list[ShotInfo], list[Problem]]:
    """Leave out the JPEG/TIFF twin of a raw file of the same shot (same folder and stem)."""
    if not prefer_raw:
        return shots, []

    def key(s: ShotInfo) -> tuple:
        p = Path(s.path)
        return (str(p.parent), p.stem.upper(), s.camera_body, s.capture_time, s.exposure_s)

    raws = {key(s): s for s in shots if s.kind == "raw"}
    kept, notes = [], []
    for shot in shots:
        twin = raws.get(key(shot)) if shot.kind != "raw" else None
        if twin is None:
            kept.append(shot)
        else:
            reason = f"JPEG twin of {Path(twin.path).name}: the raw file is merged instead"
            notes.append(Problem(str(shot.path), reason, fatal=False))
    return kept, notes


def _split_runs(members: list[ShotInfo], max_gap_s: float) -> list[list[ShotInfo]]:
    """Split time-sorted shots at pauses and at a restarted exposure sequence."""
    runs: list[list[ShotInfo]] = []
    current: list[ShotInfo] = []
    for shot in members:
        if current:
            prev = current[-1]
            gap = (shot.capture_time - prev.capture_time).total_seconds() - float(
                prev.exposure_s or 0.0
            )
            distinct = {round(math.log2(s.relative_exposure or 1.0), 4) for s in current}
            restarted = (
                len(distinct) >= 2
                and _same_exposure(shot, current[0])
                and _setting_key(shot) == _setting_key(current[0])
            )
            if gap > max_gap_s or restarted:
                runs.append(current)
                current = []
        current.append(shot)
    if current:
        runs.append(current)
    return runs


def _check_run(
    run: list[ShotInfo], min_frames: int, max_gap_s: float
) -> tuple[Bracket | None, list[Problem]]:
    problems: list[Problem] = []
    counts = Counter(_setting_key(s) for s in run)
    best = max(counts.values())
    setting = next(_setting_key(s) for s in run if counts[_setting_key(s)] == best)
    kept: list[ShotInfo] = []
    for shot in run:
        key = _setting_key(shot)
        if key != setting:
            if key[0] != setting[0]:
                reason = (
                    f"bracket mixes apertures: f/{key[0]:g} differs from the bracket's "
                    f"f/{setting[0]:g}; frame left out"
                )
            else:
                reason = (
                    f"bracket mixes ISO speeds (auto-ISO left on?): ISO {key[1]:g} differs "
                    f"from the bracket's ISO {setting[1]:g}; frame left out"
                )
            problems.append(Problem(str(shot.path), reason))
            continue
        twin = next((k for k in kept if _same_exposure(k, shot)), None)
        if twin is not None:
            problems.append(
                Problem(
                    str(shot.path),
                    f"duplicate exposure time {format_exposure(shot.exposure_s or 0.0)} "
                    f"(same as {Path(twin.path).name}); frame left out",
                )
            )
            continue
        kept.append(shot)

    if len(kept) < min_frames:
        if len(run) == 1:
            reason = f"lone shot: no other exposure within {max_gap_s:g} s to bracket with"
        else:
            reason = f"only {len(kept)} usable exposure(s) in this group; not a bracket"
        problems.extend(Problem(str(s.path), reason) for s in kept)
        return None, problems

    ordered = sorted(kept, key=lambda s: s.relative_exposure or 0.0)
    bracket = Bracket(shots=ordered)
    by_time = sorted(kept, key=lambda s: s.capture_time)
    if [id(s) for s in by_time] != [id(s) for s in ordered] and [id(s) for s in by_time] != [
        id(s) for s in reversed(ordered)
    ]:
        names = ", ".join(Path(s.path).name for s in by_time)
        bracket.notes.append(
            f"frames were not taken in exposure order ({names}); ordered by t·S/N²"
        )
    bid = bracket.bracket_id
    problems = [dataclasses.replace(p, bracket_id=bid) for p in problems]
    return bracket, problems
