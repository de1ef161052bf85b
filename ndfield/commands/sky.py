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
    from ndfield.model.inputs.site import SiteError, read_site
    from ndfield.model.inputs.sky_perez1993 import (
        sky_maps_perez1993,
        sky_parameters_perez1993,
        sun_disc_perez1993,
    )
    from ndfield.units import radiance_from_luminance

    width, height = parse_panorama_size(args.size)
    try:
        site = read_site(args.site)
    except SiteError as error:
        raise CliError(str(error)) from None
    time = parse_local_time(args.time, site.localize)
    dni, dhi, source = hour_irradiance(args, site, time)

    sun = site.sun_position([time])
    params = sky_parameters_perez1993(
        [dni],
        [dhi],
        sun.altitude_deg,
        sun.azimuth_deg,
        sun.day_of_year,
        ground_reflectance=site.ground_reflectance,
        normalisation=args.normalisation,
    )
    disc = sun_disc_perez1993(params, sun_altitude_deg=sun.altitude_deg)
    lum = sky_maps_perez1993(
        params, width, height, sun="disc" if args.sun == "disc" else "analytic"
    )[0]
    meta = ImageMeta(
        primaries="radiance",
        capdate=time,
        extra={
            "NDFIELD_PROJECTION": "equirect",
            "NDFIELD_SKY_MODEL": "perez1993",
            "NDFIELD_SKY_NORMALISATION": args.normalisation,
            "NDFIELD_DNI_WM2": f"{dni:g}",
            "NDFIELD_DHI_WM2": f"{dhi:g}",
            "NDFIELD_WEATHER": source.replace(" ", "_"),
            "NDFIELD_SUN_ALTITUDE_DEG": f"{sun.altitude_deg[0]:.4f}",
            "NDFIELD_SUN_AZIMUTH_DEG": f"{sun.azimuth_deg[0]:.4f}",
            "NDFIELD_SUN_LUMINANCE_CDM2": f"{disc.lum_cdm2[0]:.6g}",
            "NDFIELD_SUN_IN_MAP": "disc" if args.sun == "disc" else "none",
            "NDFIELD_SKY_EPSILON": f"{params.epsilon[0]:.4f}",
            "NDFIELD_SKY_DELTA": f"{params.delta[0]:.4f}",
            "NDFIELD_DIFFUSE_HORIZONTAL_LUX": f"{params.diffuse_horizontal_lux[0]:.6g}",
            "NDFIELD_GLOBAL_HORIZONTAL_LUX": f"{params.global_horizontal_lux[0]:.6g}",
            "NDFIELD_GROUND_REFLECTANCE": f"{site.ground_reflectance:g}",
        },
    )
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
