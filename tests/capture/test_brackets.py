"""Tests of :func:`ndfield.capture.brackets.group_brackets` on hand-made shots."""

from __future__ import annotations

from datetime import datetime, timedelta
from pathlib import Path

import pytest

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
    assert not brackets[0].notes  # a camera's own order is no news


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


# -- grouping that follows the photographer ------------------------------------------

#: A hand-shot phone bracket: 1/250 s to 1 s doubling, ISO 1000, f/1.8.
PHONE_TIMES = [2.0**-k for k in range(8, -1, -1)]
#: Pauses between its frames [s] (7 to 10 s, with 19 s and 27 s).
PHONE_PAUSES_S = [7.0, 9.0, 19.0, 8.0, 10.0, 27.0, 7.0, 9.0]


def _phone_bracket(start, first_index=1, times=PHONE_TIMES, pauses=PHONE_PAUSES_S, **kw):
    kw.setdefault("f", 1.8)
    kw.setdefault("iso", 1000.0)
    shots, when = [], start
    for i, t in enumerate(times):
        shots.append(_shot(f"IMG_{first_index + i:04d}.JPG", t, when, **kw))
        if i < len(pauses):
            when = when + timedelta(seconds=t + pauses[i])
    return shots


def test_slow_hand_shot_bracket_is_one_bracket():
    brackets, problems = group_brackets(_phone_bracket(T0))
    assert problems == []
    assert len(brackets) == 1 and brackets[0].exposures_s == PHONE_TIMES
    assert (brackets[0].f_number, brackets[0].iso) == (1.8, 1000.0)


def test_slow_bracket_split_by_a_short_gap():
    pauses = [7.0, 9.0, 19.0, 8.0, 10.0, 8.0, 7.0, 27.0]
    brackets, problems = group_brackets(_phone_bracket(T0, pauses=pauses), max_gap_s=10.0)
    assert [len(b.shots) for b in brackets] == [3, 5]  # the old rule: 2 brackets, a lone shot
    assert any("lone shot" in p.reason and "--bracket-gap" in p.reason for p in problems)


def test_two_brackets_a_minute_apart_are_two():
    first = _phone_bracket(T0, pauses=[2.0] * 8)
    second = _phone_bracket(T0 + timedelta(minutes=1), first_index=10, pauses=[2.0] * 8)
    assert (second[0].capture_time - first[-1].capture_time).total_seconds() < 60
    brackets, problems = group_brackets(first + second)
    assert problems == []
    assert [len(b.shots) for b in brackets] == [9, 9]
    assert [b.start_time for b in brackets] == [T0, T0 + timedelta(minutes=1)]


def test_sweep_that_goes_down():
    shots = _phone_bracket(T0, times=PHONE_TIMES[::-1])
    brackets, problems = group_brackets(shots)
    assert problems == [] and len(brackets) == 1
    assert brackets[0].exposures_s == PHONE_TIMES  # darkest first, whatever the order shot


def test_sweep_up_then_straight_back_down_is_two_brackets():
    up = _phone_bracket(T0, pauses=[3.0] * 8)
    start = up[-1].capture_time + timedelta(seconds=4)
    down = _phone_bracket(start, first_index=10, times=PHONE_TIMES[::-1], pauses=[3.0] * 8)
    brackets, problems = group_brackets(up + down)
    assert problems == []
    assert [len(b.shots) for b in brackets] == [9, 9]
    assert brackets[1].shots[-1].path.name == "IMG_0010.JPG"


def test_interleaved_bodies():
    a = _phone_bracket(T0, serial="A")
    b = _phone_bracket(T0 + timedelta(seconds=3), first_index=20, serial="B")
    mixed = sorted(a + b, key=lambda s: s.capture_time)
    brackets, problems = group_brackets(mixed)
    assert problems == []
    assert sorted((b.shots[0].body_serial, len(b.shots)) for b in brackets) == [("A", 9), ("B", 9)]
    assert all(len({s.body_serial for s in b.shots}) == 1 for b in brackets)


