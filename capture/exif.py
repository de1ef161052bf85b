"""Exposure metadata of one camera file (JPEG, TIFF or raw).

:func:`read_shot` reads a file once (read-only), hashes it, and returns a
:class:`ShotInfo` with what the merge needs: exposure time, f-number, ISO
speed, capture time, camera body and lens.  EXIF is parsed with *exifread*
(JPEG, TIFF and the TIFF-based raw formats: DNG, NEF, CR2, ARW, ORF, RW2,
PEF ...), with Pillow as a fallback for JPEG/TIFF; for raw files LibRaw's
metadata (``rawpy``'s ``raw.other``) is the second source, where 0 means
"missing".  LibRaw is consulted only for a value the EXIF lacks (rawpy unpacks the
raw data to give its metadata, which the decode does again); the LibRaw values
are then stored with the tags under ``"libraw"``.

Pitfalls handled (all recorded in :attr:`ShotInfo.problems` or
:attr:`ShotInfo.notes`, never silently):

* Nominal shutter speeds: a camera's "1/125" is really 2⁻⁷ s, its "1/30" is
  2⁻⁵ s.  With ``exact_times=True`` (default) a time that matches a label of
  the 1/3-stop series is replaced by its exact value 2^(k/3) s; any other
  value (phones, cameras that store the true time) is kept as recorded.
* An empty or zero ``FNumber`` (manual lens): the APEX ``ApertureValue`` is
  used if present, else a set-up value ``f_number=``; otherwise the shot is
  flagged and :attr:`ShotInfo.relative_exposure` is ``None`` (never a
  division by zero).
* ISO above 65535: ``ISOSpeedRatings`` saturates at 65535, the real value is
  in ``RecommendedExposureIndex`` or ``ISOSpeed``.
* ``ExposureBias`` is never mistaken for the exposure time.

Camera clocks carry no time zone: :attr:`ShotInfo.capture_time` is the naive
camera-clock time (with ``SubSecTimeOriginal``); the ingest localises it once.

Public objects
--------------
ShotInfo, ExifError, read_shot, exact_exposure_s, RAW_EXTENSIONS, file_kind
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import math
import os
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

__all__ = [
    "ShotInfo",
    "ExifError",
    "read_shot",
    "exact_exposure_s",
    "file_kind",
    "JPEG_EXTENSIONS",
    "TIFF_EXTENSIONS",
    "RAW_EXTENSIONS",
]

JPEG_EXTENSIONS = frozenset({".jpg", ".jpeg", ".jpe"})
TIFF_EXTENSIONS = frozenset({".tif", ".tiff"})
#: Raw formats LibRaw reads (the common ones; DNG is TIFF-based).
RAW_EXTENSIONS = frozenset(
    {
        ".dng", ".cr2", ".cr3", ".crw", ".nef", ".nrw", ".arw", ".srf", ".sr2", ".raf",
        ".orf", ".rw2", ".pef", ".srw", ".x3f", ".3fr", ".fff", ".iiq", ".mos", ".mrw",
        ".erf", ".kdc", ".dcr", ".rwl", ".raw",
    }
)  # fmt: skip

# EXIF tag ids (EXIF 2.32 / TIFF 6.0).
_TAG_NAMES: dict[int, str] = {
    0x010F: "Make",
    0x0110: "Model",
    0x0132: "DateTime",
    0x829A: "ExposureTime",
    0x829D: "FNumber",
    0x8822: "ExposureProgram",
    0x8827: "ISOSpeedRatings",
    0x8830: "SensitivityType",
    0x8831: "StandardOutputSensitivity",
    0x8832: "RecommendedExposureIndex",
    0x8833: "ISOSpeed",
    0x9003: "DateTimeOriginal",
    0x9011: "OffsetTimeOriginal",
    0x9201: "ShutterSpeedValue",
    0x9202: "ApertureValue",
    0x9204: "ExposureBiasValue",
    0x9291: "SubSecTimeOriginal",
    0xA402: "ExposureMode",
    0xA431: "BodySerialNumber",
    0xA432: "LensSpecification",
    0xA433: "LensMake",
    0xA434: "LensModel",
    0xA435: "LensSerialNumber",
    0xC614: "UniqueCameraModel",
    0xC62F: "CameraSerialNumber",
}

#: Shutter-speed labels cameras print for the 1/3-stop series [s], each
#: mapped to its exact value 2^(k/3) s.
_THIRD_STOP_LABELS: tuple[float, ...] = tuple(
    [1 / d for d in (8000, 6400, 5000, 4000, 3200, 2500, 2000, 1600, 1250, 1000, 800, 640)]
    + [1 / d for d in (500, 400, 320, 250, 200, 160, 125, 100, 80, 60, 50, 40, 30, 25, 20)]
    + [1 / d for d in (15, 13, 10, 8, 6, 5, 4)]
    + [0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.3, 1.6, 2.0, 2.5, 3.2, 4.0, 5.0, 6.0, 8.0, 10.0]
    + [13.0, 15.0, 20.0, 25.0, 30.0, 40.0, 50.0, 60.0]
)
# A recorded value within this relative distance of a label is that label.
_LABEL_TOLERANCE = 0.005


class ExifError(Exception):
    """A camera file that cannot be read, or lacks a tag the merge needs.

    Attributes
    ----------
    path : Path
        The file.
    tag : str or None
        The missing or bad tag, if the problem is one tag.
    """

    def __init__(self, path: str | os.PathLike[str], message: str, tag: str | None = None):
        self.path = Path(path)
        self.tag = tag
        self.reason = message
        super().__init__(f"{self.path}: {message}")


@dataclasses.dataclass
class ShotInfo:
    """What one camera file says about its exposure.

    Attributes
    ----------
    path : Path
        The file (as given to :func:`read_shot`).
    size_bytes : int
        File size [bytes].
    sha256 : str
        Hex SHA-256 of the file content.
    kind : {"jpeg", "tiff", "raw"}
        Decoder family.
    make, model, body_serial, lens_model : str or None
        Camera body and lens as recorded.
    exposure_s : float or None
        Exposure time used for merging [s]: the exact value of a nominal
        1/3-stop label when ``exposure_rounding == "third-stop"``, else the
        recorded time.
    nominal_exposure_s : float or None
        Exposure time as recorded in the file [s].
    exposure_rounding : {"third-stop", "none"}
        Whether ``exposure_s`` was mapped from a nominal label.
    f_number : float or None
        Aperture f-number [-].
    f_number_source : {"exif", "apex", "libraw", "setup", "missing"}
        Where ``f_number`` came from.
    iso : float or None
        ISO speed [-] (``RecommendedExposureIndex``/``ISOSpeed`` above 65535).
    capture_time : datetime or None
        Naive camera-clock time of the shot, with sub-seconds.
    utc_offset : str or None
        ``OffsetTimeOriginal`` (e.g. ``"+01:00"``) when the camera wrote one.
    tags : dict
        The EXIF values read (JSON-serialisable), for the catalog.
    problems : list of str
        Reasons this shot cannot be merged (missing tags ...).
    notes : list of str
        Non-fatal remarks (rounded shutter, ISO from REI ...).
    """

    path: Path
    size_bytes: int
    sha256: str
    kind: str
    make: str | None = None
    model: str | None = None
    body_serial: str | None = None
    lens_model: str | None = None
    exposure_s: float | None = None
    nominal_exposure_s: float | None = None
    exposure_rounding: str = "none"
    f_number: float | None = None
    f_number_source: str = "missing"
    iso: float | None = None
    capture_time: datetime | None = None
    utc_offset: str | None = None
    tags: dict[str, Any] = dataclasses.field(default_factory=dict)
    problems: list[str] = dataclasses.field(default_factory=list)
    notes: list[str] = dataclasses.field(default_factory=list)

    @property
    def relative_exposure(self) -> float | None:
        """Photographic exposure ``t·(S/100)/N²`` [s] (``None`` if a factor is missing).

        Proportional to the sensor exposure per unit scene luminance, so it
        orders frames of a bracket and normalises mixed f-number and ISO.
        """
        t, n, s = self.exposure_s, self.f_number, self.iso
        if t is None or n is None or s is None or t <= 0 or n <= 0 or s <= 0:
            return None
        return t * (s / 100.0) / (n * n)

    @property
    def camera_body(self) -> str:
        """A file-name-safe key for the camera body: make, model and serial."""
        parts = [p for p in (self.make, self.model, self.body_serial) if p]
        key = "_".join(parts) if parts else "unknown-camera"
        return "".join(c if c.isalnum() or c in "-_." else "-" for c in key)

    def require(self) -> ShotInfo:
        """Return ``self``, or raise :class:`ExifError` for the first problem.

        Raises
        ------
        ExifError
            Naming the file and the missing tag.
        """
        if self.problems:
            reason = self.problems[0]
            names = [t for t in _TAG_NAMES.values() if t in reason]
            tag = max(names, key=len) if names else None
            raise ExifError(self.path, reason, tag=tag)
        return self

    def to_json(self) -> dict[str, Any]:
        """A JSON-serialisable record for the catalog."""
        out = dataclasses.asdict(self)
        out["path"] = str(self.path)
        out["capture_time"] = self.capture_time.isoformat() if self.capture_time else None
        out["relative_exposure"] = self.relative_exposure
        return out


def exact_exposure_s(nominal_s: float) -> float | None:
    """Exact time [s] of a nominal 1/3-stop shutter label, or ``None`` if it is not one.

    Parameters
    ----------
    nominal_s : float
        Exposure time as a camera records it [s], e.g. 1/125.

    Returns
    -------
    float or None
        ``2**(k/3)`` [s] for the label's stop index ``k``.

    Examples
    --------
    >>> exact_exposure_s(1 / 125) == 2.0**-7
    True
    >>> exact_exposure_s(0.0123) is None
    True
    """
    if not nominal_s > 0 or not math.isfinite(nominal_s):
        return None
    for label in _THIRD_STOP_LABELS:
        if abs(nominal_s - label) <= _LABEL_TOLERANCE * label:
            k = round(3.0 * math.log2(label))
            return 2.0 ** (k / 3.0)
    return None


def file_kind(path: str | os.PathLike[str]) -> str | None:
    """``"jpeg"``, ``"tiff"``, ``"raw"`` from the extension, or ``None`` if not an image."""
    ext = Path(path).suffix.lower()
    if ext in JPEG_EXTENSIONS:
        return "jpeg"
    if ext in TIFF_EXTENSIONS:
        return "tiff"
    if ext in RAW_EXTENSIONS:
        return "raw"
    return None


def read_shot(
    path: str | os.PathLike[str],
    *,
    exact_times: bool = True,
    f_number: float | None = None,
    data: bytes | None = None,
) -> ShotInfo:
    """Read the exposure metadata of one camera file.

    Parameters
    ----------
    path : path-like
        JPEG, TIFF or raw file.  Opened read-only, never modified.
    exact_times : bool
        Map nominal 1/3-stop shutter labels to their exact 2^(k/3) s values.
    f_number : float, optional
        Set-up f-number [-] for shots whose EXIF has none (manual lens).
    data : bytes, optional
        The file content if already read (avoids a second read).

    Returns
    -------
    ShotInfo
        With ``problems`` listing every missing tag the merge needs.

    Raises
    ------
    ExifError
        If the file cannot be read or is not a recognised image.
    """
    path = Path(path)
    kind = file_kind(path)
    if kind is None:
        raise ExifError(path, f"not a camera image (extension {path.suffix!r})")
    if data is None:
        try:
            with open(path, "rb") as handle:
                data = handle.read()
        except OSError as error:
            raise ExifError(path, f"cannot read file: {error.strerror or error}") from error
    if not data:
        raise ExifError(path, "file is empty")
    shot = ShotInfo(
        path=path, size_bytes=len(data), sha256=hashlib.sha256(data).hexdigest(), kind=kind
    )
    tags = _tags_exifread(data)
    if not tags and kind in ("jpeg", "tiff"):
        tags = _tags_pillow(data)
    # LibRaw's metadata is read only when a value the merge needs is missing from the
    # EXIF: rawpy unpacks (decodes) the raw data to give it, which the decode repeats
    libraw = _LazyLibRaw(data if kind == "raw" else None)
    if not tags and not libraw.load():
        raise ExifError(path, "no EXIF metadata found (file truncated or not an image?)")
    shot.tags = {k: v for k, v in tags.items() if _jsonable(v)}
    _fill(shot, tags, libraw, exact_times=exact_times, setup_f_number=f_number)
    if libraw.loaded and libraw.load():
        shot.tags["libraw"] = {
            k: (v.isoformat() if isinstance(v, datetime) else v)
            for k, v in libraw.load().items()
            if _jsonable(v)
        }
    return shot


class _LazyLibRaw:
    """LibRaw's metadata of a raw file (:func:`_tags_rawpy`), read on first use.

    ``data`` is the file content, or None for files that are not raw (no values).
    """

    def __init__(self, data: bytes | None):
        self._data = data
        self._tags: dict[str, Any] | None = None

    @property
    def loaded(self) -> bool:
        return self._tags is not None

    def load(self) -> dict[str, Any]:
        if self._tags is None:
            self._tags = _tags_rawpy(self._data) if self._data is not None else {}
            self._data = None
        return self._tags

    def get(self, key: str, default: Any = None) -> Any:
        return self.load().get(key, default)

    def __getitem__(self, key: str) -> Any:
        return self.load()[key]


def _fill(
    shot: ShotInfo,
    tags: dict[str, Any],
    libraw: _LazyLibRaw,
    *,
    exact_times: bool,
    setup_f_number: float | None,
) -> None:
    shot.make = _text(tags.get("Make")) or _text(libraw.get("make"))
    shot.model = _text(tags.get("Model")) or _text(libraw.get("model"))
    shot.body_serial = _text(tags.get("BodySerialNumber")) or _text(tags.get("CameraSerialNumber"))
    shot.lens_model = _text(tags.get("LensModel")) or _text(libraw.get("lens_model"))

    _fill_exposure_time(shot, tags, libraw, exact_times)
    _fill_aperture(shot, tags, libraw, setup_f_number)
    _fill_iso(shot, tags, libraw)
    _fill_capture_time(shot, tags, libraw)


def _fill_exposure_time(
    shot: ShotInfo, tags: dict[str, Any], libraw: _LazyLibRaw, exact_times: bool
) -> None:
    """Exposure time [s]: ExposureTime, else APEX ShutterSpeedValue, else LibRaw."""
    t = _positive(tags.get("ExposureTime"))
    if t is None and _number(tags.get("ShutterSpeedValue")) is not None:
        tv = _number(tags.get("ShutterSpeedValue"))
        t = 2.0 ** (-tv) if tv is not None and abs(tv) < 40 else None
        if t is not None:
            shot.notes.append("exposure time from APEX ShutterSpeedValue")
    if t is None:
        t = _positive(libraw.get("shutter_speed"))
        if t is not None:
            shot.notes.append("exposure time from LibRaw metadata")
    shot.nominal_exposure_s = t
    if t is None:
        shot.problems.append("missing ExposureTime")
        return
    exact = exact_exposure_s(t) if exact_times else None
    if exact is not None:
        shot.exposure_s = exact
        shot.exposure_rounding = "third-stop"
    else:
        shot.exposure_s = t


def _fill_aperture(
    shot: ShotInfo, tags: dict[str, Any], libraw: _LazyLibRaw, setup_f_number: float | None
) -> None:
    """f-number: FNumber, else APEX ApertureValue, else LibRaw, else the set-up's."""
    n = _positive(tags.get("FNumber"))
    source = "exif"
    if n is None:
        av = _number(tags.get("ApertureValue"))
        if av is not None and 0 < av < 40:
            n, source = 2.0 ** (av / 2.0), "apex"
    if n is None:
        n, source = _positive(libraw.get("aperture")), "libraw"
    if n is None and setup_f_number is not None and setup_f_number > 0:
        n, source = float(setup_f_number), "setup"
    if n is None:
        source = "missing"
        shot.problems.append("missing FNumber (manual lens?): give the set-up f-number")
    shot.f_number, shot.f_number_source = n, source


