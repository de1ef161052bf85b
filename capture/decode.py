"""Decode one camera frame for merging.

* JPEG and 8-bit TIFF: the (H, W, 3) uint8 RGB code values, exactly as stored
  (no EXIF rotation, no colour management); the camera response maps them to
  relative exposure later.  JPEGs are decoded with libjpeg-turbo through
  simplejpeg in strict mode: a recoverable libjpeg error ("Corrupt JPEG data:
  premature end of data segment", "... extraneous bytes before marker"), which
  other readers (Pillow, OpenCV) pass over by painting the missing blocks grey,
  makes the frame a :class:`DecodeError`.  The pixels are those Pillow gives
  (the same library, the same integer IDCT and upsampling).  Flipped bits that
  keep the entropy-coded data in step are not seen by any decoder; the pixel
  checks of :mod:`ndfield.capture.frame_checks` find those frames.
* Raw (every format LibRaw reads): **linear** sensor data through rawpy, with
  no tone curve, no auto-brightening and a fixed white balance::

      postprocess(gamma=(1, 1), no_auto_bright=True, output_bps=16,
                  use_camera_wb=False, use_auto_wb=False, user_wb=<daylight>,
                  output_color=sRGB, user_flip=0,
                  highlight_mode=Clip, adjust_maximum_thr=0)

  ``adjust_maximum_thr=0`` matters: LibRaw's default (0.75) rescales each
  frame by its own maximum and breaks the exposure ratios of a bracket.
  The fixed white balance is the file's daylight multipliers (normalised to
  green = 1), or unity where LibRaw has none, so every frame of a bracket gets
  the same one.  The output is linear RGB with sRGB (Rec. 709) primaries, or
  the camera's own primaries with ``color="raw"``.  LibRaw has already
  subtracted the black level and scaled the white level to 65535, times
  ``1/min(wb)`` (it normalises the multipliers to the smallest); the result is
  multiplied by ``min(wb)/65535`` to float32, so 1.0 is the green white level.
  The saturation mask comes from the undemosaiced ``raw_image_visible``: a
  pixel is saturated when any CFA site of its 2×2 cell (the Bayer quad at even
  row and column) is at or above the white level, or when LibRaw
  clipped one of its output channels (a channel with a white-balance
  multiplier above the smallest clips below the sensor white level).

Files are read once into memory (read-only) and never modified.  A truncated
or corrupt file raises :class:`DecodeError` naming the file.

Public objects
--------------
Frame, DecodeError, load_frame
"""

from __future__ import annotations

import dataclasses
import io
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ndfield.capture.exif import ShotInfo, file_kind

__all__ = ["Frame", "DecodeError", "load_frame"]


class DecodeError(Exception):
    """A frame that cannot be decoded (truncated, corrupt or unsupported)."""

    def __init__(self, path: str | os.PathLike[str], message: str):
        self.path = Path(path)
        self.reason = message
        super().__init__(f"{self.path}: {message}")


@dataclasses.dataclass
class Frame:
    """Decoded pixels of one frame.

    Attributes
    ----------
    path : Path
        Source file.
    pixels : ndarray (H, W, 3)
        uint8 code values (JPEG/TIFF); for raw, float32 linear values in
        [0, 1] relative to the green white level, or uint16 (see
        ``value_scale``) with saturated pixels at 65535.
    linear : bool
        True for raw data (no response curve needed).
    saturated : ndarray (H, W) bool or None
        Raw only: pixels at or above the sensor white level.
    primaries : str
        ``"srgb"`` or ``"raw"`` (camera primaries) for raw data; ``"srgb"``
        (assumed) for JPEG/TIFF.
    black_level, white_level : float or None
        Raw only: mean black level and white level [sensor units].
    value_scale : float
        Factor from ``pixels`` (uint16 read as value / 65535) to the fraction of
        the green white level; 1 for float32 and 8-bit frames.
    """

    path: Path
    pixels: NDArray[np.generic]
    linear: bool
    saturated: NDArray[np.bool_] | None = None
    primaries: str = "srgb"
    black_level: float | None = None
    white_level: float | None = None
    value_scale: float = 1.0

    @property
    def shape(self) -> tuple[int, int]:
        return int(self.pixels.shape[0]), int(self.pixels.shape[1])


