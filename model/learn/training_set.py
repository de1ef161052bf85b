"""Build a training set from a panorama folder and the site's physics.

The targets are the calibrated panoramas of a folder (see
:mod:`ndfield.io.panorama_folder`); the sun position of each hour comes from
its time and the site, DNI and DHI from the index (``dni_wm2``/``dhi_wm2``
columns, e.g. from a weather station on site) or else from the site's weather
file, and the sky maps and sun patches from :class:`~ndfield.model.inputs.hour_inputs.ModelInputs`
(the crude model, never the folder's own truth).  Panoramas larger than the
model resolution are reduced by solid-angle-weighted block averages, which
conserve each block's flux.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ndfield.geometry import equirect_solid_angles
from ndfield.io.panorama_folder import PanoramaFolderError, PanoramaRecord, read_luminance
from ndfield.model.inputs.conditions import HourConditions
from ndfield.model.inputs.hour_inputs import ModelInputs
from ndfield.model.inputs.site import Site
from ndfield.model.inputs.weather import WeatherData
from ndfield.model.learn.dataset import TrainingSet

__all__ = [
    "build_training_set",
    "downsample_equirect",
    "downsample_valid",
    "hour_irradiance",
    "read_valid_mask",
]


def downsample_equirect(lum_cdm2: NDArray[np.floating], width: int) -> NDArray[np.float32]:
    """Reduce an equirectangular luminance panorama to ``width`` by flux-conserving blocks.

    >>> downsample_equirect(np.ones((4, 8)), 4).tolist()
    [[1.0, 1.0, 1.0, 1.0], [1.0, 1.0, 1.0, 1.0]]
    """
    height, source_width = lum_cdm2.shape
    if source_width == width:
        return np.asarray(lum_cdm2, dtype=np.float32)
    factor = source_width // width
    if factor < 1 or factor * width != source_width:
        raise ValueError(f"cannot reduce width {source_width} to {width} by an integer factor")
    omega = equirect_solid_angles(source_width)
    flux = (lum_cdm2 * omega).reshape(height // factor, factor, width, factor).sum(axis=(1, 3))
    area = omega.reshape(height // factor, factor, width, factor).sum(axis=(1, 3))
    return (flux / area).astype(np.float32)


def read_valid_mask(path) -> NDArray[np.bool_]:  # noqa: ANN001 - path-like
    """An 8-bit PNG validity mask (non-zero = valid), read without changing the file."""
    import cv2

    mask = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if mask is None:
        raise PanoramaFolderError(f"{path}: not a readable mask image")
    return mask > 0


def downsample_valid(valid: NDArray[np.bool_], width: int) -> NDArray[np.bool_]:
    """A reduced pixel is valid only if every source pixel in its block is."""
    height, source_width = valid.shape
    factor = source_width // width
    if factor < 1 or factor * width != source_width:
        raise ValueError(f"cannot reduce mask width {source_width} to {width}")
    return valid.reshape(height // factor, factor, width, factor).all(axis=(1, 3))


def build_training_set(
    records: list[PanoramaRecord],
    site: Site,
    inputs: ModelInputs,
    weather: WeatherData | None = None,
    valid: NDArray[np.bool_] | None = None,
    physics_inputs: bool = True,
) -> TrainingSet:
    """Targets, conditions, sky maps and sun patches of the folder's hours.

    ``physics_inputs=False`` leaves the sky maps and sun patches at zero: a
    path-gains fit, which trains no network, reads neither.
    """
    if not records:
        raise PanoramaFolderError("the panorama folder lists no hours")
    width, height = inputs.width, inputs.height
    times = [record.time for record in records]
    sun = site.sun_position(times)
    dni, dhi = hour_irradiance(records, site, weather)
    conditions = HourConditions(times, sun.altitude_deg, sun.azimuth_deg, dni, dhi)
    lum = np.empty((len(records), height, width), dtype=np.float32)
    for i, record in enumerate(records):
        lum[i] = downsample_equirect(read_luminance(record.file), width)
    if physics_inputs:
        skymap, sunpatch = inputs(conditions)
    else:
        skymap = sunpatch = np.zeros((len(records), height, width), dtype=np.float32)
    mask = np.ones((height, width), dtype=bool) if valid is None else valid.copy()
    for record in records:  # a pixel is trained on only where every capture holds data
        if record.valid is not None:
            mask &= downsample_valid(read_valid_mask(record.valid), width)
    return TrainingSet(conditions, lum, skymap, sunpatch, mask, equirect_solid_angles(width))


def hour_irradiance(
    records: list[PanoramaRecord], site: Site, weather: WeatherData | None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """DNI and DHI [W/m²] of each hour: the index's columns, else the weather file's record."""
    if all("dni_wm2" in r.extra and "dhi_wm2" in r.extra for r in records):
        try:
            dni = np.array([float(r.extra["dni_wm2"]) for r in records])
            dhi = np.array([float(r.extra["dhi_wm2"]) for r in records])
        except ValueError as error:
            raise PanoramaFolderError(f"index: bad dni_wm2/dhi_wm2 value ({error})") from None
        return np.maximum(dni, 0), np.maximum(dhi, 0)
    data = weather if weather is not None else site.weather()
    rows = [data.record_index(r.time) for r in records]
    return np.maximum(data.dni_wm2[rows], 0), np.maximum(data.dhi_wm2[rows], 0)
