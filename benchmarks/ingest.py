"""Benchmark ``ndfield ingest`` against decoding alone (the floor).

A whole ingest (read + hash + EXIF + decode + merge + write .hdr/.exr/.png +
catalog) is timed on synthetic DNG and JPEG cards, side by side with decoding
the same files alone: rawpy/LibRaw ``postprocess`` with the same linear
parameters for DNG, serially and one frame per core, and Pillow for JPEG.
The target is a RAW ingest within 1.5x of LibRaw's serial decode time.  A card
of several brackets shows the pipelining (bracket k+1 decodes while bracket k
merges and writes); a one-bracket card is the worst case (nothing to overlap).

Also measured: the share of each stage (run one after another on one bracket,
wall clock and CPU time), and the size and write time of the lossless OpenEXR
compressions on a merged capture.

Run from the repository root::

    python -m benchmarks.ingest            # 2048 px fisheye: 1 and 6 brackets of 7
    python -m benchmarks.ingest --quick    # 1024 px: 1 and 4 brackets of 7
    python -m benchmarks.ingest --large    # also 24 MP: 1 and 3 brackets of 7
"""

from __future__ import annotations

import argparse
import hashlib
import io
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from benchmarks.report import machine_line, markdown_table, update_section

_LINEAR = {
    "gamma": (1, 1),
    "no_auto_bright": True,
    "output_bps": 16,
    "use_camera_wb": False,
    "use_auto_wb": False,
    "user_wb": [1.0, 1.0, 1.0, 1.0],
    "user_flip": 0,
    "adjust_maximum_thr": 0.0,
}


def _decode_dng(paths: list[Path]) -> None:
    import rawpy

    for path in paths:
        with rawpy.imread(io.BytesIO(path.read_bytes())) as raw:
            raw.postprocess(
                output_color=rawpy.ColorSpace.sRGB, highlight_mode=rawpy.HighlightMode.Clip,
                **_LINEAR,
            )  # fmt: skip


def _decode_dng_threads(paths: list[Path]) -> None:
    """The same decode, one frame per core (up to 4) at a time."""
    from concurrent.futures import ThreadPoolExecutor

    workers = max(1, min(len(paths), os.cpu_count() or 1, 4))
    with ThreadPoolExecutor(max_workers=workers) as pool:
        list(pool.map(lambda p: _decode_dng([p]), paths))


def _decode_ndfield(paths: list[Path]) -> None:
    from ndfield.capture.decode import load_frame

    for path in paths:
        load_frame(path, raw_dtype="uint16")


def _decode_jpeg(paths: list[Path]) -> None:
    import numpy as np
    from PIL import Image

    for path in paths:
        with Image.open(io.BytesIO(path.read_bytes())) as image:
            np.asarray(image.convert("RGB"))


def _openmp() -> str:
    import rawpy

    return "yes" if rawpy.flags and rawpy.flags.get("OPENMP") else "no"


def _timed(action: Callable[[], Any]) -> tuple[float, float, Any]:
    """(wall [s], CPU time of the whole process, all threads [s], result)."""
    wall, cpu = time.perf_counter(), time.process_time()
    result = action()
    return time.perf_counter() - wall, time.process_time() - cpu, result


def _interleaved(actions: dict[str, Callable[[], Any]], repeats: int) -> dict[str, tuple]:
    """Median (wall, CPU) of each action [s], repeats interleaved (A, B, C, A, B, C, ...)."""
    walls: dict[str, list[float]] = {name: [] for name in actions}
    cpus: dict[str, list[float]] = {name: [] for name in actions}
    for _ in range(max(1, repeats)):
        for name, action in actions.items():
            wall, cpu, _ = _timed(action)
            walls[name].append(wall)
            cpus[name].append(cpu)
    return {n: (statistics.median(walls[n]), statistics.median(cpus[n])) for n in actions}


