"""The calibrate stage: every capture of a project -> calibrated fisheye and panorama.

:func:`calibrate_project` runs over the captures of ``PROJECT`` (the ``done`` brackets of
the catalog written by ``ndfield ingest``, or, when the catalog has none, every
``PROJECT/captures/*.exr`` / ``*.hdr`` with the capture time of its header) and for each
capture, in this order:

1. ND filter: multiply by the set-up's ``nd_factor`` (1 without a filter).
2. Vignetting: divide by the stored profile of the lens at the capture's f-number
   (:mod:`ndfield.calibrate.vignetting`).  Only a measured, stored profile is used; with
   none configured the step is skipped and the provenance says so.
3. Grey card: factor = meter / picture over the set-up's card region
   (:mod:`ndfield.calibrate.grey_card`) with the luminance readings matched to the bracket
   by time (:func:`ndfield.capture.meter_log.match_readings`, before and after within
   60 s).  A multi-shot set is metered once: its readings (before its first shot, after
   its last) belong to its first shot (``yaw_deg[0]``), whose view holds the grey target
   and whose direction the illuminance meter faces; the other shots take that shot's
   factor.  With no reading at all the nominal scale stays.
4. Luminous overflow (Jakubiec et al. 2016, :mod:`ndfield.calibrate.overflow`): the
   overflow mask from ingest (the ``overflow`` plane of the EXR or the ``.overflow.png``),
   plus the pixels above the set-up's ``threshold_cdm2`` when given, gets the illuminance
   the picture misses compared with the matched vertical-illuminance reading.  A capture
   without a reading (or without a mask) is calibrated *without* the fix; it is named in
   the summary's warnings and its header says why.
5. Panorama: the set's calibrated fisheyes are stitched (:mod:`ndfield.calibrate.stitch`)
   into a north-aligned equirectangular panorama; a single fisheye leaves the hidden half
   invalid (``valid`` mask).

Outputs (all written atomically)::

    PROJECT/calibrated/<stem>.hdr, .exr    calibrated fisheye (VIEW=, provenance header;
                                           the EXR keeps the overflow plane)
    PROJECT/panoramas/<stem>.hdr, .exr     calibrated panorama (EXR: "valid" plane)
    PROJECT/panoramas/<stem>.valid.png     8-bit mask, 255 = valid pixel
    PROJECT/panoramas/index.csv            model.panorama_folder index: file, time, valid,
                                           ev_meter_lux, grey_factor, overflow
    PROJECT/catalog.sqlite                 table ``calibrations`` (provenance, outputs)

``<stem>`` is the stem of the set's first capture.  Re-running redoes nothing whose
inputs (capture files, set-up, profile, matched readings) are unchanged and whose outputs
are still on disk with their recorded SHA-256; a capture that fails (unreadable file, bad
reading, missing profile...) is named with the reason and the rest go on; the exit code
is 1 when anything failed.

Public objects: :func:`calibrate_project`, :class:`CalibrationSummary`,
:class:`CaptureInfo`, :func:`list_captures`, :func:`lens_from_view`,
:data:`PIPELINE_VERSION`.  Its records live in the catalog's ``calibrations`` table,
written and read through :class:`~ndfield.catalog.Catalog`.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import json
import math
import os
import re
import warnings
from datetime import datetime, timedelta
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ndfield import exit_status
from ndfield.calibrate.setup import CameraSetup, setup_to_dict
from ndfield.catalog import Catalog
from ndfield.geometry import FisheyeLens
from ndfield.io import (
    ExrFormatError,
    HdrFormatError,
    ImageMeta,
    read_exr,
    read_hdr,
    write_bytes_atomic,
    write_exr,
    write_hdr,
)
from ndfield.io.radiance_view import fisheye_view, parse_view
from ndfield.provenance import sha256_file

if TYPE_CHECKING:
    from ndfield.capture.meter_log import BracketReadings

__all__ = [
    "calibrate_project",
    "CalibrationSummary",
    "CaptureInfo",
    "list_captures",
    "lens_from_view",
    "PIPELINE_VERSION",
]

#: Grey-card factors beyond these fail the capture: the camera's exposure scale, after
#: the ND factor and EXIF exposure, is good to a stop or so, so a factor beyond 10 x
#: (3.3 stops) means the region or the reading is wrong, not the camera.
GREY_FACTOR_LIMITS = (0.1, 10.0)
#: Largest share of a grey-card region allowed outside the fisheye's image circle.
GREY_OUTSIDE_CIRCLE_MAX = 0.1

#: Version of the calibration procedure; part of every input signature.
PIPELINE_VERSION = "ndfield-calibrate-1"


@dataclasses.dataclass(frozen=True)
class CaptureInfo:
    """One merged capture to calibrate.

    Attributes
    ----------
    stem : str
        File stem, e.g. ``2026-03-01T08-00-00``.
    path : Path
        The capture (``.exr`` preferred, else ``.hdr``).
    time : datetime
        Capture time (first exposure), tz-aware local time.
    end : datetime
        End of the bracket's last exposure, tz-aware.
    bracket_id : str or None
        Catalog bracket, when known.
    """

    stem: str
    path: Path
    time: datetime
    end: datetime
    bracket_id: str | None = None


@dataclasses.dataclass
class CalibrationSummary:
    """What a calibrate run did.

    Attributes
    ----------
    calibrated : list of str
        Panorama stems calibrated in this run.
    up_to_date : list of str
        Panorama stems whose outputs were already current (not redone).
    failed : list of (str, str)
        (capture or set, reason) of everything that failed.
    warnings : list of (str, str)
        (capture, message) of calibrations done with a step skipped or flagged.
    outputs : list of Path
        Files written in this run.
    """

    calibrated: list[str] = dataclasses.field(default_factory=list)
    up_to_date: list[str] = dataclasses.field(default_factory=list)
    failed: list[tuple[str, str]] = dataclasses.field(default_factory=list)
    warnings: list[tuple[str, str]] = dataclasses.field(default_factory=list)
    outputs: list[Path] = dataclasses.field(default_factory=list)

    #: Why nothing could be calibrated (no captures), when that is the case.
    nothing: str | None = None

    @property
    def exit_code(self) -> int:
        """:data:`~ndfield.exit_status.FAILED` when no panorama is calibrated or current,
        :data:`~ndfield.exit_status.PROBLEMS` when some failed, else
        :data:`~ndfield.exit_status.OK`."""
        if not (self.calibrated or self.up_to_date):
            return exit_status.FAILED
        return exit_status.PROBLEMS if self.failed else exit_status.OK

    def report(self) -> str:
        """Human-readable summary."""
        lines = [
            f"calibrated {len(self.calibrated)} panorama(s), {len(self.up_to_date)} already "
            f"up to date, {len(self.failed)} failed"
        ]
        if self.nothing:
            lines.append(f"  nothing calibrated: {self.nothing}")
        lines += [f"  warning: {name}: {message}" for name, message in self.warnings]
        lines += [f"  FAILED: {name}: {reason}" for name, reason in self.failed]
        return "\n".join(lines)


class _CaptureError(Exception):
    """A capture that cannot be calibrated (message names the problem)."""


# --------------------------------------------------------------------------- helpers
def _sha256(path: Path) -> str:
    """SHA-256 of a file; ``OSError`` if it cannot be read."""
    return sha256_file(path, missing_ok=False)


def _ascii(text: str) -> str:
    clean = text.encode("ascii", "replace").decode("ascii")
    return re.sub(r"[\t\r\n]+", " ", clean)


def lens_from_view(view: str | None) -> tuple[str, float] | None:
    """(projection, field of view [deg]) of a Radiance fisheye ``VIEW`` string, or None.

    None for no view or a view that is not a fisheye; the field of view is
    ``-vh`` (else ``-vv``, else 180°).

    Raises
    ------
    ndfield.io.radiance_view.RadianceViewError
        For a view string Radiance would not accept (names the word).

    >>> lens_from_view("-vta -vh 190 -vv 190")
    ('equidistant', 190.0)
    """
    if not view:
        return None
    parsed = parse_view(view)
    if parsed.projection is None:
        return None
    fov = next((getattr(parsed, key) for key in ("vh", "vv") if key in parsed.given), 180.0)
    return parsed.projection, float(fov)


def _parse_time(text: str | None, what: str) -> datetime:
    if not text:
        raise _CaptureError(f"no capture time ({what})")
    try:
        when = datetime.fromisoformat(text)
    except ValueError:
        raise _CaptureError(f"capture time {text!r} is not ISO 8601 ({what})") from None
    if when.tzinfo is None or when.utcoffset() is None:
        raise _CaptureError(f"capture time {text!r} has no UTC offset ({what})")
    return when


def _capture_file(project: Path, stem: str) -> Path | None:
    for suffix in (".exr", ".hdr"):
        candidate = project / "captures" / f"{stem}{suffix}"
        if candidate.is_file():
            return candidate
    return None


def _bracket_end(cat: Catalog, row: Any, start: datetime) -> datetime:
    """End of a bracket's last exposure from the EXIF times of its frames."""
    exposures = json.loads(row["exposures_json"] or "[]")
    fallback = start + timedelta(seconds=float(sum(exposures)))
    try:
        camera_start = datetime.fromisoformat(row["camera_time"])
    except (TypeError, ValueError):
        return fallback
    ends = []
    for exif in cat.frame_exif(row["bracket_id"]):
        try:
            taken = datetime.fromisoformat(exif["capture_time"])
            ends.append((taken - camera_start).total_seconds() + float(exif.get("exposure_s", 0)))
        except (KeyError, TypeError, ValueError):
            continue
    if not ends:
        return fallback
    return start + timedelta(seconds=max(0.0, max(ends)))


