"""``ndfield synth-card OUT``: write a synthetic camera card (brackets with EXIF, and truth)."""

from __future__ import annotations

import argparse
import re
from datetime import datetime, timedelta

from ndfield import exit_status
from ndfield.commands.common import Number, f_number, output_folder, seed

_DURATION = re.compile(
    r"^(?:(?P<h>\d+(?:\.\d+)?)h)?(?:(?P<m>\d+(?:\.\d+)?)m)?(?:(?P<s>\d+(?:\.\d+)?)s)?$"
)


def parse_duration(text: str) -> timedelta:
    """Parse ``1h``, ``30m``, ``90s``, ``1h30m`` or a number of seconds into a timedelta.

    >>> parse_duration("1h30m")
    datetime.timedelta(seconds=5400)
    """
    value = text.strip().lower()
    try:
        return timedelta(seconds=float(value))
    except ValueError:
        pass
    match = _DURATION.match(value)
    if not value or match is None or not any(match.groupdict().values()):
        raise argparse.ArgumentTypeError(f"not a duration: {text!r} (use e.g. 1h, 30m, 90s)")
    parts = {k: float(v) for k, v in match.groupdict().items() if v}
    return timedelta(
        hours=parts.get("h", 0.0), minutes=parts.get("m", 0.0), seconds=parts.get("s", 0.0)
    )


def _parse_start(text: str) -> datetime:
    try:
        moment = datetime.fromisoformat(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"not an ISO date and time: {text!r}") from error
    if moment.tzinfo is not None:
        raise argparse.ArgumentTypeError(
            f"{text!r}: a camera clock has no time zone; give local time without an offset"
        )
    return moment


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "synth-card",
        help="write a synthetic camera card of bracketed fisheye captures, with truth",
        description=(
            "Write a DCIM-like card (DCIM/100NDCAM/IMG_0001.JPG ..., or DNG with --raw) of "
            "bracketed 180° fisheye captures of a synthetic daylit room, with real EXIF, and "
            "the truth (scene radiance, camera response, manifest) under OUT/truth/. Default "
            "bracket: 7 exposures 1/8000 s ... 1/2 s in 2-EV steps at f/11, ISO 100."
        ),
    )
    parser.add_argument("out", type=output_folder, help="card folder to create")
    parser.add_argument(
        "--brackets", type=Number(int, 1, 1000), default=3, help="number of brackets (default 3)"
    )
    parser.add_argument(
        "--start",
        type=_parse_start,
        default=datetime(2026, 3, 1, 8, 0),
        help="camera clock at the first frame, local time (default 2026-03-01T08:00)",
    )
    parser.add_argument(
        "--every",
        type=parse_duration,
        default=timedelta(hours=1),
        help="interval between brackets, e.g. 1h, 30m, 90s (default 1h)",
    )
    parser.add_argument("--raw", action="store_true", help="write DNG raw files instead of JPEG")
    parser.add_argument(
        "--raw-plus-jpeg", action="store_true", help="with --raw, write a JPEG beside each DNG"
    )
    parser.add_argument(
        "--handheld", action="store_true", help="shift the scene by up to 2 px between frames"
    )
    parser.add_argument(
        "--size",
        type=Number(int, 8, 4096, "px", even=True),
        default=128,
        help="fisheye width and height [px] (default 128)",
    )
    parser.add_argument("--seed", type=seed, default=0, help="random seed (default 0)")
    parser.add_argument("--f-number", type=f_number, default=11.0, help="aperture (default 11)")
    parser.add_argument(
        "--iso", type=Number(float, 1.0, 1_000_000.0), default=100.0, help="ISO speed (default 100)"
    )
    parser.add_argument(
        "--exposure-jitter",
        type=Number(float, 0.0, 2.0),
        default=0.0,
        help="random per-frame exposure error, standard deviation in ln units (default 0)",
    )
    parser.add_argument(
        "--quality", type=Number(int, 1, 100), default=98, help="JPEG quality 1-100 (default 98)"
    )
    parser.add_argument(
        "--no-noise", action="store_true", help="noise-free frames (no shot or read noise)"
    )
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from ndfield.cli import CliError
    from ndfield.synthetic.card import write_card

    if args.raw_plus_jpeg and not args.raw:
        raise CliError("--raw-plus-jpeg needs --raw")
    try:
        manifest = write_card(
            args.out,
            brackets=args.brackets,
            start=args.start,
            every=args.every,
            raw=args.raw,
            raw_plus_jpeg=args.raw_plus_jpeg,
            handheld=args.handheld,
            size_px=args.size,
            seed=args.seed,
            f_number=args.f_number,
            iso=args.iso,
            exposure_jitter=args.exposure_jitter,
            noise=not args.no_noise,
            jpeg_quality=args.quality,
        )
    except (ValueError, OSError) as error:
        raise CliError(f"{args.out}: {error}") from error
    files = manifest.all_files()
    print(
        f"{args.out}: {len(manifest.brackets)} brackets, {len(files)} files "
        f"({args.size}x{args.size} px); truth in {manifest.path}"
    )
    return exit_status.OK
