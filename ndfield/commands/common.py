"""Argument parsing shared by several subcommands."""

from __future__ import annotations


def parse_panorama_size(text: str) -> tuple[int, int]:
    """``"128x64"`` -> (128, 64), checking the 2:1 equirectangular shape.

    Raises
    ------
    ndfield.cli.CliError
        For text that is not ``WIDTHxHEIGHT`` or not 2:1.
    """
    from ndfield.cli import CliError

    try:
        width_text, height_text = text.lower().split("x")
        width, height = int(width_text), int(height_text)
    except ValueError:
        raise CliError(f"--size {text!r}: expected WIDTHxHEIGHT, e.g. 128x64") from None
    if height < 2 or width != 2 * height:
        raise CliError(f"--size {text!r}: a panorama needs width = 2 x height")
    return width, height
