"""Every numeric option of every command is checked by the parser (finite, in range)."""

from __future__ import annotations

import argparse

import pytest

from ndfield.cli import build_parser, main
from ndfield.commands.common import Number
from ndfield.exit_status import USAGE


def _all_actions(parser: argparse.ArgumentParser, path: str = "ndfield"):
    for action in parser._actions:  # noqa: SLF001
        if isinstance(action, argparse._SubParsersAction):  # noqa: SLF001
            for name, sub in action.choices.items():
                yield from _all_actions(sub, f"{path} {name}")
        else:
            yield path, action


def test_no_numeric_option_uses_a_bare_int_or_float():
    bare = [
        f"{path} {action.option_strings or action.dest}"
        for path, action in _all_actions(build_parser())
        if action.type in (int, float)
    ]
    assert not bare, bare


def test_every_number_option_states_its_limits_in_help():
    checked = [(p, a) for p, a in _all_actions(build_parser()) if isinstance(a.type, Number)]
    assert len(checked) > 40
    for path, action in checked:
        assert action.type.describe() in (action.help or ""), (path, action.option_strings)


@pytest.mark.parametrize(
    "argv",
    [
        ["sky", "--site", "s.toml", "--time", "2026-01-01T12:00", "--dni", "inf", "--dhi", "1"],
        ["sky", "--site", "s.toml", "--time", "2026-01-01T12:00", "--dni", "5000", "--dhi", "1"],
        ["sky", "--site", "s.toml", "--time", "2026-01-01T12:00", "--dni", "1e30", "--dhi", "1"],
        ["sky", "--site", "s.toml", "--time", "2026-01-01T12:00", "--dni", "1", "--dhi", "nan"],
        ["sunpatch", "--site", "s.toml", "--time", "2026-01-01T12:00", "--edn", "-1"],
        ["dgp", "--pitch", "95", "a.hdr"],
        ["dgp", "--size", "0", "a.hdr"],
        ["dgp", "--search-radius", "0", "a.hdr"],
        ["glare", "proj", "--views", "0"],
        ["predict", "proj", "--site", "s.toml", "--chunk", "-3"],
        ["plan", "--lat", "91", "--lon", "0"],
        ["plan", "--lat", "45", "--lon", "nan"],
        ["plan", "--month", "13", "--lat", "45", "--lon", "0"],
        ["ingest", "card", "--clock-offset", "nan"],
        ["ingest", "card", "--max-gap", "0"],
        ["meter", "read", "--kind", "t10a", "--simulate", "--value", "nan"],
        ["meter", "read", "--kind", "t10a", "--simulate", "--value", "-5"],
        ["calibrate", "proj", "--width", "7"],
        ["synth-card", "out", "--quality", "101"],
        ["export", "proj", "--index", "-1"],
    ],
)
def test_bad_numbers_are_usage_errors_naming_the_option(argv, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == USAGE
    err = capsys.readouterr().err
    option = next(word for word in argv if word.startswith("--") and word != "--simulate")
    assert "Traceback" not in err
    assert f"argument {option}" in err or option in err


def test_number_accepts_its_limits_and_refuses_outside():
    pitch = Number(float, -90.0, 90.0, "deg")
    assert pitch("90") == 90.0 and pitch("-90") == -90.0
    for text in ("90.001", "-1e9", "inf", "-inf", "nan", "ninety"):
        with pytest.raises(argparse.ArgumentTypeError):
            pitch(text)
    even = Number(int, 4, 100, even=True)
    assert even("8") == 8
    with pytest.raises(argparse.ArgumentTypeError):
        even("9")
    strict = Number(float, 0.0, lo_open=True)
    with pytest.raises(argparse.ArgumentTypeError):
        strict("0")
