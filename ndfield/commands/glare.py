"""``ndfield glare PROJECT``: DGP of every predicted hour and view, written to a CSV."""

from __future__ import annotations

import argparse

from ndfield import exit_status
from ndfield.commands.common import Number, fisheye_px


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "glare",
        help="Daylight Glare Probability of every predicted hour and view direction",
        description=(
            "Cut horizontal fisheye views from every predicted panorama of a project "
            "(PROJECT/predictions, written by 'ndfield predict'), compute their Daylight "
            "Glare Probability (Wienold & Christoffersen 2006, as evalglare 3.06) and write "
            "PROJECT/glare/dgp.csv (hour, time, yaw_deg, dgp, ev_lux, glare_class, "
            "extrapolated)."
        ),
    )
    parser.add_argument("project", help="project folder")
    parser.add_argument(
        "--views",
        type=Number(int, 1, 360),
        default=10,
        help="horizontal views at equal yaw steps from north (10)",
    )
    parser.add_argument(
        "--size", type=fisheye_px, default=256, help="fisheye side [px] (256; larger is slower)"
    )
    parser.add_argument(
        "--predictions", help="prediction store folder (default PROJECT/predictions)"
    )
    parser.add_argument(
        "--chunk",
        type=Number(int, 1, 10000),
        default=16,
        help="hours evaluated per batch (bounds memory; 16)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run, lock="project")


def run(args: argparse.Namespace) -> int:
    from ndfield.cli import CliError
    from ndfield.model.glare.annual import glare_for_project
    from ndfield.model.glare.dgp import GlareViewError
    from ndfield.progress import should_show_progress

    bar = None
    if should_show_progress(args.quiet):
        from tqdm import tqdm

        bar = tqdm(desc="glare", unit="h", dynamic_ncols=True)

    def on_chunk(done: int, total: int) -> None:
        if bar is not None:
            bar.total = total
            bar.update(done - bar.n)

    try:
        table, path = glare_for_project(
            args.project,
            predictions=args.predictions,
            n_views=args.views,
            size_px=args.size,
            chunk=args.chunk,
            on_chunk=on_chunk,
        )
    except FileNotFoundError as error:
        raise CliError(str(error)) from None
    except GlareViewError as error:
        raise CliError(str(error)) from None
    finally:
        if bar is not None:
            bar.close()
    print(f"{path}: {table.n_hours} hours x {table.n_views} views")
    return exit_status.OK