def load_frame(
    path: str | os.PathLike[str],
    shot: ShotInfo | None = None,
    *,
    color: str = "srgb",
    data: bytes | None = None,
    raw_dtype: str = "float32",
) -> Frame:
    """Decode one frame.

    Parameters
    ----------
    path : path-like
        JPEG, TIFF or raw file (opened read-only).
    shot : ShotInfo, optional
        Its metadata (only ``kind`` is used); the extension decides otherwise.
    color : {"srgb", "raw"}
        Raw output primaries: linear sRGB, or the camera's raw colour space.
    data : bytes, optional
        File content if already read.
    raw_dtype : {"float32", "uint16"}
        Raw output: float32 in [0, 1] (1 = green white level), or the 16-bit
        LibRaw output with saturated pixels set to 65535 and
        :attr:`Frame.value_scale` holding the factor to the green white level
        (half the memory: a 24 MP frame is 144 MB instead of 288 MB).

    Returns
    -------
    Frame

    Raises
    ------
    DecodeError
        Truncated, corrupt or unsupported files, naming the file.
    """
    path = Path(path)
    kind = shot.kind if shot is not None else file_kind(path)
    if kind is None:
        raise DecodeError(path, f"not a camera image (extension {path.suffix!r})")
    if data is None:
        try:
            with open(path, "rb") as handle:
                data = handle.read()
        except OSError as error:
            raise DecodeError(path, f"cannot read file: {error.strerror or error}") from error
    if not data:
        raise DecodeError(path, "file is empty")
    if kind == "raw":
        return _load_raw(path, data, color, raw_dtype)
    return _load_8bit(path, data, kind)


def _load_jpeg(path: Path, data: bytes) -> Frame:
    """Decode a JPEG strictly: any libjpeg warning (corrupt data) is a :class:`DecodeError`."""
    import simplejpeg

    if data.rstrip(b"\x00").rfind(b"\xff\xd9") < 0:
        raise DecodeError(path, "JPEG is truncated (no end-of-image marker)")
    try:
        colorspace = simplejpeg.decode_jpeg_header(data)[2]
    except ValueError as error:
        raise DecodeError(path, f"cannot decode JPEG: {error}") from None
    if colorspace.upper() in ("CMYK", "YCCK"):
        raise DecodeError(path, "CMYK images are not supported (8-bit RGB only)")
    try:
        rgb = simplejpeg.decode_jpeg(data, colorspace="RGB", strict=True)
    except ValueError as error:
        text = str(error)
        if "corrupt" in text.lower() or "premature" in text.lower():
            reason = (
                f"corrupt JPEG data ({text}): part of the image was lost or damaged "
                "(a copy cut short, or a failing card); frame left out"
            )
        else:
            reason = f"cannot decode JPEG: {text}"
        raise DecodeError(path, reason) from None
    return Frame(path=path, pixels=np.ascontiguousarray(rgb), linear=False, primaries="srgb")


def _load_8bit(path: Path, data: bytes, kind: str) -> Frame:
    from PIL import Image

    if kind == "jpeg":
        return _load_jpeg(path, data)
    try:
        with Image.open(io.BytesIO(data)) as image:
            bits = getattr(image, "tag_v2", {}).get(258) if kind == "tiff" else None
            if bits is not None and max(np.atleast_1d(bits)) > 8:
                # Pillow would silently keep only the high byte of 16-bit RGB
                raise DecodeError(
                    path, f"{max(np.atleast_1d(bits))}-bit TIFF: only 8-bit TIFF is supported"
                )
            image.load()  # raises on truncated data (LOAD_TRUNCATED_IMAGES is off)
            if image.mode in ("I;16", "I;16B", "I;16L", "I", "F") or (
                image.mode not in ("RGB", "RGBA", "L", "P", "CMYK")
            ):
                raise DecodeError(path, f"{image.mode} images are not supported (8-bit RGB only)")
            if image.mode == "CMYK":
                raise DecodeError(path, "CMYK images are not supported (8-bit RGB only)")
            rgb = np.asarray(image.convert("RGB"), dtype=np.uint8)
    except DecodeError:
        raise
    except (OSError, SyntaxError, ValueError) as error:
        raise DecodeError(path, f"cannot decode {kind.upper()}: {error}") from None
    return Frame(path=path, pixels=np.ascontiguousarray(rgb), linear=False, primaries="srgb")