def list_captures(
    project: str | os.PathLike[str],
) -> tuple[list[CaptureInfo], list[tuple[str, str]]]:
    """The captures of a project, oldest first, and the problems finding them.

    The catalog's ``done`` brackets are used when there are any; otherwise every
    ``PROJECT/captures/*.exr`` (or ``*.hdr`` without an EXR twin) with the capture time of
    its header (``NDFIELD_CAPTIME`` / EXR ``capdate``, with UTC offset).

    Returns
    -------
    captures : list of CaptureInfo
    problems : list of (str, str)
        (file or bracket, reason) of captures that cannot be used.
    """
    root = Path(project)
    captures: list[CaptureInfo] = []
    problems: list[tuple[str, str]] = []
    rows: list[Any] = []
    if (root / "catalog.sqlite").is_file():
        with Catalog(root) as cat:
            rows = cat.done_brackets()
            for row in rows:
                stem = row["output_stem"]
                path = _capture_file(root, stem)
                if path is None:
                    problems.append((stem, "catalog lists it but captures/ has no .exr/.hdr"))
                    continue
                try:
                    start = _parse_time(row["capture_time"], "catalog")
                except _CaptureError as error:
                    problems.append((stem, str(error)))
                    continue
                end = _bracket_end(cat, row, start)
                captures.append(CaptureInfo(stem, path, start, end, row["bracket_id"]))
    if not rows:
        folder = root / "captures"
        paths = sorted(folder.glob("*.exr")) if folder.is_dir() else []
        exr_stems = {p.stem for p in paths}
        if folder.is_dir():
            paths += [p for p in sorted(folder.glob("*.hdr")) if p.stem not in exr_stems]
        for path in paths:
            try:
                meta = read_exr(path)[1] if path.suffix == ".exr" else read_hdr(path)[1]
                if meta.capdate is None:
                    raise _CaptureError("no capture time in the header")
                if meta.capdate.tzinfo is None or meta.capdate.utcoffset() is None:
                    raise _CaptureError("the header's capture time has no UTC offset")
                exposures = _header_exposures_s(meta.extra.get("NDFIELD_EXPOSURES", ""))
            except (OSError, HdrFormatError, ExrFormatError, _CaptureError) as error:
                problems.append((str(path), str(error)))
                continue
            end = meta.capdate + timedelta(seconds=float(sum(exposures)))
            captures.append(CaptureInfo(path.stem, path, meta.capdate, end))
    captures.sort(key=lambda c: c.time)
    return captures, problems


