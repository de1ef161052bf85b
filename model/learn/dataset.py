"""Per-pixel training data: features of (hour, pixel) pairs drawn across captures.

A training set holds, for N captured hours at one panorama resolution H × W,
the calibrated luminance maps (the targets), the Perez sky maps and the
crude-model sun patches of those hours, the hour's sun position and
irradiance, a validity mask and the per-pixel solid angles.  The ``avg``
feature is the mean of the *training* captures only; prediction and evaluation
hours never contribute to it (the public implementations leak test targets
through it).

Features are transformed once into network units (see
:mod:`ndfield.model.learn.preprocess`) and kept as float32 arrays of shape (N, P)
over the P valid pixels, so a batch is a gather of random (hour, pixel)
indices - dense per-pixel batches across captures and pixels, as Liu (2019)
found better than whole-image batches.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from ndfield.model.inputs.conditions import HourConditions
from ndfield.model.learn.preprocess import FeatureRanges, LuminanceTransform

__all__ = [
    "HourConditions",
    "normalised_conditions",
    "TrainingSet",
    "FeatureTable",
    "build_feature_table",
    "split_hours",
]


def normalised_conditions(conditions: HourConditions, ranges: FeatureRanges) -> NDArray[np.float32]:
    """(N, 4) scaled altitude, azimuth, DNI, DHI in [0, 1] - (N, 6) with window features."""
    columns = [
        ranges.scale(conditions.altitude_deg, ranges.altitude_deg),
        ranges.scale(conditions.azimuth_deg, ranges.azimuth_deg),
        ranges.scale(conditions.dni_wm2, ranges.dni_wm2),
        ranges.scale(conditions.dhi_wm2, ranges.dhi_wm2),
    ]
    if conditions.has_window_features:
        columns.append(ranges.scale_log(conditions.window_sky_lux, ranges.window_lux))
        columns.append(ranges.scale_log(conditions.window_sun_lux, ranges.window_lux))
    return np.stack(columns, axis=1)


@dataclasses.dataclass
class TrainingSet:
    """Calibrated captures and their physical inputs at one resolution.

    Attributes
    ----------
    conditions : HourConditions
        The N captured hours.
    lum_cdm2 : ndarray (N, H, W)
        Calibrated luminance panoramas [cd/m²] (the targets).
    skymap_cdm2, sunpatch_cdm2 : ndarray (N, H, W)
        Perez sky maps and crude-model sun patches of the same hours [cd/m²].
    valid : ndarray (H, W) bool
        Pixels that may be trained on and predicted (not the hidden half of a
        single fisheye, not the tripod).
    solid_angle_sr : ndarray (H, W)
        Per-pixel solid angle [sr] (loss and metric weights).
    learn : ndarray (N, H, W) bool, optional
        (hour, pixel) samples the network may learn from; False where the
        value is given by physics instead (the sun disc seen through a window).
        None: every valid pixel of every hour.
    """

    conditions: HourConditions
    lum_cdm2: NDArray[np.float32]
    skymap_cdm2: NDArray[np.float32]
    sunpatch_cdm2: NDArray[np.float32]
    valid: NDArray[np.bool_]
    solid_angle_sr: NDArray[np.float64]
    learn: NDArray[np.bool_] | None = None

    def __post_init__(self) -> None:
        n = len(self.conditions)
        shape = self.valid.shape
        for name in ("lum_cdm2", "skymap_cdm2", "sunpatch_cdm2"):
            value = np.asarray(getattr(self, name), dtype=np.float32)
            if value.shape != (n, *shape):
                raise ValueError(f"{name} has shape {value.shape}, expected {(n, *shape)}")
            if not np.all(np.isfinite(value[:, self.valid])) or np.any(value[:, self.valid] < 0):
                raise ValueError(f"{name} has negative, NaN or infinite values on valid pixels")
            setattr(self, name, value)
        if self.solid_angle_sr.shape != shape:
            raise ValueError("solid_angle_sr must match the validity mask")
        if not self.valid.any():
            raise ValueError("no valid pixels to train on")
        if self.learn is not None:
            self.learn = np.asarray(self.learn, dtype=bool)
            if self.learn.shape != (n, *shape):
                raise ValueError(f"learn has shape {self.learn.shape}, expected {(n, *shape)}")

    def feature_table(
        self,
        hours: NDArray[np.int64],
        pixel_mask: NDArray[np.bool_],
        avg_cdm2: NDArray[np.float32],
        transform: LuminanceTransform,
        ranges: FeatureRanges,
    ) -> FeatureTable:
        """Features and targets of the given hours over ``pixel_mask``, in network units."""
        return build_feature_table(
            pixel_mask,
            self.conditions.subset(hours),
            self.skymap_cdm2[hours],
            self.sunpatch_cdm2[hours],
            avg_cdm2,
            self.solid_angle_sr,
            transform,
            ranges,
            self.lum_cdm2[hours],
            None if self.learn is None else self.learn[hours],
        )

    def average_cdm2(self, hours: NDArray[np.int64] | None = None) -> NDArray[np.float32]:
        """Per-pixel mean luminance [cd/m²] over the given (training) hours only.

        Samples outside ``learn`` (the sun disc) are left out of the mean; a
        pixel with none left averages to 0.
        """
        index = np.arange(len(self.conditions)) if hours is None else np.asarray(hours)
        chosen = self.lum_cdm2[index].astype(np.float64)
        if self.learn is None:
            return chosen.mean(axis=0).astype(np.float32)
        keep = self.learn[index]
        count = keep.sum(axis=0)
        total = np.where(keep, chosen, 0.0).sum(axis=0)
        mean = np.where(count > 0, total / np.maximum(count, 1), 0.0)
        return mean.astype(np.float32)


@dataclasses.dataclass
class FeatureTable:
    """Transformed features of N hours over the P pixels of ``pixel_index``.

    ``room`` is built on the fly for a batch from the per-hour and per-pixel
    columns, so memory stays at a few (N, P) float32 arrays.
    """

    pixel_index: NDArray[np.int64]  # flat indices of the P pixels into H*W
    px: NDArray[np.float32]  # (P,)
    py: NDArray[np.float32]  # (P,)
    avg: NDArray[np.float32]  # (P,)
    hour: NDArray[np.float32]  # (N, 4) al, az, dir, dif scaled (+ 2 window features)
    skymap: NDArray[np.float32]  # (N, P)
    sunpatch: NDArray[np.float32]  # (N, P)
    target: NDArray[np.float32] | None  # (N, P) or None when predicting
    weight: NDArray[np.float32]  # (P,) solid angle, normalised to mean 1
    learn: NDArray[np.bool_] | None = None  # (N, P) samples to learn from; None: all

    def gather(
        self, hours: NDArray[np.int64], pixels: NDArray[np.int64]
    ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Room features (M, 8) and sun feature (M, 1) of (hour, pixel) pairs."""
        n_hour = self.hour.shape[1]
        room = np.empty((hours.size, n_hour + 4), dtype=np.float32)
        room[:, 0] = self.px[pixels]
        room[:, 1] = self.py[pixels]
        room[:, 2 : 2 + n_hour] = self.hour[hours]
        room[:, 2 + n_hour] = self.avg[pixels]
        room[:, 3 + n_hour] = self.skymap[hours, pixels]
        return room, self.sunpatch[hours, pixels][:, None]


