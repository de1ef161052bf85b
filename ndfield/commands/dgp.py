"""``ndfield dgp IMAGE``: Daylight Glare Probability of a fisheye or a panorama.

A fisheye needs a ``VIEW=`` header with ``-vta`` (angular) or ``-vth``
(hemispherical) and equal ``-vh``/``-vv`` on a square picture, as evalglare
does.  A panorama (``NDFIELD_PROJECTION=equirect`` or a 2:1 picture) is
evaluated on ``--views`` horizontal angular fisheyes of ``--size`` px.
"""

from __future__ import annotations

import argparse
import json
import shlex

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
            if factor <= 0:
                raise ValueError
            return {"threshold_factor": factor}
        fixed = float(value)
        if fixed <= 0:
            raise ValueError
        return {"threshold_cdm2": fixed}
    except ValueError:
        raise CliError(
            f"--threshold {text!r}: expected a luminance in cd/m² (e.g. 2000) or a factor "
            "of the average luminance (e.g. 5x)"
        ) from None


def parse_view(view: str) -> dict:
    """Type, angles and vectors of a Radiance view string (``-vta -vh 180 ...``)."""
    words = shlex.split(view)
    out = {"type": None, "vh": None, "vv": None, "vd": (0.0, 1.0, 0.0), "vu": (0.0, 0.0, 1.0)}
    out.update({"vs": 0.0, "vl": 0.0})
    i = 0
    while i < len(words):
        w = words[i]
        if w.startswith("-vt") and len(w) == 4:
            out["type"] = w[3]
        elif w in ("-vh", "-vv", "-vs", "-vl") and i + 1 < len(words):
            out[w[1:]] = float(words[i + 1])
            i += 1
        elif w in ("-vd", "-vu", "-vp") and i + 3 < len(words):
            out[w[1:]] = tuple(float(x) for x in words[i + 1 : i + 4])
            i += 3
        i += 1
    return out


def _view_up_in_frame(vd, vu):
    import numpy as np

    vdir = np.asarray(vd, float)
    vdir = vdir / np.linalg.norm(vdir)
    up = np.asarray(vu, float)
    up = up / np.linalg.norm(up)
    hvec = np.cross(vdir, up)
    if np.linalg.norm(hvec) < 1e-9:
        raise ValueError("view up is parallel to the view direction")
    hvec /= np.linalg.norm(hvec)
    vvec = np.cross(hvec, vdir)
    return np.array([up @ hvec, up @ vvec, up @ vdir])


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ndfield.cli import CliError
    from ndfield.io import ExrFormatError, HdrFormatError, read_image
    from ndfield.model.glare.dgp import (
        GlareViewError,
        default_view_yaws_deg,
        dgp_batch_wienold2006,
        dgp_panoramas,
        fisheye_geometry_radiance,
    )
    from ndfield.units import luminance_cdm2

    try:
        rgb, meta = read_image(args.image)
    except (OSError, HdrFormatError, ExrFormatError) as error:
        raise CliError(f"{args.image}: {error}") from None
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
            if args.views < 1 or args.size < 8:
                raise CliError("--views must be >= 1 and --size >= 8")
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
            view = parse_view(meta.view)
            if view["type"] not in ("a", "h"):
                raise CliError(
                    f"{args.image}: view type -vt{view['type']} is not supported "
                    "(angular -vta or hemispherical -vth fisheyes)"
                )
            if view["vh"] is None or view["vv"] is None or view["vh"] != view["vv"]:
                raise CliError(f"{args.image}: fisheye needs equal -vh and -vv, got {meta.view!r}")
            if view["vs"] or view["vl"]:
                raise CliError(f"{args.image}: shifted views (-vs/-vl) are not supported")
            if height != width:
                raise CliError(f"{args.image}: fisheye must be square, is {width}x{height}")
            try:
                geo = fisheye_geometry_radiance(width, view["type"], view["vh"])
                vup = _view_up_in_frame(view["vd"], view["vu"])
            except ValueError as error:
                raise CliError(f"{args.image}: {error}") from None
            if not np.allclose(vup, geo.vup):
                import dataclasses

                geo = dataclasses.replace(geo, vup=vup)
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
    return 0
