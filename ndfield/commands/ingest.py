"""``ndfield ingest CARD``: merge every bracket of a camera card into HDR captures."""

from __future__ import annotations

import argparse
import math

from ndfield.commands.common import f_number, output_folder, radiance_view_option


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "ingest",
        help="merge the exposure brackets of a camera card into HDR captures",
        description=(
            "Walk a camera card (read-only), group its shots into exposure brackets, merge "
            "each into PROJECT/captures/<local time>.hdr and .exr plus an overflow mask, "
            "and record everything in PROJECT/catalog.sqlite.  Re-running is idempotent; "
            "an interrupted run is completed by the next one.  Exit status 3 if some file "
            "or bracket had a problem (everything valid is still ingested), 1 if nothing "
            "could be ingested."
        ),
    )
    parser.add_argument("card", help="card folder (or a copy of it); only read")
    parser.add_argument(
        "--out",
        type=output_folder,
        default="ndfield-project",
        help="project folder (default: %(default)s)",
    )
    parser.add_argument(
        "--response",
        metavar="FILE",
        help="camera response .rsp for JPEG/TIFF (default: the stored curve of the camera "
        "body in PROJECT/responses/, else recovered from its first bracket)",
    )
    parser.add_argument(
        "--tz", default=None, help="IANA time zone of the site, e.g. Europe/Zurich (camera "
        "clocks have none; default: the --site file's time_zone; one of the two is needed)",
    )  # fmt: skip
    parser.add_argument(
        "--site", metavar="FILE", default=None, help="site file (TOML) giving the time zone"
    )
    parser.add_argument(
        "--clock-offset",
        type=_finite_seconds,
        default=0.0,
        metavar="SECONDS",
        help="seconds to add to the camera clock to get true local time [s]",
    )
    parser.add_argument(
        "--f-number",
        type=f_number,
        default=None,
        help="set-up f-number for shots whose EXIF has none (manual lens)",
    )
    parser.add_argument(
        "--nominal-times",
        action="store_true",
        help="use shutter times as recorded (default: map nominal 1/3-stop labels such as "
        "1/125 s to their exact 2^(k/3) s values)",
    )
    parser.add_argument(
        "--bracket-gap",
        "--max-gap",
        dest="bracket_gap",
        type=_positive_seconds,
        default=None,
        metavar="SECONDS",
        help="largest pause between the end of one frame and the start of the next in "
        "one bracket [s] (default 60: hand-shot brackets pause up to half a minute)",
    )
    parser.add_argument(
        "--view",
        type=radiance_view_option,
        default=None,
        help="Radiance VIEW of the captures (default: '-vta -vh 180 -vv 180')",
    )
    parser.add_argument(
        "--align", action="store_true", help="align frames before merging (handheld brackets)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run, lock="out", lock_creates=True)


def _finite_seconds(text: str) -> float:
    """A finite number of seconds, for argparse [s]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r}: give a finite number of seconds")
    return value


def _positive_seconds(text: str) -> float:
    """A finite, positive number of seconds, for argparse [s]."""
    value = _finite_seconds(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r}: give a positive number of seconds")
    return value


def _time_zone(args: argparse.Namespace) -> str:
    """``--tz``, else the ``--site`` file's time zone; never a guess."""
    from ndfield.cli import CliError

    if args.tz is not None:
        return args.tz
    if args.site:
        from ndfield.model.inputs.site import SiteError, read_site

        try:
            return read_site(args.site).time_zone
        except (OSError, SiteError) as error:
            raise CliError(f"{args.site}: {error}") from None
    raise CliError(
        "camera clocks carry no time zone: give the site's with --tz (an IANA name such as "
        "Europe/Zurich) or a --site file with a time_zone; nothing was ingested"
    )


def run(args: argparse.Namespace) -> int:
    import sys

    from ndfield.capture.brackets import DEFAULT_MAX_GAP_S
    from ndfield.capture.ingest import DEFAULT_VIEW, IngestError, ingest
    from ndfield.cli import CliError

    tz = _time_zone(args)
    try:
        summary = ingest(
            args.card,
            args.out,
            response_path=args.response,
            tz=tz,
            clock_offset_s=args.clock_offset,
            quiet=args.quiet,
            exact_times=not args.nominal_times,
            f_number=args.f_number,
            max_gap_s=DEFAULT_MAX_GAP_S if args.bracket_gap is None else args.bracket_gap,
            view=args.view or DEFAULT_VIEW,
            align=args.align,
        )
    except IngestError as error:
        raise CliError(str(error)) from None
    print(summary.report(), file=sys.stdout)
    return summary.exit_code
