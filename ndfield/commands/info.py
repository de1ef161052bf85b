"""``ndfield info IMAGE``: size, metadata and luminance statistics of an HDR image."""

from __future__ import annotations

import argparse
import json

from ndfield import exit_status


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "info",
        help="print size, header metadata and luminance statistics of .hdr/.exr images",
        description="Print size, header metadata and luminance statistics [cd/m²] of images.",
    )
    parser.add_argument("images", nargs="+", help=".hdr or .exr files")
    parser.add_argument("--json", action="store_true", help="print one JSON object per image")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    import sys

    import numpy as np

    from ndfield.cli import CliError, describe_error
    from ndfield.io import ExrFormatError, HdrFormatError, read_image
    from ndfield.units import luminance_cdm2

    failed = 0
    for path in args.images:
        try:
            rgb, meta = read_image(path)
        except (OSError, HdrFormatError, ExrFormatError) as error:
            print(f"ndfield info: {describe_error(error)}", file=sys.stderr)
            failed += 1
            continue
        lum = luminance_cdm2(rgb, "radiance" if meta.primaries == "radiance" else "srgb")
        record = {
            "path": path,
            "width": int(rgb.shape[1]),
            "height": int(rgb.shape[0]),
            "primaries": meta.primaries,
            "view": meta.view,
            "capdate": meta.capdate.isoformat() if meta.capdate else None,
            "lum_min_cdm2": float(lum.min()),
            "lum_median_cdm2": float(np.median(lum)),
            "lum_max_cdm2": float(lum.max()),
            "extra": meta.extra,
        }
        if args.json:
            print(json.dumps(record))
        else:
            print(f"{path}: {record['width']}x{record['height']} {meta.primaries}")
            for key in ("view", "capdate", "lum_min_cdm2", "lum_median_cdm2", "lum_max_cdm2"):
                print(f"  {key}: {record[key]}")
            for key, value in meta.extra.items():
                print(f"  {key}: {value}")
    if failed and failed == len(args.images):
        raise CliError(f"none of the {failed} images could be read")
    return exit_status.PROBLEMS if failed else exit_status.OK