def _fill_iso(shot: ShotInfo, tags: dict[str, Any], libraw: _LazyLibRaw) -> None:
    """ISO speed: ISOSpeedRatings, which saturates at 65535, else the extended tags."""
    iso = _positive(_first(tags.get("ISOSpeedRatings")))
    for extended in ("RecommendedExposureIndex", "ISOSpeed", "StandardOutputSensitivity"):
        value = _positive(tags.get(extended))
        if value is not None and (iso is None or iso >= 65535):
            if iso is not None:
                shot.notes.append(f"ISO {value:g} from {extended} (ISOSpeedRatings is {iso:g})")
            iso = value
            break
    if iso is None:
        iso = _positive(libraw.get("iso_speed"))
    if iso is None:
        shot.problems.append("missing ISOSpeedRatings")
    shot.iso = iso


def _fill_capture_time(shot: ShotInfo, tags: dict[str, Any], libraw: _LazyLibRaw) -> None:
    """Capture time: DateTimeOriginal + SubSecTimeOriginal, else DateTime, else LibRaw."""
    when = _parse_exif_time(_text(tags.get("DateTimeOriginal")))
    if when is None:
        when = _parse_exif_time(_text(tags.get("DateTime")))
    if when is None and isinstance(libraw.get("timestamp"), datetime):
        when = libraw["timestamp"]
    if when is not None:
        subsec = _text(tags.get("SubSecTimeOriginal"))
        if subsec and subsec.strip().isdigit():
            digits = subsec.strip()[:6]
            when = when.replace(microsecond=int(digits.ljust(6, "0")))
    else:
        shot.problems.append("missing DateTimeOriginal")
    shot.capture_time = when
    shot.utc_offset = _text(tags.get("OffsetTimeOriginal"))


