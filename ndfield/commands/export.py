"""``ndfield export PROJECT``: predicted hours as Radiance pictures (panoramas, fisheye views)."""

from __future__ import annotations

import argparse

from ndfield import exit_status
from ndfield.commands.common import Number, fisheye_px, output_folder, pitch_deg, yaw_deg


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "export",
        help="write predicted hours as Radiance .hdr (or .exr) panoramas and fisheye views",
        description=(
            "Write chosen hours of a prediction store (PROJECT/predictions) as "
            "run-length encoded Radiance pictures: the equirectangular panorama and, with "
            "--view-yaw, 180-degree angular fisheye views (VIEW= -vta) that evalglare, "
            "pcomb and falsecolor read.  Files are named by local time."
        ),
    )
    parser.add_argument("project", help="project folder")
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument(
        "--time", nargs="+", help="local times of hours, e.g. 2026-06-21T12:30 (to the minute)"
    )
    which.add_argument(
        "--index", nargs="+", type=Number(int, 0), help="positions in the store's index.csv"
    )
    which.add_argument("--all", action="store_true", help="every hour of the store")
    parser.add_argument("--out", type=output_folder, help="output folder (default PROJECT/export)")
    parser.add_argument(
        "--predictions", help="prediction store folder (default PROJECT/predictions)"
    )
    parser.add_argument("--format", choices=("hdr", "exr"), default="hdr", help="file format")
    parser.add_argument(
        "--view-yaw", nargs="*", type=yaw_deg, default=[], help="fisheye view azimuths [deg E of N]"
    )
    parser.add_argument("--view-pitch", type=pitch_deg, default=0.0, help="view elevation [deg]")
    parser.add_argument("--size", type=fisheye_px, default=512, help="fisheye side [px] (512)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run, lock="project")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ndfield.cli import CliError
    from ndfield.model.glare.export import ExportError, export_hours, hours_at
    from ndfield.model.learn.predict import PredictionStore
    from ndfield.progress import should_show_progress

    project = Path(args.project)
    try:
        store = PredictionStore(
            Path(args.predictions) if args.predictions else project / "predictions"
        )
        if args.all:
            hours = list(range(len(store)))
        elif args.index is not None:
            hours = args.index
        else:
            hours = hours_at(store, args.time)
        bar = None
        if should_show_progress(args.quiet) and len(hours) > 1:
            from tqdm import tqdm

            bar = tqdm(total=len(hours), desc="export", unit="h", dynamic_ncols=True)
        try:
            written = export_hours(
                store,
                Path(args.out) if args.out else project / "export",
                hours,
                file_format=args.format,
                view_yaws_deg=args.view_yaw,
                view_pitch_deg=args.view_pitch,
                size_px=args.size,
                on_hour=None if bar is None else (lambda done: bar.update(done - bar.n)),
            )
        finally:
            if bar is not None:
                bar.close()
    except (ExportError, FileNotFoundError, OSError, ValueError) as error:
        raise CliError(str(error)) from None
    print(f"{len(written)} pictures of {len(hours)} hours written to {written[0].parent}")
    return exit_status.OK
