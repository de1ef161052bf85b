"""Sun patches: ndfield's vectorised tracer against oconv + rtrace -ab 0.

The room of Liu (2019) as in ``docs/room-model.md`` (6 m x 14 m x 4.5 m,
south window of transmittance 0.6, a desk and a building across the street),
camera at (3, 7, 1.6) m, daylight hours of a year in Seattle (47.6 N,
122.3 W) with E_dn = 80,000 lux.  Timed, on one core (BLAS threads 1):

* ``sun_patch`` - one call, including tracing the view rays;
* ``SunPatchRenderer.render`` - one hour with the view rays traced once;
* ``render_many`` - a batch of hours, per hour;
* Radiance - ``oconv`` (scene + sun) and ``rtrace -ab 0`` with the same rays,
  per hour (:func:`ndfield.model.inputs.sunpatch.sun_patch_rtrace`).

Also reported: the share of pixels whose lit/unlit class agrees and the median
relative difference of pixels lit in both, over the Radiance hours.

Run ``python -m benchmarks.sunpatch`` (128x64 and 256x128, 1 and 2x2 rays per
pixel, 500 batched hours) or ``--quick`` (128x64 only, 100 hours).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import datetime as dt  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from benchmarks.report import machine_line, markdown_table, median_seconds, update_section  # noqa: E402
from ndfield.model.inputs.room import Box, RadianceScene, RoomModel, Window  # noqa: E402
from ndfield.model.inputs.sun import daylight_hours  # noqa: E402
from ndfield.model.inputs.sunpatch import SunPatchRenderer, sun_patch, sun_patch_rtrace  # noqa: E402

E_DN_LUX = 80000.0
CAMERA_M = (3.0, 7.0, 1.6)


def _room() -> RoomModel:
    return RoomModel(
        6.0,
        14.0,
        4.5,
        180.0,
        windows=(Window("front", 0.5, 0.9, 5.0, 2.8, 0.6, "south window"),),
        boxes=(
            Box((1.0, 9.0, 0.0), (1.6, 0.8, 0.75), 0.3, "desk"),
            Box((-20.0, 34.0, 0.0), (46.0, 12.0, 9.0), 0.25, "building"),
        ),
    )


def _year_suns() -> tuple[np.ndarray, np.ndarray]:
    suns = daylight_hours(
        dt.date(2026, 1, 1), dt.date(2026, 12, 31), "America/Los_Angeles", 47.6, -122.3
    )
    return suns.altitude_deg, suns.azimuth_deg


def run(quick: bool) -> str:
    room = _room()
    alt, az = _year_suns()
    rng = np.random.default_rng(0)
    n_batch = 100 if quick else 500
    batch = rng.choice(len(alt), size=n_batch, replace=False)
    sizes = [(128, 64)] if quick else [(128, 64), (256, 128)]
    supersamples = [1] if quick else [1, 2]
    n_radiance = 5 if quick else 10
    radiance_hours = rng.choice(len(alt), size=n_radiance, replace=False)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        scene = RadianceScene.from_room(room, Path(tmp) / "room.rad")
        for width, height in sizes:
            for k in supersamples:
                single = median_seconds(
                    lambda w=width, h=height, k=k: sun_patch(
                        room, CAMERA_M, 30.0, 180.0, E_DN_LUX, w, h, k
                    ),
                    repeats=5,
                )
                renderer = SunPatchRenderer(room, CAMERA_M, width, height, supersample=k)
                warm = median_seconds(
                    lambda r=renderer: r.render(30.0, 180.0, E_DN_LUX), repeats=10
                )
                start = time.perf_counter()
                ours = renderer.render_many(alt[batch], az[batch], np.full(n_batch, E_DN_LUX))
                per_hour = (time.perf_counter() - start) / n_batch
                rad_times, agree, rel = [], [], []
                for i in radiance_hours:
                    start = time.perf_counter()
                    theirs = sun_patch_rtrace(
                        scene, room.to_world(CAMERA_M), alt[i], az[i], E_DN_LUX, width, height, k
                    )
                    rad_times.append(time.perf_counter() - start)
                    mine = renderer.render(alt[i], az[i], E_DN_LUX)
                    agree.append(np.mean((mine > 0) == (theirs > 0)))
                    both = (mine > 0) & (theirs > 0)
                    if both.any():
                        rel.append(np.median(np.abs(mine[both] / theirs[both] - 1)))
                radiance = float(np.median(rad_times))
                assert np.all(np.isfinite(ours))
                rows.append(
                    [
                        f"{width}x{height}",
                        f"{k}x{k}",
                        f"{single * 1e3:.1f}",
                        f"{warm * 1e3:.2f}",
                        f"{per_hour * 1e3:.2f}",
                        f"{radiance * 1e3:.0f}",
                        f"{radiance / per_hour:.0f}x",
                        f"{100 * np.mean(agree):.2f} %",
                        f"{100 * np.median(rel) if rel else float('nan'):.2g} %",
                    ]
                )
    table = markdown_table(
        [
            "size",
            "rays/px",
            "sun_patch [ms]",
            "render, rays cached [ms]",
            "render_many [ms/hour]",
            "oconv+rtrace -ab 0 [ms/hour]",
            "Radiance / render_many",
            "lit/unlit agreement",
            "median rel. diff. (lit)",
        ],
        rows,
    )
    command = "python -m benchmarks.sunpatch" + (" --quick" if quick else "")
    return (
        "## Sun patches (`ndfield.model.inputs.sunpatch`)\n\n"
        f"{machine_line()} One core (BLAS threads 1).\n\n"
        "Liu's room (docs/room-model.md example: south window, desk, building across the "
        f"street), camera (3, 7, 1.6) m, E_dn 80 klx; batch of {n_batch} random daylight "
        f"hours of a Seattle year; Radiance: median over {n_radiance} of those hours, "
        "oconv of scene + sun and rtrace -ab 0 with the same rays and disc splat "
        "(`sun_patch_rtrace`). Target: 128x64 in <= 20 ms.\n\n"
        f"{table}\n\nReproduce: `{command}`"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="128x64 only, 100 hours")
    args = parser.parse_args()
    markdown = run(args.quick)
    update_section("sunpatch", markdown)
    print(markdown)


if __name__ == "__main__":
    main()
