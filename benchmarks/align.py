"""Alignment of handheld brackets: ndfield against OpenCV ``AlignMTB`` on the same frames.

Synthetic handheld cards (``write_card(..., handheld=True)``: every frame but
the middle one moved by a known sub-pixel shift up to 2 px per axis, the image
circle and vignetting fixed to the camera) are decoded and aligned by

* ndfield: :func:`ndfield.capture.align.align_mtb` (neighbour pairs clipped to
  their common well-exposed range, chained; JPEG frames with a 2.2 gamma as
  the response, as when no response is known yet);
* OpenCV: ``createAlignMTB`` (same search depth and exclusion range) on 8-bit
  grey proxies of each frame (1/2.2 gamma for raw), every frame against the
  middle one - the straightforward use.

Reported per input and size: the largest error of the whole-pixel shifts
against the true shifts rounded to whole pixels [px] over all frames and
seeds, the mean and largest error of ndfield's sub-pixel shifts [px], the time
to align one bracket, and the merged luminance error of ``ingest`` without and
with ``--align`` (median and p95 of the relative error against the true
radiance over pixels inside the image circle eroded by 4 px and not saturated
in every frame; and the same over pixels away from strong edges, where the
true luminance varies by at most 2x over 5x5 pixels).

Run ``python -m benchmarks.align`` (128, 256, 512 px; 6 seeds) or ``--quick``
(128, 256 px; 3 seeds).
"""

from __future__ import annotations

import argparse
import math
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from benchmarks.report import machine_line, markdown_table, update_section


