"""Group camera shots into exposure brackets.

A bracket is what a photographer shoots as one: a run of frames from one camera
body (make, model and serial) and lens, with one aperture and ISO speed, whose
exposure times sweep one way (or in a camera's auto-bracketing order 0, −, +, −2,
+2 …), each frame following the end of the one before within a pause of
``max_gap_s``.  The field protocols vary only the shutter time, often dialled by
hand or from a phone app seconds apart: a hand-shot iPhone bracket has frames 7 to
10 s apart with pauses of 19 and 27 s.  The default pause, :data:`DEFAULT_MAX_GAP_S`
(60 s), is twice the longest of those and a sixtieth of an hourly schedule.  Runs
split

* at a pause longer than ``max_gap_s``;
* where the aperture or ISO changes for two frames or more (a single odd frame is
  named and left out of its bracket instead);
* where the sweep restarts: a frame repeats an exposure already in the run, falls
  inside the range of exposures the run covers (every frame of a sweep or of a
  camera's centre-out order extends it), or a monotonic sweep turns back (a second
  bracket shot right after the first, up or down).  The sweep is followed in
  photographic exposure ``t·S/N²``.  A frame with the exposure of the one just
  before it is a repeated frame (named and left out), unless the sweep goes on back
  down from it.

Whether neighbouring frames show the same scene is checked on the decoded pixels
(:mod:`ndfield.capture.frame_checks`): a frame that does not is left out of its
bracket there.  Frames inside a bracket are ordered by their photographic exposure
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

#: Largest pause between the end of one frame and the start of the next [s]: twice the
#: longest pause of a hand-shot phone bracket (27 s), a sixtieth of an hourly schedule.
DEFAULT_MAX_GAP_S = 60.0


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
        time) and the start of the next inside a bracket [s]; must be positive.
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
    if not (math.isfinite(max_gap_s) and max_gap_s > 0):
        raise ValueError(f"bracket gap must be a positive number of seconds, got {max_gap_s}")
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


def _end_to_start_s(prev: ShotInfo, shot: ShotInfo) -> float:
    """Pause from the end of ``prev`` (time + exposure time) to the start of ``shot`` [s]."""
    pause = (shot.capture_time - prev.capture_time).total_seconds()
    return pause - float(prev.exposure_s or 0.0)


def _sessions(members: list[ShotInfo], max_gap_s: float) -> list[list[ShotInfo]]:
    """Split time-sorted shots of one body at pauses longer than ``max_gap_s``."""
    sessions: list[list[ShotInfo]] = []
    for shot in members:
        if sessions and _end_to_start_s(sessions[-1][-1], shot) <= max_gap_s:
            sessions[-1].append(shot)
        else:
            sessions.append([shot])
    return sessions


def _setting_runs(session: list[ShotInfo]) -> list[list[ShotInfo]]:
    """Split a session where the aperture or ISO changes for two frames or more.

    A single frame whose setting differs from the frames beside it (auto-ISO on one
    frame, an aperture ring knocked) joins the nearest run of two frames or more, to be
    named and left out by :func:`_check_run`; a setting kept for two frames or more
    starts a bracket of its own.
    """
    runs: list[list[ShotInfo]] = []
    for shot in session:
        if runs and _setting_key(runs[-1][-1]) == _setting_key(shot):
            runs[-1].append(shot)
        else:
            runs.append([shot])
    long = [i for i, run in enumerate(runs) if len(run) >= 2]
    if not long:
        return [list(session)] if len(runs) > 1 else runs
    # long runs of one setting with only odd frames between them are one run
    for a, b in zip(long[::-1][1:], long[::-1][:-1], strict=True):
        if _setting_key(runs[a][0]) == _setting_key(runs[b][0]):
            runs[a] = [s for run in runs[a : b + 1] for s in run]
            runs[a + 1 : b + 1] = [[] for _ in range(b - a)]
            long.remove(b)
    home = {i: min(long, key=lambda j: (abs(j - i), j)) for i in range(len(runs))}
    grouped: dict[int, list[ShotInfo]] = {j: [] for j in long}
    for i, run in enumerate(runs):
        grouped[home[i]].extend(run)
    return [sorted(grouped[j], key=lambda s: s.capture_time) for j in long]


def _exposure(shot: ShotInfo) -> float:
    """The frame's photographic exposure ``t·(S/100)/N²`` (its time when a factor is missing).

    The sweep is followed in exposure, not shutter time: a camera that meets its
    shutter limit mid-bracket lowers the ISO instead (a Sony RX100 VI's −1.3 EV frame
    at 1/30 s and ISO 4000 after its −0.7 EV frame at 1/30 s and ISO 6400).
    """
    return float(shot.relative_exposure or shot.exposure_s or 0.0)


def _same_time(a: ShotInfo, b: ShotInfo) -> bool:
    """Exposures within 1 % (a repeated frame)."""
    return math.isclose(_exposure(a), _exposure(b), rel_tol=0.01)


def _step(a: ShotInfo, b: ShotInfo) -> int:
    """+1 if ``b`` has the larger exposure, -1 if the smaller, 0 within 1 % (a repeat)."""
    if _same_time(a, b):
        return 0
    return 1 if _exposure(b) > _exposure(a) else -1


def _in_run(shot: ShotInfo, run: list[ShotInfo]) -> bool:
    return any(_same_time(shot, other) for other in run)


def _inside(shot: ShotInfo, run: list[ShotInfo]) -> bool:
    """Whether the frame's exposure lies strictly inside the range the run covers."""
    values = [_exposure(s) for s in run]
    return min(values) * 1.01 < _exposure(shot) < max(values) / 1.01


