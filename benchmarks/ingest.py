"""Benchmark ``ndfield ingest`` against decoding alone (the floor).

A whole ingest (read + hash + EXIF + decode + merge + write .hdr/.exr/.png +
catalog) is timed on synthetic DNG and JPEG cards, side by side with decoding
the same files alone: rawpy/LibRaw ``postprocess`` with the same linear
parameters for DNG, Pillow for JPEG.  The target is a RAW ingest within 1.5x
of LibRaw's decode time.

Run from the repository root::

    python -m benchmarks.ingest            # 2048 px fisheye, 2 brackets of 7
    python -m benchmarks.ingest --quick    # 1024 px, 1 bracket
"""

from __future__ import annotations

import argparse
import io
import shutil
import tempfile
from pathlib import Path

from benchmarks.report import machine_line, markdown_table, update_section


def _decode_dng(paths: list[Path]) -> None:
    import rawpy

    for path in paths:
        with rawpy.imread(io.BytesIO(path.read_bytes())) as raw:
            raw.postprocess(
                gamma=(1, 1), no_auto_bright=True, output_bps=16, use_camera_wb=False,
                use_auto_wb=False, user_wb=[1.0, 1.0, 1.0, 1.0],
                output_color=rawpy.ColorSpace.sRGB, user_flip=0,
                highlight_mode=rawpy.HighlightMode.Clip, adjust_maximum_thr=0.0,
            )  # fmt: skip


def _decode_dng_threads(paths: list[Path]) -> None:
    """The same decode, with the thread pool ``ingest`` decodes a bracket with."""
    import os
    from concurrent.futures import ThreadPoolExecutor

    workers = max(1, min(len(paths), os.cpu_count() or 1, 4))
    with ThreadPoolExecutor(max_workers=workers) as pool:
        list(pool.map(lambda p: _decode_dng([p]), paths))


def _decode_ndfield(paths: list[Path]) -> None:
    from ndfield.capture.decode import load_frame

    for path in paths:
        load_frame(path, raw_dtype="uint16")


def _interleaved_medians(actions: dict[str, object], repeats: int) -> dict[str, float]:
    """Median time of each action [s], the repeats interleaved (A, B, C, A, B, C, ...)."""
    import statistics
    import time

    times: dict[str, list[float]] = {name: [] for name in actions}
    for _ in range(max(1, repeats)):
        for name, action in actions.items():
            start = time.perf_counter()
            action()
            times[name].append(time.perf_counter() - start)
    return {name: statistics.median(values) for name, values in times.items()}


def _decode_jpeg(paths: list[Path]) -> None:
    import numpy as np
    from PIL import Image

    for path in paths:
        with Image.open(io.BytesIO(path.read_bytes())) as image:
            np.asarray(image.convert("RGB"))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small sizes")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)

    from ndfield.capture.debevec1997 import CameraResponse
    from ndfield.capture.ingest import ingest
    from ndfield.capture.synthetic_card import write_card

    size_px, brackets = (1024, 1) if args.quick else (2048, 2)
    rows = []
    work = Path(tempfile.mkdtemp(prefix="ndfield-bench-ingest-"))
    try:
        for raw in (True, False):
            card = work / ("dng" if raw else "jpeg")
            manifest = write_card(card, brackets=brackets, size_px=size_px, raw=raw, seed=1)
            files = [f for b in manifest.brackets for f in b.files]
            response = None
            if not raw:  # recover once, so the timing is the per-card steady state
                ingest(card, work / "warm", quiet=True)
                response = next((work / "warm" / "responses").glob("*.rsp"))
                CameraResponse.load(response)
            counter = iter(range(10**6))

            def run_ingest(c=card, r=response, counter=counter):
                project = work / f"p{next(counter)}"
                summary = ingest(c, project, response_path=r, quiet=True)
                if not summary.ok:
                    raise RuntimeError(summary.report())

            actions = {
                "decode": lambda f=files, d=(_decode_dng if raw else _decode_jpeg): d(f),
                "ingest": run_ingest,
            }
            if raw:
                actions["threads"] = lambda f=files: _decode_dng_threads(f)
                actions["ndfield"] = lambda f=files: _decode_ndfield(f)
            t = _interleaved_medians(actions, args.repeats)
            mpix = len(files) * size_px * size_px / 1e6
            rows.append(
                [
                    "DNG (LibRaw linear)" if raw else "JPEG (Pillow)",
                    f"{len(files)} x {size_px}x{size_px}",
                    f"{t['decode']:.3f}",
                    f"{t['threads']:.3f}" if raw else "",
                    f"{t['ndfield']:.3f}" if raw else "",
                    f"{t['ingest']:.3f}",
                    f"{t['ingest'] / t['decode']:.2f}",
                    f"{t['ingest'] / t['threads']:.2f}" if raw else "",
                    f"{mpix / t['ingest']:.1f}",
                ]
            )
    finally:
        shutil.rmtree(work, ignore_errors=True)
    table = markdown_table(
        ["input", "frames", "decode only [s]", "decode, ingest's threads [s]",
         "ndfield decode [s]", "whole ingest [s]", "ingest / decode",
         "ingest / threaded decode", "ingest [MP/s]"],
        rows,
    )  # fmt: skip
    command = "python -m benchmarks.ingest" + (" --quick" if args.quick else "")
    markdown = "\n\n".join(
        [
            "## Ingest: whole card vs decoding alone",
            machine_line(),
            f"Reproduce: `{command}`.  Median of {args.repeats} runs, interleaved "
            "(decode, ingest, ... in turn, so a change in machine load hits all alike), "
            "on the same files.  'decode only': LibRaw (rawpy) or Pillow decoding every "
            "file one after another; 'decode, ingest's threads': the same LibRaw decode "
            "in the thread pool ingest decodes a bracket with (up to 4 threads), the "
            "fair floor for 'ingest / threaded decode'; 'ndfield decode': "
            "`load_frame` as ingest calls it (16-bit, saturation mask), serially.  The "
            "whole ingest reads, hashes, parses EXIF, decodes, merges and writes .hdr, "
            ".exr, the overflow PNG and the catalog.  JPEG ingests use a stored camera "
            "response (recovery runs once per camera body).  Target: RAW ingest within "
            "1.5x of LibRaw's decode.",
            table,
        ]
    )
    update_section("ingest", markdown)
    print(markdown)


if __name__ == "__main__":
    main()