def _tags_exifread(data: bytes) -> dict[str, Any]:
    """EXIF values by tag name, preferring the EXIF sub-IFD over IFD0.

    exifread's own remarks on damaged fields ("Possibly corrupted field ...") are
    silenced: a tag the merge needs that is damaged is named as a problem instead.
    """
    import logging

    import exifread

    logging.getLogger("exifread").setLevel(logging.ERROR)

    try:
        raw_tags = exifread.process_file(io.BytesIO(data), details=False, extract_thumbnail=False)
    except Exception:  # exifread raises many types on damaged files
        return {}
    out: dict[str, Any] = {}
    for key, tag in raw_tags.items():
        tag_id = getattr(tag, "tag", None)
        name = _TAG_NAMES.get(tag_id) if isinstance(tag_id, int) else None
        if name is None or not (key.startswith("EXIF ") or key.startswith("Image ")):
            continue
        if name in out and key.startswith("Image "):
            continue  # keep the EXIF sub-IFD value
        out[name] = _exifread_value(tag)
    return out


def _exifread_value(tag: Any) -> Any:
    values = tag.values
    if isinstance(values, (str, bytes)):
        return _text(values)
    converted = []
    for value in values:
        if hasattr(value, "numerator") and hasattr(value, "denominator"):
            den = value.denominator
            converted.append(float(value.numerator) / den if den else None)
        else:
            converted.append(value)
    return converted[0] if len(converted) == 1 else converted


