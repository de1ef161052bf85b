"""Response recovery + bracket merge: ndfield against OpenCV on the same brackets.

For each image size a 7-frame bracket (1/8192 s ... 1/2 s in 2-EV steps, f/11,
ISO 100) of the synthetic fisheye room (window, sky, 1.6e9 cd/m² sun, light
trap) is exposed through :class:`ndfield.synthetic.camera.SyntheticCamera`
(known filmic response, vignetting, shot and read noise).  Both pipelines get the
same uint8 frames and the same relative exposures ``t · (ISO/100) / N²`` (OpenCV
has no f-number or ISO, so they are folded into its "times"):

* ndfield: ``response_debevec1997`` (stratified samples) + ``merge_bracket``
  (with its default measured exposures);
* OpenCV: ``createCalibrateDebevec(samples=SAMPLES, lambda=10, random=True)``
  (random samples, at least 500, because of OpenCV issue #26613: with its
  default 70 grid samples the curve moves with the sample count and scene)
  + ``createMergeDebevec``.

Reported: megapixels per second of recovery + merge, peak resident memory
added by each pipeline (Linux VmHWM, reset before each run), the response
RMS error against the camera's true curve over codes 9-245 (natural-log
exposure, additive constant removed) and the median / 95th-percentile relative
luminance error against the true (vignetted) radiance over pixels inside the
image circle that are neither saturated in the shortest frame nor black in the
longest, after one scale per channel (the grey-card calibration's job).

Run ``python -m benchmarks.merge`` (1, 6, 24 MP) or ``--quick`` (0.5, 2 MP).
"""

from __future__ import annotations

import argparse
import gc
import time

import cv2
import numpy as np

from benchmarks.report import machine_line, markdown_table, update_section
from ndfield.capture.debevec1997 import response_debevec1997
from ndfield.capture.merge import merge_bracket, relative_exposure
from ndfield.synthetic.camera import SyntheticCamera
from ndfield.synthetic.scene import fisheye_scene
from ndfield.units import luminance_cdm2

SAMPLES = 1000
USABLE = slice(9, 246)
TIMES_S = [2.0**-k for k in range(13, 0, -2)]
F_NUMBER, ISO = 11.0, 100.0


def _status_kb(key: str) -> int:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    return 0


def _peak_mb(action) -> tuple[float, object]:
    """Run ``action``; return (peak resident memory it added [MB], its result)."""
    gc.collect()
    try:
        with open("/proc/self/clear_refs", "w") as refs:
            refs.write("5")  # reset VmHWM to the current RSS
    except OSError:
        pass
    base = _status_kb("VmRSS")
    result = action()
    return (_status_kb("VmHWM") - base) / 1024.0, result


