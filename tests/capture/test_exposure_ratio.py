"""Tests for capture/exposure_ratio.py: exposures measured from the pixels."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield.capture.debevec1997 import CameraResponse
from ndfield.capture.exposure_ratio import measure_exposures
from ndfield.capture.merge import merge_bracket
from tests.capture import bracket_synth as bs

#: Actual / EXIF exposure of each frame of a 7-frame bracket (a re-exposing pipeline).
ERRORS = [1.0, 1.12, 0.90, 1.15, 0.88, 1.10, 1.0]


@pytest.fixture(scope="module")
def lut() -> np.ndarray:
    curve = bs.true_log_inverse()
    curve[:, 0] = curve[:, 1] - 1.0
    return CameraResponse(curve).linear_lut()


def _bracket(errors, kind="uint8", seed=11):
    radiance = bs.scene(64, 96, 1e-3, 3e2, seed=seed)
    nominal = bs.exposures(len(errors), 1.5, 8.0)[::-1]  # ascending
    actual = [h * e for h, e in zip(nominal, errors, strict=True)]
    rng = np.random.default_rng(seed)
    if kind == "uint8":
        frames = [bs.expose(radiance, h, rng) for h in actual]
    else:
        frames = [bs.expose_linear(radiance, h, rng) for h in actual]
    return radiance, frames, np.array(nominal), np.array(actual)


def test_measured_exposures_match_actual_8bit(lut):
    _, frames, nominal, actual = _bracket(ERRORS)
    names = [f"IMG_{i:04d}.JPG" for i in range(7)]
    est = measure_exposures(frames, nominal, lut=lut, low=16, high=240, names=names)
    # anchored on the median frame, so compare up to one common factor
    rel = est.measured / actual
    assert np.allclose(rel / np.median(rel), 1.0, atol=0.01), rel
    flagged = {w.split(":")[0] for w in est.warnings}
    assert flagged == {names[i] for i, e in enumerate(ERRORS) if abs(e - 1) > 0.03}
    assert np.all(est.pixels > 64)


def test_measured_exposures_linear():
    _, frames, nominal, actual = _bracket(ERRORS, kind="linear")
    est = measure_exposures(frames, nominal, low=0.01, high=0.9)
    rel = est.measured / actual
    assert np.allclose(rel / np.median(rel), 1.0, atol=0.01), rel


def test_no_warning_when_exif_is_right(lut):
    _, frames, nominal, _ = _bracket([1.0] * 5)
    est = measure_exposures(frames, nominal, lut=lut, low=16, high=240)
    assert est.warnings == []
    assert np.allclose(est.measured / nominal, 1.0, atol=0.01)


def test_threshold_parameter(lut):
    _, frames, nominal, _ = _bracket([1.0, 1.0, 1.05, 1.0, 1.0])
    assert len(measure_exposures(frames, nominal, lut=lut, low=16, high=240).warnings) == 1
    quiet = measure_exposures(frames, nominal, lut=lut, low=16, high=240, threshold=0.08)
    assert quiet.warnings == []


def test_pair_without_overlap_keeps_nominal_ratio():
    # Two frames 2^18 apart share no well-exposed pixel.
    radiance = np.geomspace(1e-3, 1e3, 16 * 32).reshape(16, 32, 1).repeat(3, axis=2)
    nominal = np.array([2.0**-18, 1.0])
    frames = [bs.expose_linear(radiance, h) for h in nominal]
    est = measure_exposures(frames, nominal, low=0.2, high=0.3)
    assert "nominal exposure ratio kept" in est.warnings[0]
    assert np.allclose(est.measured, nominal)
    assert est.pixels.tolist() == [0]


def _even_odd_spread(frames, nominal, response, measure):
    even = merge_bracket(frames[0::2], nominal[0::2], response=response, measure_exposures=measure)
    odd = merge_bracket(frames[1::2], nominal[1::2], response=response, measure_exposures=measure)
    # well exposed in both: some frame of each half has the pixel mid-range
    good_e = np.any([(f > 30) & (f < 220) for f in frames[0::2]], axis=0)
    good_o = np.any([(f > 30) & (f < 220) for f in frames[1::2]], axis=0)
    ok = good_e & good_o
    ratio = even.radiance[ok] / odd.radiance[ok]
    return float(np.percentile(np.abs(ratio / np.median(ratio) - 1.0), 95))


def test_even_and_odd_frames_agree_with_measured_exposures(lut):
    # No ground truth needed: two independent half-brackets must agree up to scale.
    _, frames, nominal, _ = _bracket(ERRORS)
    response = CameraResponse(np.log(lut.astype(np.float64)))
    measured = _even_odd_spread(frames, nominal, response, True)
    nominal_only = _even_odd_spread(frames, nominal, response, False)
    assert measured < 0.04, measured
    assert nominal_only > 2 * measured, (measured, nominal_only)


def test_uint16_well_exposed_integer_test_equals_float_test():
    from ndfield.capture.exposure_ratio import _well_exposed

    codes = np.arange(65536, dtype=np.uint16).reshape(-1, 1).repeat(3, axis=1)
    as_float = codes.astype(np.float32) / 65535.0
    limits = [
        (8 * 0.002, 0.9 * 0.98),
        (np.float64(0.016), np.float32(0.882)),  # numpy scalars promote differently
        (0.5, 0.5 + 1e-6),  # a single code or none
        (0.9, 0.1),  # empty
        (-1.0, 2.0),  # every code
        (0.0, 1.0),
    ]
    for low, high in limits:
        expected = (as_float > low) & (as_float < high)
        np.testing.assert_array_equal(_well_exposed(codes, low, high), expected)


def test_measured_exposures_uint16_equal_float_frames():
    _, frames, nominal, _ = _bracket(ERRORS, kind="linear")
    frames16 = [np.round(np.clip(f, 0, 1) * 65535).astype(np.uint16) for f in frames]
    as_float = [f.astype(np.float32) / np.float32(65535.0) for f in frames16]
    a = measure_exposures(frames16, nominal, low=0.016, high=0.882)
    b = measure_exposures(as_float, nominal, low=0.016, high=0.882)
    np.testing.assert_array_equal(a.pixels, b.pixels)
    np.testing.assert_allclose(a.measured, b.measured, rtol=1e-6)