def _peak_rss_gb(card: Path, project: Path, response: Path | None) -> float:
    """Peak resident memory of one ingest of ``card`` in a process of its own [GB]."""
    code = (
        "import sys; from pathlib import Path; from ndfield.capture.ingest import ingest; "
        "r = sys.argv[3] or None; "
        "s = ingest(Path(sys.argv[1]), Path(sys.argv[2]), response_path=r, quiet=True, "
        "tz='UTC'); "
        "sys.exit(0 if s.ok else 1)"
    )
    child = subprocess.Popen(
        [sys.executable, "-c", code, str(card), str(project), str(response or "")]
    )
    _, status, usage = os.wait4(child.pid, 0)  # the child's own resource usage
    child.returncode = os.waitstatus_to_exitcode(status)  # reaped: Popen must not wait
    if child.returncode:
        raise RuntimeError(f"ingest of {card} failed in its own process")
    shutil.rmtree(project, ignore_errors=True)
    return usage.ru_maxrss / 2**20  # kB on Linux


def _speed_rows(work: Path, cards: list[tuple[bool, int, int]], repeats: int) -> list[list[str]]:
    """One row per card (raw?, brackets, frame size [px]): decode alone vs the whole ingest."""
    from ndfield.capture.debevec1997 import CameraResponse
    from ndfield.capture.ingest import ingest
    from ndfield.synthetic.card import write_card

    rows = []
    for raw, brackets, size_px in cards:
        card = work / f"{'dng' if raw else 'jpeg'}{brackets}-{size_px}"
        manifest = write_card(card, brackets=brackets, size_px=size_px, raw=raw, seed=1)
        files = [f for b in manifest.brackets for f in b.files]
        response = None
        if not raw:  # recover once, so the timing is the per-card steady state
            ingest(card, work / "warm", quiet=True, tz="UTC")
            response = next((work / "warm" / "responses").glob("*.rsp"))
            CameraResponse.load(response)
        counter = iter(range(10**6))

        def run_ingest(c=card, r=response, counter=counter):
            project = work / f"p{next(counter)}"
            summary = ingest(c, project, response_path=r, quiet=True, tz="UTC")
            if not summary.ok:
                raise RuntimeError(summary.report())
            shutil.rmtree(project)

        actions: dict[str, Callable[[], Any]] = {
            "decode": lambda f=files, d=(_decode_dng if raw else _decode_jpeg): d(f),
            "ingest": run_ingest,
        }
        if raw:
            actions["threads"] = lambda f=files: _decode_dng_threads(f)
            actions["ndfield"] = lambda f=files: _decode_ndfield(f)
        t = _interleaved(actions, repeats)
        rss = _peak_rss_gb(card, work / "rss", response)
        mpix = len(files) * size_px * size_px / 1e6
        (dec, dec_cpu), (ing, ing_cpu) = t["decode"], t["ingest"]
        rows.append(
            [
                "DNG (LibRaw linear)" if raw else "JPEG (Pillow)",
                f"{brackets} x {len(files) // brackets} x {size_px}x{size_px}",
                f"{dec:.3f}",
                f"{t['threads'][0]:.3f}" if raw else "",
                f"{t['ndfield'][0]:.3f}" if raw else "",
                f"{ing:.3f}",
                f"**{ing / dec:.2f}**" if raw else f"{ing / dec:.2f}",
                f"{ing / t['threads'][0]:.2f}" if raw else "",
                f"{ing_cpu / dec_cpu:.2f}",
                f"{mpix / ing:.1f}",
                f"{rss:.2f}",
            ]
        )
        shutil.rmtree(card)
    return rows


