"""One bracket from decoded frames to a checked, merged capture.

* :func:`unmergeable` - why decoded frames cannot be merged (too few, sizes, kinds).
* :func:`frame_thumbnails` - thumbnails for the frame check and the consistency figure.
* :func:`response_for` - the response of an 8-bit bracket: given, stored, or recovered
  from the frames that pass the check (and stored, recorded in the catalog).
* :func:`merge_frames` - :func:`~ndfield.capture.merge.merge_bracket` on decoded
  frames (raw frames uint16 with saturation at 65535, mixed white balance evened out).
* :func:`drift_warning`, :func:`non_photometric_warning` - the warnings a merged
  capture may raise, in words a field researcher can act on.

Public objects
--------------
unmergeable, frame_thumbnails, response_for, merge_frames, aligned_common,
jsonable_shifts, drift_warning, non_photometric_warning, NON_PHOTOMETRIC
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ndfield.capture.brackets import Bracket, Problem
from ndfield.capture.frame_checks import Consistency, FrameCheck, Thumbnail, gamma_lut, thumbnails
from ndfield.capture.response import DRIFT_TOLERANCE
from ndfield.catalog import Catalog
from ndfield.provenance import sha256_file

__all__ = [
    "unmergeable",
    "frame_thumbnails",
    "response_for",
    "merge_frames",
    "aligned_common",
    "jsonable_shifts",
    "drift_warning",
    "non_photometric_warning",
    "NON_PHOTOMETRIC",
]

#: Median disagreement of a capture's frames above which its camera's JPEGs are not
#: photometric (local tone mapping, per-exposure denoising) [-].
NON_PHOTOMETRIC = 0.10


def unmergeable(bracket: Bracket, frames: list[Any]) -> str | None:
    """Why the decoded frames of a bracket cannot be merged, or None."""
    if len(frames) < 2:
        return f"bracket of {len(bracket.shots)} frames has {len(frames)} decodable; not merged"
    shapes = {f.pixels.shape for f in frames}
    if len(shapes) > 1:
        return f"frames of different sizes {sorted(shapes)}; not merged"
    if len({f.linear for f in frames}) > 1:
        return "bracket mixes raw and 8-bit frames; not merged"
    return None


def frame_thumbnails(frames: list[Any], response: Any) -> list[Thumbnail]:
    """Thumbnails of decoded frames: linear values (raw), 8-bit codes through the response,
    or through a 2.2 gamma (``response`` None) for the response-free frame check."""
    lut = None
    if not frames[0].linear:
        lut = response.linear_lut() if response is not None else gamma_lut()
    thumbs = thumbnails([f.pixels for f in frames], lut)
    for thumb, frame in zip(thumbs, frames, strict=True):
        if frame.value_scale != 1.0:
            thumb.linear *= np.float32(frame.value_scale)
    return thumbs


def drift_warning(stem: str, response_source: str, drift: float) -> str:
    return (
        f"bracket {stem}: the camera response ({response_source}) does not fit this bracket: "
        f"the exposure steps measured through it are {1 + drift:.3f} times the EXIF steps "
        f"(tolerance {DRIFT_TOLERANCE:.0%}); the capture is merged with measured exposures, "
        "not rescaled.  Was the curve recovered from a bad bracket or another camera mode? "
        "Recover it again (ndfield response) or pass --response"
    )


def non_photometric_warning(camera: str, stem: str, quality: Consistency) -> str:
    return (
        f"camera {camera}: its JPEG frames are not photometric: in {stem} they disagree by "
        f"a median {100 * quality.median:.0f} % (p95 {100 * quality.p95:.0f} %) after the "
        "response and the measured exposures (local tone mapping or per-exposure "
        "denoising); shoot RAW (DNG) for luminance work"
    )


def jsonable_shifts(shifts: Any) -> Any:
    if shifts is None:
        return None
    try:
        return np.asarray(shifts).tolist()
    except (TypeError, ValueError):
        return str(shifts)


def merge_frames(merge_bracket: Any, frames: list[Any], exposures: list[float], response: Any,
           align: bool) -> Any:  # fmt: skip
    """Merge decoded frames; raw frames are uint16 with saturated pixels at 65535."""
    pixels = []
    for frame in frames:
        data = frame.pixels
        if frame.linear and data.dtype != np.uint16 and frame.saturated is not None:
            data = data.copy()
            data[frame.saturated] = 1.0  # sensor saturation -> no weight in the merge
        pixels.append(data)
    scales = {f.value_scale for f in frames}
    if len(scales) > 1:  # frames with different white balance: bring them to one scale
        converted = []
        for data, frame in zip(pixels, frames, strict=True):
            if data.dtype == np.uint16:
                value = data.astype(np.float32) * np.float32(frame.value_scale / 65535.0)
                value[data.max(axis=-1) >= 65535] = 1.0
            else:
                value = data
            converted.append(value)
        pixels, scales = converted, {1.0}
    names = [Path(f.path).name for f in frames]
    # on all cores: alone for the card's last bracket, else beside the next one's decode
    workers = max(1, min(os.cpu_count() or 1, 4))
    result = merge_bracket(
        pixels, exposures, response=response, align=align, names=names, workers=workers
    )
    scale = scales.pop()
    if scale != 1.0:
        result.radiance *= np.float32(scale)
    return result


def response_for(
    cat: Catalog,
    project: Path,
    bracket: Bracket,
    frames: list[Any],
    exposures: list[float],
    names: list[str],
    explicit: Any,
    explicit_path: Any,
    run_id: int,
    problems: list[Problem],
    align: bool = False,
) -> tuple[Any, str, FrameCheck | None]:
    """The response for an 8-bit bracket: given, stored, or recovered from checked frames.

    Returns the response, where it came from, and (when recovered here) the check of
    the frames through it; the frames left out by that check are not in the curve.
    """
    from ndfield.capture.debevec1997 import CameraResponse, ResponseFormatError
    from ndfield.capture.response import recover_checked

    if explicit is not None:
        return explicit, f"file {explicit_path}", None
    stored = project / "responses" / f"{bracket.camera_body}.rsp"
    rel = stored.relative_to(project).as_posix()
    if stored.is_file():
        try:
            return CameraResponse.load(stored), f"stored {rel}", None
        except ResponseFormatError as error:
            problems.append(Problem(str(stored), f"{error}; recovering a new one", fatal=False))
    pixels = [f.pixels for f in frames]
    if align:  # a handheld bracket: pair the pixels of one scene point, not of one sensor site
        pixels = aligned_common(pixels, exposures, names)
    response, check = recover_checked(pixels, exposures, names, camera=bracket.camera_body)
    response.provenance.setdefault("bracket_id", bracket.bracket_id)
    if align:
        response.provenance.setdefault("aligned", True)
    response.save(stored)
    cat.record_output(rel, "response", sha256_file(stored), bracket_id=None, run_id=run_id)
    # merge with the curve exactly as stored, so a later run reproduces this output
    return CameraResponse.load(stored), f"recovered {rel} (Debevec 1997)", check


def aligned_common(
    pixels: list[NDArray], exposures: list[float], names: list[str]
) -> list[NDArray]:
    """Frames aligned (8-bit proxy, 2.2 gamma) and cropped to the area every frame covers."""
    from ndfield.capture.align import align_mtb, apply_shifts

    order = np.argsort(np.asarray(exposures, dtype=np.float64), kind="stable")
    shifts = np.zeros((len(pixels), 2), dtype=np.int64)
    shifts[order] = align_mtb(
        [pixels[i] for i in order], exposures=[exposures[i] for i in order],
        names=[names[i] for i in order],
    )  # fmt: skip
    if not np.any(shifts):
        return pixels
    moved, _ = apply_shifts(pixels, shifts)
    h, w = pixels[0].shape[:2]
    y0, y1 = int(max(shifts[:, 0].max(), 0)), h + int(min(shifts[:, 0].min(), 0))
    x0, x1 = int(max(shifts[:, 1].max(), 0)), w + int(min(shifts[:, 1].min(), 0))
    return [np.ascontiguousarray(m[y0:y1, x0:x1]) for m in moved]