def _header_exposures_s(text: str) -> list[float]:
    """Exposure times [s] of an ``NDFIELD_EXPOSURES`` header value (comma separated)."""
    try:
        exposures = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise _CaptureError(f"NDFIELD_EXPOSURES {text[:80]!r} is not a list of numbers") from None
    if not all(math.isfinite(e) and 0 < e <= 3600 for e in exposures):
        raise _CaptureError(f"NDFIELD_EXPOSURES {text[:80]!r}: exposures must be 0-3600 s")
    return exposures


def _group_sets(
    captures: list[CaptureInfo], per_set: int, max_gap_s: float
) -> tuple[list[list[CaptureInfo]], list[tuple[str, str]]]:
    """Consecutive captures in sets of ``per_set`` (each within ``max_gap_s`` of the last)."""
    if per_set == 1:
        return [[c] for c in captures], []
    sets, problems, run = [], [], []
    for capture in captures:
        if run and (capture.time - run[-1].end).total_seconds() > max_gap_s:
            problems.append(_incomplete(run, per_set))
            run = []
        run.append(capture)
        if len(run) == per_set:
            sets.append(run)
            run = []
    if run:
        problems.append(_incomplete(run, per_set))
    return sets, problems


def _incomplete(run: list[CaptureInfo], per_set: int) -> tuple[str, str]:
    names = ", ".join(c.stem for c in run)
    return (
        names,
        f"incomplete set: {len(run)} of the {per_set} shots of the head (yaw_deg in the "
        f"set-up) were taken within set_max_gap_s of each other; not stitched",
    )


# --------------------------------------------------------------------------- one capture
@dataclasses.dataclass
class _Calibrated:
    capture: CaptureInfo
    image: NDArray[np.float32]
    overflow: NDArray[np.bool_] | None
    meta: ImageMeta
    projection: str
    fov_deg: float
    centre_px: tuple[float, float] | None
    radius_px: float | None
    provenance: dict[str, Any]
    grey_factor: float | None
    warnings: list[str]


def _read_capture(info: CaptureInfo) -> tuple[NDArray[np.float32], ImageMeta, NDArray | None]:
    try:
        if info.path.suffix == ".exr":
            rgb, meta, planes = read_exr(info.path)
            plane = planes.get("overflow")
            overflow = None if plane is None else plane > 0.5
        else:
            rgb, meta = read_hdr(info.path)
            overflow = None
    except (OSError, HdrFormatError, ExrFormatError) as error:
        raise _CaptureError(f"cannot read {info.path}: {error}") from None
    if overflow is None:
        png = info.path.with_name(f"{info.stem}.overflow.png")
        if png.is_file():
            mask = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
            if mask is None or mask.shape != rgb.shape[:2]:
                raise _CaptureError(f"{png}: unreadable or not the size of the capture")
            overflow = mask > 0
    if not np.all(np.isfinite(rgb)):
        raise _CaptureError(f"{info.path}: holds NaN or infinite pixels")
    return rgb, meta, overflow


def _lens_of(setup: CameraSetup, meta: ImageMeta) -> tuple[str, float, str]:
    """The set-up's [lens] when given, else the capture's VIEW, else the default."""
    if setup.lens_given:
        return setup.projection, setup.fov_deg, "set-up file"
    try:
        from_view = lens_from_view(meta.view)
    except ValueError as error:
        raise _CaptureError(f"VIEW header: {error}; give the lens in the set-up file") from None
    if from_view is None:
        return setup.projection, setup.fov_deg, "default"
    return from_view[0], from_view[1], f"capture VIEW {meta.view!r}"


