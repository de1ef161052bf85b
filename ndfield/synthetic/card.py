"""Write a synthetic camera card: bracketed fisheye JPEGs or DNGs with real EXIF, plus truth.

:func:`write_card` lays out a card as a camera would::

    OUT/DCIM/100NDCAM/IMG_0001.JPG ... (or .DNG with ``raw=True``)
    OUT/truth/manifest.json           what was shot, and the truth to score against
    OUT/truth/bracket_0001_radiance.exr   true scene radiance [W sr⁻¹ m⁻²]
    OUT/truth/bracket_0001_overflow.png   pixels saturated in every exposure (255)

(the JPEG/DNG numbering continues across brackets: IMG_0008 starts bracket 2 of a
7-frame default).

JPEGs carry EXIF written with Pillow (IFD0 Make, Model, DateTime, Orientation;
Exif IFD ExposureTime, FNumber, ISOSpeedRatings, DateTimeOriginal,
SubSecTimeOriginal, BodySerialNumber, LensMake, LensModel, FocalLength ...).
DNGs are uncompressed 16-bit CFA (RGGB) DNG 1.4 files with BlackLevel,
WhiteLevel, ColorMatrix1 (XYZ → linear sRGB, D65, since the camera sees linear
sRGB), AsShotNeutral (1, 1, 1) and the same Exif IFD, readable by LibRaw/rawpy
(``raw.other`` gives shutter, aperture, ISO and timestamp).

Exposure times follow real cameras: the *actual* times are exact powers of two
(2⁻¹³ … 2⁻¹ s by default, 2-EV steps) while EXIF holds the *nominal* 1/3-stop
series value (1/8000, 1/2000, 1/500, 1/125, 1/30, 1/8, 1/2 s).  The f-number and
ISO written to EXIF are the ones the synthetic lens and sensor really use.
A per-frame exposure error (``exposure_errors`` / ``exposure_jitter``) makes the
actual exposure differ from the nominal one by a known factor, and the handheld
option moves the scene by a known sub-pixel shift in every frame but the middle
one of a bracket.

The capture time of a bracket is the camera clock (a naive local datetime) at
its first frame; frames follow each other after their exposure time plus 0.25 s.

Faulty cards for ingest tests: :func:`write_faulty_card` (one bracket per fault),
:func:`truncate_file`, :func:`remove_exif_tag` and :func:`damage_file` (seeded byte
edits: scan data cut with the end marker kept, flipped bits, zeroed blocks).
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import os
import struct
from collections.abc import Callable, Sequence
from datetime import datetime, timedelta
from fractions import Fraction
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ndfield.io import ImageMeta, atomic_path, write_bytes_atomic, write_exr
from ndfield.synthetic.camera import SyntheticCamera
from ndfield.synthetic.scene import FISHEYE_VIEW, SyntheticScene, fisheye_scene

__all__ = [
    "CardSpec",
    "BracketTruth",
    "CardManifest",
    "write_card",
    "write_faulty_card",
    "truncate_file",
    "remove_exif_tag",
    "damage_file",
    "DAMAGE_MODES",
    "nominal_exposure_s",
    "DEFAULT_EXPOSURES_S",
    "FAULTS",
    "EXPOSURE_TIME_TAG",
    "F_NUMBER_TAG",
    "ISO_TAG",
]

#: Actual exposure times of the default bracket: 2⁻¹³ … 2⁻¹ s in 2-EV steps [s].
DEFAULT_EXPOSURES_S: tuple[float, ...] = tuple(2.0**-k for k in range(13, 0, -2))

#: Faults :func:`write_faulty_card` writes, one bracket each, in this order.
FAULTS: tuple[str, ...] = (
    "truncated",
    "missing_exposure_time",
    "mixed_aperture",
    "mixed_iso",
    "lone_shot",
    "unordered",
)

EXPOSURE_TIME_TAG = 0x829A
F_NUMBER_TAG = 0x829D
ISO_TAG = 0x8827
_EXIF_IFD_TAG = 0x8769
_FOLDER = Path("DCIM") / "100NDCAM"
_FRAME_GAP_S = 0.25
_MIN_RAW_PX = 24  # LibRaw treats smaller images as not raw

# Nominal shutter speeds of the 1/3-stop series, index k = 3 log2(t) from -39 (2⁻¹³ s).
_NOMINAL_SERIES = (
    "1/8000 1/6400 1/5000 1/4000 1/3200 1/2500 1/2000 1/1600 1/1250 1/1000 1/800 1/640 "
    "1/500 1/400 1/320 1/250 1/200 1/160 1/125 1/100 1/80 1/60 1/50 1/40 1/30 1/25 1/20 "
    "1/15 1/13 1/10 1/8 1/6 1/5 1/4 3/10 2/5 1/2 3/5 4/5 1 13/10 8/5 2 5/2 16/5 4 5 6 8 "
    "10 13 15 20 25 30"
).split()
_NOMINAL_FIRST_THIRD_STOP = -39

# XYZ (D65) to linear sRGB: the ColorMatrix1 of a camera that sees linear sRGB.
_XYZ_TO_SRGB = (
    (3.2404542, -1.5371385, -0.4985314),
    (-0.9692660, 1.8760108, 0.0415560),
    (0.0556434, -0.2040259, 1.0572252),
)


def nominal_exposure_s(actual_s: float) -> Fraction:
    """The nominal shutter speed a camera writes to EXIF for an actual time [s].

    Times within 1/6 stop of the 1/3-stop series (1/8000 s … 30 s) map to the
    series value; others are written as the exact time (as a close fraction).

    Examples
    --------
    >>> str(nominal_exposure_s(2**-7)), str(nominal_exposure_s(0.5))
    ('1/125', '1/2')
    """
    if not math.isfinite(actual_s) or actual_s <= 0:
        raise ValueError(f"exposure time must be positive, got {actual_s}")
    third_stop = 3.0 * math.log2(actual_s)
    k = round(third_stop)
    index = k - _NOMINAL_FIRST_THIRD_STOP
    if abs(third_stop - k) < 0.5 and 0 <= index < len(_NOMINAL_SERIES):
        return Fraction(_NOMINAL_SERIES[index])
    if actual_s < 1:
        return Fraction(1, max(1, round(1.0 / actual_s)))
    return Fraction(actual_s).limit_denominator(10)


# --------------------------------------------------------------------------- manifest


@dataclasses.dataclass
class BracketTruth:
    """One bracket on the card and its truth.

    Attributes
    ----------
    index : int
        Bracket number on the card, from 1.
    capture_time : datetime
        Camera clock (naive, local) at the first frame.
    files : list of Path
        Every file of the bracket in shooting order (JPEG and/or DNG).
    exposures_s : list of float
        Actual exposure time of each frame, exposure error included [s].
    nominal_exposures_s : list of float
        ExposureTime written to EXIF [s] (NaN where the tag was left out).
    f_number : float
        Aperture of the bracket (of its first frame).
    iso : float
        ISO speed of the bracket (of its first frame).
    f_numbers, isos : list of float
        Aperture and ISO of each frame.
    frame_times : list of datetime
        Camera clock at each frame.
    exposure_factors : list of float
        Actual over nominal-series exposure (1 without an exposure error).
    shifts_px : list of (float, float)
        Handheld shift ``(dx, dy)`` of the scene in each frame [px].
    truth_radiance_path : Path
        EXR of the true scene radiance [W sr⁻¹ m⁻²] (planes ``valid``, ``sun``, ``overflow``).
    overflow_truth : Path or None
        PNG mask (255) of pixels saturated, in some channel, in every frame (JPEG 255,
        or the raw white level on DNG-only cards; noise-free, without handheld shift).
        The truth EXR also holds it as plane ``overflow``, and the pixels saturated in
        all three channels as ``overflow_all``.
    radiance_scale : float
        ``N² / (k S / 100)`` of the bracket: radiance [W sr⁻¹ m⁻²] =
        ``radiance_scale · X / t / V(θ)`` for relative exposure ``X``; equivalently
        ``ln(L V) = g(z) − ln t − ln(1 / radiance_scale)``.
    sun_xy_px : (float, float) or None
        Centre of the solar disc [px] (integers are pixel centres).
    fault : str or None
        The fault written into this bracket (see :data:`FAULTS`), None when sound.
    fault_files : list of Path
        Files that carry the fault.
    raw_files, jpeg_files : list of Path
        The DNG and JPEG files among ``files``.
    """

    index: int
    capture_time: datetime
    files: list[Path]
    exposures_s: list[float]
    nominal_exposures_s: list[float]
    f_number: float
    iso: float
    f_numbers: list[float]
    isos: list[float]
    frame_times: list[datetime]
    exposure_factors: list[float]
    shifts_px: list[tuple[float, float]]
    truth_radiance_path: Path
    overflow_truth: Path | None
    radiance_scale: float
    sun_xy_px: tuple[float, float] | None = None
    fault: str | None = None
    fault_files: list[Path] = dataclasses.field(default_factory=list)
    raw_files: list[Path] = dataclasses.field(default_factory=list)
    jpeg_files: list[Path] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class CardManifest:
    """What :func:`write_card` put on a card; saved as ``truth/manifest.json``.

    Attributes
    ----------
    root : Path
        The card folder.
    camera : SyntheticCamera
        The camera (true response, vignetting, sensitivity, noise, levels).
    brackets : list of BracketTruth
    size_px : int
        Fisheye width and height [px].
    projection, view : str
        Image geometry of the frames and truth (equidistant 180° fisheye, ``-vta``).
    seed : int
    """

    root: Path
    camera: SyntheticCamera
    brackets: list[BracketTruth]
    size_px: int
    projection: str = "fisheye"
    view: str | None = None
    seed: int = 0

    @property
    def path(self) -> Path:
        """Where the manifest is stored."""
        return self.root / "truth" / "manifest.json"

    def all_files(self) -> list[Path]:
        """Every image file on the card, in shooting order."""
        return [file for bracket in self.brackets for file in bracket.files]

    def save(self) -> Path:
        """Write ``truth/manifest.json`` atomically (paths relative to the card)."""
        root = self.root

        def rel(path: Path | None) -> str | None:
            return None if path is None else Path(path).relative_to(root).as_posix()

        brackets = []
        for b in self.brackets:
            entry = dataclasses.asdict(b)
            for key in ("files", "fault_files", "raw_files", "jpeg_files"):
                entry[key] = [rel(p) for p in getattr(b, key)]
            entry["truth_radiance_path"] = rel(b.truth_radiance_path)
            entry["overflow_truth"] = rel(b.overflow_truth)
            entry["capture_time"] = b.capture_time.isoformat()
            entry["frame_times"] = [t.isoformat() for t in b.frame_times]
            entry["nominal_exposures_s"] = [
                None if math.isnan(v) else v for v in b.nominal_exposures_s
            ]
            brackets.append(entry)
        document = {
            "format": "ndfield-synthetic-card/1",
            "size_px": self.size_px,
            "projection": self.projection,
            "view": self.view,
            "seed": self.seed,
            "camera": self.camera.to_dict(),
            "true_inverse_log_response": self.camera.inverse_log_response().tolist(),
            "brackets": brackets,
        }
        write_bytes_atomic(self.path, (json.dumps(document, indent=1) + "\n").encode())
        return self.path

    @classmethod
    def load(cls, out_dir: str | os.PathLike[str]) -> CardManifest:
        """Read ``OUT/truth/manifest.json`` back (paths made absolute under ``out_dir``)."""
        root = Path(out_dir)
        source = root / "truth" / "manifest.json"
        try:
            document = json.loads(source.read_text())
        except (OSError, ValueError) as error:
            raise ValueError(f"{source}: not a readable card manifest ({error})") from error

        def path(value: str | None) -> Path | None:
            return None if value is None else root / value

        brackets = []
        for entry in document["brackets"]:
            for key in ("files", "fault_files", "raw_files", "jpeg_files"):
                entry[key] = [root / p for p in entry.get(key, [])]
            entry["truth_radiance_path"] = path(entry["truth_radiance_path"])
            entry["overflow_truth"] = path(entry.get("overflow_truth"))
            entry["capture_time"] = datetime.fromisoformat(entry["capture_time"])
            entry["frame_times"] = [datetime.fromisoformat(t) for t in entry["frame_times"]]
            entry["nominal_exposures_s"] = [
                math.nan if v is None else float(v) for v in entry["nominal_exposures_s"]
            ]
            entry["shifts_px"] = [tuple(s) for s in entry["shifts_px"]]
            if entry.get("sun_xy_px") is not None:
                entry["sun_xy_px"] = tuple(entry["sun_xy_px"])
            brackets.append(BracketTruth(**entry))
        return cls(
            root=root,
            camera=SyntheticCamera.from_dict(document["camera"]),
            brackets=brackets,
            size_px=int(document["size_px"]),
            projection=document.get("projection", "fisheye"),
            view=document.get("view"),
            seed=int(document.get("seed", 0)),
        )


# --------------------------------------------------------------------------- frames


@dataclasses.dataclass
class _Frame:
    exposure_s: float  # actual, error included
    series_s: float  # the exact power-of-two time the nominal value stands for
    f_number: float
    iso: float
    shift_px: tuple[float, float] = (0.0, 0.0)
    omit_tags: frozenset[int] = frozenset()


def _rational(value: float, max_den: int = 10000) -> tuple[int, int]:
    fraction = Fraction(value).limit_denominator(max_den)
    return fraction.numerator, fraction.denominator


def _exif_datetime(moment: datetime) -> tuple[str, str]:
    return moment.strftime("%Y:%m:%d %H:%M:%S"), f"{moment.microsecond // 10000:02d}"


def _jpeg_exif(camera: SyntheticCamera, frame: _Frame, moment: datetime, shape) -> bytes:
    from PIL import Image, TiffImagePlugin

    stamp, subsec = _exif_datetime(moment)
    exif = Image.Exif()
    exif[0x010F] = camera.make
    exif[0x0110] = camera.model
    exif[0x0112] = 1  # Orientation: top-left
    exif[0x0131] = "ndfield synthetic camera"
    exif[0x0132] = stamp
    ifd = exif.get_ifd(_EXIF_IFD_TAG)
    nominal = nominal_exposure_s(frame.series_s)
    values = {
        EXPOSURE_TIME_TAG: TiffImagePlugin.IFDRational(nominal.numerator, nominal.denominator),
        F_NUMBER_TAG: TiffImagePlugin.IFDRational(*_rational(frame.f_number, 10)),
        0x8822: 1,  # ExposureProgram: manual
        ISO_TAG: int(round(frame.iso)),
        0x9000: b"0232",
        0x9003: stamp,
        0x9004: stamp,
        0x9291: subsec,
        0x9292: subsec,
        0x920A: TiffImagePlugin.IFDRational(*_rational(camera.focal_length_mm, 10)),
        0xA001: 1,  # ColorSpace sRGB
        0xA002: int(shape[1]),
        0xA003: int(shape[0]),
        0xA402: 2,  # ExposureMode: auto bracket
        0xA403: 1,  # WhiteBalance: manual
        0xA431: camera.serial,
        0xA433: camera.lens_make,
        0xA434: camera.lens_model,
    }
    for tag, value in values.items():
        if tag not in frame.omit_tags:
            ifd[tag] = value
    return exif.tobytes()


def _encode_jpeg(z: NDArray[np.uint8], exif: bytes, quality: int) -> bytes:
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(z, mode="RGB").save(
        buffer, format="JPEG", quality=quality, subsampling=0, exif=exif
    )
    return buffer.getvalue()


# TIFF field types and their sizes.
_BYTE, _ASCII, _SHORT, _LONG, _RATIONAL, _UNDEFINED, _SRATIONAL = 1, 2, 3, 4, 5, 7, 10
_TYPE_SIZE = {_BYTE: 1, _ASCII: 1, _SHORT: 2, _LONG: 4, _RATIONAL: 8, _UNDEFINED: 1, _SRATIONAL: 8}


def _entry(tag: int, kind: int, values) -> tuple[int, int, int, bytes]:
    if kind == _ASCII:
        data = values.encode("ascii", "replace") + b"\0"
        return tag, kind, len(data), data
    if kind == _UNDEFINED:
        return tag, kind, len(values), bytes(values)
    values = list(values)
    if kind == _BYTE:
        return tag, kind, len(values), bytes(values)
    if kind == _SHORT:
        return tag, kind, len(values), struct.pack(f"<{len(values)}H", *values)
    if kind == _LONG:
        return tag, kind, len(values), struct.pack(f"<{len(values)}I", *values)
    fmt = "I" if kind == _RATIONAL else "i"
    flat = [int(part) for pair in values for part in pair]
    return tag, kind, len(values), struct.pack(f"<{len(flat)}{fmt}", *flat)


def _pack_ifd(entries, offset: int, next_ifd: int = 0) -> bytes:
    """One IFD at file ``offset``, its out-of-line values right after it."""
    entries = sorted(entries, key=lambda e: e[0])
    data_offset = offset + 2 + 12 * len(entries) + 4
    table = [struct.pack("<H", len(entries))]
    extra = bytearray()
    for tag, kind, count, data in entries:
        if len(data) <= 4:
            table.append(struct.pack("<HHI", tag, kind, count) + data.ljust(4, b"\0"))
        else:
            if (data_offset + len(extra)) % 2:
                extra += b"\0"
            table.append(struct.pack("<HHII", tag, kind, count, data_offset + len(extra)))
            extra += data
    table.append(struct.pack("<I", next_ifd))
    return b"".join(table) + bytes(extra)


def _dng_bytes(
    camera: SyntheticCamera, frame: _Frame, moment: datetime, mosaic: NDArray[np.uint16]
) -> bytes:
    """An uncompressed 16-bit CFA DNG 1.4 of ``mosaic`` with a full Exif IFD."""
    height, width = mosaic.shape
    pixels = np.ascontiguousarray(mosaic, dtype="<u2").tobytes()
    stamp, subsec = _exif_datetime(moment)
    nominal = nominal_exposure_s(frame.series_s)
    exif_entries = [
        _entry(EXPOSURE_TIME_TAG, _RATIONAL, [(nominal.numerator, nominal.denominator)]),
        _entry(F_NUMBER_TAG, _RATIONAL, [_rational(frame.f_number, 10)]),
        _entry(0x8822, _SHORT, [1]),
        _entry(ISO_TAG, _SHORT, [int(round(frame.iso))]),
        _entry(0x9000, _UNDEFINED, b"0232"),
        _entry(0x9003, _ASCII, stamp),
        _entry(0x9004, _ASCII, stamp),
        _entry(0x9291, _ASCII, subsec),
        _entry(0x9292, _ASCII, subsec),
        _entry(0x920A, _RATIONAL, [_rational(camera.focal_length_mm, 10)]),
        _entry(0xA402, _SHORT, [2]),
        _entry(0xA403, _SHORT, [1]),
        _entry(0xA431, _ASCII, camera.serial),
        _entry(0xA433, _ASCII, camera.lens_make),
        _entry(0xA434, _ASCII, camera.lens_model),
    ]
    exif_entries = [e for e in exif_entries if e[0] not in frame.omit_tags]
    colour_matrix = [_rational(v, 1_000_000) for row in _XYZ_TO_SRGB for v in row]
    strip_offset = 8

    def ifd0(exif_offset: int) -> list:
        return [
            _entry(0x00FE, _LONG, [0]),  # NewSubfileType: main image
            _entry(0x0100, _LONG, [width]),
            _entry(0x0101, _LONG, [height]),
            _entry(0x0102, _SHORT, [16]),
            _entry(0x0103, _SHORT, [1]),  # uncompressed
            _entry(0x0106, _SHORT, [32803]),  # CFA
            _entry(0x010F, _ASCII, camera.make),
            _entry(0x0110, _ASCII, camera.model),
            _entry(0x0111, _LONG, [strip_offset]),
            _entry(0x0112, _SHORT, [1]),
            _entry(0x0115, _SHORT, [1]),
            _entry(0x0116, _LONG, [height]),
            _entry(0x0117, _LONG, [len(pixels)]),
            _entry(0x011C, _SHORT, [1]),
            _entry(0x0131, _ASCII, "ndfield synthetic camera"),
            _entry(0x0132, _ASCII, stamp),
            _entry(0x828D, _SHORT, [2, 2]),  # CFARepeatPatternDim
            _entry(0x828E, _BYTE, [0, 1, 1, 2]),  # CFAPattern RGGB
            _entry(_EXIF_IFD_TAG, _LONG, [exif_offset]),
            _entry(0xC612, _BYTE, [1, 4, 0, 0]),  # DNGVersion
            _entry(0xC613, _BYTE, [1, 1, 0, 0]),  # DNGBackwardVersion
            _entry(0xC614, _ASCII, f"{camera.make} {camera.model}"),
            _entry(0xC616, _BYTE, [0, 1, 2]),  # CFAPlaneColor
            _entry(0xC617, _SHORT, [1]),  # CFALayout rectangular
            _entry(0xC61A, _LONG, [camera.black_level]),  # BlackLevel
            _entry(0xC61D, _LONG, [camera.white_level]),  # WhiteLevel
            _entry(0xC621, _SRATIONAL, colour_matrix),  # ColorMatrix1
            _entry(0xC628, _RATIONAL, [(1, 1), (1, 1), (1, 1)]),  # AsShotNeutral
            _entry(0xC62F, _ASCII, camera.serial),  # CameraSerialNumber
            _entry(0xC65A, _SHORT, [21]),  # CalibrationIlluminant1: D65
        ]

    ifd0_offset = strip_offset + len(pixels)
    ifd0_offset += ifd0_offset % 2
    first = _pack_ifd(ifd0(0), ifd0_offset)
    exif_offset = ifd0_offset + len(first)
    exif_offset += exif_offset % 2
    packed_ifd0 = _pack_ifd(ifd0(exif_offset), ifd0_offset)
    packed_exif = _pack_ifd(exif_entries, exif_offset)
    header = b"II" + struct.pack("<HI", 42, ifd0_offset)
    body = header + pixels
    body += b"\0" * (ifd0_offset - len(body))
    body += packed_ifd0
    body += b"\0" * (exif_offset - len(body))
    return body + packed_exif


# --------------------------------------------------------------------------- writing


def _default_scene(index: int, size_px: int, seed: int) -> SyntheticScene:
    """A sun that moves along the window from bracket to bracket."""
    return fisheye_scene(
        size_px,
        sun_altitude_deg=15.0 + 4.0 * (index % 4),
        sun_azimuth_deg=168.0 + 6.0 * (index % 5),
        sky_lum_cdm2=5000.0 * (1.0 + 0.1 * (index % 3)),
        seed=seed + index,
    )


@dataclasses.dataclass
class _WrittenShots:
    """The files one bracket wrote, and when each frame was taken."""

    files: list[Path] = dataclasses.field(default_factory=list)
    raw_files: list[Path] = dataclasses.field(default_factory=list)
    jpeg_files: list[Path] = dataclasses.field(default_factory=list)
    frame_times: list[datetime] = dataclasses.field(default_factory=list)


class _CardWriter:
    def __init__(self, root: Path, camera: SyntheticCamera, size_px: int, quality: int, seed):
        folder = root / _FOLDER
        if folder.is_dir() and any(folder.iterdir()):
            raise ValueError(f"{folder} already holds files; write a card into an empty folder")
        self.root = root
        self.camera = camera
        self.size_px = size_px
        self.quality = quality
        self.seed = seed
        self.number = 1
        self.brackets: list[BracketTruth] = []

    def next_name(self) -> str:
        if self.number > 9999:
            raise ValueError("a card folder holds at most 9999 files")
        name = f"IMG_{self.number:04d}"
        self.number += 1
        return name

    def bracket(
        self,
        scene: SyntheticScene,
        frames: list[_Frame],
        start: datetime,
        *,
        raw: bool,
        jpeg: bool,
        rng: np.random.Generator,
        fault: str | None = None,
    ) -> BracketTruth:
        camera = self.camera
        index = len(self.brackets) + 1
        shot = self._write_frames(scene, frames, start, raw=raw, jpeg=jpeg, rng=rng)
        radiance_path, overflow_path = self._write_truth(scene, frames, start, index, raw, jpeg)
        first = frames[0]
        truth = BracketTruth(
            index=index,
            capture_time=start,
            files=shot.files,
            exposures_s=[f.exposure_s for f in frames],
            nominal_exposures_s=[
                math.nan
                if EXPOSURE_TIME_TAG in f.omit_tags
                else float(nominal_exposure_s(f.series_s))
                for f in frames
            ],
            f_number=first.f_number,
            iso=first.iso,
            f_numbers=[f.f_number for f in frames],
            isos=[f.iso for f in frames],
            frame_times=shot.frame_times,
            exposure_factors=[f.exposure_s / f.series_s for f in frames],
            shifts_px=[(float(f.shift_px[0]), float(f.shift_px[1])) for f in frames],
            truth_radiance_path=radiance_path,
            overflow_truth=overflow_path,
            radiance_scale=first.f_number**2 / (camera.sensitivity * first.iso / 100.0),
            sun_xy_px=scene.sun_xy_px,
            fault=fault,
            raw_files=shot.raw_files,
            jpeg_files=shot.jpeg_files,
        )
        self.brackets.append(truth)
        return truth

    def _write_frames(
        self,
        scene: SyntheticScene,
        frames: list[_Frame],
        start: datetime,
        *,
        raw: bool,
        jpeg: bool,
        rng: np.random.Generator,
    ) -> _WrittenShots:
        """Expose, quantise and write each frame (JPEG and/or DNG), one after the other."""
        camera = self.camera
        shot = _WrittenShots()
        moment = start
        for frame in frames:
            shot.frame_times.append(moment)
            x = camera.scene_exposure(
                scene.radiance, frame.exposure_s, frame.f_number, frame.iso, shift_px=frame.shift_px
            )
            x = camera.add_sensor_noise(x, frame.iso, rng)
            name = self.next_name()
            if jpeg:
                z = camera.quantise_8bit(x)
                data = _encode_jpeg(z, _jpeg_exif(camera, frame, moment, z.shape), self.quality)
                path = self.root / _FOLDER / f"{name}.JPG"
                write_bytes_atomic(path, data)
                shot.files.append(path)
                shot.jpeg_files.append(path)
            if raw:
                mosaic = camera.raw_from_exposure(x)
                path = self.root / _FOLDER / f"{name}.DNG"
                write_bytes_atomic(path, _dng_bytes(camera, frame, moment, mosaic))
                shot.files.append(path)
                shot.raw_files.append(path)
            moment = moment + timedelta(seconds=frame.exposure_s + _FRAME_GAP_S)
        return shot

    def _write_truth(
        self,
        scene: SyntheticScene,
        frames: list[_Frame],
        start: datetime,
        index: int,
        raw: bool,
        jpeg: bool,
    ) -> tuple[Path, Path]:
        """The bracket's true radiance (EXR with its masks) and overflow mask (PNG)."""
        truth_dir = self.root / "truth"
        overflow, overflow_all = self._overflow(scene, frames, raw=raw and not jpeg)
        radiance_path = truth_dir / f"bracket_{index:04d}_radiance.exr"
        write_exr(
            radiance_path,
            scene.radiance,
            ImageMeta(
                primaries="srgb",
                view=scene.view,
                capdate=start,
                extra={"NDFIELD_TRUTH": "scene_radiance_w_sr_m2"},
            ),
            planes={
                "valid": scene.valid_mask.astype(np.float32),
                "sun": scene.sun_mask.astype(np.float32),
                "overflow": overflow.astype(np.float32),
                "overflow_all": overflow_all.astype(np.float32),
            },
        )
        overflow_path = truth_dir / f"bracket_{index:04d}_overflow.png"
        _write_mask_png(overflow_path, overflow)
        return radiance_path, overflow_path

    def _overflow(self, scene: SyntheticScene, frames: list[_Frame], raw: bool):
        """Pixels saturated in every frame (noise-free, unshifted): in some / in all channels.

        Saturated means JPEG value 255 (raw: at the white level) in the frame with the
        least exposure ``t S / N²``; JPEG cards use the JPEG definition.
        """
        camera = self.camera
        darkest = min(frames, key=lambda f: f.exposure_s * f.iso / f.f_number**2)
        x = camera.scene_exposure(scene.radiance, darkest.exposure_s, darkest.f_number, darkest.iso)
        saturated = x >= 1.0 if raw else camera.quantise_8bit(x) == 255
        return np.any(saturated, axis=2), np.all(saturated, axis=2)

    def manifest(self) -> CardManifest:
        manifest = CardManifest(
            root=self.root,
            camera=self.camera,
            brackets=self.brackets,
            size_px=self.size_px,
            projection="fisheye",
            view=FISHEYE_VIEW,
            seed=self.seed,
        )
        manifest.save()
        return manifest