def make_bracket(megapixels: float, seed: int = 0):
    """Frames, relative exposures, true radiance, true curve and evaluation mask."""
    camera = SyntheticCamera()
    side = int(round(np.sqrt(megapixels * 1e6)))
    render = min(side, 1024)  # render the room once, enlarge by pixel repetition
    scene = fisheye_scene(render, seed=seed)
    factor = -(-side // render)
    radiance = np.repeat(np.repeat(scene.radiance, factor, 0), factor, 1)[:side, :side]
    valid = np.repeat(np.repeat(scene.valid_mask, factor, 0), factor, 1)[:side, :side]
    rng = np.random.default_rng(seed)
    frames = [camera.expose_8bit(radiance, t, F_NUMBER, ISO, rng) for t in TIMES_S]
    exposures = [relative_exposure(t, F_NUMBER, ISO) for t in TIMES_S]
    truth = radiance * camera.vignetting(radiance.shape)[..., None]
    mask = valid & np.all(frames[0] < 250, axis=2) & np.all(frames[-1] > 4, axis=2)
    return frames, exposures, truth, camera.inverse_log_response(), mask


def ours(frames, exposures):
    """(curve, radiance, recovery seconds, merge seconds)."""
    start = time.perf_counter()
    response = response_debevec1997(frames, exposures)
    middle = time.perf_counter()
    radiance = merge_bracket(frames, exposures, response=response).radiance
    return response.log_inverse, radiance, middle - start, time.perf_counter() - middle


def opencv(frames, exposures):
    """(curve, radiance, recovery seconds, merge seconds)."""
    times = np.asarray(exposures, dtype=np.float32)
    start = time.perf_counter()
    response = cv2.createCalibrateDebevec(SAMPLES, 10.0, True).process(frames, times)
    middle = time.perf_counter()
    merged = cv2.createMergeDebevec().process(frames, times, response)
    end = time.perf_counter()
    curve = np.log(np.maximum(response[:, 0, :].T.astype(np.float64), 1e-30))
    return curve, merged, middle - start, end - middle


def raw_check(size_px: int, repeats: int) -> list[list[object]] | None:
    """LibRaw decode alone vs ndfield's RAW decode and decode + merge, on one DNG bracket.

    All three read the same files from memory, serially, one frame after another;
    the repeats are interleaved (LibRaw, decode, decode + merge, LibRaw, ...) so a
    change in machine load hits all three alike; medians are reported.  ndfield
    decodes as ``ingest`` does (16-bit, saturated pixels at 65535) and merges with
    its measured exposures.
    """
    try:
        import rawpy

        from ndfield.capture.decode import load_frame
        from ndfield.capture.exif import read_shot
        from ndfield.synthetic.card import write_card
    except ImportError:
        return None
    import io
    import statistics
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        write_card(tmp, brackets=1, raw=True, size_px=size_px, seed=1)
        paths = sorted(Path(tmp).rglob("*.DNG"))
        shots = [read_shot(p) for p in paths]
        blobs = [p.read_bytes() for p in paths]

        def libraw_only():
            for blob in blobs:
                with rawpy.imread(io.BytesIO(blob)) as raw:
                    raw.postprocess(
                        gamma=(1, 1), no_auto_bright=True, output_bps=16, use_camera_wb=False,
                        use_auto_wb=False, user_wb=[1.0, 1.0, 1.0, 1.0], user_flip=0,
                        output_color=rawpy.ColorSpace.sRGB,
                        highlight_mode=rawpy.HighlightMode.Clip, adjust_maximum_thr=0.0,
                    )  # fmt: skip

        def decode():
            return [
                load_frame(path, shot, data=blob, raw_dtype="uint16")
                for path, shot, blob in zip(paths, shots, blobs, strict=True)
            ]

        def decode_merge():
            frames = decode()
            merge_bracket([f.pixels for f in frames], [s.relative_exposure for s in shots])

        actions = {"libraw": libraw_only, "decode": decode, "merge": decode_merge}
        times: dict[str, list[float]] = {name: [] for name in actions}
        for _ in range(max(1, repeats)):
            for name, action in actions.items():
                start = time.perf_counter()
                action()
                times[name].append(time.perf_counter() - start)
        t = {name: statistics.median(values) for name, values in times.items()}
    n_mp = size_px * size_px / 1e6
    return [
        [f"{n_mp:.2f}", len(paths), "LibRaw decode only", f"{t['libraw']:.3f}", ""],
        [f"{n_mp:.2f}", len(paths), "ndfield decode (with saturation mask)",
         f"{t['decode']:.3f}", f"{t['decode'] / t['libraw']:.2f}x"],
        [f"{n_mp:.2f}", len(paths), "ndfield decode + merge", f"{t['merge']:.3f}",
         f"{t['merge'] / t['libraw']:.2f}x"],
    ]  # fmt: skip


def even_odd_check(megapixels: float = 0.5) -> list[list[object]]:
    """Even-frame vs odd-frame HDR disagreement with EXIF-nominal and measured exposures.

    The frames get actual exposures off their EXIF values (a re-exposing pipeline);
    the response is recovered from a correct bracket of the same camera first.
    """
    from ndfield.capture.debevec1997 import CameraResponse

    frames, exposures, _, truth_curve, _ = make_bracket(megapixels, seed=5)
    response = response_debevec1997(frames, exposures)
    camera = SyntheticCamera()
    side = frames[0].shape[0]
    scene = fisheye_scene(min(side, 1024), seed=6)
    factor = -(-side // scene.radiance.shape[0])
    radiance = np.repeat(np.repeat(scene.radiance, factor, 0), factor, 1)[:side, :side]
    errors_rel = [1.0, 1.12, 0.90, 1.15, 0.88, 1.10, 1.0]
    rng = np.random.default_rng(7)
    shots = [
        camera.expose_8bit(radiance, t * e, F_NUMBER, ISO, rng)
        for t, e in zip(TIMES_S, errors_rel, strict=True)
    ]
    good = [(f > 30) & (f < 220) for f in shots]
    ok = np.any(good[0::2], axis=0) & np.any(good[1::2], axis=0)
    rows = []
    for name, curve in (("recovered", response), ("true", CameraResponse(truth_curve))):
        for measure in (False, True):
            halves = [
                merge_bracket(
                    shots[k::2], exposures[k::2], response=curve, measure_exposures=measure
                ).radiance
                for k in (0, 1)
            ]
            ratio = halves[0][ok] / halves[1][ok]
            spread = np.abs(ratio / np.median(ratio) - 1.0)
            rows.append(
                [
                    name,
                    "measured" if measure else "EXIF nominal",
                    f"{100 * np.median(spread):.2f}",
                    f"{100 * np.percentile(spread, 95):.2f}",
                ]
            )
    return rows


def memory_check(megapixels: float = 24.0, n_frames: int = 7) -> list[object]:
    """Peak memory of merging a 7-frame bracket of random 8-bit frames (inputs excluded)."""
    import tracemalloc

    from ndfield.capture.debevec1997 import linear_response

    side_w = int(round(np.sqrt(megapixels * 1e6 * 1.5)))
    side_h = int(round(megapixels * 1e6 / side_w))
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 256, (side_h, side_w, 3), dtype=np.uint8) for _ in range(n_frames)]
    exposures = [2.0 ** (2 * k) for k in range(n_frames)]
    inputs_mb = sum(f.nbytes for f in frames) / 2**20
    response = linear_response()
    tracemalloc.start()
    start = time.perf_counter()
    added, _ = _peak_mb(lambda: merge_bracket(frames, exposures, response=response))
    seconds = time.perf_counter() - start
    traced = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    return [
        f"{side_h * side_w / 1e6:.1f}",
        n_frames,
        f"{inputs_mb:.0f}",
        f"{added:.0f}",
        f"{traced:.0f}",
        f"{seconds:.2f}",
    ]


