"""``ndfield calibrate PROJECT``: calibrated fisheyes and north-aligned panoramas."""

from __future__ import annotations

import argparse

from ndfield.commands.common import Number


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "calibrate",
        help="calibrate the captures of a project into luminance panoramas",
        description=(
            "For every capture of PROJECT (from ndfield ingest): ND-filter factor, "
            "vignetting correction with a stored profile, grey-card scaling with the "
            "luminance reading matched by time, the luminous-overflow fix with the matched "
            "vertical illuminance, then the panorama (stitched from the shots of a "
            "panoramic head, or one fisheye with its hidden half invalid).  Writes "
            "PROJECT/calibrated/<time>.hdr/.exr, PROJECT/panoramas/<time>.hdr/.exr with "
            "a .valid.png mask and PROJECT/panoramas/index.csv, and records provenance in "
            "PROJECT/catalog.sqlite.  Re-running redoes nothing that is up to date.  Exit "
            "status 1 if nothing could be calibrated (no captures, or every one failed), 3 "
            "if some failed (each is named; the others are still calibrated)."
        ),
    )
    parser.add_argument("project", help="project folder written by ndfield ingest")
    parser.add_argument(
        "--setup",
        metavar="FILE",
        default=None,
        help="camera set-up file (TOML, see docs/setup.md); default: one fisheye per "
        "capture as its VIEW header says, facing north, no grey card, no vignetting profile",
    )
    parser.add_argument(
        "--width",
        type=Number(int, 4, 16384, "px", even=True),
        default=None,
        metavar="PX",
        help="panorama width [px] (even); default: the set-up's width_px (1024 unless set)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run, lock="project")


def run(args: argparse.Namespace) -> int:
    from ndfield.calibrate.pipeline import calibrate_project
    from ndfield.calibrate.setup import SetupError
    from ndfield.cli import CliError

    try:
        summary = calibrate_project(args.project, args.setup, width_px=args.width, quiet=args.quiet)
    except (FileNotFoundError, SetupError) as error:
        raise CliError(str(error)) from None
    if summary.nothing:
        raise CliError(summary.nothing)
    print(summary.report())
    return summary.exit_code