def _calibrate_capture(
    info: CaptureInfo,
    setup: CameraSetup,
    readings: Any,
) -> _Calibrated:
    image, meta, overflow = _read_capture(info)
    notes: list[str] = []
    prov: dict[str, Any] = {"capture": info.path.name, "time": info.time.isoformat()}
    projection, fov, lens_source = _lens_of(setup, meta)
    prov["lens"] = f"{projection} {fov:g} deg ({lens_source})"
    centre, radius = _image_circle(image, setup, prov)
    # 1. ND filter
    if setup.nd_factor != 1.0:
        image = (image * np.float32(setup.nd_factor)).astype(np.float32)
    prov["nd_factor"] = setup.nd_factor
    # 2. vignetting (stored profiles only)
    try:
        lens = FisheyeLens(projection, fov, centre_px=centre, radius_px=radius)
    except ValueError as error:
        raise _CaptureError(f"lens: {error}") from None
    image = _vignetting_step(image, meta, setup, lens, prov, notes)
    # 3. grey card
    image, grey_factor = _grey_card_step(image, overflow, setup, readings, lens, prov, notes)
    prov["grey_factor"] = grey_factor
    prov["reading_ids"] = list(readings.reading_ids) if readings is not None else []
    return _Calibrated(
        info, image, overflow, meta, projection, fov, centre, radius, prov, grey_factor, notes
    )


def _image_circle(
    image: NDArray[np.float32], setup: CameraSetup, prov: dict[str, Any]
) -> tuple[tuple[float, float] | None, float | None]:
    """The fisheye's image circle: detected, from the set-up, or inscribed (None, None)."""
    from ndfield.geometry import detect_image_circle

    if setup.circle == "auto":
        try:
            centre, radius = detect_image_circle(image)
        except ValueError as error:
            raise _CaptureError(f"image circle not found: {error}") from None
        prov["circle"] = f"detected centre ({centre[0]:.1f}, {centre[1]:.1f}) r {radius:.1f} px"
        return centre, radius
    if isinstance(setup.circle, tuple):
        centre, radius = setup.circle
        prov["circle"] = f"set-up centre ({centre[0]:g}, {centre[1]:g}) r {radius:g} px"
        return centre, radius
    prov["circle"] = "inscribed"
    return None, None


def _vignetting_step(
    image: NDArray[np.float32],
    meta: Any,
    setup: CameraSetup,
    lens: FisheyeLens,
    prov: dict[str, Any],
    notes: list[str],
) -> NDArray[np.float32]:
    """The image corrected with the stored vignetting profile of its lens and f-number."""
    from ndfield.calibrate.vignetting import correct_vignetting, load_profile

    if setup.vignetting_profiles is None:
        prov["vignetting"] = "not corrected: no vignetting profile configured in the set-up"
        notes.append("vignetting not corrected (no stored profile configured)")
        return image
    f_number = setup.vignetting_f_number
    if f_number is None:
        try:
            f_number = float(meta.extra.get("NDFIELD_FNUMBER", "nan"))
        except ValueError:
            f_number = math.nan
    if not (f_number and math.isfinite(f_number) and f_number > 0):
        raise _CaptureError(
            "the capture header has no f-number (NDFIELD_FNUMBER) to pick the vignetting "
            "profile; set [vignetting] f_number in the set-up"
        )
    try:
        profile = load_profile(setup.vignetting_profiles, setup.vignetting_lens or "", f_number)
    except (KeyError, ValueError, OSError) as error:
        message = error.args[0] if isinstance(error, KeyError) else str(error)
        raise _CaptureError(f"vignetting: {message}") from None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        image = correct_vignetting(image, profile, lens)
    notes += [str(w.message) for w in caught]
    coeffs = ",".join(f"{c:.6g}" for c in profile.coefficients)
    prov["vignetting"] = (
        f"profile {profile.key!r} from {setup.vignetting_profiles.name} "
        f"(V coefficients {coeffs}, to {profile.theta_max_deg:g} deg)"
    )
    return image


def _grey_card_step(
    image: NDArray[np.float32],
    overflow: NDArray[np.bool_] | None,
    setup: CameraSetup,
    readings: Any,
    lens: FisheyeLens,
    prov: dict[str, Any],
    notes: list[str],
) -> tuple[NDArray[np.float32], float | None]:
    """The image scaled so its grey card matches the luminance meter, and the factor."""
    from ndfield.calibrate.grey_card import GreyCardWarning, apply_grey_card, grey_card_factor

    if readings is not None and readings.unstable:
        changes = [
            f"{name} {100 * value:+.0f} %"
            for name, value in (("Ev", readings.ev_change), ("grey card", readings.grey_change))
            if value is not None
        ]
        notes.append(
            "the light changed during the bracket (before -> after readings: "
            f"{', '.join(changes) or 'rose from 0'})"
        )
    if setup.grey_card is None:
        prov["grey_card"] = "not scaled: no grey-card region in the set-up"
        return image, None
    if readings is None or readings.grey_cdm2 is None:
        prov["grey_card"] = "not scaled: no luminance reading matched to the bracket"
        notes.append("grey card not scaled: no luminance reading matched to the bracket")
        return image, None
    before, after = readings.grey_before_cdm2, readings.grey_after_cdm2
    first, second = (before, after) if before is not None else (after, None)
    valid = None if overflow is None else ~overflow
    _check_grey_region(setup.grey_card, image.shape, lens.centre_px, lens.radius_px)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", GreyCardWarning)
        try:
            result = grey_card_factor(image, setup.grey_card, first, second, valid=valid)
        except ValueError as error:
            raise _CaptureError(f"grey card: {error}") from None
    _check_grey_factor(result.factor, result.image_cdm2, result.meter_cdm2)
    notes += [str(w.message) for w in caught if issubclass(w.category, GreyCardWarning)]
    readings_text = " / ".join(f"{v:g}" for v in result.readings_cdm2)
    prov["grey_card"] = (
        f"factor {result.factor:.6g} = meter {result.meter_cdm2:.6g} / picture "
        f"{result.image_cdm2:.6g} cd/m2 over {result.n_pixels} px "
        f"(readings {readings_text} cd/m2)"
    )
    return apply_grey_card(image, result), result.factor


