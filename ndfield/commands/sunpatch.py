"""``ndfield sunpatch``: one direct-sun-only panorama of a site's crude room model."""

from __future__ import annotations

import argparse

from ndfield import exit_status
from ndfield.commands.common import (
    Number,
    dhi_wm2,
    dni_wm2,
    edn_lux,
    hour_irradiance,
    parse_local_time,
    parse_panorama_size,
    picture_file,
)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "sunpatch",
        help="write one sun patch (direct sun only, as rtrace -ab 0) of the site's room",
        description=(
            "Write the sun patch of one hour: the luminance panorama seen from the site's "
            "camera position in its crude room model ([room], docs/room-model.md) lit by the "
            "direct sun alone (Lambertian surfaces, glazing transmittance, the 0.533 deg sun "
            "disc where seen through a window), as an equirectangular picture (grey radiance, "
            "luminance = 179 x value). The direct-normal illuminance comes from --edn, or "
            "from DNI and DHI (--dni/--dhi, else the site's weather record whose hour "
            "contains --time) through the Perez (1990) direct luminous efficacy, as the sky "
            "maps of 'ndfield sky' use."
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
    parser.add_argument(
        "--edn", type=edn_lux, help="direct-normal illuminance [lux] (instead of DNI/DHI)"
    )
    parser.add_argument("--size", default="128x64", help="WIDTHxHEIGHT, width = 2 x height")
    parser.add_argument(
        "--supersample",
        type=Number(int, 1, 16),
        default=2,
        help="k: trace k x k rays per pixel for anti-aliased shadow edges (default 2)",
    )
    parser.add_argument(
        "--out", type=picture_file, required=True, help="output picture (.hdr or .exr)"
    )
    parser.set_defaults(handler=run)


def _direct_normal_lux(args: argparse.Namespace, site, time, sun) -> tuple[float, str]:  # noqa: ANN001
    """E_dn [lux] and a note on where it came from."""
    from ndfield.cli import CliError
    from ndfield.model.inputs.sky_perez1993 import direct_normal_lux_perez1990

    if args.edn is not None:
        if args.dni is not None or args.dhi is not None:
            raise CliError("give either --edn or --dni/--dhi, not both")
        return float(args.edn), "command line (--edn)"
    dni, dhi, source = hour_irradiance(args, site, time, "give --dni and --dhi or --edn")
    edn = direct_normal_lux_perez1990(
        [dni], [dhi], sun.altitude_deg, sun.azimuth_deg, sun.day_of_year
    )
    return float(edn[0]), f"DNI {dni:g} DHI {dhi:g} W/m2 ({source})"


def run(args: argparse.Namespace) -> int:
    from ndfield.cli import CliError
    from ndfield.io import ImageMeta, write_image
    from ndfield.model.inputs.room import RoomModelError
    from ndfield.model.inputs.site import SiteError, read_site
    from ndfield.model.inputs.sunpatch import SunPatchRenderer
    from ndfield.units import radiance_from_luminance

    width, height = parse_panorama_size(args.size)
    try:
        site = read_site(args.site)
        room = site.room()
    except (SiteError, RoomModelError) as error:
        raise CliError(str(error)) from None
    if site.camera_position_m is None:
        raise CliError(f"{site.source}: key 'camera.position': missing (room coordinates, m)")
    time = parse_local_time(args.time, site.localize)
    sun = site.sun_position([time])
    edn_lux, source = _direct_normal_lux(args, site, time, sun)
    try:
        renderer = SunPatchRenderer(
            room, site.camera_position_m, width, height, supersample=args.supersample
        )
    except ValueError as error:
        raise CliError(f"{site.source}: {error}") from None
    alt, az = float(sun.altitude_deg[0]), float(sun.azimuth_deg[0])
    lum = renderer.render(alt, az, edn_lux)
    meta = ImageMeta(
        primaries="radiance",
        capdate=time,
        extra={
            "NDFIELD_PROJECTION": "equirect",
            "NDFIELD_KIND": "sunpatch",
            "NDFIELD_SUN_ALTITUDE_DEG": f"{alt:.4f}",
            "NDFIELD_SUN_AZIMUTH_DEG": f"{az:.4f}",
            "NDFIELD_DIRECT_NORMAL_LUX": f"{edn_lux:.6g}",
            "NDFIELD_DIRECT_SOURCE": source.replace(" ", "_"),
            "NDFIELD_SUPERSAMPLE": str(args.supersample),
            "NDFIELD_CAMERA_ROOM_M": ",".join(f"{v:g}" for v in site.camera_position_m),
        },
    )
    try:
        written = write_image(args.out, radiance_from_luminance(lum), meta)
    except OSError as error:
        raise CliError(f"{args.out}: cannot write: {error.strerror}") from None
    lit = int((lum > 0).sum())
    print(
        f"{written}: {width}x{height} sun patch, sun {alt:.2f}/{az:.2f} deg, "
        f"E_dn {edn_lux:.6g} lux from {source}, {lit} lit pixels, max {float(lum.max()):.4g} cd/m2"
    )
    return exit_status.OK