def _tags_pillow(data: bytes) -> dict[str, Any]:
    from PIL import Image

    try:
        with Image.open(io.BytesIO(data)) as image:
            exif = image.getexif()
            merged: dict[int, Any] = dict(exif)
            merged.update(exif.get_ifd(0x8769))
    except Exception:  # Pillow raises many types on damaged files
        return {}
    out: dict[str, Any] = {}
    for tag_id, value in merged.items():
        name = _TAG_NAMES.get(tag_id)
        if name is None:
            continue
        if hasattr(value, "numerator") and hasattr(value, "denominator"):
            value = float(value.numerator) / value.denominator if value.denominator else None
        out[name] = _text(value) if isinstance(value, (str, bytes)) else value
    return out


def _tags_rawpy(data: bytes) -> dict[str, Any]:
    """LibRaw's metadata; zero values mean missing and are dropped."""
    try:
        import rawpy

        with rawpy.imread(io.BytesIO(data)) as raw:
            other = raw.other
            out: dict[str, Any] = {}
            for name in ("shutter_speed", "aperture", "iso_speed", "focal_length"):
                value = getattr(other, name, None)
                if value is not None and float(value) > 0:
                    out[name] = float(value)
            stamp = getattr(other, "timestamp", None)
            if isinstance(stamp, datetime):
                if stamp.year > 1971:  # LibRaw gives the epoch when the file has no time
                    out["timestamp"] = stamp
            elif isinstance(stamp, (int, float)) and stamp > 86400 * 366:
                out["timestamp"] = datetime.fromtimestamp(stamp, timezone.utc).replace(tzinfo=None)
            lens = getattr(raw, "lens", None)
            lens_model = _text(getattr(lens, "model", None)) if lens is not None else None
            if lens_model:
                out["lens_model"] = lens_model
            return out
    except Exception:  # LibRaw errors on unsupported or damaged files
        return {}


