"""Calibration of one capture: vignetting + grey card + overflow + projection to panoramas.

For each fisheye size a synthetic square equidistant 180° capture (sky gradient, ground,
a 0.53° sun clipped at 1e5 cd/m², vignetting of a known polynomial) is calibrated with
ndfield's steps and projected into the panorama sizes the model uses.  Side by side in
the same run:

* the overflow step against Radiance's ``evalglare -M`` on the same picture (evalglare
  also reads the file and evaluates glare, so its time is an upper bound of its share);
* the projection against a plain ``cv2.remap`` (bilinear point sampling of the same
  directions, no flux conservation), with the error of ``Σ L ω`` of each panorama
  against the calibrated fisheye (the sun holds most of the flux).

Per-pixel solid angles are cached per lens geometry; their one-off cost is reported
separately ("geometry, first capture").  Run ``python -m benchmarks.calibrate`` (24 MP)
or ``--quick`` (1 MP).
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
import time
from functools import partial
from pathlib import Path

import cv2
import numpy as np

from benchmarks.report import machine_line, markdown_table, median_seconds, update_section
from ndfield import geometry as geo
from ndfield.calibrate.grey_card import BoxRegion, apply_grey_card, grey_card_factor
from ndfield.calibrate.illuminance import ev_fisheye_lux
from ndfield.calibrate.overflow import correct_overflow_jakubiec2016
from ndfield.calibrate.vignetting import VignettingProfile, correct_vignetting
from ndfield.io import ImageMeta, write_hdr
from ndfield.units import LUMINOUS_EFFICACY_LM_PER_W, SUN_DIAMETER_DEG

PANO_WIDTHS = (128, 256, 512)
COEF = (1.0, 0.0, -2.0e-5, -4.0e-7, 1.5e-9)
SUN_AZ, SUN_EL = 15.0, 30.0


def make_capture(side: int):
    """Vignetted luminance capture, overflow mask and meter Ev of the true scene."""
    dirs, valid = geo.fisheye_directions(side, yaw_deg=0.0, pitch_deg=0.0)
    elevation = np.degrees(np.arcsin(np.clip(dirs[..., 2], -1, 1)))
    lum = np.where(elevation > 0, 4000.0 + 3000.0 * np.sin(np.radians(elevation)), 1500.0)
    sun = geo.direction_from_angles(SUN_AZ, SUN_EL)
    sun_px = np.degrees(np.arccos(np.clip(dirs @ sun, -1, 1))) < SUN_DIAMETER_DEG / 2
    if not sun_px.any():
        x, y, _ = geo.fisheye_pixels_from_directions(sun, side)
        sun_px[int(y), int(x)] = True
    true = lum.copy()
    omega = geo.fisheye_solid_angles(side)
    true[sun_px] = 1.6e9 * (6.8e-5 / omega[sun_px].sum()) if sun_px.sum() else 1.6e9
    ev_true = ev_fisheye_lux(np.where(valid, true, 0.0))
    lum[sun_px] = 1e5  # clipped in every exposure
    theta = np.degrees(np.arccos(np.clip(dirs[..., 1], -1, 1)))
    captured = np.where(valid, lum * np.polynomial.polynomial.polyval(theta, COEF), 0.0)
    captured = (captured * 0.8).astype(np.float32)  # exposure error the grey card removes
    return captured, sun_px, ev_true, valid


def calibrate_capture(captured, sun_px, ev_true, profile, box, card_cdm2):
    img = correct_vignetting(captured, profile)
    factor = grey_card_factor(img, box, card_cdm2)
    img = apply_grey_card(img, factor)
    return img, correct_overflow_jakubiec2016(img, sun_px, ev_true).image


def _grey(img, box, card):
    return apply_grey_card(img, grey_card_factor(img, box, card))


def naive_remap(img, width):
    dirs = geo.equirect_directions(width)
    x, y, inside = geo.fisheye_pixels_from_directions(dirs, img.shape[:2])
    map_x = np.where(inside, x - 0.5, -10).astype(np.float32)
    map_y = np.where(inside, y - 0.5, -10).astype(np.float32)
    return cv2.remap(img, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)


def pano_flux(pano):
    return float(np.sum(pano * geo.equirect_solid_angles(pano.shape[1])))


def evalglare_seconds(img, ev_lux, repeats):
    try:
        import pyradiance
    except ImportError:
        return None
    folder = Path(pyradiance.__file__).parent / "bin"
    env = {"RAYPATH": f".:{folder.parent / 'lib'}", "PATH": str(folder)}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "in.hdr"
        rgb = np.repeat(img[..., None] / LUMINOUS_EFFICACY_LM_PER_W, 3, axis=-1)
        write_hdr(path, rgb, ImageMeta(primaries="radiance", view="-vta -vh 180 -vv 180"))
        args = [str(folder / "evalglare"), "-M", "5e4", f"{ev_lux:.2f}", "out.hdr", "in.hdr"]
        return median_seconds(
            lambda: subprocess.run(args, cwd=tmp, env=env, capture_output=True, timeout=600),
            repeats,
        )


def _projection_rows(calibrated, side: int, t_steps: float, repeats: int) -> list[list[str]]:
    """Fisheye to panorama at the model's sizes: ours against a plain remap, time and flux."""
    flux_src = float(np.sum(calibrated * geo.fisheye_solid_angles(side)))
    rows = []
    for width in PANO_WIDTHS:
        t_ours = median_seconds(partial(geo.fisheye_to_panorama, calibrated, width), repeats)
        t_naive = median_seconds(partial(naive_remap, calibrated, width), repeats)
        ours, _ = geo.fisheye_to_panorama(calibrated, width)
        err_ours = pano_flux(ours) / flux_src - 1
        err_naive = pano_flux(naive_remap(calibrated, width)) / flux_src - 1
        rows.append(
            [
                f"{side}x{side}",
                f"{width}x{width // 2}",
                f"{t_ours:.2f}",
                f"{t_naive:.3f}",
                f"{100 * err_ours:+.2f}",
                f"{100 * err_naive:+.1f}",
                f"{t_steps + t_ours:.2f}",
            ]
        )
    return rows


