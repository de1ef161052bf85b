"""The ``ndfield`` command line.

This module only builds the parser.  Each subcommand lives in a small module
that exposes ``register(subparsers)``; the handler it installs parses its
arguments and calls importable functions (``ndfield.capture.ingest`` ...), so
tests can call :func:`main` with an argument list and read its exit code.
Heavy imports happen inside the handlers, keeping ``ndfield --help`` fast.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys
from collections.abc import Sequence

from ndfield import __version__, exit_status
from ndfield.commands.common import annotate_limits

__all__ = ["main", "build_parser", "describe_error", "COMMAND_MODULES", "CliError"]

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


#: Set this environment variable to 1 to see the traceback of an expected error.
TRACEBACK_ENV = "NDFIELD_TRACEBACK"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ndfield",
        description=(
            "Field HDR capture, photometric calibration, and annual luminance and "
            "glare prediction from a month of fisheye captures."
        ),
        epilog="Exit status: 0 done, 1 nothing done (error named on stderr), 2 bad "
        "command line, 3 done with problems in some files (named), 130 interrupted.",
    )
    parser.add_argument("--version", action="version", version=f"ndfield {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module_name in COMMAND_MODULES:
        importlib.import_module(module_name).register(subparsers)
    for sub in subparsers.choices.values():
        if sub.get_default("lock"):
            sub.add_argument(
                "--wait",
                action="store_true",
                help="if another command is writing this project, wait for it to finish "
                "(default: exit at once with status 1 and say which command holds it)",
            )
    annotate_limits(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ndfield`` with ``argv`` (default ``sys.argv[1:]``); return the exit code.

    Expected errors (bad input, unreadable or missing files, a busy project) are
    printed as one line naming the file or option and return
    :data:`~ndfield.exit_status.FAILED`; output cut off by a closed pipe (``| head``)
    ends quietly as Unix tools do.
    """
    parser = build_parser()
    words = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(words)
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help()
        return exit_status.USAGE
    try:
        with _project_lock(args, words):
            code = int(handler(args) or exit_status.OK)
        sys.stdout.flush()
        return code
    except BrokenPipeError:
        return _quiet_broken_pipe()
    except KeyboardInterrupt:
        print(f"ndfield {args.command}: interrupted", file=sys.stderr)
        return exit_status.INTERRUPTED
    except (CliError, ValueError, OSError) as error:
        if os.environ.get(TRACEBACK_ENV) == "1":
            raise
        print(f"ndfield {args.command}: error: {describe_error(error)}", file=sys.stderr)
        return exit_status.FAILED


def describe_error(error: BaseException) -> str:
    """One line for an expected error; an ``OSError`` names its file.

    >>> describe_error(FileNotFoundError(2, "No such file or directory", "a.hdr"))
    'a.hdr: No such file or directory'
    """
    if isinstance(error, OSError) and error.strerror:
        names = [str(name) for name in (error.filename, error.filename2) if name is not None]
        return ": ".join(names + [error.strerror])
    return " ".join(str(error).split()) or type(error).__name__


def _project_lock(
    args: argparse.Namespace, words: list[str]
) -> contextlib.AbstractContextManager[object]:
    """The project lock for commands that write a project (``set_defaults(lock=ATTR)``)."""
    attribute = getattr(args, "lock", None)
    folder = getattr(args, attribute, None) if attribute else None
    if folder is None:
        return contextlib.nullcontext()
    from ndfield.lock import ProjectLock

    create = bool(getattr(args, "lock_creates", False))
    if not create and not os.path.isdir(folder):
        return contextlib.nullcontext()  # the command itself says the folder is missing
    command = " ".join(["ndfield", *words])[:300]
    return ProjectLock(
        folder, command, wait_s=None if getattr(args, "wait", False) else 0.0, create=create
    )


def _quiet_broken_pipe() -> int:
    """The reader of stdout went away (``ndfield info ... | head``): stop quietly."""
    with contextlib.suppress(OSError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    return exit_status.BROKEN_PIPE


if __name__ == "__main__":
    sys.exit(main())
