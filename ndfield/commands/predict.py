"""``ndfield predict``: every daylight hour of the year (or a period) from a trained model."""

from __future__ import annotations

import argparse

from ndfield import exit_status
from ndfield.commands.common import Number, output_folder, year


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "predict",
        help="predict luminance panoramas for every daylight hour of the weather year",
        description=(
            "Predict the luminance panorama of every daylight hour of the site's weather "
            "file (or --from/--to) into a chunked prediction store (see docs/formats.md), "
            "with an extrapolation flag and distance per hour."
        ),
    )
    parser.add_argument("project", help="project folder")
    parser.add_argument("--site", required=True, help="site file (TOML)")
    parser.add_argument("--model", help="model file (default PROJECT/model.ndmodel)")
    period = parser.add_mutually_exclusive_group()
    period.add_argument("--year", action="store_true", help="the whole weather year (default)")
    period.add_argument("--from", dest="start", help="first day YYYY-MM-DD")
    parser.add_argument("--to", dest="end", help="last day YYYY-MM-DD")
    parser.add_argument(
        "--weather-year",
        type=year,
        default=None,
        help="calendar year given to the weather records (default: the file's)",
    )
    parser.add_argument(
        "--out", type=output_folder, help="prediction folder (default PROJECT/predictions)"
    )
    parser.add_argument(
        "--chunk", type=Number(int, 1, 100_000), default=256, help="hours per chunk file"
    )
    parser.add_argument("--device", help="torch device (default: cuda if present, else cpu)")
    parser.add_argument(
        "--precision",
        choices=("float32", "bfloat16"),
        default="float32",
        help="network arithmetic: bfloat16 is 2-3x faster on CPUs with AMX/AVX-512 BF16 "
        "and on recent GPUs, at the accuracy cost given in docs/benchmarks.md "
        "(default float32)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run, lock="project")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from tqdm import tqdm

    from ndfield.cli import CliError
    from ndfield.commands.common import parse_date_range
    from ndfield.model.inputs.room import RoomModelError
    from ndfield.model.inputs.site import SiteError, read_site
    from ndfield.model.inputs.weather import WeatherFormatError
    from ndfield.model.learn.model_file import ModelFileError, TrainedModel
    from ndfield.model.learn.workflow import predict_site
    from ndfield.progress import should_show_progress

    project = Path(args.project)
    start, end = parse_date_range(args)
    bar = tqdm(unit="h", desc="predict", disable=not should_show_progress(args.quiet))

    def on_chunk(done: int, total: int) -> None:
        bar.total = total
        bar.update(done - bar.n)

    try:
        model = TrainedModel.load(Path(args.model) if args.model else project / "model.ndmodel")
        site = read_site(args.site)
        weather = site.weather(year=args.weather_year)
        out = Path(args.out) if args.out else project / "predictions"
        store = predict_site(
            model,
            site,
            out,
            start=start,
            end=end,
            weather=weather,
            chunk_hours=args.chunk,
            device=args.device,
            on_chunk=on_chunk,
            precision=args.precision,
        )
    except (
        ModelFileError,
        SiteError,
        RoomModelError,
        WeatherFormatError,
        OSError,
        ValueError,
    ) as error:
        raise CliError(str(error)) from None
    finally:
        bar.close()
    flagged = int(store.extrapolated.sum())
    print(
        f"{len(store)} hours predicted into {out}; {flagged} flagged as extrapolated "
        f"({100 * flagged / max(len(store), 1):.0f} %)"
    )
    return exit_status.OK