class _OneBracket:
    """The stages of one DNG bracket, each a method timed on its own.

    The stages hand their results on (shots, frames, merge result, radiance) through
    the instance, as the ingest does; ``radiance`` is prepared before the file writes
    and not timed.
    """

    def __init__(self, work: Path, size_px: int) -> None:
        import ndfield.capture.ingest as ingest_mod
        from ndfield.synthetic.card import write_card

        self.ingest = ingest_mod
        self.work = work
        self.card = work / "stages"
        manifest = write_card(self.card, brackets=1, size_px=size_px, raw=True, seed=2)
        self.files = list(manifest.brackets[0].files)
        self.out = work / "stage-out"
        self.out.mkdir()
        self.done = work / "stages-done"
        ingest_mod.ingest(self.card, self.done, quiet=True, tz="UTC")
        self.runs = 0
        self.state: dict[str, Any] = {}

    def read(self) -> None:
        from ndfield.capture.exif import read_shot

        self.state["shots"] = [read_shot(p) for p in self.files]

    def decode(self) -> None:
        from ndfield.capture.decode import load_frame

        self.state["frames"] = [load_frame(p, s, raw_dtype="uint16") for p, s in
                                zip(self.files, self.state["shots"], strict=True)]  # fmt: skip

    def measure(self) -> None:
        import numpy as np

        from ndfield.capture.exposure_ratio import measure_exposures

        exposures = np.asarray([s.relative_exposure for s in self.state["shots"]])
        order = np.argsort(exposures)
        frames = [self.state["frames"][i].pixels for i in order]
        measure_exposures(frames, exposures[order], low=8 * 0.002, high=0.9 * 0.98)

    def merge(self) -> None:
        from ndfield.capture.merge import merge_bracket

        exposures = [s.relative_exposure for s in self.state["shots"]]
        self.state["result"] = merge_bracket([f.pixels for f in self.state["frames"]], exposures)

    def radiance(self) -> None:
        import numpy as np

        rad = self.state["result"].radiance * np.float32(self.ingest.nominal_scale(None, True))
        self.state["rad"] = np.ascontiguousarray(rad, dtype=np.float32)

    def hdr(self) -> None:  # as the ingest: the file's hash from the bytes written
        from ndfield.io import ImageMeta, write_hdr

        write_hdr(self.out / "c.hdr", self.state["rad"], ImageMeta(), digest=hashlib.sha256())

    def exr(self) -> None:
        import numpy as np

        from ndfield.io import ImageMeta, write_exr

        planes = {"overflow": self.state["result"].overflow_mask.astype(np.float32)}
        write_exr(self.out / "c.exr", self.state["rad"], ImageMeta(), planes=planes,
                  compression=self.ingest.EXR_COMPRESSION)  # fmt: skip

    def png(self) -> None:
        import cv2
        import numpy as np

        from ndfield.io import write_bytes_atomic

        _, data = cv2.imencode(".png", self.state["result"].overflow_mask.astype(np.uint8) * 255)
        write_bytes_atomic(self.out / "c.overflow.png", data.tobytes())
        hashlib.sha256(data.tobytes()).hexdigest()

    def hash_exr(self) -> None:  # OpenEXR writes to a path: its hash is read back
        self.ingest._sha256_file(self.out / "c.exr")

    def hash_outputs(self) -> None:  # what a re-run checks
        for name in ("c.hdr", "c.exr", "c.overflow.png"):
            self.ingest._sha256_file(self.out / name)

    def whole_serial(self) -> None:
        ahead = self.ingest._DECODE_AHEAD
        self.ingest._DECODE_AHEAD = 0
        try:
            self.runs += 1
            project = self.work / f"s{self.runs}"
            summary = self.ingest.ingest(self.card, project, quiet=True, tz="UTC")
            if not summary.ok:
                raise RuntimeError(summary.report())
            shutil.rmtree(project)
        finally:
            self.ingest._DECODE_AHEAD = ahead

    def rerun(self) -> None:  # nothing to redo: walk, read, catalog, output check
        summary = self.ingest.ingest(self.card, self.done, quiet=True, tz="UTC")
        if summary.brackets_skipped != 1:
            raise RuntimeError(summary.report())

    def stages(self) -> list[tuple[str, Callable[[], Any]]]:
        """(name, action) in the order they run; the table's arithmetic relies on it."""
        exr = self.ingest.EXR_COMPRESSION.upper()
        return [
            ("file reading, hashing, EXIF (exifread; LibRaw only for tags it lacks)", self.read),
            ("re-run of the done card", self.rerun),
            ("LibRaw decode (postprocess)", lambda: _decode_dng(self.files)),
            ("ndfield decode (LibRaw + levels + saturation mask)", self.decode),
            ("exposure measurement (in the merge)", self.measure),
            ("merge (with the exposure measurement)", self.merge),
            (".hdr write (RGBE RLE, SHA-256 of the bytes, fsync)", self.hdr),
            (f".exr write ({exr}, fsync)", self.exr),
            ("overflow PNG (with its SHA-256)", self.png),
            ("SHA-256 of the .exr (read back)", self.hash_exr),
            ("re-run check: SHA-256 of the 3 outputs", self.hash_outputs),
            ("whole ingest, one bracket at a time (no decode ahead)", self.whole_serial),
        ]


