"""Recover a camera response from checked frames, and check a stored one against a bracket.

* :func:`recover_checked` - Debevec & Malik (1997) on a bracket, from the frames
  that agree with their neighbours (:mod:`ndfield.capture.frame_checks`, a check
  that needs no response), so one corrupt or moved frame cannot bend the curve
  that every later bracket of the camera uses.
* :func:`recover_card_response` - the response of a folder or card: its brackets
  grouped from EXIF, the best one (most frames, then widest range) decoded and
  recovered as above.  What ``ndfield response`` runs.
* :func:`response_drift` - whether a stored response still fits a bracket: with
  the right curve the exposure steps measured from the pixels match the EXIF
  steps; a curve of the wrong contrast scales every measured step by one power.

Public objects
--------------
recover_checked, recover_card_response, response_drift, CardResponse, ResponseError,
DRIFT_TOLERANCE
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ndfield.capture.brackets import Bracket, Problem, group_brackets
from ndfield.capture.debevec1997 import CameraResponse, response_debevec1997
from ndfield.capture.frame_checks import FrameCheck, check_frames, gamma_lut, thumbnails

__all__ = [
    "recover_checked",
    "recover_card_response",
    "response_drift",
    "CardResponse",
    "ResponseError",
    "DRIFT_TOLERANCE",
]

#: Largest relative difference between the measured and the EXIF exposure steps of a
#: bracket (the slope of log measured against log EXIF exposure, minus one) that a stored
#: response may show before a warning names the bracket [-].
DRIFT_TOLERANCE = 0.05


class ResponseError(ValueError):
    """No response can be recovered from the folder as given."""


def recover_checked(
    frames: Sequence[NDArray[np.uint8]],
    exposures: Sequence[float],
    names: Sequence[str],
    *,
    camera: str = "",
    samples: int = 5000,
    smoothness: float = 20.0,
) -> tuple[CameraResponse, FrameCheck]:
    """Recover a response, leaving out the frames that disagree through it.

    Parameters
    ----------
    frames : sequence of ndarray (H, W, 3) uint8
        A bracket of one static scene [8-bit code].
    exposures : sequence of float
        Relative exposure of each frame, ``t·(S/100)/N²`` [s].
    names : sequence of str
        Frame names (file names) for the reasons.
    camera : str
        Camera body recorded in the response.
    samples : int
        Pixels sampled per channel.
    smoothness : float
        Smoothness weight λ [-].

    Returns
    -------
    response : CameraResponse
        Recovered from the frames kept; its provenance lists the frames left out.
    check : FrameCheck
        The check of every frame.

    Raises
    ------
    ValueError
        Fewer than two frames agree, or too few well-exposed pixels.
    """
    check = check_frames(thumbnails(frames, gamma_lut()), exposures, names)
    if len(check.keep) < 2:
        raise ValueError(f"only {len(check.keep)} frame(s) agree with each other")
    response = response_debevec1997(
        [frames[i] for i in check.keep],
        [exposures[i] for i in check.keep],
        samples=samples,
        smoothness=smoothness,
        camera=camera,
    )
    if check.dropped:
        response.provenance["frames_left_out"] = [names[i] for i in sorted(check.dropped)]
    return response, check


def response_drift(
    exposures_nominal: Sequence[float], exposures_measured: Sequence[float] | None
) -> float | None:
    """Slope of ln(measured) against ln(EXIF) exposure, minus one [-].

    Parameters
    ----------
    exposures_nominal, exposures_measured : sequence of float
        A merged bracket's EXIF and measured relative exposures [s].

    Returns
    -------
    float or None
        0 when the measured steps match the EXIF steps; None if not measured or the
        bracket spans less than one stop.

    Examples
    --------
    >>> round(response_drift([1, 4, 16], [1, 4.8, 23.0]), 3)
    0.131
    """
    if exposures_measured is None or len(exposures_nominal) < 2:
        return None
    x = np.log(np.asarray(exposures_nominal, dtype=np.float64))
    y = np.log(np.asarray(exposures_measured, dtype=np.float64))
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))) or np.ptp(x) < math.log(2):
        return None
    slope = np.polyfit(x - x.mean(), y - y.mean(), 1)[0]
    return float(slope - 1.0)


@dataclasses.dataclass
class CardResponse:
    """What :func:`recover_card_response` made.

    Attributes
    ----------
    response : CameraResponse
    bracket : Bracket
        The bracket it was recovered from.
    frames_used : list of Path
        The frames kept.
    check : FrameCheck
        The frames left out and why.
    brackets_found : int
        Brackets of the chosen body in the folder.
    problems : list of Problem
        Files not grouped into any bracket.
    """

    response: CameraResponse
    bracket: Bracket
    frames_used: list[Path]
    check: FrameCheck
    brackets_found: int
    problems: list[Problem]

    @property
    def camera(self) -> str:
        """Make, model and serial of the body."""
        first = self.bracket.shots[0]
        parts = (first.make, first.model, first.body_serial)
        return " ".join(p for p in parts if p) or self.bracket.camera_body

    @property
    def exposure_range(self) -> float:
        """Longest over shortest relative exposure of the frames used [-]."""
        exposures = self.bracket.relative_exposures
        return max(exposures) / min(exposures)


def _eight_bit_shots(source: Path, exact_times: bool, f_number: float | None) -> list:
    from ndfield.capture.exif import ExifError, file_kind, read_shot

    files = sorted(p for p in source.rglob("*") if p.is_file() and not p.name.startswith("."))
    eight_bit = [p for p in files if file_kind(p) in ("jpeg", "tiff")]
    if not eight_bit:
        raw = sum(1 for p in files if file_kind(p) == "raw")
        extra = f" ({raw} raw files are linear and need no curve)" if raw else ""
        raise ResponseError(f"{source}: no JPEG or TIFF frames found{extra}")
    shots = []
    for path in eight_bit:
        try:
            shots.append(read_shot(path, exact_times=exact_times, f_number=f_number))
        except ExifError as error:
            shots.append(error)
    return shots


def _best_bracket(brackets: list[Bracket], source: Path, camera: str | None) -> Bracket:
    if camera:
        brackets = [b for b in brackets if b.camera_body == camera]
    if not brackets:
        wanted = f" of camera {camera}" if camera else ""
        raise ResponseError(f"{source}: no usable bracket{wanted} found")
    bodies = sorted({b.camera_body for b in brackets})
    if len(bodies) > 1:
        raise ResponseError(
            f"{source}: brackets of several camera bodies ({', '.join(bodies)}); "
            "choose one with --camera"
        )

    def rank(bracket: Bracket) -> tuple[int, float]:
        exposures = bracket.relative_exposures
        return (len(bracket.shots), max(exposures) / min(exposures))

    return max(brackets, key=rank)


def _decoded(bracket: Bracket, source: Path) -> list[NDArray[np.uint8]]:
    from ndfield.capture.decode import DecodeError, load_frame

    frames = []
    for shot in bracket.shots:
        try:
            frame = load_frame(shot.path, shot)
        except DecodeError as error:
            raise ResponseError(str(error)) from None
        if frame.linear or frame.pixels.dtype != np.uint8:
            raise ResponseError(f"{shot.path}: not an 8-bit frame; a response needs 8-bit data")
        frames.append(frame.pixels)
    sizes = {f.shape for f in frames}
    if len(sizes) > 1:
        raise ResponseError(f"{source}: frames of bracket {bracket.bracket_id} differ in size")
    return frames


def recover_card_response(
    source: str | os.PathLike[str],
    *,
    camera: str | None = None,
    samples: int = 5000,
    smoothness: float = 20.0,
    f_number: float | None = None,
    exact_times: bool = True,
) -> CardResponse:
    """Recover the response of a camera from the best bracket in a folder or card.

    Parameters
    ----------
    source : path-like
        A folder holding a bracket, or a whole card (walked recursively).
    camera : str, optional
        Camera body key (``make_model_serial``) when the folder holds several.
    samples : int
        Pixels sampled per channel.
    smoothness : float
        Smoothness weight λ [-].
    f_number : float, optional
        F-number for frames whose EXIF has none [-].
    exact_times : bool
        Map nominal 1/3-stop shutter labels to exact times.

    Returns
    -------
    CardResponse

    Raises
    ------
    ResponseError
        No folder, no 8-bit frames, no bracket, several bodies, an undecodable frame,
        or too few frames that agree.
    """
    root = Path(source)
    if not root.is_dir():
        raise ResponseError(f"{root}: not a folder")
    shots = _eight_bit_shots(root, exact_times, f_number)
    brackets, problems = group_brackets(shots)
    best = _best_bracket(brackets, root, camera)
    frames = _decoded(best, root)
    names = [Path(s.path).name for s in best.shots]
    label = " ".join(p for p in (best.shots[0].make, best.shots[0].model) if p)
    serial = best.shots[0].body_serial
    try:
        response, check = recover_checked(
            frames, best.relative_exposures, names,
            camera=" ".join(p for p in (label, serial) if p) or best.camera_body,
            samples=samples, smoothness=smoothness,
        )  # fmt: skip
    except ValueError as error:
        raise ResponseError(f"bracket {best.bracket_id}: {error}") from None
    used = [Path(best.shots[i].path) for i in check.keep]
    response.provenance["camera_body"] = best.camera_body
    response.provenance["bracket_id"] = best.bracket_id
    response.provenance["files"] = [str(p) for p in used]
    count = sum(1 for b in brackets if b.camera_body == best.camera_body)
    return CardResponse(response, best, used, check, count, problems)
