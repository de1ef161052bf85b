"""``ndfield dgp IMAGE``: Daylight Glare Probability of a fisheye or a panorama.

A fisheye needs a ``VIEW=`` header with ``-vta`` (angular) or ``-vth``
(hemispherical) and equal ``-vh``/``-vv`` on a square picture, as evalglare
does.  A panorama (``NDFIELD_PROJECTION=equirect`` or a 2:1 picture) is
evaluated on ``--views`` horizontal angular fisheyes of ``--size`` px.
"""

from __future__ import annotations

import argparse
import json
import math

from ndfield import exit_status
from ndfield.commands.common import Number, fisheye_px, pitch_deg, yaw_deg


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "dgp",
        help="Daylight Glare Probability (as evalglare) of a fisheye or panorama image",
        description=(
            "Daylight Glare Probability (Wienold & Christoffersen 2006, computed as "
            "evalglare 3.06 does) of a fisheye picture (VIEW= -vta or -vth header) or of "
            "fisheye views cut from an equirectangular panorama."
        ),
    )
    parser.add_argument("image", help=".hdr or .exr fisheye or panorama")
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument(
        "--threshold",
        default="2000",
        help=(
            "glare-source threshold: a luminance in cd/m² (default 2000), or 'Nx' for N "
            "times the view's average luminance (evalglare -b N with N <= 100)"
        ),
    )
    parser.add_argument(
        "--search-radius",
        type=Number(float, 0.0, 3.1416, "rad", lo_open=True),
        default=0.2,
        help="evalglare's -r [rad] (default 0.2)",
    )
    parser.add_argument("--no-peaks", action="store_true", help="no peak extraction (evalglare -x)")
    parser.add_argument(
        "--low-light", action="store_true", help="low-light correction (evalglare -C l+)"
    )
    parser.add_argument(
        "--views",
        type=Number(int, 1, 360),
        default=10,
        help="panoramas: number of horizontal views (10)",
    )
    parser.add_argument(
        "--yaw0", type=yaw_deg, default=0.0, help="panoramas: yaw of the first view [deg E of N]"
    )
    parser.add_argument(
        "--pitch", type=pitch_deg, default=0.0, help="panoramas: view elevation [deg] (0)"
    )
    parser.add_argument(
        "--size", type=fisheye_px, default=512, help="panoramas: fisheye side [px] (512)"
    )
    parser.set_defaults(handler=run)


def _parse_threshold(text: str) -> dict:
    from ndfield.cli import CliError

    value = text.strip().lower()
    try:
        if value.endswith("x"):
            factor = float(value[:-1])
            if not (math.isfinite(factor) and 0 < factor <= 100):
                raise ValueError
            return {"threshold_factor": factor}
        fixed = float(value)
        if not (math.isfinite(fixed) and 0 < fixed <= 1e9):
            raise ValueError
        return {"threshold_cdm2": fixed}
    except ValueError:
        raise CliError(
            f"--threshold {text!r}: expected a luminance in cd/m² (0 to 1e9, e.g. 2000) or "
            "a factor of the average luminance (0 to 100, e.g. 5x)"
        ) from None


def run(args: argparse.Namespace) -> int:
    from ndfield.cli import CliError
    from ndfield.io import ExrFormatError, HdrFormatError, read_image
    from ndfield.model.glare.dgp import GlareViewError, default_view_yaws_deg, dgp_batch_wienold2006
    from ndfield.model.glare.panorama_dgp import dgp_panoramas
    from ndfield.model.glare.picture_view import fisheye_geometry_of_view
    from ndfield.units import luminance_cdm2

    try:
        rgb, meta = read_image(args.image)
    except (HdrFormatError, ExrFormatError) as error:
        raise CliError(str(error)) from None
    lum = luminance_cdm2(rgb, "radiance" if meta.primaries == "radiance" else "srgb")
    options = _parse_threshold(args.threshold)
    options.update(
        search_radius_rad=args.search_radius,
        peak_extraction=not args.no_peaks,
        low_light=args.low_light,
    )
    height, width = lum.shape
    is_pano = meta.extra.get("NDFIELD_PROJECTION", "").lower() == "equirect" or (
        meta.view is None and width == 2 * height
    )
    records = []
    try:
        if is_pano:
            if width != 2 * height:
                raise CliError(f"{args.image}: equirect panorama must be 2:1, is {width}x{height}")
            yaws = default_view_yaws_deg(args.views, args.yaw0)
            batch = dgp_panoramas(
                lum, yaws, args.pitch, args.size, hour_labels=[args.image], **options
            )
            for v, yaw in enumerate(yaws):
                rec = batch.result(v).as_dict()
                rec.update(view=v, yaw_deg=float(yaw), pitch_deg=args.pitch, size_px=args.size)
                records.append(rec)
        else:
            if not meta.view:
                raise CliError(
                    f"{args.image}: no VIEW= line in the header (a fisheye needs one, e.g. "
                    "'-vta -vh 180 -vv 180'), and it is not a 2:1 panorama"
                )
            geo = fisheye_geometry_of_view(meta.view, width, height, args.image)
            batch = dgp_batch_wienold2006(lum[None], geo, labels=[args.image], **options)
            rec = batch.result(0).as_dict()
            rec.update(view=meta.view, size_px=width)
            records.append(rec)
    except GlareViewError as error:
        raise CliError(str(error)) from None

    if args.json:
        print(json.dumps({"image": args.image, "views": records}))
    else:
        for rec in records:
            where = f"yaw {rec['yaw_deg']:g}" if is_pano else "fisheye"
            print(
                f"{args.image} [{where}]: DGP {rec['dgp']:.4f} ({rec['glare_class']}), "
                f"Ev {rec['ev_lux']:.1f} lux, {len(rec['sources'])} glare sources"
            )
    return exit_status.OK
