"""Render a site's hours with the synthetic-site physics into a panorama folder.

``ndfield synth-site OUT --site site.toml --from 2026-03-01 --to 2026-03-31``
writes, for every daylight hour of the period::

    OUT/panoramas/<time>.hdr   true luminance (grey radiance, project panorama convention)
    OUT/sunpatch/<time>.hdr    the true direct-sun-only panorama
    OUT/skymap/<time>.hdr      the Perez sky map of the hour (sun as a flux-conserving disc)
    OUT/window.exr             share of each pixel seen through a window, and its transmittance
    OUT/index.csv              file, time, sunpatch, skymap, altitude, azimuth, DNI, DHI

the input format of :mod:`ndfield.io.panorama_folder`, so the truth can be
trained on directly, compared with predictions, or fed to the synthetic camera.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ndfield.io import ImageMeta, write_exr
from ndfield.io.panorama_folder import write_index, write_luminance
from ndfield.model.inputs.hours import SiteHours
from ndfield.model.inputs.room import RoomModel
from ndfield.model.inputs.sky_perez1993 import sky_maps_perez1993
from ndfield.synthetic.site import RoomRenderer

__all__ = ["render_site_hours", "time_stem"]


def time_stem(time) -> str:  # noqa: ANN001 - datetime
    """File-name stem of an hour, e.g. ``2026-03-20T12-30-00-0500``."""
    return time.strftime("%Y-%m-%dT%H-%M-%S%z").replace("+", "p")


def render_site_hours(
    room: RoomModel,
    camera_m: tuple[float, float, float],
    hours: SiteHours,
    out_dir: str | os.PathLike[str],
    *,
    width: int = 128,
    supersample: int = 3,
    chunk_hours: int = 64,
    on_chunk: Callable[[int, int], None] | None = None,
) -> Path:
    """Render and write every hour of ``hours``; returns the index path.

    Hours already written (all three files present) are not rendered again.
    """
    root = Path(out_dir)
    for sub in ("panoramas", "sunpatch", "skymap"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    renderer = RoomRenderer(room, camera_m, width=width, supersample=supersample)
    write_exr(
        root / "window.exr",
        np.stack(
            [
                renderer.window_fraction,
                renderer.window_transmittance,
                np.zeros_like(renderer.window_fraction),
            ],
            axis=-1,
        ).astype(np.float32),
        ImageMeta(extra={"NDFIELD_CHANNELS": "R=window fraction,G=transmittance"}),
    )
    rows = []
    total = len(hours)
    for start in range(0, total, chunk_hours):
        index = np.arange(start, min(start + chunk_hours, total))
        stems = [time_stem(hours.conditions.times[i]) for i in index]
        todo = [
            k
            for k, stem in enumerate(stems)
            if not all(
                (root / sub / f"{stem}.hdr").exists() for sub in ("panoramas", "sunpatch", "skymap")
            )
        ]
        if todo:
            part = hours.sky.select(index[todo])
            rendered = renderer.render(part)
            skymaps = sky_maps_perez1993(part, width, width // 2, sun="disc")
            for j, k in enumerate(todo):
                time = hours.conditions.times[index[k]]
                stem = stems[k]
                write_luminance(root / "sunpatch" / f"{stem}.hdr", rendered.sunpatch_cdm2[j], time)
                write_luminance(root / "skymap" / f"{stem}.hdr", skymaps[j], time)
                # the panorama last: its presence marks the hour complete
                write_luminance(root / "panoramas" / f"{stem}.hdr", rendered.lum_cdm2[j], time)
        for k, i in enumerate(index):
            c = hours.conditions
            rows.append(
                {
                    "file": f"panoramas/{stems[k]}.hdr",
                    "time": c.times[i].isoformat(),
                    "sunpatch": f"sunpatch/{stems[k]}.hdr",
                    "skymap": f"skymap/{stems[k]}.hdr",
                    "altitude_deg": f"{c.altitude_deg[i]:.4f}",
                    "azimuth_deg": f"{c.azimuth_deg[i]:.4f}",
                    "dni_wm2": f"{c.dni_wm2[i]:.2f}",
                    "dhi_wm2": f"{c.dhi_wm2[i]:.2f}",
                }
            )
        if on_chunk is not None:
            on_chunk(int(index[-1]) + 1, total)
    return write_index(root, rows)
