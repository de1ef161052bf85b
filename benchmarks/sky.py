"""A year of Perez sky maps: ndfield's vectorised model against gendaylit + rtrace.

    python -m benchmarks.sky            # full: every daylight hour, 128x64 and 256x128
    python -m benchmarks.sky --quick    # 500 hours, 128x64 only

Ours: sun positions, Perez parameters and every map of the daylight hours of
the Greensboro typical year (tests/data/greensboro_723170.epw), computed in
chunks of 256 hours.  Radiance: ``gendaylit`` + ``oconv`` + ``rtrace -ab 0``
on the same pixel directions, one hour at a time (the way a script drives
them); measured on a few hours and extrapolated to the year.
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.report import machine_line, markdown_table, update_section
from ndfield.model.inputs.sky_perez1993 import (
    _panorama_directions,
    iter_sky_maps_perez1993,
    sky_parameters_perez1993,
)
from ndfield.model.inputs.sun import sun_position
from ndfield.model.inputs.weather import read_epw

ROOT = Path(__file__).resolve().parents[1]
EPW = ROOT / "tests" / "data" / "greensboro_723170.epw"


def _daylight_hours(limit: int | None):
    weather = read_epw(EPW, year=2026)
    sun = sun_position(weather.times, weather.meta.latitude_deg, weather.meta.longitude_deg)
    keep = np.flatnonzero((sun.altitude_deg > 0) & (weather.dhi_wm2 > 0))
    if limit is not None:
        keep = keep[np.linspace(0, keep.size - 1, min(limit, keep.size)).astype(int)]
    return weather, keep


def _ours_seconds(weather, keep, width: int, height: int) -> float:
    start = time.perf_counter()
    times = [weather.times[i] for i in keep]
    sun = sun_position(times, weather.meta.latitude_deg, weather.meta.longitude_deg)
    params = sky_parameters_perez1993(
        weather.dni_wm2[keep],
        weather.dhi_wm2[keep],
        sun.altitude_deg,
        sun.azimuth_deg,
        sun.day_of_year,
    )
    total = 0.0
    for _, maps in iter_sky_maps_perez1993(params, width, height, sun="disc"):
        total += float(maps[:, 0, 0].sum())
    assert np.isfinite(total)
    return time.perf_counter() - start


def _radiance_seconds_per_hour(weather, keep, width: int, height: int, hours: int) -> float:
    from tests.conftest import radiance_env, radiance_tool

    env = radiance_env()
    dirs = _panorama_directions(width, height)
    rays = np.concatenate([np.zeros_like(dirs), dirs], axis=1).astype(np.float32).tobytes()
    lon_w = -weather.meta.longitude_deg
    mer_w = -15.0 * weather.meta.utc_offset_h
    picks = keep[np.linspace(0, keep.size - 1, hours).astype(int)]
    per_hour = []
    with tempfile.TemporaryDirectory() as folder:
        octree = Path(folder) / "sky.oct"
        for i in picks:
            t = weather.times[i]
            start = time.perf_counter()
            sky = subprocess.run(
                [radiance_tool("gendaylit"), str(t.month), str(t.day), f"{t.hour + 0.5}",
                 "-a", f"{weather.meta.latitude_deg}", "-o", f"{lon_w}", "-m", f"{mer_w}",
                 "-W", f"{weather.dni_wm2[i]}", f"{weather.dhi_wm2[i]}"],
                capture_output=True, text=True, env=env,
            )  # fmt: skip
            if sky.returncode != 0:
                continue  # gendaylit's own sun below the horizon
            scene = sky.stdout + (
                "\nskyfunc glow skyglow\n0\n0\n4 1 1 1 0\n\nskyglow source sky\n0\n0\n4 0 0 1 360\n"
            )
            with open(octree, "wb") as handle:
                subprocess.run([radiance_tool("oconv"), "-"], input=scene.encode(),
                               stdout=handle, env=env, check=True)  # fmt: skip
            subprocess.run([radiance_tool("rtrace"), "-h", "-ab", "0", "-ff", str(octree)],
                           input=rays, capture_output=True, env=env, check=True)  # fmt: skip
            per_hour.append(time.perf_counter() - start)
    return float(np.median(per_hour)) if per_hour else float("nan")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="500 hours, 128x64 only")
    args = parser.parse_args(argv)
    sizes = [(128, 64)] if args.quick else [(128, 64), (256, 128)]
    weather, keep = _daylight_hours(500 if args.quick else None)
    radiance_hours = 3 if args.quick else 20
    rows = []
    for width, height in sizes:
        _ours_seconds(weather, keep[:50], width, height)  # warm-up
        repeats = [_ours_seconds(weather, keep, width, height) for _ in range(3)]
        ours = float(np.median(repeats))
        theirs = _radiance_seconds_per_hour(weather, keep, width, height, radiance_hours)
        theirs_total = theirs * keep.size
        rows.append([
            f"{width}x{height}", keep.size, f"{ours:.2f}", f"{1000 * ours / keep.size:.2f}",
            f"{1000 * theirs:.1f} ({radiance_hours} h)", f"{theirs_total:.0f}",
            f"{theirs_total / ours:.0f}x",
        ])  # fmt: skip
        print(rows[-1])
    mode = "quick (500 hours)" if args.quick else "full (every daylight hour of the year)"
    markdown = "\n".join([
        "## Perez sky maps (benchmarks/sky.py)",
        "",
        machine_line(),
        "",
        f"Mode: {mode}. Command: `python -m benchmarks.sky{' --quick' if args.quick else ''}`.",
        "Ours: sun positions + Perez 1993 parameters + every map, sun as a disc, "
        "median of 3 runs. Radiance: `gendaylit` + `oconv` + `rtrace -ab 0` on the same "
        "pixel directions, per hour, median over the hours named, **extrapolated** to all "
        "hours (not run for the whole year).",
        "",
        markdown_table(
            ["map", "hours", "ours total [s]", "ours per hour [ms]",
             "gendaylit+rtrace per hour [ms]", "gendaylit+rtrace year [s, extrapolated]",
             "ratio"],
            rows,
        ),
        "",
        "Accuracy (tests/model/inputs/test_sky_perez1993.py, 6 hours from overcast to clear and "
        "low sun): with gendaylit's normalisation the median per-pixel difference above 15° "
        "is below 0.03 %; with the exact normalisation (default) about 1 % (2.9 % for the "
        "clearest sky), because gendaylit's sky integrates to only 97.3-99.3 % of its "
        "nominal diffuse illuminance.",
    ])  # fmt: skip
    update_section("sky", markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
