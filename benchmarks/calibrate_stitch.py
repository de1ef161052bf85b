"""The whole calibrate step per capture, and its panorama warp against a plain OpenCV remap.

A project is built from scratch for each fisheye size: an equidistant 180° fisheye of a
sky (3000-7000 cd/m²) over a ground (900 cd/m²), a grey card of 150 cd/m², and a 0.53°
sun of 1.6e9 cd/m² clipped at 3e4 cd/m² with its overflow mask, seen through a known
vignetting V(θ) = 1 − 0.35 (θ/90°)² and a scale error of 0.6; the grey-card and
vertical-illuminance readings are the truth.  ``calibrate_project`` then runs vignetting,
grey card, overflow fix and panorama for every capture (timed from a fresh copy of the
project each repeat, so nothing is skipped as up to date).

Side by side, the fisheye -> panorama step alone: ndfield's flux-conserving warp
(:func:`ndfield.geometry.fisheye_to_panorama`) against ``cv2.remap`` with
``INTER_LINEAR`` point sampling of the same calibrated fisheye, with the error of the
vertical illuminance toward the camera's heading computed from each panorama against the
true Ev (the calibrated fisheye's Ev equals the meter after the overflow fix).

Run ``python -m benchmarks.calibrate_stitch`` (1024² and 24 MP fisheyes) or ``--quick``
(512² only); panorama widths 128, 256 and 512 px.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from datetime import datetime, timedelta, timezone
from pathlib import Path

import cv2
import numpy as np

from benchmarks.report import machine_line, markdown_table, median_seconds, update_section
from ndfield.calibrate.illuminance import ev_fisheye_lux, ev_panorama_lux
from ndfield.calibrate.pipeline import calibrate_project
from ndfield.calibrate.vignetting import VignettingProfile, save_profile
from ndfield.capture.meter_log import MeterRecord, add_reading, open_readings_db
from ndfield.geometry import (
    FisheyeLens,
    equirect_directions,
    equirect_solid_angles,
    fisheye_directions,
    fisheye_pixels_from_directions,
    fisheye_solid_angles,
    fisheye_to_panorama,
)
from ndfield.io import ImageMeta, read_exr, write_exr
from ndfield.units import SUN_DIAMETER_DEG, luminance_cdm2, radiance_from_luminance

WIDTHS = (128, 256, 512)
VIG = (1.0, 0.0, -0.35 / 90.0**2)
LENS = "Benchmark fisheye"
T0 = datetime(2026, 6, 21, 12, 0, 0, tzinfo=timezone(timedelta(hours=2)))
SUN_CDM2, CLIP_CDM2, CARD_CDM2 = 1.6e9, 3.0e4, 150.0


def _truth(shape: tuple[int, int]) -> np.ndarray:
    """True luminance [cd/m²] of the fisheye (directions in the camera frame, y forward)."""
    height, width = shape
    dirs, inside = fisheye_directions(shape, FisheyeLens("equidistant", 180.0))
    up = dirs[..., 2]
    lum = np.where(up > 0, 3000.0 + 4000.0 * up, 900.0)
    radius = min(shape) / 2.0
    cy, cx = height / 2.0, width / 2.0
    card = (slice(int(cy + 0.2 * radius), int(cy + 0.3 * radius)),
            slice(int(cx - 0.6 * radius), int(cx - 0.5 * radius)))  # fmt: skip
    lum[card] = CARD_CDM2
    off = np.radians(35.0)  # the sun 35 deg off the lens axis, up and to the right
    sun_dir = np.array([np.sin(off) * 0.7071, np.cos(off), np.sin(off) * 0.7071])
    cos_sun = dirs @ sun_dir
    lum[cos_sun > np.cos(np.radians(SUN_DIAMETER_DEG / 2))] = SUN_CDM2
    return np.where(inside, lum, 0.0)


def _build_project(root: Path, shape: tuple[int, int], n_captures: int) -> tuple[float, str]:
    (root / "captures").mkdir(parents=True)
    truth = _truth(shape)
    dirs, _ = fisheye_directions(shape, FisheyeLens("equidistant", 180.0))
    theta = np.degrees(np.arccos(np.clip(dirs[..., 1], -1, 1)))
    seen = truth * np.polynomial.polynomial.polyval(theta, VIG) * 0.6
    overflow = seen > CLIP_CDM2
    rgb = radiance_from_luminance(np.minimum(seen, CLIP_CDM2))
    ev_true = ev_fisheye_lux(truth)
    conn = open_readings_db(root)
    for k in range(n_captures):
        when = T0 + timedelta(minutes=10 * k)
        meta = ImageMeta(
            view="-vta -vh 180 -vv 180",
            capdate=when,
            extra={"NDFIELD_FNUMBER": "8", "NDFIELD_EXPOSURES": "0.001,0.01,0.1"},
        )
        write_exr(root / "captures" / f"c{k}.exr", rgb, meta, planes={"overflow": overflow})
        for kind, value in (("grey_cdm2", CARD_CDM2), ("ev_lux", ev_true)):
            add_reading(
                conn,
                MeterRecord((when - timedelta(seconds=10)).astimezone(timezone.utc), kind, value),
            )
    conn.close()
    save_profile(root / "vignetting.json", VignettingProfile(LENS, 8.0, VIG, 90.0, 0.0, 9, "x"))
    height, width = shape
    radius = min(shape) / 2.0
    y0, x0 = int(height / 2 + 0.22 * radius), int(width / 2 - 0.58 * radius)
    setup = root / "setup.toml"
    setup.write_text(
        "[lens]\nprojection = 'equidistant'\nfov_deg = 180.0\n"
        "[head]\nheading_deg = 90.0\n"
        f"[grey_card]\nbox = [{x0}, {y0}, {x0 + max(2, int(0.06 * radius))}, "
        f"{y0 + max(2, int(0.06 * radius))}]\n"
        f"[vignetting]\nprofiles = 'vignetting.json'\nlens = '{LENS}'\n"
    )
    return ev_true, str(setup)


def _plain_remap(img: np.ndarray, width: int) -> np.ndarray:
    """Point-sampled fisheye -> panorama with cv2.remap (INTER_LINEAR), camera east."""
    dirs = equirect_directions(width)
    x, y, inside = fisheye_pixels_from_directions(
        dirs, img.shape[:2], FisheyeLens("equidistant", 180.0), yaw_deg=90.0
    )
    map_x = np.where(inside, x - 0.5, -10).astype(np.float32)
    map_y = np.where(inside, y - 0.5, -10).astype(np.float32)
    return cv2.remap(img, map_x, map_y, cv2.INTER_LINEAR, borderValue=0)


def _calibrate_seconds(
    template: Path, setup: str, width: int, scratch: Path, n_captures: int, repeats: int
) -> float:
    """Median seconds of ``calibrate_project`` on fresh copies of ``template``."""
    elapsed = []
    for k in range(repeats):
        target = scratch / f"run-{width}-{k}"
        shutil.copytree(template, target)
        start = time.perf_counter()
        summary = calibrate_project(target, setup, width_px=width, quiet=True)
        elapsed.append(time.perf_counter() - start)
        if summary.failed or len(summary.calibrated) != n_captures:
            raise RuntimeError(summary.report())
        shutil.rmtree(target)
    return float(np.median(elapsed))


def _peer_row(img: np.ndarray, shape, width: int, ev_true: float, repeats: int) -> list[str]:
    def ours():
        return fisheye_to_panorama(img, width, FisheyeLens("equidistant", 180.0), yaw_deg=90.0)

    def plain():
        return _plain_remap(img, width)

    t_nd, t_cv = median_seconds(ours, repeats), median_seconds(plain, repeats)
    lum_nd, lum_cv = luminance_cdm2(ours()[0]), luminance_cdm2(plain())
    ev_nd = ev_panorama_lux(lum_nd, 90.0)
    ev_cv = ev_panorama_lux(lum_cv, 90.0)
    omega = equirect_solid_angles(width)
    flux_fish = float(np.sum(luminance_cdm2(img) * fisheye_solid_angles(img.shape[:2])))
    flux_nd, flux_cv = float(np.sum(lum_nd * omega)), float(np.sum(lum_cv * omega))
    return [
        f"{shape[1]}x{shape[0]}",
        f"{width}x{width // 2}",
        f"{t_nd:.3f}",
        f"{t_cv:.4f}",
        f"{t_nd / t_cv:.0f}",
        f"{100 * (ev_nd / ev_true - 1):+.2f}",
        f"{100 * (ev_cv / ev_true - 1):+.1f}",
        f"{100 * (flux_nd / flux_fish - 1):+.2f}",
        f"{100 * (flux_cv / flux_fish - 1):+.1f}",
    ]


def run(sizes: list[tuple[int, int]], n_captures: int, repeats: int) -> str:
    rows = []
    peer_rows = []
    for shape in sizes:
        with tempfile.TemporaryDirectory() as tmp:
            scratch = Path(tmp)
            template = scratch / "template"
            ev_true, setup = _build_project(template, shape, n_captures)
            mp = shape[0] * shape[1] / 1e6
            for width in WIDTHS:
                seconds = _calibrate_seconds(template, setup, width, scratch, n_captures, repeats)
                rows.append([f"{shape[1]}x{shape[0]} ({mp:.1f} MP)", f"{width}x{width // 2}",
                             f"{seconds / n_captures:.3f}"])  # fmt: skip
            calibrated = scratch / "calibrated-once"
            shutil.copytree(template, calibrated)
            calibrate_project(calibrated, setup, width_px=WIDTHS[0], quiet=True)
            img = read_exr(calibrated / "calibrated" / "c0.exr")[0]
            ev_fish = ev_fisheye_lux(img)
            print(f"{shape}: fisheye Ev after calibration {100 * (ev_fish / ev_true - 1):+.2f} %")
            for width in WIDTHS:
                peer_rows.append(_peer_row(img, shape, width, ev_true, repeats))
    header = ["fisheye", "panorama", "calibrate [s / capture]"]
    peer_header = [
        "fisheye",
        "panorama",
        "ndfield warp [s]",
        "cv2.remap [s]",
        "time ratio",
        "ndfield Ev error [%]",
        "cv2.remap Ev error [%]",
        "ndfield flux error [%]",
        "cv2.remap flux error [%]",
    ]
    return "\n\n".join(
        [
            "## Calibrate pipeline (vignetting, grey card, overflow fix, panorama)",
            machine_line(),
            "Seconds per capture for the whole `calibrate_project` step (read, vignetting, "
            "grey card, Jakubiec overflow fix, fisheye + panorama written as .hdr and .exr), "
            f"median of {repeats} runs over {n_captures} captures each:",
            markdown_table(header, rows),
            "The fisheye -> panorama step alone, ndfield's flux-conserving warp against a "
            "point-sampled `cv2.remap` (INTER_LINEAR) of the same calibrated fisheye, with "
            "the error of the vertical illuminance toward the camera's heading computed "
            "from the panorama against the true Ev (0.53° sun of 1.6e9 cd/m²), and of the "
            "flux Σ L ω of the whole picture against the calibrated fisheye's (point "
            "sampling keeps, repeats or loses the few sun pixels by chance):",
            markdown_table(peer_header, peer_rows),
            "Reproduce: `python -m benchmarks.calibrate_stitch` (`--quick`: 512² fisheye only).",
        ]
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="512x512 fisheye only")
    args = parser.parse_args()
    if args.quick:
        text = run([(512, 512)], n_captures=2, repeats=3)
    else:
        text = run([(1024, 1024), (4000, 6000)], n_captures=2, repeats=3)
    print(text)
    update_section("calibrate-pipeline", text)


if __name__ == "__main__":
    main()
