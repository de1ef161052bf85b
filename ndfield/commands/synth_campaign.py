"""``ndfield synth-campaign``: N different synthetic rooms and their campaign file."""

from __future__ import annotations

import argparse

from ndfield.commands.common import parse_panorama_size


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "synth-campaign",
        help="write N different synthetic rooms (projects with a month of panoramas) "
        "and OUT/campaign.toml",
        description=(
            "Write N synthetic rooms that differ in orientation, window size, room size "
            "and latitude, each a project with the calibrated panoramas of every daylight "
            "hour of a month (rendered by the synthetic site), and OUT/campaign.toml for "
            "'ndfield campaign'."
        ),
    )
    parser.add_argument("out", help="output folder")
    parser.add_argument("--rooms", type=int, required=True, help="number of rooms")
    parser.add_argument("--size", default="128x64", help="panorama size WxH (W = 2H)")
    parser.add_argument("--from", dest="start", default="2026-03-01", help="first day YYYY-MM-DD")
    parser.add_argument("--to", dest="end", default="2026-03-31", help="last day YYYY-MM-DD")
    parser.add_argument("--seed", type=int, default=0, help="seed of the room parameters")
    parser.add_argument("--epochs", type=int, help="epochs written to the campaign's defaults")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from datetime import date

    from ndfield.cli import CliError
    from ndfield.synthetic.campaign import write_synthetic_campaign

    width, _ = parse_panorama_size(args.size)
    if args.rooms < 1:
        raise CliError(f"--rooms must be at least 1, got {args.rooms}")
    if args.epochs is not None and args.epochs < 1:
        raise CliError(f"--epochs must be at least 1, got {args.epochs}")
    try:
        start, end = date.fromisoformat(args.start), date.fromisoformat(args.end)
    except ValueError as error:
        raise CliError(f"--from/--to: {error}") from None
    if end < start:
        raise CliError(f"--to {end} is before --from {start}")
    path = write_synthetic_campaign(
        args.out,
        args.rooms,
        width_px=width,
        start=start,
        end=end,
        year=start.year,
        seed=args.seed,
        epochs=args.epochs,
        say=print,
    )
    print(f"campaign file: {path}")
    return 0