def _parse_exif_time(text: str | None) -> datetime | None:
    if not text:
        return None
    text = text.strip().replace("\x00", "")
    for fmt in ("%Y:%m:%d %H:%M:%S", "%Y-%m-%d %H:%M:%S", "%Y:%m:%d %H:%M:%S.%f"):
        try:
            return datetime.strptime(text[:26], fmt)
        except ValueError:
            continue
    return None


def _text(value: Any) -> str | None:
    if value is None:
        return None
    if isinstance(value, bytes):
        value = value.decode("utf-8", "replace")
    if isinstance(value, (list, tuple)):
        return None
    text = str(value).replace("\x00", "").strip()
    return text or None


def _first(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return value[0] if value else None
    return value


def _number(value: Any) -> float | None:
    value = _first(value)
    if value is None or isinstance(value, (str, bytes)):
        return None
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


def _positive(value: Any) -> float | None:
    number = _number(value)
    return number if number is not None and number > 0 else None


def _jsonable(value: Any) -> bool:
    if value is None or isinstance(value, (bool, int, float, str)):
        return not (isinstance(value, float) and not math.isfinite(value))
    if isinstance(value, (list, tuple)):
        return all(_jsonable(v) for v in value)
    if isinstance(value, dict):
        return all(_jsonable(v) for v in value.values())
    return isinstance(value, datetime)
