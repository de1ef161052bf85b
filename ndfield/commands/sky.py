"""``ndfield sky``: one Perez all-weather sky map for a site and a time."""

from __future__ import annotations

import argparse

from ndfield import exit_status
from ndfield.commands.common import (
    dhi_wm2,
    dni_wm2,
    hour_irradiance,
    parse_local_time,
    parse_panorama_size,
    picture_file,
)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "sky",
        help="write one Perez (1993) all-weather sky map (equirectangular .hdr/.exr)",
        description=(
            "Write the Perez, Seals & Michalsky (1993) sky luminance map of one hour at a "
            "site as an equirectangular panorama (grey radiance, luminance = 179 x value): "
            "the sky above the horizon, the ground (global horizontal illuminance x "
            "ground reflectance / pi) below, and the sun as a 0.533 deg disc. DNI and DHI "
            "default to the site's weather-file record whose hour contains --time."
        ),
    )
    parser.add_argument("--site", required=True, help="site file (TOML, see docs/site.md)")
    parser.add_argument(
        "--time",
        required=True,
        help="ISO 8601 time, e.g. 2026-03-20T12:00:00-05:00 (without an offset, the "
        "site's time zone is used)",
    )
    parser.add_argument("--dni", type=dni_wm2, help="direct-normal irradiance [W/m2]")
    parser.add_argument("--dhi", type=dhi_wm2, help="diffuse-horizontal irradiance [W/m2]")
    parser.add_argument("--size", default="128x64", help="WIDTHxHEIGHT, width = 2 x height")
    parser.add_argument(
        "--sun",
        choices=("disc", "none"),
        default="disc",
        help="draw the sun as an energy-conserving disc (default) or leave it out",
    )
    parser.add_argument(
        "--normalisation",
        choices=("exact", "gendaylit"),
        default="exact",
        help="scale the sky to the exact diffuse illuminance (default) or as gendaylit does",
    )
    parser.add_argument(
        "--out", type=picture_file, required=True, help="output picture (.hdr or .exr)"
    )
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from ndfield.cli import CliError
    from ndfield.io import ImageMeta, write_image
    from ndfield.model.inputs.hours import sky_hour
    from ndfield.model.inputs.site import SiteError, read_site
    from ndfield.units import radiance_from_luminance

    width, height = parse_panorama_size(args.size)
    try:
        site = read_site(args.site)
    except SiteError as error:
        raise CliError(str(error)) from None
    time = parse_local_time(args.time, site.localize)
    dni, dhi, source = hour_irradiance(args, site, time)
    sky = sky_hour(
        site,
        time,
        dni,
        dhi,
        (width, height),
        normalisation=args.normalisation,
        sun_in_map=args.sun == "disc",
    )
    header = sky.header(dni, dhi, source)
    meta = ImageMeta(primaries="radiance", capdate=time, extra=header)
    lum, sun, params = sky.lum_cdm2, sky.sun, sky.params
    try:
        written = write_image(args.out, radiance_from_luminance(lum), meta)
    except OSError as error:
        raise CliError(f"{args.out}: cannot write: {error.strerror}") from None
    print(
        f"{written}: {width}x{height} sky, sun {sun.altitude_deg[0]:.2f}/"
        f"{sun.azimuth_deg[0]:.2f} deg, DNI {dni:g} DHI {dhi:g} W/m2 ({source}), "
        f"epsilon {params.epsilon[0]:.3f} delta {params.delta[0]:.3f}"
    )
    return exit_status.OK