def errors(curve, radiance, truth_curve, truth, mask) -> tuple[float, float, float]:
    """(response RMS [ln], median and 95th-percentile relative luminance error)."""
    diff = curve[:, USABLE] - truth_curve[:, USABLE]
    diff -= diff.mean(axis=1, keepdims=True)
    rms = float(np.sqrt(np.mean(diff**2, axis=1)).max())
    finite = mask & np.all(np.isfinite(radiance), axis=2) & np.all(radiance > 0, axis=2)
    scale = np.median(truth[finite] / radiance[finite], axis=0)
    lum = luminance_cdm2(radiance * scale)[mask]
    ref = luminance_cdm2(truth)[mask]
    err = np.abs(np.nan_to_num(lum / ref, nan=np.inf) - 1.0)
    return rms, float(np.median(err)), float(np.percentile(err, 95))


def run(sizes: list[float], repeats: int) -> str:
    rows = []
    for mp in sizes:
        frames, exposures, truth, truth_curve, mask = make_bracket(mp)
        n_mp = frames[0].shape[0] * frames[0].shape[1] / 1e6
        results = {}
        for name, pipeline in (("ndfield", ours), ("OpenCV", opencv)):
            stages = []
            peak = 0.0
            for _ in range(repeats if mp < 10 else 1):
                added, (curve, radiance, t_rec, t_merge) = _peak_mb(
                    lambda p=pipeline, f=frames, e=exposures: p(f, e)
                )
                stages.append((t_rec + t_merge, t_rec, t_merge))
                peak = max(peak, added)
            seconds, t_rec, t_merge = np.median(np.asarray(stages), axis=0)
            nonfinite = int(np.size(radiance) - np.isfinite(radiance).sum())
            rms, med, p95 = errors(curve, radiance, truth_curve, truth, mask)
            results[name] = (seconds, t_merge)
            rows.append(
                [
                    f"{n_mp:.1f}",
                    name,
                    f"{seconds:.3f}",
                    f"{t_rec:.3f}",
                    f"{t_merge:.3f}",
                    f"{n_mp / seconds:.2f}",
                    f"{n_mp / t_merge:.1f}",
                    f"{peak:.0f}",
                    f"{rms:.4f}",
                    f"{100 * med:.2f}",
                    f"{100 * p95:.2f}",
                    str(nonfinite),
                ]
            )
            del curve, radiance
            gc.collect()
        ratio_all = results["OpenCV"][0] / results["ndfield"][0]
        ratio_merge = results["OpenCV"][1] / results["ndfield"][1]
        rows.append(
            [f"{n_mp:.1f}", "speed-up", f"{ratio_all:.1f}x", "", f"{ratio_merge:.1f}x", "",
             "", "", "", "", "", ""]
        )  # fmt: skip
        print(markdown_table(HEADER, rows[-3:]), flush=True)
        del frames, truth, mask
        gc.collect()
    return markdown_table(HEADER, rows)


