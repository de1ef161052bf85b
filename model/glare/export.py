"""Predicted hours as Radiance pictures: panoramas, and fisheye views evalglare reads.

A prediction store (:mod:`ndfield.model.learn.predict`) keeps luminance in chunked
``.npy`` files; :func:`export_hours` writes chosen hours as run-length encoded
RGBE (or float32 OpenEXR) pictures:

* ``<time>.hdr`` - the equirectangular panorama (``NDFIELD_PROJECTION=equirect``),
  grey pixels ``R = G = B = L / 179``, so the luminance is the same under
  Radiance's and sRGB primaries;
* ``<time>_yaw<deg>_pitch<deg>.hdr`` - with view directions, 180° angular
  fisheyes (``VIEW= -vta -vh 180 -vv 180 -vd ... -vu 0 0 1``) cut from the panorama
  with the flux-conserving :func:`ndfield.geometry.panorama_to_fisheye`, ready
  for ``evalglare``, ``pcomb`` or ``falsecolor``.

``<time>`` is the hour's local time as ``YYYY-MM-DDTHH-MM-SS`` (the captures'
naming).  Headers carry ``CAPDATE=`` (local time), ``GMT=``, the extrapolation
flag and distance of the hour, and whether its sun passes a window's edge
(``NDFIELD_SUN_AT_EDGE``, :mod:`ndfield.model.inputs.sun_edges`).  Pixels the
model does not predict are 0.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from datetime import datetime
from pathlib import Path

import numpy as np

from ndfield.geometry import camera_basis, panorama_to_fisheye
from ndfield.io import ImageMeta, write_image
from ndfield.model.learn.predict import PredictionStore
from ndfield.units import radiance_from_luminance

__all__ = ["ExportError", "export_hours", "hours_at", "fisheye_view_string"]

FORMATS = ("hdr", "exr")


class ExportError(ValueError):
    """An hour or view that cannot be exported (named in the message)."""


def fisheye_view_string(yaw_deg: float, pitch_deg: float = 0.0) -> str:
    """Radiance VIEW options of a 180° angular fisheye looking at (yaw, pitch) [deg].

    World axes are east, north, up (Radiance's x, y, z).

    >>> fisheye_view_string(180.0)
    '-vta -vh 180 -vv 180 -vp 0 0 0 -vd 0 -1 0 -vu 0 0 1'
    """
    _, up, forward = camera_basis(yaw_deg, pitch_deg)

    def vector(v: np.ndarray) -> str:
        return " ".join(f"{x:.6g}" for x in np.round(v, 9) + 0.0)

    return f"-vta -vh 180 -vv 180 -vp 0 0 0 -vd {vector(forward)} -vu {vector(up)}"


def hours_at(store: PredictionStore, times: Sequence[str]) -> list[int]:
    """Store positions of hours given as local times (``2026-06-21T12:30``, any precision).

    Raises
    ------
    ExportError
        A time that matches no hour of the store, or several.
    """
    local = [t.replace(tzinfo=None).isoformat() for t in store.times]
    found = []
    for text in times:
        try:
            wanted = datetime.fromisoformat(text).replace(tzinfo=None).isoformat()
        except ValueError:
            raise ExportError(f"{text!r}: not a time (expected e.g. 2026-06-21T12:30)") from None
        matches = [i for i, t in enumerate(local) if t.startswith(wanted[: len(text)])]
        exact = [i for i, t in enumerate(local) if t == wanted]
        if exact:
            matches = exact
        if not matches:
            raise ExportError(f"{text}: no predicted hour at that time in {store.root}")
        if len(matches) > 1:
            raise ExportError(
                f"{text}: matches {len(matches)} hours of {store.root}; give the time to the minute"
            )
        found.append(matches[0])
    return found


def _stem(time: datetime) -> str:
    return time.strftime("%Y-%m-%dT%H-%M-%S")


def export_hours(
    store: PredictionStore,
    out_dir: str | os.PathLike[str],
    hours: Sequence[int],
    *,
    file_format: str = "hdr",
    view_yaws_deg: Sequence[float] = (),
    view_pitch_deg: float = 0.0,
    size_px: int = 512,
    on_hour: Callable[[int], None] | None = None,
) -> list[Path]:
    """Write the given hours of a prediction store as pictures (see the module docs).

    Parameters
    ----------
    store : PredictionStore
        Predictions written by ``ndfield predict``.
    out_dir : path-like
        Destination folder (created).
    hours : sequence of int
        Store positions of the hours (see :func:`hours_at`).
    file_format : {"hdr", "exr"}
        Radiance RGBE or float32 OpenEXR.
    view_yaws_deg : sequence of float
        View azimuths [deg east of north]; empty: the panoramas only.
    view_pitch_deg : float
        View elevation [deg].
    size_px : int
        Fisheye side [px].
    on_hour : callable, optional
        ``on_hour(done)`` progress callback.

    Returns
    -------
    list of Path
        The files written (each atomically).
    """
    if file_format not in FORMATS:
        raise ExportError(f"format must be one of {FORMATS}, not {file_format!r}")
    if size_px < 8:
        raise ExportError(f"fisheye size {size_px} px is too small (8 px at least)")
    if not -90.0 <= view_pitch_deg <= 90.0:
        raise ExportError(f"view pitch {view_pitch_deg} deg is outside [-90, 90]")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    valid = store.valid
    times = store.times
    written: list[Path] = []
    for done, i in enumerate(hours, start=1):
        if not 0 <= i < len(store):
            raise ExportError(f"hour {i}: the store holds hours 0 to {len(store) - 1}")
        row = store.index[i]
        lum = np.where(valid, store.read(i), 0.0).astype(np.float32)
        extra = {
            "NDFIELD_SOURCE": "prediction",
            "NDFIELD_EXTRAPOLATED": row["extrapolated"],
            "NDFIELD_DISTANCE": row["distance"],
            "NDFIELD_SUN_AT_EDGE": row.get("sun_at_edge") or "0",
        }
        stem = _stem(times[i])
        meta = ImageMeta(
            primaries="radiance",
            capdate=times[i],
            extra={**extra, "NDFIELD_PROJECTION": "equirect"},
        )
        written.append(
            write_image(out / f"{stem}.{file_format}", radiance_from_luminance(lum), meta)
        )
        for yaw in view_yaws_deg:
            view, ok = panorama_to_fisheye(lum, float(yaw), view_pitch_deg, size_px, valid=valid)
            if not ok.any():
                raise ExportError(
                    f"{times[i].isoformat()}, view yaw {yaw:g} deg: no predicted pixel in view"
                )
            meta = ImageMeta(
                primaries="radiance",
                view=fisheye_view_string(float(yaw), view_pitch_deg),
                capdate=times[i],
                extra={**extra, "NDFIELD_PROJECTION": "fisheye-equidistant"},
            )
            name = f"{stem}_yaw{float(yaw) % 360:05.1f}_pitch{view_pitch_deg:+05.1f}.{file_format}"
            pixels = radiance_from_luminance(np.where(ok, view, 0.0))
            written.append(write_image(out / name, pixels, meta))
        if on_hour is not None:
            on_hour(done)
    return written
