"""``ndfield response BRACKET_OR_CARD --out camera.rsp``: recover and store a camera response.

The folder (one bracket, or a whole card) is walked recursively; JPEG and
8-bit TIFF frames are grouped into brackets by their EXIF (same body, lens,
aperture and ISO, consecutive capture times, distinct exposures); the bracket
with the most frames (then the widest exposure range) of the chosen camera body
is decoded and its response recovered with Debevec & Malik (1997), leaving out
frames that disagree with their neighbours
(:func:`ndfield.capture.response.recover_card_response`).  The curve is written
atomically as a ``.rsp`` JSON file that ``ndfield ingest --response`` reuses for
every later bracket of that body.  Raw files need no curve and are skipped.
"""

from __future__ import annotations

import argparse

from ndfield.commands.common import Number, f_number, output_file


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "response",
        help="recover a camera response curve (Debevec 1997) from a bracket and store it",
        description=(
            "Recover the inverse response g(z) of each colour channel (Debevec & Malik 1997, "
            "doi:10.1145/258734.258884) from a bracket of 8-bit JPEG/TIFF frames in a folder "
            "or card, and write it as a .rsp JSON file for later ingests."
        ),
    )
    parser.add_argument("source", help="folder holding a bracket, or a whole card (recursive)")
    parser.add_argument("--out", type=output_file, required=True, help="output .rsp file")
    parser.add_argument(
        "--camera",
        help="camera body key (make_model_serial) when the folder holds several bodies",
    )
    parser.add_argument(
        "--samples",
        type=Number(int, 10, 1_000_000),
        default=5000,
        help="pixels sampled per channel (default 5000)",
    )
    parser.add_argument(
        "--smoothness",
        type=Number(float, 0.0, 1e6),
        default=20.0,
        help="smoothness weight lambda (default 20)",
    )
    parser.add_argument(
        "--f-number",
        type=f_number,
        help="f-number for frames whose EXIF has none (manual lens) [-]",
    )
    parser.add_argument(
        "--nominal-times",
        action="store_true",
        help="use the exposure times as recorded instead of exact 1/3-stop values",
    )
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ndfield.capture.response import ResponseError, recover_card_response
    from ndfield.cli import CliError

    try:
        made = recover_card_response(
            args.source,
            camera=args.camera,
            samples=args.samples,
            smoothness=args.smoothness,
            f_number=args.f_number,
            exact_times=not args.nominal_times,
        )
    except ResponseError as error:
        raise CliError(str(error)) from None
    for problem in made.problems:
        print(f"skipped {problem}")
    for index, reason in sorted(made.check.dropped.items()):
        print(f"left out {made.bracket.shots[index].path}: {reason}")
    out = made.response.save(args.out)
    print(
        f"{out}: response of {made.camera} from {len(made.frames_used)} frames "
        f"({', '.join(Path(p).name for p in made.frames_used)}), "
        f"exposure range {made.exposure_range:.0f}:1"
    )
    if made.brackets_found > 1:
        print(f"  ({made.brackets_found} brackets found; used the one with most frames)")
    return 0