def _restarts(run: list[ShotInfo], shot: ShotInfo, after: ShotInfo | None) -> bool:
    """Whether ``shot`` starts a new sweep instead of continuing ``run``.

    Every frame of a bracket extends the range of exposures covered so far: a
    sweep up or down, and cameras' auto-bracketing order from the centre out
    (0, −, +, −2, +2 …).  So a sweep restarts when the frame repeats an exposure
    already in the run (other than the one just before it), falls inside the
    range already covered (a camera's next bracket starting at 0 after its −
    frame), or when a monotonic sweep (two steps or more the same way) turns
    back.  A frame with the exposure of the one just before it is a repeated
    frame, unless the frame ``after`` it goes on the way back (a sweep shot down
    right after one shot up).
    """
    steps = [_step(a, b) for a, b in zip(run, run[1:], strict=False)]
    step = _step(run[-1], shot)
    if step == 0:
        if after is None or not steps or _same_time(after, shot):
            return False
        return _step(shot, after) == -steps[-1] and _in_run(after, run[:-1])
    if _in_run(shot, run[:-1]) or _inside(shot, run):
        return True
    turns = [s for s in steps if s != 0]
    monotonic = len(turns) >= 2 and len(set(turns)) == 1
    return monotonic and step != turns[-1]


def _split_sweeps(run: list[ShotInfo]) -> list[list[ShotInfo]]:
    """Split a run of one setting where the exposure sweep restarts.

    Frames of another aperture or ISO (to be named and left out by
    :func:`_check_run`) ride along with the sweep they were shot in, without
    taking part in finding where it restarts.
    """
    setting = Counter(_setting_key(s) for s in run).most_common(1)[0][0]
    frames = [s for s in run if _setting_key(s) == setting]
    position = {id(s): k for k, s in enumerate(frames)}
    sweeps: list[list[ShotInfo]] = []
    odd: list[ShotInfo] = []  # odd frames waiting for the sweep they belong to
    for shot in run:
        if _setting_key(shot) != setting:
            (sweeps[-1] if sweeps else odd).append(shot)
            continue
        i = position[id(shot)]
        after = frames[i + 1] if i + 1 < len(frames) else None
        sweep = [s for s in sweeps[-1] if _setting_key(s) == setting] if sweeps else []
        if sweep and not _restarts(sweep, shot, after):
            sweeps[-1].append(shot)
        else:
            sweeps.append([*odd, shot])
            odd = []
    return sweeps or [odd]


def _split_runs(members: list[ShotInfo], max_gap_s: float) -> list[list[ShotInfo]]:
    """Split time-sorted shots of one body into candidate brackets.

    At pauses longer than ``max_gap_s``, where the aperture or ISO changes (for two
    frames or more), and where the exposure sweep restarts.
    """
    runs: list[list[ShotInfo]] = []
    for session in _sessions(members, max_gap_s):
        for setting_run in _setting_runs(session):
            runs.extend(_split_sweeps(setting_run))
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
            reason = (
                f"lone shot: no other exposure of this camera within {max_gap_s:g} s "
                "to bracket with (see --bracket-gap)"
            )
        else:
            reason = f"only {len(kept)} usable exposure(s) in this group; not a bracket"
        problems.extend(Problem(str(s.path), reason) for s in kept)
        return None, problems

    bracket = Bracket(shots=sorted(kept, key=lambda s: s.relative_exposure or 0.0))
    bid = bracket.bracket_id
    problems = [dataclasses.replace(p, bracket_id=bid) for p in problems]
    return bracket, problems
