"""``ndfield synth-site``: render the physically based synthetic site for a period."""

from __future__ import annotations

import argparse

from ndfield import exit_status
from ndfield.commands.common import Number, output_folder, parse_panorama_size, year


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "synth-site",
        help="render true hourly luminance panoramas of a site's crude room (synthetic truth)",
        description=(
            "Render hourly luminance panoramas of the site's crude room (direct sun, Perez sky "
            "and ground through the windows, radiosity interreflection) for every daylight "
            "hour of a period, with the true sun patches and sky maps alongside, into a "
            "panorama folder with an index.csv."
        ),
    )
    parser.add_argument("out", type=output_folder, help="output folder")
    parser.add_argument("--site", required=True, help="site file (TOML), see docs/site.md")
    parser.add_argument("--from", dest="start", help="first day, YYYY-MM-DD (default: Jan 1)")
    parser.add_argument("--to", dest="end", help="last day, YYYY-MM-DD (default: Dec 31)")
    parser.add_argument("--year", type=year, default=2026, help="calendar year of the hours")
    parser.add_argument("--size", default="128x64", help="panorama size WxH (W = 2H)")
    parser.add_argument(
        "--supersample", type=Number(int, 1, 16), default=3, help="rays per pixel per axis"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from datetime import date

    from tqdm import tqdm

    from ndfield.cli import CliError
    from ndfield.model.inputs.hours import site_daylight_hours
    from ndfield.model.inputs.room import RoomModelError
    from ndfield.model.inputs.site import SiteError, read_site
    from ndfield.model.inputs.weather import WeatherFormatError
    from ndfield.progress import should_show_progress
    from ndfield.synthetic.year import render_site_hours

    width, _ = parse_panorama_size(args.size)
    try:
        start = date.fromisoformat(args.start) if args.start else date(args.year, 1, 1)
        end = date.fromisoformat(args.end) if args.end else date(args.year, 12, 31)
    except ValueError as error:
        raise CliError(f"--from/--to: {error}") from None
    try:
        site = read_site(args.site)
        room = site.room()
        weather = site.weather(year=args.year)
    except (SiteError, RoomModelError, WeatherFormatError, OSError) as error:
        raise CliError(str(error)) from None
    if site.camera_position_m is None:
        raise CliError(f"{args.site}: [camera] position is needed to render the panoramas")
    hours = site_daylight_hours(site, weather, start=start, end=end)
    if len(hours) == 0:
        raise CliError(f"no daylight hours between {start} and {end} (polar night?)")
    bar = tqdm(
        total=len(hours), unit="h", desc="synth-site", disable=not should_show_progress(args.quiet)
    )

    def advance(done: int, total: int) -> None:
        bar.update(done - bar.n)

    try:
        index = render_site_hours(
            room,
            site.camera_position_m,
            hours,
            args.out,
            width=width,
            supersample=args.supersample,
            on_chunk=advance,
        )
    except ValueError as error:
        raise CliError(str(error)) from None
    finally:
        bar.close()
    print(f"{len(hours)} hours rendered; index: {index}")
    return exit_status.OK
