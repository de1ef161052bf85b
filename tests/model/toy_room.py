"""A tiny room with known light transport, for model-stage tests."""

from __future__ import annotations

from datetime import datetime, timedelta, timezone

import numpy as np

from ndfield.model.inputs.conditions import HourConditions
from ndfield.model.learn.dataset import TrainingSet


def toy_room(n_hours=40, height=8, width=16, seed=0) -> TrainingSet:
    """Luminance = diffuse room response to the sky + a sun patch, known exactly."""
    rng = np.random.default_rng(seed)
    start = datetime(2026, 3, 1, 8, tzinfo=timezone.utc)
    times = [start + timedelta(hours=i) for i in range(n_hours)]
    altitude = rng.uniform(5, 60, n_hours)
    azimuth = rng.uniform(90, 270, n_hours)
    dni = rng.uniform(0, 900, n_hours)
    dhi = rng.uniform(20, 300, n_hours)
    conditions = HourConditions(times, altitude, azimuth, dni, dhi)
    rows = np.linspace(0, 1, height)[:, None]
    cols = np.linspace(0, 1, width)[None, :]
    room_shape = 0.5 + rows * (1 + np.cos(2 * np.pi * cols))
    skymap = dhi[:, None, None] * 40.0 * (rows < 0.3) * np.ones((1, 1, width))
    sunpatch = np.zeros((n_hours, height, width))
    for i in range(n_hours):
        col = int(azimuth[i] / 360 * width)
        sunpatch[i, height - 2 :, col] = dni[i] * 300.0
    lum = dhi[:, None, None] * room_shape[None] * 0.8 + 0.9 * skymap + 0.05 * sunpatch
    solid_angle = np.cos(np.linspace(-1.4, 1.4, height))[:, None] * np.ones((1, width))
    valid = np.ones((height, width), dtype=bool)
    return TrainingSet(
        conditions,
        lum.astype(np.float32),
        skymap.astype(np.float32),
        sunpatch.astype(np.float32),
        valid,
        solid_angle,
    )
