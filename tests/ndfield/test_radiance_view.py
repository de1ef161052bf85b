"""Tests for ndfield/io/radiance_view.py."""

from __future__ import annotations

import pytest

from ndfield.io.radiance_view import RadianceViewError, fisheye_view, parse_view


def test_parse_a_full_view():
    view = parse_view("-vta -vp 1 2 1.5 -vd 1 0 0 -vu 0 0 1 -vh 180 -vv 180 -vs 0 -vl 0")
    assert view.type == "a" and view.projection == "equidistant"
    assert view.vp == (1.0, 2.0, 1.5) and view.vd == (1.0, 0.0, 0.0)
    assert view.vh == view.vv == 180.0


def test_defaults_are_radiances():
    view = parse_view("-vh 30")
    assert view.type == "v" and view.vd == (0.0, 1.0, 0.0) and view.vu == (0.0, 0.0, 1.0)
    assert view.vv == 45.0 and view.given == frozenset({"vh"})


def test_a_program_name_before_the_options_is_skipped():
    assert parse_view("rpict -vth -vh 180 -vv 180").projection == "orthographic"


def test_format_round_trips():
    text = "-vts -vp 0 0 1.2 -vd 0 -1 0 -vh 200 -vv 200"
    assert parse_view(parse_view(text).format()) == parse_view(text)
    assert fisheye_view("equidistant", 190) == "-vta -vh 190 -vv 190"
    assert fisheye_view("equisolid", 180) is None


@pytest.mark.parametrize(
    ("text", "word"),
    [
        ("garbage", "no view options"),
        ("", "no view options"),
        ("-vta -vh", "-vh needs 1 number"),
        ("-vta -vh wide -vv 180", "-vh wide"),
        ("-vta -vh nan -vv nan", "must be finite"),
        ("-vta -vh inf -vv inf", "must be finite"),
        ("-vtq -vh 180", "'-vtq'"),
        ("-vta -vh 180 -vv 180 garbage", "'garbage'"),
        ("-vta -vd 0 0 0", "zero vector"),
        ("-vta -vd 0 0 1 -vu 0 0 2", "parallel"),
        ("-vth -vh 200 -vv 200", "-vh 200"),
        ("-vtv -vh 180 -vv 60", "-vh 180"),
        ("-vta -vh -10 -vv 180", "-vh -10"),
        ("-vta -vp 1 2", "-vp needs 3"),
        ("-vta 'unclosed", "closing quotation"),
    ],
)
def test_garbage_is_an_error_naming_the_word(text, word):
    with pytest.raises(RadianceViewError, match="view") as info:
        parse_view(text)
    assert word in str(info.value)
