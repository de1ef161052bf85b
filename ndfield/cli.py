"""The ``ndfield`` command line.

This module only builds the parser.  Each subcommand lives in a small module
that exposes ``register(subparsers)``; the handler it installs parses its
arguments and calls importable functions (``ndfield.capture.ingest`` ...), so
tests can call :func:`main` with an argument list and read its exit code.
Heavy imports happen inside the handlers, keeping ``ndfield --help`` fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from ndfield import __version__

__all__ = ["main", "build_parser", "COMMAND_MODULES", "CliError"]

#: Modules that each register one or more subcommands, in ``--help`` order.
COMMAND_MODULES: tuple[str, ...] = (
    "ndfield.commands.demo",
    "ndfield.commands.plan",
    "ndfield.commands.synth_card",
    "ndfield.commands.meter",
    "ndfield.commands.log",
    "ndfield.commands.ingest",
    "ndfield.commands.response",
    "ndfield.commands.calibrate",
    "ndfield.commands.synth_site",
    "ndfield.commands.sky",
    "ndfield.commands.sunpatch",
    "ndfield.commands.train",
    "ndfield.commands.predict",
    "ndfield.commands.export",
    "ndfield.commands.dgp",
    "ndfield.commands.glare",
    "ndfield.commands.report",
    "ndfield.commands.synth_campaign",
    "ndfield.commands.campaign",
    "ndfield.commands.info",
)


class CliError(Exception):
    """An expected problem (bad input, missing file): printed without a traceback."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ndfield",
        description=(
            "Field HDR capture, photometric calibration, and annual luminance and "
            "glare prediction from a month of fisheye captures."
        ),
    )
    parser.add_argument("--version", action="version", version=f"ndfield {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module_name in COMMAND_MODULES:
        importlib.import_module(module_name).register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ndfield`` with ``argv`` (default ``sys.argv[1:]``); return the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help()
        return 2
    try:
        return int(handler(args) or 0)
    except CliError as error:
        print(f"ndfield {args.command}: error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"ndfield {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