def test_repeated_frame_left_out_and_named():
    times = PHONE_TIMES[:5] + [PHONE_TIMES[4]] + PHONE_TIMES[5:]
    shots = _phone_bracket(T0, times=times, pauses=[8.0] * 9)
    brackets, problems = group_brackets(shots)
    assert len(brackets) == 1 and brackets[0].exposures_s == PHONE_TIMES
    assert len(problems) == 1 and "duplicate exposure time" in problems[0].reason
    assert Path(problems[0].path).name == "IMG_0006.JPG"


def test_settings_changed_for_a_whole_bracket_split_it():
    low = _phone_bracket(T0, times=PHONE_TIMES[:4], pauses=[3.0] * 3)
    start = low[-1].capture_time + timedelta(seconds=3)
    high = _phone_bracket(start, first_index=5, times=PHONE_TIMES[4:], pauses=[3.0] * 4, iso=200.0)
    brackets, problems = group_brackets(low + high)
    assert problems == []
    assert sorted(b.iso for b in brackets) == [200.0, 1000.0]


def test_bad_bracket_gap_refused():
    for gap in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="bracket gap"):
            group_brackets(_phone_bracket(T0), max_gap_s=gap)


def _sony_rx100m6_card():
    """The EXIF of a real card (Sony DSC-RX100M6, auto bracketing 0, -0.7, +0.7, -1.3, +1.3
    EV with auto-ISO, f/3.2): three single shots, a bracket cut short after two frames,
    then two full brackets 8 s and 18 s later; the camera met its 1/30 s shutter limit
    and took each -1.3 EV frame at ISO 4000 instead of 6400."""
    rows = [  # name, exposure time [s], f-number, ISO, seconds after the first shot
        ("DSC08191.JPG", 1 / 4, 2.8, 3200, 0), ("DSC08192.JPG", 1 / 4, 2.8, 3200, 3),
        ("DSC08193.JPG", 1 / 4, 3.2, 2500, 27), ("DSC08194.JPG", 1 / 15, 3.2, 6400, 39),
        ("DSC08195.JPG", 1 / 25, 3.2, 6400, 39), ("DSC08196.JPG", 1 / 20, 3.2, 6400, 47),
        ("DSC08197.JPG", 1 / 30, 3.2, 6400, 47), ("DSC08198.JPG", 1 / 13, 3.2, 6400, 47),
        ("DSC08199.JPG", 1 / 30, 3.2, 4000, 47), ("DSC08200.JPG", 1 / 8, 3.2, 6400, 48),
        ("DSC08201.JPG", 1 / 20, 3.2, 6400, 66), ("DSC08202.JPG", 1 / 30, 3.2, 6400, 66),
        ("DSC08203.JPG", 1 / 13, 3.2, 6400, 67), ("DSC08204.JPG", 1 / 30, 3.2, 4000, 67),
        ("DSC08205.JPG", 1 / 8, 3.2, 6400, 67),
    ]  # fmt: skip
    return [_shot(name, t, T0 + timedelta(seconds=s), f=f, iso=iso) for name, t, f, iso, s in rows]


def test_a_real_cameras_auto_brackets_are_found_in_its_own_order():
    brackets, problems = group_brackets(_sony_rx100m6_card())
    names = [sorted(s.path.name[3:8] for s in b.shots) for b in brackets]
    assert names == [
        ["08194", "08195"],
        ["08196", "08197", "08198", "08200"],
        ["08201", "08202", "08203", "08205"],
    ]
    assert not any(b.notes for b in brackets)
    left_out = {Path(p.path).name: p.reason for p in problems}
    assert "ISO 4000" in left_out["DSC08199.JPG"] and "ISO 4000" in left_out["DSC08204.JPG"]
    assert set(left_out) == {f"DSC0819{i}.JPG" for i in (1, 2, 3, 9)} | {"DSC08204.JPG"}


def test_a_frame_inside_the_range_already_covered_starts_the_next_bracket():
    """A camera's centre-out bracket cut short after 0 and -1 EV, then a full one whose
    metering moved by half a stop: its 0 EV falls between the first two frames."""
    times = [2.0**-7, 2.0**-8, 2.0**-7.5, 2.0**-8.5, 2.0**-6.5]
    brackets, problems = group_brackets(_bracket(T0, times=times))
    assert problems == [] and [len(b.shots) for b in brackets] == [2, 3]
