"""Tests of :func:`ndfield.capture.brackets.group_brackets` on hand-made shots."""

from __future__ import annotations

from datetime import datetime, timedelta
from pathlib import Path

from ndfield.capture.brackets import group_brackets
from ndfield.capture.exif import ExifError, ShotInfo

T0 = datetime(2026, 3, 1, 8, 0, 0)
TIMES = [2.0**-13, 2.0**-11, 2.0**-9, 2.0**-7, 2.0**-5, 2.0**-3, 2.0**-1]


def _shot(name, t, when, *, f=11.0, iso=100.0, serial="1", problems=()):
    return ShotInfo(
        path=Path("DCIM") / name,
        size_bytes=1,
        sha256=f"{name}-{t}-{when}",
        kind="jpeg",
        make="NDcam",
        model="One",
        body_serial=serial,
        lens_model="8mm",
        exposure_s=t,
        nominal_exposure_s=t,
        f_number=f,
        iso=iso,
        capture_time=when,
        problems=list(problems),
    )


def _bracket(start, first_index=1, times=TIMES, **kw):
    shots, when = [], start
    for i, t in enumerate(times):
        shots.append(_shot(f"IMG_{first_index + i:04d}.JPG", t, when, **kw))
        when = when + timedelta(seconds=t + 0.7)
    return shots


def test_two_brackets_an_hour_apart():
    shots = _bracket(T0) + _bracket(T0 + timedelta(hours=1), first_index=8)
    brackets, problems = group_brackets(shots)
    assert problems == []
    assert [len(b.shots) for b in brackets] == [7, 7]
    assert brackets[0].start_time == T0
    assert brackets[1].exposures_s == TIMES


def test_back_to_back_brackets_split_on_restart():
    first = _bracket(T0)
    second = _bracket(first[-1].capture_time + timedelta(seconds=1.5), first_index=8)
    brackets, problems = group_brackets(first + second)
    assert problems == []
    assert [len(b.shots) for b in brackets] == [7, 7]


def test_frames_ordered_by_relative_exposure_not_name():
    # camera order 0, -2, +2 EV with file names in capture order
    times = [2.0**-7, 2.0**-9, 2.0**-5]
    shots = _bracket(T0, times=times)
    brackets, _ = group_brackets(list(reversed(shots)))
    assert brackets[0].exposures_s == sorted(times)
    assert [s.path.name for s in brackets[0].shots] == [
        "IMG_0002.JPG",
        "IMG_0001.JPG",
        "IMG_0003.JPG",
    ]
    assert brackets[0].notes


def test_bracket_mixing_apertures_names_the_odd_frame():
    shots = _bracket(T0)
    shots[3].f_number = 8.0
    brackets, problems = group_brackets(shots)
    assert len(brackets) == 1 and len(brackets[0].shots) == 6
    assert len(problems) == 1
    assert problems[0].path.endswith("IMG_0004.JPG")
    assert "apertures" in problems[0].reason and "f/8" in problems[0].reason


def test_bracket_mixing_iso_auto_iso():
    shots = _bracket(T0)
    shots[0].iso = 400.0
    shots[1].iso = 800.0
    brackets, problems = group_brackets(shots)
    assert len(brackets[0].shots) == 5
    assert {Path(p.path).name for p in problems} == {"IMG_0001.JPG", "IMG_0002.JPG"}
    assert all("ISO" in p.reason for p in problems)


def test_lone_shot():
    shots = _bracket(T0) + [_shot("IMG_0100.JPG", 2.0**-7, T0 + timedelta(minutes=30))]
    brackets, problems = group_brackets(shots)
    assert len(brackets) == 1
    assert len(problems) == 1 and "lone shot" in problems[0].reason
    assert problems[0].path.endswith("IMG_0100.JPG")


def test_duplicate_exposure_time():
    times = [2.0**-9, 2.0**-7, 2.0**-7, 2.0**-5]
    brackets, problems = group_brackets(_bracket(T0, times=times))
    assert brackets[0].exposures_s == [2.0**-9, 2.0**-7, 2.0**-5]
    assert len(problems) == 1 and "duplicate exposure time 1/128 s" in problems[0].reason
    assert problems[0].path.endswith("IMG_0003.JPG")


def test_unreadable_and_missing_tags_are_problems():
    shots = _bracket(T0)
    bad = _shot("IMG_0050.JPG", 2.0**-3, T0, problems=["missing ExposureTime"])
    err = ExifError("DCIM/IMG_0051.JPG", "no EXIF metadata found")
    brackets, problems = group_brackets(shots + [bad, err])
    assert len(brackets[0].shots) == 7
    reasons = {Path(p.path).name: p.reason for p in problems}
    assert reasons == {
        "IMG_0050.JPG": "missing ExposureTime",
        "IMG_0051.JPG": "no EXIF metadata found",
    }


def test_two_cameras_at_the_same_time():
    shots = _bracket(T0, serial="A") + _bracket(T0, first_index=20, serial="B")
    brackets, problems = group_brackets(shots)
    assert problems == []
    assert sorted(b.shots[0].body_serial for b in brackets) == ["A", "B"]


def test_bracket_id_independent_of_paths():
    a, _ = group_brackets(_bracket(T0))
    moved = _bracket(T0)
    for s in moved:
        s.path = Path("/elsewhere") / s.path
    b, _ = group_brackets(moved)
    assert a[0].bracket_id == b[0].bracket_id


def test_long_exposures_do_not_split():
    times = [1.0, 4.0, 16.0, 30.0]
    brackets, problems = group_brackets(_bracket(T0, times=times), max_gap_s=5.0)
    assert problems == [] and len(brackets[0].shots) == 4