def _check_grey_region(
    region: Any,
    shape: tuple[int, ...],
    centre: tuple[float, float] | None,
    radius: float | None,
) -> None:
    """Fail a grey-card region that lies outside the fisheye's image circle.

    More than :data:`GREY_OUTSIDE_CIRCLE_MAX` of its pixels outside the circle
    (the black corners of the picture) means the region misses the card.
    """
    height, width = shape[:2]
    cx, cy = centre if centre is not None else (width / 2.0, height / 2.0)
    r = radius if radius is not None else min(width, height) / 2.0
    from ndfield.calibrate.grey_card import region_mask

    try:
        mask = region_mask(region, shape)
    except ValueError as error:
        raise _CaptureError(f"grey card: {error}") from None
    rows, cols = np.nonzero(mask)
    outside = (cols + 0.5 - cx) ** 2 + (rows + 0.5 - cy) ** 2 > r**2
    if outside.mean() > GREY_OUTSIDE_CIRCLE_MAX:
        raise _CaptureError(
            f"grey card: {100 * outside.mean():.0f} % of the region {region} lies outside "
            f"the image circle (centre {cx:.0f}, {cy:.0f}, radius {r:.0f} px): it cannot hold "
            "the card; fix [grey_card] in the set-up"
        )


def _check_grey_factor(factor: float, image_cdm2: float, meter_cdm2: float) -> None:
    """Fail a grey-card factor no exposure error explains (outside :data:`GREY_FACTOR_LIMITS`)."""
    lo, hi = GREY_FACTOR_LIMITS
    if not lo <= factor <= hi:
        raise _CaptureError(
            f"grey card: factor x{factor:.3g} (meter {meter_cdm2:g} / picture {image_cdm2:.3g} "
            f"cd/m2) is outside {lo:g}-{hi:g}: the region misses the card, or the reading "
            "belongs to another target; the capture is not scaled"
        )


def _overflow_step(cal: _Calibrated, setup: CameraSetup, readings: Any) -> None:
    """Step 4, after the grey-card factor of every shot of the set is known."""
    from ndfield.calibrate.illuminance import luminance_map
    from ndfield.calibrate.overflow import correct_overflow_jakubiec2016

    mask = cal.overflow
    if setup.overflow_threshold_cdm2 is not None:
        above = luminance_map(cal.image) >= setup.overflow_threshold_cdm2
        mask = above if mask is None else (mask | above)
    ev = None if readings is None else readings.ev_lux
    try:
        result = correct_overflow_jakubiec2016(
            cal.image,
            mask,
            ev,
            FisheyeLens(
                cal.projection, cal.fov_deg, centre_px=cal.centre_px, radius_px=cal.radius_px
            ),
        )
    except ValueError as error:
        raise _CaptureError(f"overflow fix: {error}") from None
    cal.image = result.image
    cal.provenance["overflow"] = f"{result.status}: {result.reason}"
    cal.provenance["overflow_status"] = result.status
    cal.provenance["ev_meter_lux"] = result.ev_meter_lux
    cal.provenance["ev_image_lux"] = result.ev_image_lux
    cal.provenance["ev_corrected_lux"] = result.ev_corrected_lux
    if result.status in ("no_reading", "no_mask", "capped"):
        cal.warnings.append(f"overflow fix {result.status}: {result.reason}")


# --------------------------------------------------------------------------- one set
def _header_extra(prov: dict[str, Any]) -> dict[str, str]:
    keys = {
        "lens": "NDFIELD_CAL_LENS",
        "circle": "NDFIELD_CAL_CIRCLE",
        "nd_factor": "NDFIELD_ND_FACTOR",
        "vignetting": "NDFIELD_VIGNETTING",
        "grey_card": "NDFIELD_GREY_CARD",
        "grey_factor": "NDFIELD_GREY_FACTOR",
        "overflow": "NDFIELD_OVERFLOW",
        "ev_meter_lux": "NDFIELD_EV_METER_LUX",
        "ev_image_lux": "NDFIELD_EV_IMAGE_LUX",
        "ev_corrected_lux": "NDFIELD_EV_CORRECTED_LUX",
        "reading_ids": "NDFIELD_READING_IDS",
    }
    out = {"NDFIELD_CALIBRATION": PIPELINE_VERSION}
    for key, header in keys.items():
        value = prov.get(key)
        if value is None or value == []:
            continue
        if isinstance(value, list):
            value = ",".join(str(v) for v in value)
        elif isinstance(value, float):
            value = f"{value:.8g}"
        out[header] = _ascii(str(value))
    return out


