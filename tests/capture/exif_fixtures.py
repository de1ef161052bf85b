"""Small EXIF-tagged JPEGs and TIFFs built with Pillow, for the capture tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image
from PIL.TiffImagePlugin import IFDRational

__all__ = ["write_tagged_image"]


def write_tagged_image(
    path: Path,
    *,
    exposure: tuple[int, int] | None = (1, 125),
    fnumber: tuple[int, int] | None = (11, 1),
    iso: int | None = 100,
    when: str | None = "2026:03:01 08:00:00",
    subsec: str | None = None,
    make: str = "NDcam",
    model: str = "Fisheye One",
    serial: str = "0042",
    lens: str = "Circular 8mm",
    rei: int | None = None,
    aperture_value: float | None = None,
    pixels: np.ndarray | None = None,
) -> Path:
    """Write an image with the given EXIF; ``None`` leaves a tag out."""
    if pixels is None:
        pixels = np.full((16, 32, 3), 118, np.uint8)
    image = Image.fromarray(pixels)
    exif = Image.Exif()
    exif[0x010F] = make
    exif[0x0110] = model
    sub = exif.get_ifd(0x8769)
    if exposure is not None:
        sub[0x829A] = IFDRational(*exposure)
    if fnumber is not None:
        sub[0x829D] = IFDRational(*fnumber)
    if iso is not None:
        sub[0x8827] = iso
    if rei is not None:
        sub[0x8830] = 2
        sub[0x8832] = rei
    if aperture_value is not None:
        sub[0x9202] = IFDRational(int(aperture_value * 1000), 1000)
    if when is not None:
        sub[0x9003] = when
    if subsec is not None:
        sub[0x9291] = subsec
    sub[0xA431] = serial
    sub[0xA434] = lens
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() in (".tif", ".tiff"):
        # Pillow's TIFF writer drops the EXIF sub-IFD: store its tags in IFD0,
        # as some raw writers do.
        from PIL.TiffImagePlugin import ImageFileDirectory_v2

        info = ImageFileDirectory_v2()
        for tag, value in list(exif.items()) + list(sub.items()):
            if tag != 0x8769:
                info[tag] = value
        image.save(path, "TIFF", tiffinfo=info)
    else:
        image.save(path, "JPEG", exif=exif, quality=95)
    return path


#: Nominal shutter labels of the default bracket and their exact times 2^-13 ... 2^-1 s.
BRACKET_LABELS = [(1, 8000), (1, 2000), (1, 500), (1, 125), (1, 30), (1, 8), (1, 2)]


def truth_luminance(height: int = 24, width: int = 48) -> np.ndarray:
    """Known scene [cd/m²]: 1 ... 10^6 cd/m² left to right, a 1.6e9 cd/m² sun corner."""
    lum = np.logspace(0.0, 6.0, width)[None, :].repeat(height, 0)
    lum[:3, :3] = 1.6e9
    return lum


def bracket_codes(lum_cdm2: np.ndarray, exposure_s: float, f_number: float = 11.0) -> np.ndarray:
    """8-bit frame of a gamma-2.2 camera that saturates 10^6 cd/m² at 2^-13 s, f/11, ISO 100."""
    k = 11.0**2 / (1e6 * 2.0**-13)
    x = lum_cdm2 * exposure_s / f_number**2 * k
    z = np.round(255.0 * np.clip(x, 0.0, 1.0) ** (1 / 2.2)).astype(np.uint8)
    return np.repeat(z[..., None], 3, axis=2)


def write_jpeg_card(
    card,
    *,
    brackets: int = 2,
    start=None,
    every_s: float = 3600.0,
    first_index: int = 1,
    height: int = 24,
    width: int = 48,
    ext: str = "JPG",
) -> list[list[Path]]:
    """A DCIM card of ``brackets`` 7-frame brackets of :func:`truth_luminance`.

    Returns the files of each bracket.
    """
    from datetime import datetime, timedelta

    start = start or datetime(2026, 3, 1, 8, 0, 0)
    lum = truth_luminance(height, width)
    files, index = [], first_index
    for b in range(brackets):
        when = start + timedelta(seconds=b * every_s)
        members = []
        for i, label in enumerate(BRACKET_LABELS):
            path = Path(card) / "DCIM" / "100NDCAM" / f"IMG_{index:04d}.{ext}"
            write_tagged_image(
                path,
                exposure=label,
                when=when.strftime("%Y:%m:%d %H:%M:%S"),
                pixels=bracket_codes(lum, 2.0 ** (-13 + 2 * i)),
            )
            members.append(path)
            index += 1
            when += timedelta(seconds=1)
        files.append(members)
    return files


def write_true_response(path: Path, camera: str = "NDcam_Fisheye-One_0042") -> Path:
    """The exact ``.rsp`` of :func:`bracket_codes`'s gamma-2.2 camera (g(128) = 0)."""
    from ndfield.capture.debevec1997 import CameraResponse

    z = np.arange(256, dtype=np.float64)
    g = 2.2 * (np.log(np.maximum(z, 0.5)) - np.log(128.0))
    curve = np.repeat(g[None, :], 3, axis=0)
    CameraResponse(curve, camera, {"method": "analytic gamma 2.2"}).save(path)
    return path


