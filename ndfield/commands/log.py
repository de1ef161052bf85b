"""``ndfield log PROJECT``: record meter readings before and after each bracket."""

from __future__ import annotations

import argparse

from ndfield import exit_status
from ndfield.commands.common import Number, positive_int, timeout_s


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "log",
        help="record meter readings before/after each bracket into the project catalog",
        description=(
            "Read the illuminance meter (Ev at the lens [lux]) and the luminance meter "
            "(grey card [cd/m²]) before and after each bracket while you shoot, and "
            "store every reading in PROJECT/catalog.sqlite as it arrives.  Press Enter "
            "before and after each bracket (text typed first becomes a note; q stops), "
            "or use --interval.  --import-csv adds readings typed in by hand."
        ),
    )
    parser.add_argument("project", help="project folder (holds catalog.sqlite)")
    parser.add_argument("--illuminance", metavar="PORT", help="serial port of the lux meter")
    parser.add_argument("--luminance", metavar="PORT", help="serial port of the luminance meter")
    parser.add_argument(
        "--kinds",
        default="t10a,ls100",
        metavar="ILL,LUM",
        help="drivers of the illuminance and luminance meters (default t10a,ls100)",
    )
    parser.add_argument(
        "--import-csv",
        metavar="FILE",
        help="import readings typed by hand: time (ISO 8601 with offset), kind "
        "(ev_lux|grey_cdm2), value, phase (before|after), note",
    )
    parser.add_argument("--simulate", action="store_true", help="log from simulated meters (demo)")
    parser.add_argument(
        "--interval",
        type=Number(float, 0.0, 86_400.0, "s", lo_open=True),
        metavar="S",
        help="read every S seconds",
    )
    parser.add_argument("--count", type=positive_int, help="stop after N brackets (or N rounds)")
    parser.add_argument("--timeout", type=timeout_s, default=2.0, help="meter reply timeout [s]")
    parser.set_defaults(handler=run, lock="project")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ndfield.capture.meter_log import MeterCsvError, import_readings_csv, log_readings
    from ndfield.capture.meters import METER_DRIVERS, MeterError
    from ndfield.cli import CliError
    from ndfield.synthetic.meter_sim import simulate

    project = Path(args.project)
    if not project.is_dir():
        raise CliError(f"project folder {project} does not exist")
    kinds = [k.strip().lower() for k in args.kinds.split(",")]
    if len(kinds) != 2 or any(k not in METER_DRIVERS for k in kinds):
        known = ", ".join(sorted(METER_DRIVERS))
        raise CliError(f"--kinds must name two drivers (ILL,LUM) among {known}: {args.kinds!r}")

    if args.import_csv:
        try:
            added, skipped = import_readings_csv(project, args.import_csv)
        except MeterCsvError as error:
            raise CliError(str(error)) from error
        print(f"{args.import_csv}: {added} readings imported, {skipped} already present")
        if not (args.illuminance or args.luminance or args.simulate):
            return exit_status.OK

    sims = []
    illuminance, luminance = args.illuminance, args.luminance
    opts: dict[str, dict[str, float]] = {k: {"timeout_s": args.timeout} for k in kinds}
    if args.simulate:
        try:
            for kind in kinds:
                sims.append(simulate(kind))
        except ValueError as error:
            for sim in sims:
                sim.stop()
            raise CliError(str(error)) from error
        illuminance, luminance = sims[0].port, sims[1].port
        print(f"simulated {kinds[0]} on {illuminance}, {kinds[1]} on {luminance}")
        opts[kinds[0]].update({"settle_s": 0.0} if kinds[0] == "t10a" else {})
    if illuminance is None and luminance is None:
        raise CliError("give --illuminance PORT and/or --luminance PORT (or --simulate)")
    try:
        records = log_readings(
            project,
            illuminance,
            luminance,
            illuminance_kind=kinds[0],
            luminance_kind=kinds[1],
            interval_s=args.interval,
            count=args.count,
            meter_opts=opts,
        )
    except (MeterError, ValueError) as error:
        raise CliError(str(error)) from error
    finally:
        for sim in sims:
            sim.stop()
    failed = sum(1 for r in records if not r.ok)
    print(f"{len(records)} readings stored in {project / 'catalog.sqlite'} ({failed} not valid)")
    return exit_status.OK