def _stage_times(bench: _OneBracket, repeats: int) -> dict[str, tuple[float, float]]:
    """Median (wall, CPU) of each stage [s] over ``repeats`` runs of them all in order."""
    stages = bench.stages()
    walls: dict[str, list[float]] = {name: [] for name, _ in stages}
    cpus: dict[str, list[float]] = {name: [] for name, _ in stages}
    for _ in range(max(1, repeats)):
        for name, action in stages:
            if name.startswith(".hdr"):
                bench.radiance()
            wall, cpu, _ = _timed(action)
            walls[name].append(wall)
            cpus[name].append(cpu)
    return {n: (statistics.median(walls[n]), statistics.median(cpus[n])) for n in walls}


def _stage_table(times: dict[str, tuple[float, float]]) -> str:
    """The stages' table: nested stages are taken apart by difference (decode, merge, catalog)."""
    wall = {n: t[0] for n, t in times.items()}
    cpu = {n: t[1] for n, t in times.items()}
    names = list(times)
    rd, again, lib, nd, meas, mrg = names[:6]
    sha, whole = names[-2], names[-1]  # the re-run's output hashing, the whole ingest
    parts = [
        (rd, wall[rd], cpu[rd]),
        (lib, wall[lib], cpu[lib]),
        ("levels + saturation mask (ndfield decode - LibRaw)", wall[nd] - wall[lib],
         cpu[nd] - cpu[lib]),
        (meas, wall[meas], cpu[meas]),
        ("merge (weighted mean, overflow)", wall[mrg] - wall[meas], cpu[mrg] - cpu[meas]),
    ] + [(n, wall[n], cpu[n]) for n in names[6:-2]]  # fmt: skip
    parts.append(
        ("catalog (SQLite), walk, run set-up (re-run - reading - output hashing)",
         wall[again] - wall[rd] - wall[sha], cpu[again] - cpu[rd] - cpu[sha])
    )  # fmt: skip
    total = sum(c for _, _, c in parts)
    rows = [[name, f"{w:.3f}", f"{c:.3f}", f"{100 * c / total:.0f} %"] for name, w, c in parts]
    rows.append(["sum of the stages", f"{sum(w for _, w, _ in parts):.3f}", f"{total:.3f}",
                 "100 %"])  # fmt: skip
    rows.append([whole, f"{wall[whole]:.3f}", f"{cpu[whole]:.3f}", ""])
    return markdown_table(["stage (7 frames)", "wall [s]", "CPU [s]", "share of CPU"], rows)


def _stage_shares(work: Path, size_px: int, repeats: int) -> tuple[str, Path]:
    """Each stage of one DNG bracket run one after another: wall and CPU time and shares."""
    bench = _OneBracket(work, size_px)
    return _stage_table(_stage_times(bench, repeats)), bench.out


