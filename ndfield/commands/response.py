"""``ndfield response BRACKET_OR_CARD --out camera.rsp``: recover and store a camera response.

The folder (one bracket, or a whole card) is walked recursively; JPEG and
8-bit TIFF frames are grouped into brackets by their EXIF (same body, lens,
aperture and ISO, consecutive capture times, distinct exposures); the bracket
with the most frames (then the widest exposure range) of the chosen camera body
is decoded and its response recovered with Debevec & Malik (1997).  The curve
is written atomically as a ``.rsp`` JSON file that ``ndfield ingest --response``
reuses for every later bracket of that body.  Raw files need no curve and are
skipped.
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

    import numpy as np

    from ndfield.capture.brackets import group_brackets
    from ndfield.capture.debevec1997 import response_debevec1997
    from ndfield.capture.decode import DecodeError, load_frame
    from ndfield.capture.exif import ExifError, file_kind, read_shot
    from ndfield.cli import CliError

    source = Path(args.source)
    if not source.is_dir():
        raise CliError(f"{source}: not a folder")
    files = sorted(p for p in source.rglob("*") if p.is_file() and not p.name.startswith("."))
    eight_bit = [p for p in files if file_kind(p) in ("jpeg", "tiff")]
    skipped_raw = sum(1 for p in files if file_kind(p) == "raw")
    if not eight_bit:
        extra = f" ({skipped_raw} raw files are linear and need no curve)" if skipped_raw else ""
        raise CliError(f"{source}: no JPEG or TIFF frames found{extra}")
    shots = []
    for path in eight_bit:
        try:
            shot = read_shot(path, exact_times=not args.nominal_times, f_number=args.f_number)
            shots.append(shot)
        except ExifError as error:
            shots.append(error)
    brackets, problems = group_brackets(shots)
    for problem in problems:
        print(f"skipped {problem}")
    if args.camera:
        brackets = [b for b in brackets if b.camera_body == args.camera]
    bodies = sorted({b.camera_body for b in brackets})
    if not brackets:
        wanted = f" of camera {args.camera}" if args.camera else ""
        raise CliError(f"{source}: no usable bracket{wanted} found")
    if len(bodies) > 1:
        raise CliError(
            f"{source}: brackets of several camera bodies ({', '.join(bodies)}); "
            "choose one with --camera"
        )

    def rank(bracket):
        exposures = bracket.relative_exposures
        return (len(bracket.shots), max(exposures) / min(exposures))

    best = max(brackets, key=rank)
    frames = []
    for shot in best.shots:
        try:
            frame = load_frame(shot.path, shot)
        except DecodeError as error:
            raise CliError(str(error)) from None
        if frame.linear or frame.pixels.dtype != np.uint8:
            raise CliError(f"{shot.path}: not an 8-bit frame; a response needs 8-bit data")
        frames.append(frame.pixels)
    sizes = {f.shape for f in frames}
    if len(sizes) > 1:
        raise CliError(f"{source}: frames of bracket {best.bracket_id} differ in size {sizes}")
    exposures = best.relative_exposures
    camera = " ".join(
        p for p in (best.shots[0].make, best.shots[0].model, best.shots[0].body_serial) if p
    )
    try:
        response = response_debevec1997(
            frames,
            exposures,
            samples=args.samples,
            smoothness=args.smoothness,
            camera=camera or best.camera_body,
        )
    except ValueError as error:
        raise CliError(f"bracket {best.bracket_id}: {error}") from None
    response.provenance["camera_body"] = best.camera_body
    response.provenance["bracket_id"] = best.bracket_id
    response.provenance["files"] = [str(s.path) for s in best.shots]
    out = response.save(args.out)
    print(
        f"{out}: response of {camera or best.camera_body} from {len(frames)} frames "
        f"({', '.join(Path(s.path).name for s in best.shots)}), "
        f"exposure range {max(exposures) / min(exposures):.0f}:1"
    )
    if len(brackets) > 1:
        print(f"  ({len(brackets)} brackets found; used the one with most frames)")
    return 0