#: XYZ (D65) -> linear sRGB, so a DNG with this ColorMatrix1 has camera RGB = linear sRGB.
_XYZ_TO_SRGB = np.array(
    [
        [3.2404542, -1.5371385, -0.4985314],
        [-0.9692660, 1.8760108, 0.0415560],
        [0.0556434, -0.2040259, 1.0572252],
    ]
)


def mosaic_rggb(rgb: np.ndarray) -> np.ndarray:
    """RGGB Bayer mosaic (H, W) of an (H, W, 3) image."""
    out = np.empty(rgb.shape[:2], dtype=np.float64)
    out[0::2, 0::2] = rgb[0::2, 0::2, 0]
    out[0::2, 1::2] = rgb[0::2, 1::2, 1]
    out[1::2, 0::2] = rgb[1::2, 0::2, 1]
    out[1::2, 1::2] = rgb[1::2, 1::2, 2]
    return out


def write_tagged_dng(
    path: Path,
    fraction: np.ndarray,
    *,
    exposure: tuple[int, int] | None = (1, 125),
    fnumber: tuple[int, int] | None = (11, 1),
    iso: int = 100,
    when: str = "2026:03:01 08:00:00",
    black: int = 512,
    white: int = 16383,
) -> Path:
    """A minimal uncompressed RGGB DNG (LibRaw needs at least 22x22 pixels).

    ``fraction`` is the (H, W) mosaic as a fraction of the white level above
    black (values above 1 clip at the white level).
    """
    import tifffile

    dn = np.clip(np.round(black + fraction * (white - black)), 0, white).astype(np.uint16)

    def srational(values):
        return [v for x in values for v in (int(round(x * 1_000_000)), 1_000_000)]

    tags = [
        (50706, "B", 4, (1, 4, 0, 0), True),  # DNGVersion
        (50707, "B", 4, (1, 1, 0, 0), True),  # DNGBackwardVersion
        (50708, "s", 0, "NDcam Raw One", True),  # UniqueCameraModel
        (33421, "H", 2, (2, 2), True),  # CFARepeatPatternDim
        (33422, "B", 4, (0, 1, 1, 2), True),  # CFAPattern: RGGB
        (50710, "B", 3, (0, 1, 2), True),  # CFAPlaneColor
        (50711, "H", 1, 1, True),  # CFALayout
        (50713, "H", 2, (1, 1), True),  # BlackLevelRepeatDim
        (50714, "H", 1, black, True),  # BlackLevel
        (50717, "H", 1, white, True),  # WhiteLevel
        (50721, "2i", 9, srational(_XYZ_TO_SRGB.ravel()), True),  # ColorMatrix1
        (50728, "2I", 3, srational((1, 1, 1)), True),  # AsShotNeutral
        (50778, "H", 1, 21, True),  # CalibrationIlluminant1: D65
        (271, "s", 0, "NDcam", True),
        (272, "s", 0, "Raw One", True),
        (34855, "H", 1, iso, True),
        (36867, "s", 0, when, True),
        (42033, "s", 0, "0042", True),  # BodySerialNumber
    ]
    if exposure is not None:
        tags.append((33434, "2I", 1, exposure, True))
    if fnumber is not None:
        tags.append((33437, "2I", 1, fnumber, True))
    path.parent.mkdir(parents=True, exist_ok=True)
    tifffile.imwrite(path, dn, photometric=32803, extratags=tags, subfiletype=0, metadata=None)
    return path


def write_dng_card(card, *, brackets: int = 1, height: int = 32, width: int = 64):
    """A card of 7-frame DNG brackets of :func:`truth_luminance` (linear sensor)."""
    from datetime import datetime, timedelta

    lum = truth_luminance(height, width)
    k = 11.0**2 / (1e6 * 2.0**-13)  # 10^6 cd/m² reaches the white level at 2^-13 s
    files, index = [], 1
    for b in range(brackets):
        when = datetime(2026, 3, 1, 8, 0, 0) + timedelta(hours=b)
        members = []
        for i, label in enumerate(BRACKET_LABELS):
            x = lum * 2.0 ** (-13 + 2 * i) / 121.0 * k
            path = Path(card) / "DCIM" / "100NDCAM" / f"IMG_{index:04d}.DNG"
            grey = np.repeat(x[..., None], 3, axis=2)
            write_tagged_dng(
                path, mosaic_rggb(grey), exposure=label, when=when.strftime("%Y:%m:%d %H:%M:%S")
            )
            members.append(path)
            index += 1
            when += timedelta(seconds=1)
        files.append(members)
    return files