def _write_mask_png(path: Path, mask: NDArray[np.bool_]) -> None:
    from PIL import Image

    with atomic_path(path) as tmp:
        Image.fromarray(np.where(mask, 255, 0).astype(np.uint8), mode="L").save(tmp, format="PNG")


def _frames_for(
    exposures_s: Sequence[float],
    f_number: float,
    iso: float,
    factors: Sequence[float],
    shifts: Sequence[tuple[float, float]],
) -> list[_Frame]:
    return [
        _Frame(
            exposure_s=float(t) * float(factor),
            series_s=float(t),
            f_number=float(f_number),
            iso=float(iso),
            shift_px=shift,
        )
        for t, factor, shift in zip(exposures_s, factors, shifts, strict=True)
    ]


def _handheld_shifts(n: int, rng: np.random.Generator, max_shift_px: float):
    shifts = [
        (float(dx), float(dy)) for dx, dy in rng.uniform(-max_shift_px, max_shift_px, size=(n, 2))
    ]
    shifts[n // 2] = (0.0, 0.0)
    return shifts


def _check_card_args(
    size_px: int, exposures_s: Sequence[float], f_number: float, iso: float, raw: bool
):
    if size_px < 8 or size_px % 2:
        raise ValueError(f"size_px must be even and at least 8, got {size_px}")
    if raw and size_px < _MIN_RAW_PX:
        raise ValueError(f"LibRaw reads raw images of at least {_MIN_RAW_PX} px, got {size_px}")
    if len(exposures_s) == 0:
        raise ValueError("a bracket needs at least one exposure time")
    for value in exposures_s:
        if not math.isfinite(value) or value <= 0:
            raise ValueError(f"exposure times must be positive, got {value}")
    if not (math.isfinite(f_number) and f_number > 0 and math.isfinite(iso) and iso > 0):
        raise ValueError(f"f_number and iso must be positive, got {f_number}, {iso}")


@dataclasses.dataclass(frozen=True)
class CardSpec:
    """What a synthetic card holds: its brackets, their timing, frames and files.

    Attributes
    ----------
    brackets : int
        Number of brackets.
    start : datetime
        Camera clock (naive, local) at the first frame of the first bracket.
    every : timedelta
        Interval between bracket starts.
    raw : bool
        Write DNG raw files (instead of JPEGs, or beside them with ``raw_plus_jpeg``).
    raw_plus_jpeg : bool
        With ``raw``, write ``IMG_nnnn.JPG`` and ``IMG_nnnn.DNG`` of every frame.
    handheld : bool
        Move the scene by a random shift up to ``max_shift_px`` [px] in every frame
        but the middle one of each bracket.
    max_shift_px : float
        Largest handheld shift per axis [px].
    exposures_s : sequence of float
        Actual exposure times of a bracket, in shooting order [s]; EXIF gets the
        nominal 1/3-stop value of each.
    f_number, iso : float
        Aperture and ISO speed of every frame.
    size_px : int
        Fisheye width and height [px] (even; at least 24 with ``raw``, LibRaw's minimum).
    seed : int
        Seed of the scenes, noise, shifts and exposure errors.
    exposure_errors : sequence of float, optional
        Actual / nominal exposure factor of each frame of every bracket.
    exposure_jitter : float
        Standard deviation of a random log-normal exposure error per frame [ln units].
    noise : bool
        Shot and read noise (False: noise-free frames).
    jpeg_quality : int
        Pillow JPEG quality (4:4:4 chroma).

    Raises
    ------
    ValueError
        For values no camera could shoot (named).
    """

    brackets: int = 3
    start: datetime = datetime(2026, 3, 1, 8, 0)
    every: timedelta = timedelta(hours=1)
    raw: bool = False
    raw_plus_jpeg: bool = False
    handheld: bool = False
    max_shift_px: float = 2.0
    exposures_s: Sequence[float] = DEFAULT_EXPOSURES_S
    f_number: float = 11.0
    iso: float = 100.0
    size_px: int = 128
    seed: int = 0
    exposure_errors: Sequence[float] | None = None
    exposure_jitter: float = 0.0
    noise: bool = True
    jpeg_quality: int = 98

    def __post_init__(self) -> None:
        exposures = tuple(float(t) for t in self.exposures_s)
        object.__setattr__(self, "exposures_s", exposures)
        _check_card_args(self.size_px, exposures, self.f_number, self.iso, self.raw)
        if self.brackets < 1:
            raise ValueError(f"brackets must be at least 1, got {self.brackets}")
        if not 1 <= self.jpeg_quality <= 100:
            raise ValueError(f"jpeg_quality must be 1 to 100, got {self.jpeg_quality}")
        if self.exposure_errors is not None and len(self.exposure_errors) != len(exposures):
            raise ValueError(
                f"exposure_errors has {len(self.exposure_errors)} factors for "
                f"{len(exposures)} exposures"
            )


def write_card(
    out_dir: str | os.PathLike[str],
    spec: CardSpec | None = None,
    *,
    camera: SyntheticCamera | None = None,
    scene: SyntheticScene | Callable[[int, datetime], SyntheticScene] | None = None,
    **changes,
) -> CardManifest:
    """Write a DCIM-like card of bracketed fisheye captures and its truth.

    Parameters
    ----------
    out_dir : path
        Card folder (created); files go to ``DCIM/100NDCAM`` and truth to ``truth/``.
    spec : CardSpec, optional
        What the card holds (default ``CardSpec()``); keyword arguments named as
        its fields change it (``write_card(out, brackets=2, raw=True)``).
    camera : SyntheticCamera, optional
        Default ``SyntheticCamera()``.
    scene : SyntheticScene or callable, optional
        The scene of every bracket, or ``scene(index, capture_time)`` per bracket
        (index from 0); default a room whose sun moves along the window.

    Returns
    -------
    CardManifest
        Also saved as ``OUT/truth/manifest.json``.
    """
    spec = dataclasses.replace(spec or CardSpec(), **changes)
    writer = _CardWriter(Path(out_dir), camera or SyntheticCamera(), spec.size_px,
                         spec.jpeg_quality, spec.seed)  # fmt: skip
    rng = np.random.default_rng(spec.seed)
    for index in range(spec.brackets):
        capture_time = spec.start + index * spec.every
        bracket_scene = _bracket_scene(scene, index, capture_time, spec)
        writer.bracket(
            bracket_scene,
            _bracket_frames(spec, rng),
            capture_time,
            raw=spec.raw,
            jpeg=(not spec.raw) or spec.raw_plus_jpeg,
            rng=rng if spec.noise else None,
        )
    return writer.manifest()


def _bracket_scene(scene, index: int, capture_time: datetime, spec: CardSpec) -> SyntheticScene:
    """The scene of bracket ``index``: the given one, the callable's, or the default room."""
    if scene is None:
        chosen = _default_scene(index, spec.size_px, spec.seed)
    elif callable(scene):
        chosen = scene(index, capture_time)
    else:
        chosen = scene
    if chosen.radiance.shape[:2] != (spec.size_px, spec.size_px):
        raise ValueError(f"scene is {chosen.radiance.shape[:2]} pixels, size_px is {spec.size_px}")
    return chosen


def _bracket_frames(spec: CardSpec, rng: np.random.Generator) -> list:
    """The frames of one bracket: exposure errors (given and random) and handheld shifts."""
    n = len(spec.exposures_s)
    factors = list(spec.exposure_errors) if spec.exposure_errors is not None else [1.0] * n
    if spec.exposure_jitter > 0:
        factors = [f * float(np.exp(rng.normal(0.0, spec.exposure_jitter))) for f in factors]
    shifts = _handheld_shifts(n, rng, spec.max_shift_px) if spec.handheld else [(0.0, 0.0)] * n
    return _frames_for(list(spec.exposures_s), spec.f_number, spec.iso, factors, shifts)


def write_faulty_card(
    out_dir: str | os.PathLike[str],
    *,
    raw: bool = False,
    size_px: int = 64,
    seed: int = 0,
    start: datetime = datetime(2026, 3, 1, 8, 0),
    every: timedelta = timedelta(hours=1),
    exposures_s: Sequence[float] = DEFAULT_EXPOSURES_S,
) -> CardManifest:
    """A card with a sound bracket, one bracket per fault in :data:`FAULTS`, and a sound one.

    Faults (``BracketTruth.fault``; ``fault_files`` names the files concerned):

    * ``"truncated"``: the middle frame is cut to a third of its bytes;
    * ``"missing_exposure_time"``: the middle frame has no EXIF ExposureTime;
    * ``"mixed_aperture"``: the middle frame is shot (and tagged) at one stop wider;
    * ``"mixed_iso"``: the middle frame is shot (and tagged) at twice the ISO;
    * ``"lone_shot"``: a single frame;
    * ``"unordered"``: frames shot middle, shorter, longer (as auto-bracketing does),
      so file order differs from exposure order (sound, but must be sorted).

    Parameters as :func:`write_card`; brackets are ``every`` apart.
    """
    exposures = [float(t) for t in exposures_s]
    _check_card_args(size_px, exposures, 11.0, 100.0, raw)
    if len(exposures) < 3:
        raise ValueError("faulty brackets need at least 3 exposures")
    camera = SyntheticCamera()
    writer = _CardWriter(Path(out_dir), camera, size_px, 98, seed)
    rng = np.random.default_rng(seed)
    middle = len(exposures) // 2
    plan = ("good", *FAULTS, "good")
    for index, fault in enumerate(plan):
        capture_time = start + index * every
        scene = _default_scene(index, size_px, seed)
        no_shift = [(0.0, 0.0)] * len(exposures)
        frames = _frames_for(exposures, 11.0, 100.0, [1.0] * len(exposures), no_shift)
        if fault == "missing_exposure_time":
            frames[middle].omit_tags = frozenset({EXPOSURE_TIME_TAG})
        elif fault == "mixed_aperture":
            frames[middle].f_number = 8.0
        elif fault == "mixed_iso":
            frames[middle].iso = 200.0
        elif fault == "lone_shot":
            frames = [frames[middle]]
        elif fault == "unordered":
            n_frames = len(exposures)
            order = [middle] + [
                i
                for pair in zip(
                    range(middle - 1, -1, -1), range(middle + 1, n_frames), strict=False
                )
                for i in pair
            ]
            order += [i for i in range(len(exposures)) if i not in order]
            frames = [frames[i] for i in order]
        truth = writer.bracket(
            scene,
            frames,
            capture_time,
            raw=raw,
            jpeg=not raw,
            rng=rng,
            fault=None if fault == "good" else fault,
        )
        if fault == "truncated":
            victim = truth.files[middle]
            truncate_file(victim, keep_fraction=1.0 / 3.0)
            truth.fault_files = [victim]
        elif fault in ("missing_exposure_time", "mixed_aperture", "mixed_iso"):
            truth.fault_files = [truth.files[middle]]
        elif fault in ("lone_shot", "unordered"):
            truth.fault_files = list(truth.files)
    return writer.manifest()


# --------------------------------------------------------------------------- fault helpers


def truncate_file(path: str | os.PathLike[str], keep_fraction: float = 0.5) -> Path:
    """Cut a file to its first ``keep_fraction`` of bytes, in place (a card pulled too early).

    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "x.bin"; _ = p.write_bytes(b"0123456789")
    >>> truncate_file(p, 0.3).read_bytes()
    b'012'
    """
    if not 0.0 <= keep_fraction < 1.0:
        raise ValueError(f"keep_fraction must be in [0, 1), got {keep_fraction}")
    target = Path(path)
    data = target.read_bytes()
    write_bytes_atomic(target, data[: int(len(data) * keep_fraction)])
    return target


def remove_exif_tag(path: str | os.PathLike[str], tag: int = EXPOSURE_TIME_TAG) -> Path:
    """Remove one EXIF tag (Exif IFD or IFD0) from a JPEG, in place, without re-encoding.

    Parameters
    ----------
    path : path
        A JPEG file with an APP1 Exif segment.
    tag : int
        The tag, e.g. :data:`EXPOSURE_TIME_TAG` (0x829A) or :data:`F_NUMBER_TAG`.
    """
    from PIL import Image

    target = Path(path)
    data = target.read_bytes()
    if data[:2] != b"\xff\xd8":
        raise ValueError(f"{target}: not a JPEG file")
    position = 2
    while position + 4 <= len(data):
        if data[position] != 0xFF:
            break
        marker = data[position + 1]
        length = struct.unpack(">H", data[position + 2 : position + 4])[0]
        segment = data[position + 4 : position + 2 + length]
        if marker == 0xE1 and segment.startswith(b"Exif\0\0"):
            exif = Image.Exif()
            exif.load(segment)
            exif_ifd = exif.get_ifd(_EXIF_IFD_TAG)
            exif_ifd.pop(tag, None)
            exif.pop(tag, None)
            payload = exif.tobytes()
            new_segment = b"\xff\xe1" + struct.pack(">H", len(payload) + 2) + payload
            write_bytes_atomic(
                target, data[:position] + new_segment + data[position + 2 + length :]
            )
            return target
        if marker == 0xDA:  # start of scan: no more metadata segments
            break
        position += 2 + length
    raise ValueError(f"{target}: no EXIF segment found")


#: What :func:`damage_file` does to a file.
DAMAGE_MODES: tuple[str, ...] = ("cut", "flip", "zero", "garbage_exif")


def _payload_span(data: bytes) -> tuple[int, int]:
    """(first, end) byte of a file's image data: a JPEG's scan, else all but the header."""
    if data[:2] == b"\xff\xd8":
        start = data.find(b"\xff\xda")
        end = data.rfind(b"\xff\xd9")
        if 0 <= start < end:
            return start + 16, end
    return min(len(data), 512), len(data)


def _metadata_span(data: bytes) -> tuple[int, int]:
    """(first, end) byte of a file's metadata: a JPEG's APP1 Exif segment, else the header."""
    start = data.find(b"Exif\0\0")
    if data[:2] == b"\xff\xd8" and start > 0:
        length = struct.unpack(">H", data[start - 2 : start])[0]
        return start + 6, min(len(data), start - 2 + length)
    return 8, min(len(data), 512)


def damage_file(path: str | os.PathLike[str], mode: str, *, seed: int = 0, count: int = 3) -> Path:
    """Damage a file in place as a failing card or a bad copy does (seeded, repeatable).

    Parameters
    ----------
    path : path
        A JPEG, TIFF or DNG file.
    mode : {"cut", "flip", "zero", "garbage_exif"}
        ``cut``: the image data cut at a random point, the rest dropped, and a JPEG's
        end-of-image marker kept (a copy that stopped early but was closed);
        ``flip``: ``count`` random bits of the image data flipped; ``zero``: ``count``
        random blocks of 16 to 256 bytes of the image data set to 0; ``garbage_exif``:
        ``count`` random runs of 4 to 32 random bytes written over the metadata.
    seed : int
        Seed of the positions and values.
    count : int
        Bits, blocks or runs to change.

    Returns
    -------
    Path
    """
    if mode not in DAMAGE_MODES:
        raise ValueError(f"mode must be one of {DAMAGE_MODES}, got {mode!r}")
    target = Path(path)
    data = bytearray(target.read_bytes())
    rng = np.random.default_rng(seed)
    first, end = _metadata_span(data) if mode == "garbage_exif" else _payload_span(data)
    if end - first < 2:
        raise ValueError(f"{target}: too small to damage")
    if mode == "cut":
        cut = int(rng.integers(first, end))
        tail = b"\xff\xd9" if data[:2] == b"\xff\xd8" else b""
        data = data[:cut] + tail
    elif mode == "flip":
        for position in rng.integers(first, end, count):
            data[int(position)] ^= 1 << int(rng.integers(0, 8))
    else:
        low, high = (16, 256) if mode == "zero" else (4, 32)
        for _ in range(count):
            size = int(rng.integers(low, high + 1))
            at = int(rng.integers(first, max(first + 1, end - size)))
            size = min(size, end - at)
            data[at : at + size] = bytes(size) if mode == "zero" else rng.bytes(size)
    write_bytes_atomic(target, bytes(data))
    return target