def _opencv_shifts(frames: list[np.ndarray], max_shift_px: int = 32) -> np.ndarray:
    from ndfield.capture.align import proxy_8bit

    h, w = frames[0].shape[:2]
    max_bits = math.ceil(math.log2(4 * (max_shift_px + 1)))
    max_bits = max(1, min(max_bits, int(math.log2(max(min(h, w) // 16, 2)))))
    mtb = cv2.createAlignMTB(max_bits, 4, True)
    proxies = [proxy_8bit(f) for f in frames]
    ref = len(frames) // 2
    out = np.zeros((len(frames), 2), dtype=np.int64)
    for i, proxy in enumerate(proxies):
        if i != ref:
            dx, dy = mtb.calculateShift(proxies[ref], proxy)
            out[i] = (dy, dx)
    return out


def _lum_errors(manifest, project: Path, max_contrast: float | None) -> tuple[float, float]:
    from ndfield.io import read_exr, read_hdr
    from ndfield.units import luminance_cdm2

    bracket = manifest.brackets[0]
    truth, _, planes = read_exr(bracket.truth_radiance_path)
    lum_truth = luminance_cdm2(truth) * manifest.camera.vignetting(truth.shape[:2])
    rgb, _ = read_hdr(next((project / "captures").glob("*.hdr")))
    valid = cv2.erode((planes["valid"] > 0).astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
    usable = valid & (planes["overflow"] == 0) & (lum_truth > 0)
    if max_contrast is not None:
        lum32 = lum_truth.astype(np.float32)
        low = cv2.erode(lum32, np.ones((5, 5), np.uint8))
        high = cv2.dilate(lum32, np.ones((5, 5), np.uint8))
        usable &= high <= max_contrast * np.maximum(low, 1e-30)
    ratio = luminance_cdm2(rgb)[usable] / lum_truth[usable]
    rel = np.abs(ratio / np.median(ratio) - 1.0)
    return float(np.median(rel)), float(np.percentile(rel, 95))


def run(sizes: list[int], seeds: int) -> list[list[object]]:
    from ndfield.capture.align import align_mtb, measure_shifts
    from ndfield.capture.decode import load_frame
    from ndfield.capture.ingest import ingest
    from ndfield.synthetic.card import write_card

    rows = []
    work = Path(tempfile.mkdtemp(prefix="ndfield-bench-align-"))
    try:
        for raw in (False, True):
            for size in sizes:
                ours_int, cv_int, sub_err, t_ours, t_cv = [], [], [], [], []
                lum = {key: [] for key in ("plain", "aligned", "plain_s", "aligned_s")}
                for seed in range(seeds):
                    card = work / f"card-{raw}-{size}-{seed}"
                    manifest = write_card(
                        card, brackets=1, handheld=True, size_px=size, seed=seed, raw=raw
                    )
                    bracket = manifest.brackets[0]
                    order = np.argsort(bracket.exposures_s)
                    frames = [
                        load_frame(bracket.files[i], raw_dtype="uint16").pixels for i in order
                    ]
                    exposures = [bracket.exposures_s[i] for i in order]
                    true = np.array([(-bracket.shifts_px[i][1], -bracket.shifts_px[i][0])
                                     for i in order])  # fmt: skip
                    start = time.perf_counter()
                    ours = align_mtb(frames, exposures=exposures)
                    t_ours.append(time.perf_counter() - start)
                    start = time.perf_counter()
                    theirs = _opencv_shifts(frames)
                    t_cv.append(time.perf_counter() - start)
                    ours_int.append(np.abs(ours - np.rint(true)).max())
                    cv_int.append(np.abs(theirs - np.rint(true)).max())
                    fine = measure_shifts(frames, exposures=exposures)
                    sub_err.extend(np.abs(fine - true).max(axis=1)[np.any(true != 0, axis=1)])
                    for align, key in ((False, "plain"), (True, "aligned")):
                        project = work / f"p-{raw}-{size}-{seed}-{align}"
                        summary = ingest(card, project, quiet=True, align=align, tz="UTC")
                        if not summary.ok:
                            raise RuntimeError(summary.report())
                        lum[key].append(_lum_errors(manifest, project, None))
                        lum[key + "_s"].append(_lum_errors(manifest, project, 2.0))

                def pct(key, which, lum=lum):
                    return f"{100 * max(v[which] for v in lum[key]):.1f}"

                rows.append(
                    [
                        "DNG" if raw else "JPEG",
                        size,
                        seeds,
                        f"{max(ours_int):.0f}",
                        f"{max(cv_int):.0f}",
                        f"{np.mean(sub_err):.2f} / {np.max(sub_err):.2f}",
                        f"{1000 * statistics.median(t_ours):.0f} / "
                        f"{1000 * statistics.median(t_cv):.0f}",
                        f"{pct('plain', 0)} / {pct('plain', 1)}",
                        f"{pct('aligned', 0)} / {pct('aligned', 1)}",
                        f"{pct('plain_s', 0)} / {pct('plain_s', 1)}",
                        f"{pct('aligned_s', 0)} / {pct('aligned_s', 1)}",
                    ]
                )
                print(rows[-1], flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="128 and 256 px, 3 seeds")
    args = parser.parse_args(argv)
    sizes, seeds = ([128, 256], 3) if args.quick else ([128, 256, 512], 6)
    rows = run(sizes, seeds)
    table = markdown_table(
        ["input", "size [px]", "seeds", "ndfield max int. error [px]",
         "OpenCV max int. error [px]", "ndfield sub-px error mean / max [px]",
         "align time ndfield / OpenCV [ms]", "unaligned lum. err median / p95 [%]",
         "aligned lum. err median / p95 [%]", "unaligned, away from edges [%]",
         "aligned, away from edges [%]"],
        rows,
    )  # fmt: skip
    command = "python -m benchmarks.align" + (" --quick" if args.quick else "")
    text = "\n\n".join(
        [
            "## Alignment of handheld brackets (ndfield vs OpenCV AlignMTB)",
            machine_line() + f" OpenCV {cv2.__version__}.",
            f"Reproduce: `{command}`.  Synthetic handheld cards (7 frames 1/8192-1/2 s, "
            "true shifts up to 2 px per axis, the middle frame unshifted).  Integer "
            "errors: largest |found - round(true)| over all frames and seeds.  OpenCV: "
            "`createAlignMTB` on 8-bit grey proxies, every frame against the middle one.  "
            "Luminance errors: worst seed of `ingest` without / with `--align` against "
            "the true radiance (median / p95 of the relative error, one scale), over "
            "pixels not saturated in every frame, inside the image circle less 4 px; "
            "'away from edges': pixels whose true luminance varies by at most 2x over "
            "5x5 pixels.  At strong edges whole-pixel alignment leaves the sub-pixel "
            "part of each shift (up to 0.5 px); resampling frames by the sub-pixel "
            "shifts was tried and made the p95 worse (bilinear resampling blurs edges "
            "of every frame but the reference), so the merge applies whole pixels.",
            table,
        ]
    )
    update_section("align", text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