def _capture_rows(side: int, repeats: int, profile) -> tuple[list[str], list[list[str]]]:
    """One capture of ``side`` px: the calibration steps' row and its projection rows."""
    captured, sun_px, ev_true, valid = make_capture(side)
    box = BoxRegion(side // 2 - side // 40, side * 3 // 4, side // 2 + side // 40, side * 4 // 5)
    card = float(np.mean(captured[box.y0 : box.y1, box.x0 : box.x1])) / 0.8
    # geometry: first capture pays for the solid angles, later ones reuse the cache
    geo.solid_angles._cached_integral_map.cache_clear()
    start = time.perf_counter()
    geo.fisheye_solid_angles(side)
    geo.fisheye_projected_solid_angles(side)
    geometry_s = time.perf_counter() - start
    t_vig = median_seconds(partial(correct_vignetting, captured, profile), repeats)
    t_grey = median_seconds(partial(_grey, captured, box, card), repeats)
    t_over = median_seconds(
        partial(correct_overflow_jakubiec2016, captured, sun_px, ev_true), repeats
    )
    before, calibrated = calibrate_capture(captured, sun_px, ev_true, profile, box, card)
    ev_before = ev_fisheye_lux(before)
    ev_after = ev_fisheye_lux(calibrated)
    t_eg = evalglare_seconds(calibrated, ev_true, max(1, repeats // 2)) if side <= 5000 else None
    row = [
        f"{side}x{side} ({side * side / 1e6:.1f} MP)",
        f"{geometry_s:.2f}",
        f"{t_vig:.2f}",
        f"{t_grey:.3f}",
        f"{t_over:.2f}",
        "n/a" if t_eg is None else f"{t_eg:.2f}",
        f"{100 * (ev_before / ev_true - 1):+.1f}",
        f"{100 * (ev_after / ev_true - 1):+.2f}",
    ]
    return row, _projection_rows(calibrated, side, t_vig + t_grey + t_over, repeats)


def run(sides: list[int], repeats: int, mode: str) -> str:
    theta = np.arange(0.0, 91.0, 10.0)
    profile = VignettingProfile("synthetic", 11.0, COEF, 90.0, 0.0, theta.size, "target series")
    rows, proj_rows = [], []
    for side in sides:
        row, projections = _capture_rows(side, repeats, profile)
        rows.append(row)
        proj_rows += projections
    command = "python -m benchmarks.calibrate" + (" --quick" if mode == "quick" else "")
    return "\n\n".join(
        [
            "## Calibration of one capture (benchmarks/calibrate.py)",
            machine_line(),
            f"Mode: {mode}. Command: `{command}`. Median of {repeats} runs. Synthetic square "
            "equidistant 180° capture with known vignetting, a 20 % exposure error and a "
            "sun clipped at 1e5 cd/m²; meter Ev from the true scene.",
            markdown_table(
                [
                    "fisheye",
                    "geometry, first capture [s]",
                    "vignetting [s]",
                    "grey card [s]",
                    "overflow [s]",
                    "evalglare -M [s]",
                    "Ev before overflow fix vs meter [%]",
                    "Ev after vs meter [%]",
                ],
                rows,
            ),
            "Projection to the panorama sizes the model uses (ours: flux-conserving area "
            "average; plain: one bilinear `cv2.remap` sample per pixel). Error of Σ L ω of "
            "the panorama against the calibrated fisheye.",
            markdown_table(
                [
                    "fisheye",
                    "panorama",
                    "ours [s]",
                    "plain remap [s]",
                    "ours flux error [%]",
                    "plain flux error [%]",
                    "capture total, ours [s]",
                ],
                proj_rows,
            ),
        ]
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="1 MP fisheye only, 3 repeats")
    args = parser.parse_args(argv)
    if args.quick:
        markdown = run([1000], repeats=3, mode="quick")
    else:
        markdown = run([1000, 4900], repeats=3, mode="full")
    update_section("calibrate", markdown)
    print(markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
