"""``ndfield plan``: which month to capture, the short alternatives and the hourly schedule."""

from __future__ import annotations

import argparse

from ndfield import exit_status
from ndfield.commands.common import Number, png_file, year


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "plan",
        help="plan the captures: best month, 9-/12-day alternatives, hourly schedule",
        description=(
            "Rank the months by the share of the year's sun-path area their sun positions "
            "sweep (astral), and print the hourly capture schedule between sunrise and "
            "sunset for each day of the best month and of the 9-day (Mar 19-21, Jun 20-22, "
            "Dec 20-22) and 12-day (+ Sep 22-24) alternatives, with the expected number of "
            "captures.  Give a site file or --lat, --lon and --tz."
        ),
    )
    parser.add_argument("--site", help="site file (site.toml)")
    parser.add_argument(
        "--lat", type=Number(float, -90.0, 90.0, "deg"), help="latitude [deg], north positive"
    )
    parser.add_argument(
        "--lon", type=Number(float, -180.0, 180.0, "deg"), help="longitude [deg], EAST positive"
    )
    parser.add_argument("--tz", help="IANA time zone, e.g. America/Los_Angeles")
    parser.add_argument("--year", type=year, help="year of the captures (default: this year)")
    parser.add_argument(
        "--month", type=Number(int, 1, 12), help="schedule this month (1-12) instead of the best"
    )
    parser.add_argument("--png", type=png_file, help="write a sun-path figure to this PNG")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from ndfield.cli import CliError
    from ndfield.model.plan import format_plan, plan_captures, plot_sun_path

    if args.site:
        from ndfield.model.inputs.site import SiteError, read_site

        try:
            site = read_site(args.site)
        except (SiteError, OSError) as error:
            raise CliError(str(error)) from None
        lat, lon, tz = site.latitude_deg, site.longitude_deg, site.time_zone
    else:
        if args.lat is None or args.lon is None or args.tz is None:
            raise CliError("give --site site.toml, or all of --lat, --lon and --tz")
        lat, lon, tz = args.lat, args.lon, args.tz
    try:
        plan = plan_captures(lat, lon, tz, args.year, month=args.month)
    except (ValueError, KeyError) as error:
        raise CliError(f"cannot plan for ({lat}, {lon}, {tz!r}): {error}") from None
    print(format_plan(plan), end="")
    if args.png:
        print(f"sun path: {plot_sun_path(plan, args.png)}")
    return exit_status.OK
