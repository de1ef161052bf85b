"""Prediction stores written by hand in the documented layout, for glare and report tests.

The panoramas are a uniform room (30 cd/m²) with one bright south window
(azimuth 145-215°, elevation 0-45°) whose luminance is chosen per hour, so the
DGP of the south view is known to rise with it while the north view never
sees the window.  For 64x32 panoramas and 64 px fisheyes (yaw 180):
window 1000 cd/m² -> DGP 0.205 (imperceptible), 5000 -> 0.397 (perceptible),
8000 -> 0.52 (intolerable); the north view stays at 0.165.
"""

from __future__ import annotations

import csv
import json
from datetime import datetime
from pathlib import Path

import numpy as np

from ndfield.model.learn.predict import INDEX_COLUMNS

ROOM_CDM2 = 30.0


def window_panorama(window_cdm2: float, height: int = 32) -> np.ndarray:
    """(H, 2H) luminance [cd/m²]: uniform room with a south window of ``window_cdm2``."""
    el = 90.0 - (np.arange(height) + 0.5) / height * 180.0
    az = (np.arange(2 * height) + 0.5) / (2 * height) * 360.0
    win = (el[:, None] > 0) & (el[:, None] < 45) & (np.abs(az[None, :] - 180.0) < 35.0)
    return np.where(win, window_cdm2, ROOM_CDM2).astype(np.float32)


def write_store(
    root: Path,
    times: list[datetime],
    lum: np.ndarray,
    *,
    extrapolated: list[bool] | None = None,
    distance: list[float] | None = None,
    sun_at_edge: list[bool] | None = None,
    chunk_hours: int = 4,
) -> Path:
    """Write a prediction store (meta.json, index.csv, chunks/lum_NNNNN.npy)."""
    root = Path(root)
    (root / "chunks").mkdir(parents=True, exist_ok=True)
    n, height, width = lum.shape
    meta = {
        "layout_version": 1,
        "width": width,
        "height": height,
        "units": "cd/m2",
        "dtype": "float32",
        "hours": n,
        "chunk_hours": chunk_hours,
    }
    (root / "meta.json").write_text(json.dumps(meta))
    rows = []
    for chunk_id, start in enumerate(range(0, n, chunk_hours)):
        name = f"lum_{chunk_id:05d}.npy"
        np.save(root / "chunks" / name, lum[start : start + chunk_hours].astype(np.float32))
        for offset, i in enumerate(range(start, min(n, start + chunk_hours))):
            rows.append(
                {
                    "hour": i,
                    "time": times[i].isoformat(),
                    "altitude_deg": "30.0",
                    "azimuth_deg": "180.0",
                    "dni_wm2": "500.0",
                    "dhi_wm2": "100.0",
                    "distance": f"{(distance or [0.01] * n)[i]:.5f}",
                    "extrapolated": int((extrapolated or [False] * n)[i]),
                    "sun_at_edge": int((sun_at_edge or [False] * n)[i]),
                    "chunk": name,
                    "offset": offset,
                }
            )
    with open(root / "index.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=INDEX_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    return root
