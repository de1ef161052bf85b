"""``ndfield demo``: run the whole pipeline on the embedded default site."""

from __future__ import annotations

import argparse

from ndfield import exit_status
from ndfield.commands.common import output_folder


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "demo",
        help="run the whole pipeline on the embedded default site (synthetic campaign)",
        description=(
            "Shoot a synthetic month in the embedded south-facing office with the synthetic "
            "camera and meters, then ingest, calibrate, train, predict the year, evaluate "
            "glare, write the report and compare the predictions with the synthetic truth."
        ),
    )
    parser.add_argument(
        "--out",
        type=output_folder,
        default="ndfield-demo",
        help="output folder (default ./ndfield-demo)",
    )
    parser.add_argument("--budget", default="4m", help="training time budget (e.g. 4m, 10m)")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ndfield.cli import CliError
    from ndfield.synthetic.demo import DemoError, DemoSettings, run_demo

    try:
        summary = run_demo(args.out, DemoSettings(train_budget=args.budget))
    except DemoError as error:
        raise CliError(str(error)) from None
    print("\n[demo] predictions against the synthetic truth on held-out hours:")
    for key in ("hours_compared", "log10_mse", "log10_rer", "dgp_r2", "dgp_mse"):
        if key in summary:
            value = summary[key]
            print(f"  {key}: {value:.4g}" if isinstance(value, float) else f"  {key}: {value}")
    report = Path(args.out) / "project" / "report" / "index.html"
    print(f"[demo] report: {report.resolve()}")
    return exit_status.OK
