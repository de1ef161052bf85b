"""``ndfield report PROJECT``: the annual glare report (HTML, PNG figures, CSV tables)."""

from __future__ import annotations

import argparse

from ndfield import exit_status
from ndfield.commands.common import Number, fisheye_px, output_folder


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "report",
        help="write the annual glare report of a project (index.html, figures, CSVs)",
        description=(
            "Write a report folder with index.html, PNG figures (DGP classes per view, "
            "annual DGP heatmaps, glare by view direction, falsecolor panoramas and fisheye "
            "views, captures against predictions, extrapolation flags) and CSV tables "
            "(DGP per hour and view; per view class shares, glare autonomy and an "
            "EN 17037-style rating for an occupancy schedule).  The glare table "
            "PROJECT/glare/dgp.csv is computed first when missing."
        ),
    )
    parser.add_argument("project", help="project folder")
    parser.add_argument("--out", type=output_folder, help="report folder (default PROJECT/report)")
    parser.add_argument(
        "--schedule",
        default="mon-fri 8-18",
        help="occupancy: 'DAYS START-END' in local time, e.g. 'mon-fri 8-18' (default), "
        "'all 7:30-19', 'mon,wed 9-12'",
    )
    parser.add_argument(
        "--time-zone",
        help="IANA zone of the schedule's clock (default: the zone of PROJECT/site.toml, "
        "else the UTC offset of the predicted times)",
    )
    parser.add_argument(
        "--hours",
        action="append",
        default=[],
        metavar="TIME[,TIME...]",
        help="hours for falsecolor figures, ISO 8601 (e.g. 2026-03-20T12:30); repeat the "
        "option or separate times with commas",
    )
    parser.add_argument(
        "--worst",
        type=Number(int, 0, 100),
        default=3,
        help="falsecolor figures of the N worst hours (3)",
    )
    parser.add_argument("--predictions", help="prediction store (default PROJECT/predictions)")
    parser.add_argument(
        "--captures", help="panorama folder of calibrated captures (default PROJECT/panoramas)"
    )
    parser.add_argument(
        "--views",
        type=Number(int, 1, 360),
        default=10,
        help="views if the glare table is computed (10)",
    )
    parser.add_argument(
        "--size", type=fisheye_px, default=256, help="fisheye side for DGP [px] (256)"
    )
    parser.add_argument(
        "--fisheye-px", type=fisheye_px, default=256, help="fisheye side in the figures [px] (256)"
    )
    parser.add_argument("--recompute", action="store_true", help="recompute PROJECT/glare/dgp.csv")
    parser.set_defaults(handler=run, lock="project")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ndfield.cli import CliError
    from ndfield.io.panorama_folder import PanoramaFolderError
    from ndfield.model.glare.dgp import GlareViewError
    from ndfield.model.glare.report import site_time_zone, write_report
    from ndfield.model.glare.summary import parse_schedule

    zone = args.time_zone or site_time_zone(Path(args.project))
    if args.time_zone:
        _check_time_zone(args.time_zone)
    try:
        schedule = parse_schedule(args.schedule, zone)
    except (ValueError, KeyError) as error:
        raise CliError(f"--schedule {args.schedule!r}: {error}") from None
    try:
        index = write_report(
            args.project,
            args.out,
            predictions=args.predictions,
            captures=args.captures,
            schedule=schedule,
            hours=[t for group in args.hours for t in group.split(",") if t.strip()],
            n_worst=args.worst,
            n_views=args.views,
            size_px=args.size,
            fisheye_px=args.fisheye_px,
            recompute=args.recompute,
        )
    except (FileNotFoundError, PanoramaFolderError, GlareViewError, ValueError) as error:
        raise CliError(str(error)) from None
    print(index)
    return exit_status.OK


def _check_time_zone(name: str) -> None:
    """Refuse an ``--time-zone`` that is not an IANA zone name."""
    from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

    from ndfield.cli import CliError

    try:
        ZoneInfo(name)
    except (ZoneInfoNotFoundError, ValueError):
        raise CliError(
            f"--time-zone {name!r}: not an IANA time zone (e.g. Europe/Zurich)"
        ) from None
