"""Tests for capture/debevec1997.py against a camera with a known response."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ndfield.capture.debevec1997 import (
    CameraResponse,
    ResponseFormatError,
    hat_weights,
    linear_response,
    response_debevec1997,
    stratified_samples,
)
from tests.capture import bracket_synth as bs

#: Codes over which the curve is checked: weighted by the merge, away from clipping.
USABLE = slice(9, 246)


def _bracket(seed: int = 3, height: int = 96, width: int = 128):
    radiance = bs.scene(height, width, 1e-3, 3e2, seed=seed)
    exposures = bs.exposures(7, 2.0, 20.0)
    rng = np.random.default_rng(seed)
    return [bs.expose(radiance, h, rng) for h in exposures], exposures


def _rms_vs_truth(curve: np.ndarray) -> np.ndarray:
    truth = bs.true_log_inverse()
    diff = curve[:, USABLE] - truth[:, USABLE]
    diff -= diff.mean(axis=1, keepdims=True)  # remove the additive constant
    return np.sqrt(np.mean(diff**2, axis=1))


def test_response_rms_within_0p02_ln_units():
    frames, exposures = _bracket()
    response = response_debevec1997(frames, exposures)
    rms = _rms_vs_truth(response.log_inverse)
    assert np.all(rms <= 0.02), rms
    assert np.allclose(response.log_inverse[:, 128], 0.0)
    assert np.all(np.diff(response.log_inverse, axis=1) >= 0)


def test_response_frames_out_of_order_same_curve():
    frames, exposures = _bracket()
    a = response_debevec1997(frames, exposures, rng=1)
    b = response_debevec1997(frames[::-1], exposures[::-1], rng=1)
    assert np.max(np.abs(a.log_inverse[:, USABLE] - b.log_inverse[:, USABLE])) < 0.02


def test_response_stable_with_sample_count():
    # OpenCV #26613: the curve should not move with the number of samples.
    frames, exposures = _bracket()
    small = response_debevec1997(frames, exposures, samples=800, rng=2)
    large = response_debevec1997(frames, exposures, samples=6000, rng=5)
    diff = small.log_inverse[:, USABLE] - large.log_inverse[:, USABLE]
    assert np.max(np.sqrt(np.mean(diff**2, axis=1))) < 0.02


def test_response_all_saturated_bracket_raises():
    frames = [np.full((16, 32, 3), 255, np.uint8) for _ in range(3)]
    with pytest.raises(ValueError, match="well exposed"):
        response_debevec1997(frames, [1.0, 2.0, 4.0])


@pytest.mark.parametrize(
    ("frames", "exposures", "message"),
    [
        ([np.zeros((4, 4, 3), np.uint8)], [1.0], "two or more"),
        ([np.zeros((4, 4, 3), np.uint8)] * 2, [1.0, 0.0], "positive"),
        ([np.zeros((4, 4, 3), np.uint16)] * 2, [1.0, 2.0], "uint8"),
        ([np.zeros((4, 4, 3), np.uint8), np.zeros((4, 5, 3), np.uint8)], [1.0, 2.0], "size"),
    ],
)
def test_response_bad_input(frames, exposures, message):
    with pytest.raises(ValueError, match=message):
        response_debevec1997(frames, exposures)


def test_stratified_samples_cover_rare_tones():
    # 99 % of the image is mid grey; the stratified picks must still reach the rare tones.
    frame = np.full((100, 100, 3), 128, np.uint8)
    frame.reshape(-1, 3)[:100] = np.linspace(0, 255, 100).astype(np.uint8)[:, None]
    idx = stratified_samples([frame], 1, 320, np.random.default_rng(0))
    values = frame[..., 1].reshape(-1)[idx]
    assert len(np.unique(values >> 3)) == 32  # every intensity bin represented
    assert np.mean(values == 128) < 0.1


def test_hat_weights_zero_outside_range():
    w = hat_weights(4, 250)
    assert w[:5].max() == 0 and w[250:].max() == 0 and w.max() == 1.0
    with pytest.raises(ValueError):
        hat_weights(200, 100)


def test_linear_response_is_log_of_code():
    r = linear_response()
    assert r.log_inverse[1, 64] == pytest.approx(np.log(0.5))
    assert np.isfinite(r.log_inverse).all()


def test_save_load_roundtrip(tmp_path):
    frames, exposures = _bracket(height=48, width=64)
    response = response_debevec1997(frames, exposures, camera="Test Cam #42")
    path = response.save(tmp_path / "sub" / "camera.rsp")
    loaded = CameraResponse.load(path)
    assert loaded.camera == "Test Cam #42"
    assert np.allclose(loaded.log_inverse, response.log_inverse, atol=1e-6)
    assert loaded.provenance["method"] == "debevec1997"
    doc = json.loads(path.read_text())
    assert doc["format"] == "ndfield-camera-response" and len(doc["log_inverse"]["g"]) == 256
    assert not list(path.parent.glob(".*partial"))


def test_load_rejects_bad_files(tmp_path):
    (tmp_path / "a.rsp").write_text("not json")
    (tmp_path / "b.rsp").write_text(json.dumps({"format": "something else"}))
    (tmp_path / "c.rsp").write_text(
        json.dumps({"format": "ndfield-camera-response", "log_inverse": {"r": [0.0] * 10}})
    )
    for name in ("a.rsp", "b.rsp", "c.rsp", "missing.rsp"):
        with pytest.raises(ResponseFormatError, match=name):
            CameraResponse.load(tmp_path / name)


def test_camera_response_rejects_nan():
    curve = np.zeros((3, 256))
    curve[0, 3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        CameraResponse(curve)


def test_response_of_synthetic_fisheye_camera():
    # The project's synthetic camera and room scene (sun, window, light trap).
    camera_mod = pytest.importorskip("ndfield.synthetic.camera")
    scene_mod = pytest.importorskip("ndfield.synthetic.scene")
    from ndfield.capture.merge import relative_exposure

    camera = camera_mod.SyntheticCamera()
    scene = scene_mod.fisheye_scene(192, seed=1)
    times_s = [2.0**-k for k in range(13, 0, -2)]  # 1/8192 s ... 1/2 s
    rng = np.random.default_rng(1)
    frames = [camera.expose_8bit(scene.radiance, t, 11.0, 100, rng) for t in times_s]
    exposures = [relative_exposure(t, 11.0, 100) for t in times_s]
    response = response_debevec1997(frames, exposures, camera="NDField SynthCam S1 SC0001234")
    truth = camera.inverse_log_response()
    diff = response.log_inverse[:, USABLE] - truth[:, USABLE]
    diff -= diff.mean(axis=1, keepdims=True)
    assert np.all(np.sqrt(np.mean(diff**2, axis=1)) <= 0.02)