HEADER = [
    "MP",
    "pipeline",
    "recover + merge [s]",
    "recover [s]",
    "merge [s]",
    "MP/s (total)",
    "MP/s (merge)",
    "peak added RSS [MB]",
    "response RMS [ln]",
    "median lum. err [%]",
    "p95 lum. err [%]",
    "NaN/Inf px",
]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="0.5 and 2 MP only")
    parser.add_argument("--repeats", type=int, default=3, help="timing repeats (median)")
    args = parser.parse_args(argv)
    sizes = [0.5, 2.0] if args.quick else [1.0, 6.0, 24.0]
    table = run(sizes, args.repeats)
    memory = markdown_table(
        ["MP", "frames", "inputs [MB]", "peak added RSS [MB]", "tracemalloc peak [MB]", "time [s]"],
        [memory_check()],
    )
    print(memory, flush=True)
    even_odd = markdown_table(
        ["response", "exposures", "median disagreement [%]", "p95 disagreement [%]"],
        even_odd_check(),
    )
    print(even_odd, flush=True)
    raw_rows = raw_check(1024 if args.quick else 2048, args.repeats)
    if raw_rows is not None:
        raw_table = markdown_table(["MP", "frames", "path", "time [s]", "vs LibRaw"], raw_rows)
        print(raw_table, flush=True)
    command = "python -m benchmarks.merge" + (" --quick" if args.quick else "")
    text = "\n\n".join(
        [
            "## Response recovery + merge (ndfield vs OpenCV Debevec)",
            machine_line() + f" OpenCV {cv2.__version__}, {cv2.getNumThreads()} threads.",
            f"Reproduce: `{command}`.  7 uint8 frames 1/8192-1/2 s, f/11, ISO 100 of the "
            "synthetic fisheye room; OpenCV calibrated with "
            f"{SAMPLES} random samples (issue #26613), lambda 10; ndfield with its defaults "
            "(5000 stratified samples, smoothness 20, measured exposures).  Time is the "
            "median of the repeats.  Peak memory is "
            "the resident memory each pipeline adds above the loaded frames.  Errors: "
            "response RMS over codes 9-245 against the true curve; luminance error over "
            "pixels not saturated in the shortest and not black in the longest frame, "
            "after one scale per channel.  'speed-up' = OpenCV time / ndfield time "
            "(recover + merge, and merge alone).",
            table,
            "Memory of a 7-frame 24-megapixel 8-bit merge (random frames, chunked rows; "
            "the uint8 inputs themselves are not counted, the float32 output is):",
            memory,
            "Self-consistency without ground truth (0.5 MP): frames exposed 0.88-1.15x off "
            "their EXIF values; HDR of the even frames vs HDR of the odd frames, pixels well "
            "exposed (codes 31-219) in some frame of each half, up to one global scale:",
            even_odd,
        ]
        + (
            [
                "RAW: one DNG bracket of the synthetic card, the same files from memory, "
                "serially; LibRaw (rawpy) linear decode of every frame alone, against "
                "ndfield's decode (ndfield.capture.decode: 16-bit as ingest uses it, with "
                "the saturation mask) and its decode + merge (measured exposures).  "
                "Repeats interleaved, medians:",
                raw_table,
            ]
            if raw_rows is not None
            else []
        )
    )
    update_section("merge", text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