def _write_fisheye(project: Path, cal: _Calibrated) -> list[Path]:
    extra = {**cal.meta.extra, **_header_extra(cal.provenance)}
    extra["NDFIELD_SOURCE_CAPTURE"] = _ascii(cal.capture.path.name)
    view = fisheye_view(cal.projection, cal.fov_deg) or cal.meta.view
    extra["NDFIELD_PROJECTION"] = cal.projection
    extra["NDFIELD_FOV_DEG"] = f"{cal.fov_deg:g}"
    meta = ImageMeta(primaries=cal.meta.primaries, view=view, capdate=cal.capture.time, extra=extra)
    folder = project / "calibrated"
    planes = {} if cal.overflow is None else {"overflow": cal.overflow.astype(np.float32)}
    return [
        write_hdr(folder / f"{cal.capture.stem}.hdr", cal.image, meta),
        write_exr(folder / f"{cal.capture.stem}.exr", cal.image, meta, planes=planes),
    ]


def _signature(
    shots: list[CaptureInfo], setup: CameraSetup, readings: list[Any], width: int
) -> str:
    digest = hashlib.sha256(PIPELINE_VERSION.encode())
    digest.update(json.dumps(setup_to_dict(setup), sort_keys=True, default=str).encode())
    digest.update(str(width).encode())
    if setup.vignetting_profiles is not None and setup.vignetting_profiles.is_file():
        digest.update(setup.vignetting_profiles.read_bytes())
    for shot, match in zip(shots, readings, strict=True):
        digest.update(shot.path.name.encode())
        digest.update(_sha256(shot.path).encode())
        png = shot.path.with_name(f"{shot.stem}.overflow.png")
        if shot.path.suffix != ".exr" and png.is_file():
            digest.update(_sha256(png).encode())
        values = None
        if match is not None:
            values = [
                match.ev_before_lux,
                match.ev_after_lux,
                match.grey_before_cdm2,
                match.grey_after_cdm2,
                sorted(match.reading_ids),
            ]
        digest.update(json.dumps(values).encode())
    return digest.hexdigest()


def _up_to_date(project: Path, row: Any, signature: str) -> bool:
    if row is None or row["status"] != "done" or row["signature"] != signature:
        return False
    outputs = json.loads(row["outputs_json"] or "{}")
    if not outputs:
        return False
    for rel, sha in outputs.items():
        path = project / rel
        if not path.is_file() or _sha256(path) != sha:
            return False
    return True


def _process_set(
    project: Path,
    shots: list[CaptureInfo],
    setup: CameraSetup,
    readings: list[Any],
    width_px: int | None,
    supersample: int | None,
) -> tuple[list[Path], dict[str, Any], dict[str, str], list[tuple[str, str]]]:
    cals = []
    for shot, match in zip(shots, readings, strict=True):
        try:
            cals.append(_calibrate_capture(shot, setup, match))
        except _CaptureError as error:
            raise _CaptureError(f"{shot.path.name}: {error}") from None
    _share_grey_factor(cals)
    for cal, match in zip(cals, readings, strict=True):
        try:
            _overflow_step(cal, setup, match)
        except _CaptureError as error:
            raise _CaptureError(f"{cal.capture.path.name}: {error}") from None
    result, width = _stitch(cals, setup, width_px, supersample)
    written: list[Path] = []
    for cal in cals:
        written += _write_fisheye(project, cal)
    panorama, mask_path = _write_panorama(project, cals, setup, result)
    written += panorama
    first = cals[0]
    provenance = {
        "setup": setup_to_dict(setup),
        "shots": [c.provenance for c in cals],
        "stitch": {
            "yaw_deg": result.yaw_deg,
            "pitch_deg": result.pitch_deg,
            "roll_deg": result.roll_deg,
            "nominal_yaw_deg": result.nominal_yaw_deg,
            "corrections_deg": result.corrections_deg,
            "inliers": result.inliers,
            "notes": result.notes,
            "width_px": width,
        },
    }
    statuses = {c.provenance.get("overflow_status", "") for c in cals}
    index = {
        "file": f"{first.capture.stem}.hdr",
        "time": first.capture.time.isoformat(),
        "valid": mask_path.name,
        "ev_meter_lux": _join_values(c.provenance.get("ev_meter_lux") for c in cals),
        "grey_factor": _join_values(c.grey_factor for c in cals),
        "overflow": "/".join(sorted(s for s in statuses if s)),
    }
    shot_warnings = [(c.capture.stem, w) for c in cals for w in c.warnings]
    return written, provenance, index, shot_warnings


def _share_grey_factor(cals: list[_Calibrated]) -> None:
    """Shots of a set without a grey-card reading take the mean factor of the others."""
    scaled = [c.grey_factor for c in cals if c.grey_factor is not None]
    if not scaled or len(scaled) == len(cals):
        return
    mean_factor = float(np.mean(scaled))
    for cal in cals:
        if cal.grey_factor is not None:
            continue
        cal.image = (cal.image * np.float32(mean_factor)).astype(np.float32)
        cal.grey_factor = mean_factor
        cal.provenance["grey_card"] = (
            f"factor {mean_factor:.6g}: mean of the other shots of the set (no reading of its own)"
        )
        cal.provenance["grey_factor"] = mean_factor
        cal.warnings = [w for w in cal.warnings if not w.startswith("grey card not")]
        cal.warnings.append(
            f"grey card: no reading of its own; scaled by the set's mean factor {mean_factor:.4g}"
        )


