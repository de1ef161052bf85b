"""Tests for ndfield/cli.py."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from ndfield import __version__
from ndfield.cli import build_parser, main
from ndfield.io import write_hdr


def test_version(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert __version__ in capsys.readouterr().out


def test_every_subcommand_has_help(capsys):
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices  # noqa: SLF001
    assert commands
    for name in commands:
        with pytest.raises(SystemExit) as exit_info:
            main([name, "--help"])
        assert exit_info.value.code == 0, name
        assert "usage:" in capsys.readouterr().out


def test_python_dash_m():
    done = subprocess.run(
        [sys.executable, "-m", "ndfield", "--version"], capture_output=True, text=True
    )
    assert done.returncode == 0 and __version__ in done.stdout


def test_info_reads_an_image(tmp_path, capsys):
    path = write_hdr(tmp_path / "a.hdr", np.ones((4, 8, 3)))
    assert main(["info", "--json", str(path)]) == 0
    assert '"width": 8' in capsys.readouterr().out


def test_info_missing_file_is_an_error_without_traceback(tmp_path, capsys):
    assert main(["info", str(tmp_path / "missing.hdr")]) == 1
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err + captured.out
