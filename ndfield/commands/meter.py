"""``ndfield meter``: read one meter reading, or serve a simulated meter for a demo."""

from __future__ import annotations

import argparse
import json

from ndfield import exit_status
from ndfield.commands.common import Number, meter_value, timeout_s


def register(subparsers: argparse._SubParsersAction) -> None:
    from ndfield.capture.meters import METER_DRIVERS

    kinds = sorted(METER_DRIVERS)
    parser = subparsers.add_parser(
        "meter",
        help="read an illuminance/luminance meter on a serial port (or a simulated one)",
        description=(
            "Talk to a meter on a serial port: 'read' prints one reading [lux] or "
            "[cd/m²]; 'simulate' serves a simulated meter on a pseudo-terminal."
        ),
    )
    actions = parser.add_subparsers(dest="meter_action", metavar="ACTION", required=True)

    read = actions.add_parser(
        "read",
        help="print one reading",
        description="Print one reading of the meter on PORT (value, unit, UTC time, status).",
    )
    read.add_argument("--port", help="serial device, e.g. /dev/ttyUSB0 or COM3")
    read.add_argument("--kind", required=True, choices=kinds, help="meter driver")
    read.add_argument(
        "--simulate", action="store_true", help="read a simulated meter instead of PORT"
    )
    read.add_argument("--value", type=meter_value, help="reading of the simulated meter")
    read.add_argument("--timeout", type=timeout_s, default=2.0, help="reply timeout [s]")
    read.add_argument("--retries", type=Number(int, 1, 100), default=3, help="tries per command")
    read.add_argument("--json", action="store_true", help="print a JSON object")
    read.set_defaults(handler=run_read)

    sim = actions.add_parser(
        "simulate",
        help="serve a simulated meter on a pseudo-terminal",
        description="Serve a simulated meter; prints its port path and serves until Ctrl-C.",
    )
    sim.add_argument("--kind", required=True, choices=kinds, help="meter to simulate")
    sim.add_argument("--value", type=meter_value, help="reading served [lux] or [cd/m²]")
    sim.add_argument(
        "--seconds",
        type=Number(float, 0.0, 604_800.0, "s", lo_open=True),
        help="stop after this many seconds",
    )
    sim.set_defaults(handler=run_simulate)


def run_read(args: argparse.Namespace) -> int:
    from ndfield.capture.meters import MeterError, open_meter
    from ndfield.cli import CliError
    from ndfield.synthetic.meter_sim import simulate

    if not args.simulate and not args.port:
        raise CliError("give --port PORT (or --simulate)")
    sim = simulate(args.kind, args.value) if args.simulate else None
    port = sim.port if sim is not None else args.port
    opts: dict[str, float] = {"timeout_s": args.timeout, "retries": args.retries}
    if sim is not None and args.kind == "t10a":
        opts["settle_s"] = 0.0
    try:
        with open_meter(args.kind, port, **opts) as meter:
            reading = meter.read()
    except (MeterError, ValueError) as error:
        raise CliError(str(error)) from error
    finally:
        if sim is not None:
            sim.stop()
    if args.json:
        print(
            json.dumps(
                {
                    "kind": reading.quantity,
                    "meter": reading.meter,
                    "port": port,
                    "value": reading.value,
                    "unit": reading.unit,
                    "time": reading.time.isoformat(),
                    "status": reading.status,
                    "message": reading.message,
                }
            )
        )
    elif reading.value is not None:
        extra = f" ({reading.message})" if reading.message else ""
        print(
            f"{reading.time.isoformat(timespec='seconds')} {reading.quantity} "
            f"{reading.value:g} {reading.unit} {reading.status}{extra}"
        )
    else:
        print(
            f"{reading.time.isoformat(timespec='seconds')} {reading.quantity} no value: "
            f"{reading.status} ({reading.message})"
        )
    return exit_status.OK if reading.ok else exit_status.FAILED


def run_simulate(args: argparse.Namespace) -> int:
    from ndfield.synthetic.meter_sim import main

    argv = ["--kind", args.kind]
    if args.value is not None:
        argv += ["--value", str(args.value)]
    if args.seconds is not None:
        argv += ["--seconds", str(args.seconds)]
    return main(argv)