def _stitch(
    cals: list[_Calibrated], setup: CameraSetup, width_px: int | None, supersample: int | None
) -> tuple[Any, int]:
    """The set's shots stitched into one panorama (one lens for all), and its width [px]."""
    from ndfield.calibrate.stitch import RotationRefinement, auto_panorama_width, stitch_fisheyes

    lenses = {(c.projection, c.fov_deg) for c in cals}
    if len(lenses) > 1:
        raise _CaptureError(f"the shots of one set have different lenses {sorted(lenses)}")
    projection, fov = lenses.pop()
    first = cals[0]
    width = width_px or setup.width_px
    if not width:
        width = auto_panorama_width(first.image.shape[:2], fov, first.radius_px)
    result = stitch_fisheyes(
        [c.image for c in cals],
        list(setup.yaw_deg),
        width,
        [FisheyeLens(projection, fov, c.centre_px, c.radius_px) for c in cals],
        heading_deg=setup.heading_deg,
        pitch_deg=setup.pitch_deg,
        refine=RotationRefinement(setup.refine_dof, setup.max_refine_deg) if setup.refine else None,
        feather_deg=setup.feather_deg,
        supersample=supersample,
    )
    return result, width


def _write_panorama(
    project: Path, cals: list[_Calibrated], setup: CameraSetup, result: Any
) -> tuple[list[Path], Path]:
    """PROJECT/panoramas/STEM.hdr, .exr and .valid.png with the set's provenance header."""
    first = cals[0]
    stem = first.capture.stem
    extra = {"NDFIELD_PROJECTION": "equirect", "NDFIELD_CALIBRATION": PIPELINE_VERSION}
    extra["NDFIELD_CAPTURES"] = _ascii(",".join(c.capture.path.name for c in cals))
    extra["NDFIELD_HEADING_DEG"] = f"{setup.heading_deg:g}"
    extra["NDFIELD_SHOT_YAWS_DEG"] = ",".join(f"{y:.4f}" for y in result.yaw_deg)
    extra["NDFIELD_SHOT_PITCHES_DEG"] = ",".join(f"{p:.4f}" for p in result.pitch_deg)
    extra["NDFIELD_STITCH"] = _ascii(
        "; ".join(result.notes) or ("refined" if result.refined else "nominal rotations")
    )
    for k, cal in enumerate(cals):
        for key, value in _header_extra(cal.provenance).items():
            if key != "NDFIELD_CALIBRATION":
                extra[key if len(cals) == 1 else f"{key}_{k}"] = value
    meta = ImageMeta(primaries=first.meta.primaries, capdate=first.capture.time, extra=extra)
    pano_dir = project / "panoramas"
    written = [
        write_hdr(pano_dir / f"{stem}.hdr", result.pano, meta),
        write_exr(
            pano_dir / f"{stem}.exr",
            result.pano,
            meta,
            planes={"valid": result.valid.astype(np.float32)},
        ),
    ]
    ok, png = cv2.imencode(".png", result.valid.astype(np.uint8) * 255)
    if not ok:
        raise _CaptureError("cannot encode the validity mask as PNG")
    mask_path = pano_dir / f"{stem}.valid.png"
    write_bytes_atomic(mask_path, png.tobytes())
    written.append(mask_path)
    return written, mask_path


def _join_values(values: Any) -> str:
    return ";".join("" if v is None else f"{v:.6g}" for v in values)


# --------------------------------------------------------------------------- the project
def calibrate_project(
    project: str | os.PathLike[str],
    setup: CameraSetup | str | os.PathLike[str] | None = None,
    *,
    width_px: int | None = None,
    supersample: int | None = None,
    max_gap_s: float = 60.0,
    quiet: bool = False,
) -> CalibrationSummary:
    """Calibrate every capture of a project and write its panoramas.

    Parameters
    ----------
    project : path-like
        Project folder written by ``ndfield ingest`` (or holding ``captures/*.exr``).
    setup : CameraSetup or path-like, optional
        The camera set-up (or its TOML file); default: a single equidistant fisheye
        described by each capture's ``VIEW`` header, heading 0 (north), no grey card, no
        vignetting profile.
    width_px : int, optional
        Panorama width [px]; overrides the set-up's ``width_px`` (default 1024; 0 there
        matches the fisheye's resolution).
    supersample : int, optional
        Sub-samples per panorama pixel side for the warp (default automatic).
    max_gap_s : float
        Longest time between a meter reading and its bracket [s].
    quiet : bool
        No progress bar.

    Returns
    -------
    CalibrationSummary

    Raises
    ------
    FileNotFoundError
        The project folder does not exist.
    ndfield.calibrate.setup.SetupError
        The set-up file is invalid.
    """
    from ndfield.calibrate.setup import read_setup
    from ndfield.io.panorama_folder import write_index
    from ndfield.progress import progress

    root = Path(project)
    if not root.is_dir():
        raise FileNotFoundError(f"project folder {root} does not exist")
    if setup is None:
        setup = CameraSetup()
    elif not isinstance(setup, CameraSetup):
        setup = read_setup(setup)
    summary = CalibrationSummary()
    captures, problems = list_captures(root)
    summary.failed += problems
    if not captures and not problems:
        summary.nothing = (
            f"no captures in {root / 'captures'} (run 'ndfield ingest CARD --out {root}' first)"
        )
        return summary
    sets, set_problems = _group_sets(captures, setup.shots_per_set, setup.set_max_gap_s)
    summary.failed += set_problems
    by_stem = _readings_by_stem(root, captures, sets, max_gap_s)
    with Catalog(root) as cat:
        run_id = cat.start_run(
            "calibrate",
            None,
            {"setup": str(setup.source) if setup.source else None, "width_px": width_px},
        )
        for shots in progress(sets, total=len(sets), desc="calibrate", unit="set", quiet=quiet):
            shot_readings = [by_stem[s.stem] for s in shots]
            job = _SetJob(root, cat, run_id, setup, width_px, supersample)
            job.calibrate(shots, shot_readings, summary)
        index_rows = cat.calibration_index_rows()
        index_rows = [r for r in index_rows if (root / "panoramas" / r["file"]).is_file()]
        if index_rows and _index_changed(root / "panoramas" / "index.csv", index_rows):
            summary.outputs.append(write_index(root / "panoramas", index_rows))
        cat.finish_run(
            run_id,
            "failed" if summary.failed else "done",
            {
                "calibrated": summary.calibrated,
                "up_to_date": len(summary.up_to_date),
                "failed": summary.failed,
            },
        )
    return summary


