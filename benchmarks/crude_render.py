"""The crude render's daylight-coefficient operator: build time and a year of hours.

    python -m benchmarks.crude_render            # every daylight hour of the year
    python -m benchmarks.crude_render --quick    # every 9th hour (about 490)

The demo site's room (``ndfield/data/demo_site.toml``: 6 x 14 x 4.5 m, south
window of transmittance 0.6, camera at (3, 10, 1.2) m, Greensboro typical
year), empty and with three desks (1.2 x 0.8 x 0.75 m, reflectance 0.35, in a
row 6 m from the back wall), rendered at 128 x 64 px with 2 x 2 rays per
pixel, 0.5 m radiosity patches and the Tregenza sky (MF:1, 146 columns with
the ground) by :class:`ndfield.model.inputs.crude_render.CrudeRender`:

* **build**: patches, form factors with the desks' visibility, the radiosity
  inverse, the window transfer, the camera rays and ``D_sky`` (once per room
  and camera);
* **year**: :meth:`CrudeRender.render` of all the hours in one call (sky
  vectors, ``D_sky · s``, the sun term with the exact sun of each hour: the
  patches' direct sun and its interreflection, the sharp sun patches seen, the
  sun disc, and the Perez sky seen through the window).

Timed on one thread (BLAS and OpenMP limited to 1, so that the run leaves the
other core to whoever shares the machine); both the wall-clock time and the
process's CPU time are reported, since a shared machine stretches the first.
Also reported: how far the crude render of the exact room is from the
synthetic site's render (the continuous Perez sky in the interreflection) on
24 hours spread over the year, as the median and 95th percentile of
|log10(crude / site)| over pixels >= 1 cd/m2.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from benchmarks.report import machine_line, markdown_table, update_section  # noqa: E402
from ndfield.model.inputs.crude_render import CrudeRender  # noqa: E402
from ndfield.model.inputs.hours import site_daylight_hours  # noqa: E402
from ndfield.model.inputs.room import Box, RoomModel  # noqa: E402
from ndfield.model.inputs.site import read_site  # noqa: E402
from ndfield.synthetic.site import RoomRenderer  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SITE = ROOT / "ndfield" / "data" / "demo_site.toml"
WIDTH = 128
YEAR = 2026
COMPARED_HOURS = 24


def _rooms(room: RoomModel) -> list[tuple[str, RoomModel]]:
    desks = tuple(
        Box((0.7 + 1.7 * i, 6.0, 0.0), (1.2, 0.8, 0.75), 0.35, f"desk {i + 1}") for i in range(3)
    )
    return [("empty", room), ("three desks", dataclasses.replace(room, boxes=desks))]


def _timed(action):
    wall, cpu = time.perf_counter(), time.process_time()
    result = action()
    return result, time.perf_counter() - wall, time.process_time() - cpu


def _agreement(room: RoomModel, camera, crude: CrudeRender, params) -> tuple[float, float]:
    truth = RoomRenderer(room, camera, WIDTH, supersample=2, patch_m=0.5).render(params).lum_cdm2
    ours = crude.render(params)
    keep = (truth >= 1.0) & (ours >= 1.0)
    err = np.abs(np.log10(ours[keep]) - np.log10(truth[keep]))
    return float(np.median(err)), float(np.percentile(err, 95))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="every 9th daylight hour")
    parser.add_argument("--no-write", action="store_true", help="print only, do not update docs")
    args = parser.parse_args(argv)
    site = read_site(SITE)
    hours = site_daylight_hours(site, site.weather(year=YEAR))
    step = 9 if args.quick else 1
    params = hours.sky.select(np.arange(0, len(hours), step))
    sample = hours.sky.select(np.linspace(0, len(hours) - 1, COMPARED_HOURS).astype(np.int64))
    camera = site.camera_position_m
    rows = []
    for name, room in _rooms(site.room()):
        crude, build_wall, build_cpu = _timed(lambda room=room: CrudeRender(room, camera, WIDTH))
        lum, year_wall, year_cpu = _timed(lambda crude=crude: crude.render(params))
        median, p95 = _agreement(room, camera, crude, sample)
        rows.append([
            name, len(crude.patches), f"{build_wall:.1f} / {build_cpu:.1f}", len(params),
            f"{year_wall:.1f} / {year_cpu:.1f}", f"{1000 * year_cpu / len(params):.2f}",
            f"{median:.4f} / {p95:.3f}",
        ])  # fmt: skip
        print(rows[-1], lum.shape, flush=True)
    command = "python -m benchmarks.crude_render" + (" --quick" if args.quick else "")
    markdown = "\n".join(
        [
            "## Crude render: the daylight-coefficient operator (benchmarks/crude_render.py)",
            "",
            machine_line(),
            f"Reproduce with `{command}` (one thread; wall-clock / CPU seconds).",
            "",
            "The demo room (6 x 14 x 4.5 m, south window) empty and with three desks, "
            f"{WIDTH}x{WIDTH // 2} px, 2x2 rays per pixel, 0.5 m patches, Tregenza sky + ground "
            "(146 columns). *Build*: once per room and camera. *Year*: `CrudeRender.render` of "
            f"the daylight hours of the Greensboro typical year ({len(params)} hours) in one call. "
            "*Against the site*: median / 95th percentile |log10(crude / synthetic site)| on "
            f"{COMPARED_HOURS} hours spread over the year (same room, same radiosity; the site "
            "uses the continuous Perez sky for the interreflected light).",
            "",
            markdown_table(
                [
                    "room",
                    "patches",
                    "build [s]",
                    "hours",
                    "year [s]",
                    "CPU per hour [ms]",
                    "against the site",
                ],
                rows,
            ),  # fmt: skip
        ]
    )
    print(markdown)
    if not args.no_write:
        update_section("crude-render", markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
