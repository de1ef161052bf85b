"""Tests for capture/merge.py on brackets of known radiance."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield.capture.align import AlignmentError
from ndfield.capture.debevec1997 import CameraResponse, response_debevec1997
from ndfield.capture.merge import BracketError, merge_bracket, relative_exposure
from ndfield.units import luminance_cdm2
from tests.capture import bracket_synth as bs


@pytest.fixture(scope="module")
def true_response() -> CameraResponse:
    curve = bs.true_log_inverse()
    curve[:, 0] = curve[:, 1] - 1.0  # z = 0 has no finite inverse; any finite floor
    return CameraResponse(curve, "synthetic")


def _errors(merged: np.ndarray, truth: np.ndarray, mask: np.ndarray) -> tuple[float, float]:
    """Median and 95th-percentile relative luminance error after one scale per channel.

    8-bit responses fix g(128) = 0 in each channel, so each channel carries its own
    constant; the grey-card calibration sets the global scale and white balance in
    practice.  (Linear frames need no scale at all, see test_merge_linear_accuracy.)
    """
    scale = np.median(truth[mask] / np.maximum(merged[mask], 1e-30), axis=0)
    lum, ref = luminance_cdm2(merged * scale)[mask], luminance_cdm2(truth)[mask]
    ratio = lum / ref
    err = np.abs(ratio / np.median(ratio) - 1.0)
    return float(np.median(err)), float(np.percentile(err, 95))


def _finite(result) -> bool:
    return bool(np.isfinite(result.radiance).all() and result.radiance.dtype == np.float32)


def test_merge_jpeg_accuracy_with_recovered_response():
    radiance = bs.scene(96, 128, 1e-3, 1e3, seed=4)
    exposures = bs.exposures(7, 2.0, 20.0)
    rng = np.random.default_rng(4)
    frames = [bs.expose(radiance, h, rng) for h in exposures]
    response = response_debevec1997(frames, exposures)
    result = merge_bracket(frames, exposures, response=response)
    assert _finite(result)
    med, p95 = _errors(result.radiance, radiance, ~result.overflow_mask)
    assert med <= 0.03 and p95 <= 0.08, (med, p95)


@pytest.mark.parametrize("dtype", [np.float32, np.uint16])
def test_merge_linear_accuracy(dtype):
    radiance = bs.scene(64, 96, 1e-3, 1e3, seed=5)
    exposures = bs.exposures(7, 2.0, 20.0)
    rng = np.random.default_rng(5)
    frames = [bs.expose_linear(radiance, h, rng) for h in exposures]
    if dtype == np.uint16:
        frames = [np.rint(f * 65535).astype(np.uint16) for f in frames]
    result = merge_bracket(frames, exposures)
    assert _finite(result)
    med, p95 = _errors(result.radiance, radiance, ~result.overflow_mask)
    assert med <= 0.03 and p95 <= 0.08, (med, p95)
    # linear data: relative units are v / H, so no scale at all is needed
    ok = ~result.overflow_mask & ~result.underflow_mask
    assert np.median(luminance_cdm2(result.radiance)[ok] / luminance_cdm2(radiance)[ok]) == (
        pytest.approx(1.0, rel=0.01)
    )


def test_merge_all_saturated(true_response):
    frames = [np.full((16, 32, 3), 255, np.uint8) for _ in range(3)]
    exposures = [0.5, 0.25, 1.0]
    result = merge_bracket(frames, exposures, response=true_response)
    assert _finite(result)
    assert result.overflow_mask.all() and not result.underflow_mask.any()
    shortest = np.exp(true_response.log_inverse[:, 255]) / 0.25
    assert np.allclose(result.radiance, shortest[None, None, :], rtol=1e-5)


def test_merge_all_black(true_response):
    frames = [np.zeros((16, 32, 3), np.uint8) for _ in range(3)]
    result = merge_bracket(frames, [1.0, 4.0, 2.0], response=true_response)
    assert _finite(result)
    assert result.underflow_mask.all() and not result.overflow_mask.any()
    longest = np.exp(true_response.log_inverse[:, 0]) / 4.0
    assert np.allclose(result.radiance, longest[None, None, :], rtol=1e-5)


def test_merge_all_saturated_linear():
    frames = [np.ones((16, 32, 3), np.float32) for _ in range(2)]
    result = merge_bracket(frames, [1.0, 0.1])
    assert result.overflow_mask.all()
    assert np.allclose(result.radiance, 10.0)


def test_merge_exposure_ratio_2_18(true_response):
    # 1/8000 s and 30 s at the same aperture and ISO: a ratio of 240000 (~2^17.9).
    exposures = [relative_exposure(1 / 8000, 1.0, 100), relative_exposure(30.0, 1.0, 100)]
    lum = np.geomspace(1e-3, 5e3, 16 * 32).reshape(16, 32)
    radiance = np.repeat(lum[..., None], 3, axis=2).astype(np.float32)
    frames = [bs.expose(radiance, h) for h in exposures]
    result = merge_bracket(frames, exposures, response=true_response)
    assert _finite(result)
    assert any("nominal exposure ratio kept" in w for w in result.warnings)
    measured = ~result.overflow_mask & ~result.underflow_mask
    assert measured.sum() > 100
    ratio = result.radiance[..., 1][measured] / radiance[..., 1][measured]
    assert np.percentile(np.abs(ratio / np.median(ratio) - 1), 95) < 0.08
    # green values between the two frames' ranges are flagged and hold a lower bound
    gap = (frames[1][..., 1] >= 250) & (frames[0][..., 1] <= 4)
    assert gap.sum() > 10 and result.overflow_mask[gap].all()
    scale = np.median(ratio)
    assert np.all(result.radiance[..., 1][gap] <= radiance[..., 1][gap] * scale * 1.05)


def test_merge_single_bright_pixel(true_response):
    # A 1.6e9 cd/m2 pixel: saturated in every frame, flagged alone, neighbours intact.
    radiance = np.full((16, 32, 3), 0.2, np.float32)
    radiance[7, 11] = 1.6e9 / 179.0
    exposures = bs.exposures(5, 2.0, 2.0)
    frames = [bs.expose(radiance, h) for h in exposures]
    result = merge_bracket(frames, exposures, response=true_response)
    assert _finite(result)
    assert result.overflow_mask.sum() == 1 and result.overflow_mask[7, 11]
    rest = np.ones((16, 32), bool)
    rest[7, 11] = False
    ratio = result.radiance[rest] / radiance[rest]
    assert np.allclose(ratio, np.median(ratio, axis=0), rtol=0.02)


def test_merge_one_pixel_sun_measured_by_shortest_frame():
    # A one-pixel-wide vertical sun stripe 2^16 x brighter than the room, still
    # below white in the shortest frame: recovered exactly, nothing flagged.
    radiance = np.full((32, 32, 3), 0.05, np.float32)
    radiance[:, 16] = 0.05 * 2.0**16
    exposures = [2.0 ** (-k) for k in range(0, 19, 3)]
    frames = [bs.expose_linear(radiance, h) for h in exposures]
    result = merge_bracket(frames, exposures)
    assert _finite(result) and not result.overflow_mask.any()
    assert np.allclose(result.radiance[:, 16], radiance[:, 16], rtol=0.01)
    assert np.allclose(result.radiance[:, 15], radiance[:, 15], rtol=0.01)


def test_merge_duplicate_exposures_raise(true_response):
    frames = [np.full((8, 8, 3), 100, np.uint8)] * 3
    with pytest.raises(BracketError, match="b.jpg and c.jpg have the same exposure"):
        merge_bracket(
            frames, [0.5, 0.25, 0.25], response=true_response, names=["a.jpg", "b.jpg", "c.jpg"]
        )


def test_merge_frames_out_of_order(true_response):
    radiance = bs.scene(32, 48, 1e-2, 1e2, seed=6)
    exposures = bs.exposures(5, 2.0, 8.0)
    frames = [bs.expose(radiance, h) for h in exposures]
    perm = [3, 0, 4, 1, 2]
    a = merge_bracket(frames, exposures, response=true_response)
    b = merge_bracket(
        [frames[i] for i in perm], [exposures[i] for i in perm], response=true_response
    )
    assert np.array_equal(a.radiance, b.radiance)
    assert list(b.order) == [perm.index(i) for i in (4, 3, 2, 1, 0)]
    assert np.all(np.diff(b.exposures_nominal) > 0)


def test_merge_chunking_does_not_change_result(true_response):
    radiance = bs.scene(37, 40, 1e-3, 1e3, seed=7)
    exposures = bs.exposures(4, 3.0, 4.0)
    frames = [bs.expose(radiance, h) for h in exposures]
    a = merge_bracket(frames, exposures, response=true_response, chunk_rows=5)
    b = merge_bracket(frames, exposures, response=true_response, chunk_rows=1000)
    assert np.array_equal(a.radiance, b.radiance)
    assert np.array_equal(a.overflow_mask, b.overflow_mask)


@pytest.mark.parametrize("kind", ["uint8", "uint16", "float32"])
def test_merge_on_threads_equals_serial(true_response, kind):
    """Chunks merged on several threads give the bytes of a serial merge, masks included."""
    radiance = bs.scene(61, 40, 1e-3, 1e3, seed=8)
    radiance[:9, :7] = 1e9  # saturated in every frame: overflow
    radiance[-5:, -6:] = 0.0  # black in every frame: underflow
    exposures = bs.exposures(5, 2.0, 4.0)
    if kind == "uint8":
        frames, response = [bs.expose(radiance, h) for h in exposures], true_response
    else:
        linear = [np.clip(radiance * h, 0.0, 1.0).astype(np.float32) for h in exposures]
        if kind == "uint16":
            linear = [np.round(v * 65535).astype(np.uint16) for v in linear]
        frames, response = linear, None
    serial = merge_bracket(frames, exposures, response=response, chunk_rows=3)
    threaded = merge_bracket(frames, exposures, response=response, chunk_rows=3, workers=3)
    assert serial.overflow_mask.any() and serial.underflow_mask.any()
    assert np.array_equal(threaded.radiance, serial.radiance)
    assert np.array_equal(threaded.overflow_mask, serial.overflow_mask)
    assert np.array_equal(threaded.underflow_mask, serial.underflow_mask)


def test_merge_nan_input_never_nan_output():
    frames = [np.full((8, 8, 3), 0.3, np.float32), np.full((8, 8, 3), 0.6, np.float32)]
    frames[1][2, 3] = np.nan
    frames[0][4, 4] = np.inf
    result = merge_bracket(frames, [1.0, 2.0], measure_exposures=False)
    assert _finite(result)
    assert result.radiance[2, 3, 0] == pytest.approx(0.3)


def test_merge_measured_exposures_recorded(true_response):
    radiance = bs.scene(48, 64, 1e-2, 1e2, seed=8)
    nominal = bs.exposures(5, 1.0, 4.0)
    actual = list(nominal)
    actual[1] *= 1.2
    frames = [bs.expose(radiance, h) for h in actual]
    names = [f"IMG_{i}.JPG" for i in range(5)]
    result = merge_bracket(frames, nominal, response=true_response, names=names)
    assert any(w.startswith("IMG_1.JPG") for w in result.warnings)
    # sorted ascending: IMG_1 is the fourth shortest
    assert result.exposures_measured[3] / result.exposures_nominal[3] == pytest.approx(1.2, 0.02)
    off = merge_bracket(frames, nominal, response=true_response, measure_exposures=False)
    assert off.exposures_measured is None
    assert np.array_equal(off.exposures_used, off.exposures_nominal)


def test_merge_with_alignment(true_response):
    rng = np.random.default_rng(9)
    big = np.exp(rng.uniform(-3, 3, (20, 20)))
    big = np.kron(big, np.ones((12, 12)))  # blocky scene, 240 x 240
    radiance = np.repeat(big[..., None], 3, axis=2).astype(np.float32)
    exposures = bs.exposures(3, 2.0, 1.0)
    offsets = [(2, -3), (0, 0), (-1, 2)]
    frames = [
        bs.expose(radiance[20 + dy : 220 + dy, 20 + dx : 220 + dx], h)
        for (dy, dx), h in zip(offsets, exposures, strict=True)
    ]
    result = merge_bracket(frames, exposures, response=true_response, align=True)
    # sorted shortest first: frames 2, 1, 0; frame content at (y + dy, x + dx) needs (dy, dx)
    assert result.shifts.tolist() == [[-1, 2], [0, 0], [2, -3]]
    assert any("aligned" in w for w in result.warnings)
    truth = radiance[20:220, 20:220]
    med, p95 = _errors(result.radiance, truth, ~result.overflow_mask)
    assert med < 0.03 and p95 < 0.08
    with pytest.raises(AlignmentError, match="limit"):
        merge_bracket(frames, exposures, response=true_response, align=True, max_shift_px=1)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"frames": [np.zeros((4, 4, 3), np.uint8)] * 2, "exposures": [1.0, 2.0]}, "response"),
        ({"frames": [np.zeros((4, 4, 3), np.float32)] * 2, "exposures": [1.0]}, "2 frames"),
        ({"frames": [np.zeros((4, 4), np.float32)] * 2, "exposures": [1.0, 2.0]}, "shape"),
        (
            {"frames": [np.zeros((4, 4, 3), np.float32)] * 2, "exposures": [1.0, float("inf")]},
            "positive finite",
        ),
        (
            {
                "frames": [np.zeros((4, 4, 3), np.float32), np.zeros((4, 4, 3), np.uint16)],
                "exposures": [1.0, 2.0],
            },
            "dtype",
        ),
    ],
)
def test_merge_bad_input(kwargs, message):
    with pytest.raises(BracketError, match=message):
        merge_bracket(**kwargs)


def test_relative_exposure_rejects_missing_fnumber():
    with pytest.raises(BracketError, match="f/0"):
        relative_exposure(1 / 125, 0.0, 100)


def _synthetic_camera_bracket():
    camera_mod = pytest.importorskip("ndfield.synthetic.camera")
    scene_mod = pytest.importorskip("ndfield.synthetic.scene")
    camera = camera_mod.SyntheticCamera()
    scene = scene_mod.fisheye_scene(192, seed=2)
    times_s = [2.0**-k for k in range(13, 0, -2)]  # the default card: 1/8192 ... 1/2 s, f/11
    exposures = [relative_exposure(t, 11.0, 100) for t in times_s]
    truth = scene.radiance * camera.vignetting(scene.radiance.shape)[..., None]
    return camera, scene, times_s, exposures, truth


def test_merge_synthetic_camera_jpeg_path():
    camera, scene, times_s, exposures, truth = _synthetic_camera_bracket()
    rng = np.random.default_rng(2)
    frames = [camera.expose_8bit(scene.radiance, t, 11.0, 100, rng) for t in times_s]
    response = response_debevec1997(frames, exposures)
    result = merge_bracket(frames, exposures, response=response)
    assert _finite(result)
    mask = scene.valid_mask & ~result.overflow_mask & ~result.underflow_mask
    med, p95 = _errors(result.radiance, truth, mask)
    assert med <= 0.03 and p95 <= 0.08, (med, p95)
    assert result.overflow_mask[scene.sun_mask].all()


def test_merge_synthetic_camera_raw_path():
    # Linear sensor data: black-subtracted, scaled by the white level, 2x2 RGGB superpixels.
    camera, scene, times_s, exposures, truth = _synthetic_camera_bracket()
    rng = np.random.default_rng(3)
    span = float(camera.white_level - camera.black_level)
    frames = []
    for t in times_s:
        raw = camera.expose_raw(scene.radiance, t, 11.0, 100, rng).astype(np.float32)
        lin = (raw - camera.black_level) / span
        rgb = np.stack(
            [lin[0::2, 0::2], 0.5 * (lin[0::2, 1::2] + lin[1::2, 0::2]), lin[1::2, 1::2]], axis=2
        )
        frames.append(np.clip(rgb, 0.0, None).astype(np.float32))
    result = merge_bracket(frames, exposures)
    truth_half = truth.reshape(96, 2, 96, 2, 3).mean(axis=(1, 3))
    valid = scene.valid_mask.reshape(96, 2, 96, 2).all(axis=(1, 3))
    mask = valid & ~result.overflow_mask & ~result.underflow_mask
    med, p95 = _errors(result.radiance, truth_half, mask)
    assert med <= 0.03 and p95 <= 0.08, (med, p95)
    # linear units: radiance = X / H, so truth * sensitivity, no free scale
    ratio = luminance_cdm2(result.radiance)[mask] / luminance_cdm2(truth_half)[mask]
    assert np.median(ratio) == pytest.approx(camera.sensitivity, rel=0.01)


@pytest.mark.parametrize("raw", [False, True], ids=["jpeg", "dng"])
def test_merge_synthetic_card_files(tmp_path, raw):
    # Real files of the synthetic card: compressed JPEGs (through a recovered curve)
    # and DNGs (linear), decoded as ingest does, against the card's truth radiance.
    card_mod = pytest.importorskip("ndfield.synthetic.card")
    decode = pytest.importorskip("ndfield.capture.decode")
    exif = pytest.importorskip("ndfield.capture.exif")
    from ndfield.io import read_exr

    manifest = card_mod.write_card(tmp_path, brackets=1, size_px=192, seed=4, raw=raw)
    paths = sorted((tmp_path / "DCIM").rglob("*.DNG" if raw else "*.JPG"))
    shots = [exif.read_shot(p) for p in paths]
    frames = []
    for path, shot in zip(paths, shots, strict=True):
        frame = decode.load_frame(path, shot)
        pixels = frame.pixels
        if frame.linear and frame.saturated is not None and frame.saturated.any():
            pixels = pixels.copy()
            pixels[frame.saturated] = 1.0  # sensor saturation: no weight
        frames.append(pixels)
    exposures = [s.relative_exposure for s in shots]
    response = None if raw else response_debevec1997(frames, exposures)
    result = merge_bracket(frames, exposures, response=response)
    assert _finite(result)
    truth, _, _ = read_exr(tmp_path / "truth" / "bracket_0001_radiance.exr")
    truth = truth * manifest.camera.vignetting(truth.shape)[..., None]
    mask = (truth.min(axis=2) > 0) & ~result.overflow_mask & ~result.underflow_mask
    med, p95 = _errors(result.radiance, truth, mask)
    assert med <= 0.03 and p95 <= 0.08, (med, p95)