def _readings_by_stem(
    root: Path, captures: list[CaptureInfo], sets: list[list[CaptureInfo]], max_gap_s: float
) -> dict[str, BracketReadings]:
    """The meter readings matched to each capture, by its stem.

    The meters are read once per set, before its first shot and after its last:
    the readings belong to the set's first shot (yaw_deg[0]), whose view holds
    the grey target and whose direction the illuminance meter faces.  The other
    shots take its grey-card factor and have no vertical-illuminance reading of
    their own.
    """
    from ndfield.capture.meter_log import load_readings, match_readings

    readings = load_readings(root) if captures else []
    windows = [(shots[0].time, shots[-1].end) for shots in sets]
    set_matched = match_readings(readings, windows, max_gap_s=max_gap_s)
    unmatched = match_readings([], [(c.time, c.end) for c in captures], max_gap_s=max_gap_s)
    by_stem = {c.stem: m for c, m in zip(captures, unmatched, strict=True)}
    for shots, match in zip(sets, set_matched, strict=True):
        by_stem[shots[0].stem] = match
    return by_stem


@dataclasses.dataclass(frozen=True)
class _SetJob:
    """What calibrating one set of shots needs besides the shots and readings."""

    root: Path
    cat: Catalog
    run_id: int
    setup: CameraSetup
    width_px: int | None
    supersample: int | None

    def calibrate(
        self,
        shots: list[CaptureInfo],
        shot_readings: list[BracketReadings],
        summary: CalibrationSummary,
    ) -> None:
        """Calibrate one set unless its panorama is up to date; record it in the catalog."""
        root, cat = self.root, self.cat
        stem = shots[0].stem
        rel_pano = f"panoramas/{stem}.hdr"
        try:
            signature = _signature(shots, self.setup, shot_readings, self.width_px or 0)
        except OSError as error:
            summary.failed.append((stem, f"cannot read the capture: {error}"))
            return
        if _up_to_date(root, cat.calibration(rel_pano), signature):
            summary.up_to_date.append(stem)
            return
        try:
            written, provenance, index, shot_warnings = _process_set(
                root, shots, self.setup, shot_readings, self.width_px, self.supersample
            )
        except (_CaptureError, ValueError) as error:
            reason = str(error)
            summary.failed.append((stem, reason))
            _record(cat, rel_pano, shots, signature, "failed", reason, {}, {}, {}, self.run_id)
            return
        outputs = {p.relative_to(root).as_posix(): _sha256(p) for p in written}
        _record(
            cat, rel_pano, shots, signature, "done", None, provenance, outputs, index, self.run_id
        )
        summary.calibrated.append(stem)
        summary.outputs += written
        summary.warnings += shot_warnings


def _index_changed(path: Path, rows: list[dict[str, str]]) -> bool:
    """Whether ``index.csv`` would change (it is rewritten only then)."""
    fields = ["file", "time"] + sorted({k for row in rows for k in row} - {"file", "time"})
    buffer = io.StringIO(newline="")
    writer = csv.DictWriter(buffer, fieldnames=fields)
    writer.writeheader()
    writer.writerows(rows)
    try:
        with open(path, newline="") as handle:
            return handle.read() != buffer.getvalue()
    except OSError:
        return True


def _record(
    cat: Catalog,
    rel_pano: str,
    shots: list[CaptureInfo],
    signature: str,
    status: str,
    reason: str | None,
    provenance: dict[str, Any],
    outputs: dict[str, str],
    index: dict[str, str],
    run_id: int,
) -> None:
    cat.record_calibration(
        rel_pano,
        captures=[s.path.name for s in shots],
        time=shots[0].time.isoformat(),
        signature=signature,
        status=status,
        reason=reason,
        provenance=provenance,
        outputs=outputs,
        index=index,
        run_id=run_id,
    )