def _exr_table(rad_path: Path, repeats: int) -> str:
    """Size and write time of each lossless OpenEXR compression on one merged capture."""
    import numpy as np

    from ndfield.io import ImageMeta, read_exr, write_exr

    rgb, _, planes = read_exr(rad_path)
    overflow = planes.get("overflow", np.zeros(rgb.shape[:2], np.float32))
    rows = []
    raw_mb = (rgb.nbytes + overflow.nbytes) / 1e6
    for name in ("zip", "zips", "piz", "rle", "none"):
        target = rad_path.with_name(f"cmp-{name}.exr")
        times = [
            _timed(lambda n=name, t=target: write_exr(
                t, rgb, ImageMeta(), planes={"overflow": overflow}, compression=n))
            for _ in range(max(1, repeats))
        ]  # fmt: skip
        size_mb = target.stat().st_size / 1e6
        rows.append(
            [
                name.upper(),
                f"{size_mb:.2f}",
                f"{100 * size_mb / raw_mb:.0f} %",
                f"{statistics.median(t[0] for t in times):.3f}",
                f"{statistics.median(t[1] for t in times):.3f}",
            ]
        )
    return markdown_table(
        ["compression", "size [MB]", "of float32 data", "write wall [s]", "write CPU [s]"], rows
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small sizes")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--large", action="store_true", help="also 24 MP DNG cards (1 and 3 brackets; ~10 min)"
    )
    args = parser.parse_args(argv)

    import ndfield.capture.ingest as ingest_mod

    size_px, n_brackets = (1024, 4) if args.quick else (2048, 6)
    cards = [(True, 1, size_px), (True, n_brackets, size_px), (False, 1, size_px)]
    if args.large:  # 4896² = 24.0 MP, a full-frame camera's raw
        cards += [(True, 1, 4896), (True, 3, 4896)]
    load_before = os.getloadavg()[0]
    work = Path(tempfile.mkdtemp(prefix="ndfield-bench-ingest-"))
    try:
        speed = _speed_rows(work, cards, args.repeats)
        shares, out = _stage_shares(work, size_px, args.repeats)
        exr = _exr_table(out / "c.exr", args.repeats)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    load_after = os.getloadavg()[0]
    table = markdown_table(
        ["input", "brackets x frames", "decode only [s]", "decode, one frame per core [s]",
         "ndfield decode [s]", "whole ingest [s]", "ingest / decode",
         "ingest / threaded decode", "CPU: ingest / decode", "ingest [MP/s]",
         "ingest peak RSS [GB]"],
        speed,
    )  # fmt: skip
    command = "python -m benchmarks.ingest" + (" --quick" if args.quick else "")
    command += " --large" if args.large else ""
    if args.repeats != 3:
        command += f" --repeats {args.repeats}"
    markdown = "\n\n".join(
        [
            "## Ingest: whole card vs decoding alone",
            machine_line()
            + f"  Load average (1 min): {load_before:.1f} before the run (other work on the "
            f"machine), {load_after:.1f} at its end, on {os.cpu_count()} cores.",
            f"Reproduce: `{command}`.  Median of {args.repeats} runs, interleaved "
            "(decode, ingest, ... in turn, so a change in machine load hits all alike), "
            "on the same files.  'decode only': LibRaw (rawpy) or Pillow decoding every "
            "file one after another (LibRaw itself spreads parts of each frame over the cores "
            f"where it is built with OpenMP: here {_openmp()}); 'decode, one frame per core': "
            "the same LibRaw decode in a thread pool, one frame per core (up to 4); "
            "'ndfield decode': `load_frame` as ingest calls it (16-bit, saturation mask), "
            "serially.  The whole ingest reads, hashes, parses EXIF, decodes, merges and "
            "writes .hdr, .exr, the overflow PNG and the catalog; on a card of several "
            "brackets, bracket k+1 decodes while bracket k merges and writes (ingest decodes "
            f"{ingest_mod.decode_workers()} raw frames at a time here, each on "
            f"{ingest_mod.openmp_threads_per_frame(ingest_mod.decode_workers())} "
            "OpenMP thread(s): frames side by side fill the cores without OpenMP's spinning "
            "at its barriers).  'CPU: "
            "ingest / decode' is the ratio of the process CPU times (all threads): on a "
            "machine shared with other work it is what the wall-clock ratio tends to.  "
            "JPEG ingests use a stored camera response (recovery runs once per camera "
            "body).  'ingest peak RSS': the most resident memory of one ingest of the card "
            "run in a process of its own (Python, numpy, LibRaw and OpenEXR included).  "
            "Target: RAW ingest within 1.5x of LibRaw's serial decode.",
            table,
            "### Where the time goes",
            "One DNG bracket, each stage run alone one after another (medians of "
            f"{args.repeats}); shares are of the sum of the stages' CPU times (the catalog "
            "row is a re-run of the finished card, which walks, reads, checks the outputs "
            "and updates the catalog, less its reading and output hashing).  Differences "
            "of two timings (mask, merge, catalog) carry the noise of a shared machine.",
            shares,
            "### OpenEXR compression of a capture",
            "The merged capture above (float32 R, G, B and the overflow plane), written "
            "with each lossless compression OpenEXR offers for float32 (PXR24, B44 and "
            "DWA are lossy or half-float only).  Captures are written with "
            f"{ingest_mod.EXR_COMPRESSION.upper()} (`ndfield.capture.ingest."
            "EXR_COMPRESSION`): ZIP's files are smaller, but its compression costs "
            "about four times as much CPU, a large part of what the ingest adds to "
            "decoding; PIZ is slower still at ZIP's size.",
            exr,
        ]
    )
    update_section("ingest", markdown)
    print(markdown)


if __name__ == "__main__":
    main()
