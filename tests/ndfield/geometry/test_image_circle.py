"""Tests of ndfield/geometry/image_circle.py: finding the image circle."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield import geometry as geo


def test_detect_image_circle():
    h, w = 120, 160
    x = np.arange(w)[None, :] + 0.5
    y = np.arange(h)[:, None] + 0.5
    img = np.where((x - 83.2) ** 2 + (y - 58.7) ** 2 <= 51.3**2, 1000.0, 0.5)
    img = img * (1 + 0.3 * np.sin(x / 7.0))  # non-uniform content inside
    (cx, cy), radius = geo.detect_image_circle(img)
    assert cx == pytest.approx(83.2, abs=0.5)
    assert cy == pytest.approx(58.7, abs=0.5)
    assert radius == pytest.approx(51.3, abs=0.5)


def test_detect_image_circle_no_border():
    with pytest.raises(ValueError, match="image circle"):
        geo.detect_image_circle(np.ones((20, 20)))