def _load_raw(path: Path, data: bytes, color: str, raw_dtype: str = "float32") -> Frame:
    import cv2
    import rawpy

    if color not in ("srgb", "raw"):
        raise ValueError(f"color must be 'srgb' or 'raw', got {color!r}")
    if raw_dtype not in ("float32", "uint16"):
        raise ValueError(f"raw_dtype must be 'float32' or 'uint16', got {raw_dtype!r}")
    try:
        with rawpy.imread(io.BytesIO(data)) as raw:
            white = float(raw.white_level)
            blacks = np.asarray(raw.black_level_per_channel, dtype=np.float64)
            if not white > float(blacks.max(initial=0.0)):
                raise DecodeError(path, f"bad raw levels: white {white:g} <= black {blacks}")
            wb = _daylight_multipliers(raw.daylight_whitebalance)
            sat_sites = _saturated_sites(raw, white)
            rgb16 = raw.postprocess(
                gamma=(1, 1),
                no_auto_bright=True,
                output_bps=16,
                use_camera_wb=False,
                use_auto_wb=False,
                user_wb=wb,
                output_color=rawpy.ColorSpace.sRGB if color == "srgb" else rawpy.ColorSpace.raw,
                user_flip=0,
                highlight_mode=rawpy.HighlightMode.Clip,
                adjust_maximum_thr=0.0,
            )
    except DecodeError:
        raise
    except (rawpy.LibRawError, OSError, ValueError) as error:
        reason = f"cannot decode raw file: {type(error).__name__}: {error}"
        raise DecodeError(path, reason) from None

    mask = _saturated_pixels(sat_sites, rgb16)
    # LibRaw normalises the multipliers to their smallest, so green (multiplier 1)
    # came out scaled by 1/min(wb): min(wb) brings 1.0 back to the green white level.
    value_scale = float(min(wb))
    if raw_dtype == "uint16":
        # saturated pixels to 65535 in every channel (OR with all ones), in place
        pixels = rgb16
        if mask.any():
            cv2.bitwise_or(rgb16, (65535, 65535, 65535, 0), dst=rgb16, mask=mask.view(np.uint8))
    else:
        pixels = rgb16.astype(np.float32)
        pixels *= np.float32(value_scale / 65535.0)
        value_scale = 1.0
    return Frame(
        path=path,
        pixels=pixels,
        linear=True,
        saturated=mask,
        primaries=color,
        black_level=float(blacks.mean()),
        white_level=white,
        value_scale=value_scale,
    )


def _daylight_multipliers(daylight_whitebalance: Sequence[float]) -> list[float]:
    """LibRaw's daylight white balance as four multipliers relative to green.

    Missing, non-finite or non-positive values give no white balance (all 1).
    """
    daylight = np.asarray(daylight_whitebalance, dtype=np.float64)
    if daylight.size < 3 or not np.all(np.isfinite(daylight[:3])) or daylight[1] <= 0:
        return [1.0, 1.0, 1.0, 1.0]
    d = daylight[:4] if daylight.size >= 4 else np.append(daylight[:3], daylight[1])
    if d[3] <= 0:
        d[3] = d[1]
    wb = [float(v) for v in (d / d[1])]
    return wb if min(wb) > 0 else [1.0, 1.0, 1.0, 1.0]


def _saturated_sites(raw: Any, white: float) -> NDArray[np.bool_]:
    """CFA sites at their channel's white level (the camera's per-channel levels
    when it gives them, else the overall white level)."""
    visible = np.asarray(raw.raw_image_visible)
    thresholds = np.asarray(raw.camera_white_level_per_channel or [], dtype=np.float64)
    if thresholds.size >= 4 and np.all(thresholds > 0):
        colors = np.asarray(raw.raw_colors_visible)  # only needed here
        return visible >= thresholds[np.clip(colors, 0, thresholds.size - 1)]
    return visible >= white


def _saturated_pixels(sat_sites: NDArray[np.bool_], rgb16: NDArray[np.uint16]) -> NDArray[np.bool_]:
    """Pixels of the demosaicked picture that are saturated.

    A pixel is saturated if any CFA site of its 2x2 Bayer cell is at the white
    level, or if LibRaw clipped any of its channels at 65535 (a white-balanced
    channel clips below the sensor white level).
    """
    import cv2

    height, width = rgb16.shape[:2]
    if sat_sites.any():
        mask = _quad_any(sat_sites)
    else:  # short exposures: no site at the white level
        mask = np.zeros(sat_sites.shape, dtype=bool)
    if mask.shape != (height, width):
        mask = cv2.resize(mask.view(np.uint8), (width, height), interpolation=cv2.INTER_NEAREST) > 0
    unclipped = cv2.inRange(rgb16, (0, 0, 0), (65534, 65534, 65534))  # 255: no channel at 65535
    return mask | (unclipped == 0)


def _quad_any(sites: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """True for every pixel of a 2x2 cell (at even row/column) with any True site."""
    import cv2

    h, w = sites.shape
    if h % 2 or w % 2:
        padded = np.zeros((h + h % 2, w + w % 2), dtype=bool)
        padded[:h, :w] = sites
        sites = padded
    # OR of the four CFA sites of each cell, from strided views (no copies)
    cells = (sites[0::2, 0::2] | sites[0::2, 1::2]) | (sites[1::2, 0::2] | sites[1::2, 1::2])
    # each cell to its 2x2 pixels: nearest-neighbour at exactly twice the size
    full = cv2.resize(
        cells.view(np.uint8), (sites.shape[1], sites.shape[0]), interpolation=cv2.INTER_NEAREST
    )
    return np.ascontiguousarray(full.view(bool)[:h, :w])