def build_feature_table(
    pixel_mask: NDArray[np.bool_],
    conditions: HourConditions,
    skymap_cdm2: NDArray[np.float32],
    sunpatch_cdm2: NDArray[np.float32],
    avg_cdm2: NDArray[np.float32],
    solid_angle_sr: NDArray[np.float64],
    transform: LuminanceTransform,
    ranges: FeatureRanges,
    target_cdm2: NDArray[np.float32] | None = None,
    learn: NDArray[np.bool_] | None = None,
) -> FeatureTable:
    """Transform hours and pixels into network units.

    Parameters
    ----------
    pixel_mask : (H, W) bool
        Pixels to include (valid pixels the network models).
    skymap_cdm2, sunpatch_cdm2, target_cdm2 : (N, H, W)
        Luminance maps [cd/m²]; ``target_cdm2`` only for training/validation.
    learn : (N, H, W) bool, optional
        Samples to learn from (see :class:`TrainingSet`).
    avg_cdm2 : (H, W)
        Mean luminance of the training captures [cd/m²].
    """
    height, width = pixel_mask.shape
    flat = np.flatnonzero(pixel_mask.ravel())
    rows, cols = np.divmod(flat, width)
    n = len(conditions)

    def per_pixel(maps: NDArray[np.float32]) -> NDArray[np.float32]:
        return transform.forward(maps.reshape(n, height * width)[:, flat])

    weight = solid_angle_sr.ravel()[flat]
    return FeatureTable(
        pixel_index=flat,
        px=((cols + 0.5) / width).astype(np.float32),
        py=((rows + 0.5) / height).astype(np.float32),
        avg=transform.forward(avg_cdm2.ravel()[flat]),
        hour=normalised_conditions(conditions, ranges),
        skymap=per_pixel(skymap_cdm2),
        sunpatch=per_pixel(sunpatch_cdm2),
        target=None if target_cdm2 is None else per_pixel(target_cdm2),
        weight=(weight / weight.mean()).astype(np.float32),
        learn=None if learn is None else learn.reshape(n, height * width)[:, flat],
    )


def split_hours(
    n_hours: int, validation_fraction: float = 0.2, seed: int = 0
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Split whole captures (not pixels) into training and validation hours.

    Validation hours are spread evenly over the period (every k-th capture
    from a random offset), so a month's validation set covers its whole span.

    >>> train, val = split_hours(10, 0.2, seed=1)
    >>> len(train), len(val), sorted(set(train) | set(val)) == list(range(10))
    (8, 2, True)
    """
    if n_hours < 2:
        raise ValueError("need at least two captures to hold some out for validation")
    n_val = max(1, int(round(n_hours * validation_fraction)))
    rng = np.random.default_rng(seed)
    positions = (np.arange(n_val) + rng.uniform()) * n_hours / n_val
    val = np.unique(np.clip(positions.astype(np.int64), 0, n_hours - 1))
    train = np.setdiff1d(np.arange(n_hours), val)
    return train, val
