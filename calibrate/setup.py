"""The camera set-up file (TOML): lens, image circle, heading, head yaws, grey card, filters.

A set-up file describes how the captures of a project were taken, everything the
calibrate stage needs that the pictures do not say themselves.  Every key is optional;
``docs/setup.md`` documents them with an example::

    [lens]
    projection = "equidistant"     # equidistant | equisolid | orthographic | stereographic
    fov_deg = 180.0                # field of view across the image circle [deg]
    circle = "inscribed"           # "inscribed", "auto" (detected), or a table:
    # circle = { centre_px = [2000.0, 1500.0], radius_px = 1480.0 }

    [head]
    heading_deg = 180.0            # azimuth the yaw-0 shot looks at [deg east of north]
    pitch_deg = 0.0                # elevation of the lens axis [deg] (90 = sky camera)
    yaw_deg = [0.0, 180.0]         # yaw of each shot of a set, from heading_deg [deg]
    set_max_gap_s = 120.0          # longest pause between the shots of one set [s]

    [grey_card]
    box = [100, 200, 140, 240]     # x0, y0, x1, y1 [px] (pixels [y0:y1, x0:x1]); or
    # circle = [120.0, 220.0, 15.0]  # cx, cy, radius [px]

    [vignetting]
    profiles = "vignetting.json"   # profile file (relative to this file)
    lens = "Sigma 8mm F3.5"        # profile lens name; f-number from each capture

    [overflow]
    threshold_cdm2 = 5.0e6         # optional: pixels at or above also count as overflow

    [filter]
    nd_factor = 1.0                # attenuation of an ND filter (ND 3.0 -> 1000)

    [panorama]
    width_px = 1024                # output width [px] (0 = matched to the fisheye: slow)
    feather_deg = 10.0             # width of the blend at each circle's edge [deg]
    refine = true                  # refine the head's rotations by feature matching
    refine_dof = "yaw"             # "yaw" (about the vertical) or "full" (3 axes)
    max_refine_deg = 5.0           # largest correction accepted [deg]

Public objects: :class:`CameraSetup`, :class:`SetupError`, :func:`read_setup`,
:func:`setup_from_dict`, :func:`setup_to_dict`.
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
from typing import Any

import tomllib

from ndfield.calibrate.grey_card import BoxRegion, CircleRegion, Region
from ndfield.geometry import PROJECTIONS

__all__ = ["CameraSetup", "SetupError", "read_setup", "setup_from_dict", "setup_to_dict"]

_SECTIONS: dict[str, set[str]] = {
    "lens": {"projection", "fov_deg", "circle"},
    "head": {"heading_deg", "pitch_deg", "yaw_deg", "set_max_gap_s"},
    "grey_card": {"box", "circle"},
    "vignetting": {"profiles", "lens", "f_number"},
    "overflow": {"threshold_cdm2"},
    "filter": {"nd_factor"},
    "panorama": {"width_px", "feather_deg", "refine", "refine_dof", "max_refine_deg"},
}


class SetupError(ValueError):
    """A set-up file that cannot be used (the message names the file and the key)."""


@dataclasses.dataclass(frozen=True)
class CameraSetup:
    """How a project's captures were taken.

    Attributes
    ----------
    projection : str
        Fisheye projection (see :data:`ndfield.geometry.PROJECTIONS`).
    fov_deg : float
        Field of view across the image circle [deg].
    circle : str or ((float, float), float)
        ``"inscribed"`` (centred, radius half the shorter side), ``"auto"`` (detected in
        each capture) or ``((cx, cy), radius)`` [px].
    heading_deg : float
        Azimuth of the view direction of the yaw-0 shot [deg east of north].
    pitch_deg : float
        Elevation of the lens axis [deg].
    yaw_deg : tuple of float
        Yaw of each shot of a set relative to ``heading_deg`` [deg, clockwise from above];
        one entry for a single fisheye.
    set_max_gap_s : float
        Longest pause between consecutive shots of one set [s].
    grey_card : BoxRegion, CircleRegion or None
        The grey card's pixels in each capture.
    vignetting_profiles : Path or None
        Vignetting profile file (:mod:`ndfield.calibrate.vignetting`).
    vignetting_lens : str or None
        Lens name of the profile; the f-number comes from each capture's header unless
        ``vignetting_f_number`` is given.
    vignetting_f_number : float or None
        Aperture to look the profile up at (for lenses that do not report it).
    overflow_threshold_cdm2 : float or None
        Luminance at or above which pixels also count as overflow [cd/m²].
    nd_factor : float
        Attenuation factor of a neutral-density filter in front of the lens (>= 1);
        pixels are multiplied by it before the grey-card scaling.
    width_px : int
        Panorama width [px] (default 1024); 0 matches the fisheye's angular resolution
        (4000 px for a 6-megapixel fisheye: minutes per capture).
    feather_deg : float
        Width of the blend ramp inside each image circle's edge [deg].
    refine : bool
        Refine the head's rotations by feature matching where images overlap.
    refine_dof : str
        ``"yaw"``: refine rotations about the vertical only; ``"full"``: about all axes.
    max_refine_deg : float
        Largest rotation correction accepted from feature matching [deg].
    lens_given : bool
        Whether the file had a ``[lens]`` section (otherwise each capture's ``VIEW`` header
        describes the lens).
    source : Path or None
        The file it was read from.
    """

    projection: str = "equidistant"
    fov_deg: float = 180.0
    circle: str | tuple[tuple[float, float], float] = "inscribed"
    heading_deg: float = 0.0
    pitch_deg: float = 0.0
    yaw_deg: tuple[float, ...] = (0.0,)
    set_max_gap_s: float = 120.0
    grey_card: Region | None = None
    vignetting_profiles: Path | None = None
    vignetting_lens: str | None = None
    vignetting_f_number: float | None = None
    overflow_threshold_cdm2: float | None = None
    nd_factor: float = 1.0
    width_px: int = 1024
    feather_deg: float = 10.0
    refine: bool = True
    refine_dof: str = "yaw"
    max_refine_deg: float = 5.0
    lens_given: bool = False
    source: Path | None = None

    @property
    def shots_per_set(self) -> int:
        """Number of fisheye shots that make one panorama."""
        return len(self.yaw_deg)


def _number(value: Any, where: str, *, positive: bool = False, lo: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SetupError(f"{where}: expected a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise SetupError(f"{where}: {number} is not finite")
    if positive and number <= 0:
        raise SetupError(f"{where}: must be positive, got {number:g}")
    if lo is not None and number < lo:
        raise SetupError(f"{where}: must be >= {lo:g}, got {number:g}")
    return number


def _numbers(value: Any, where: str, count: int | None = None) -> list[float]:
    if not isinstance(value, list) or (count is not None and len(value) != count):
        size = f"{count} numbers" if count else "a list of numbers"
        raise SetupError(f"{where}: expected {size}, got {value!r}")
    return [_number(v, f"{where}[{i}]") for i, v in enumerate(value)]


def setup_from_dict(
    table: dict[str, Any], source: str | os.PathLike[str] | None = None
) -> CameraSetup:
    """Check a parsed set-up table and build a :class:`CameraSetup`.

    Parameters
    ----------
    table : dict
        Parsed TOML (sections ``lens``, ``head``, ``grey_card``, ``vignetting``,
        ``overflow``, ``filter``, ``panorama``).
    source : path-like, optional
        The file the table came from (for messages and relative paths).

    Raises
    ------
    SetupError
        An unknown section or key, or an invalid value (the message names both).
    """
    name = str(source) if source is not None else "set-up"
    base = Path(source).parent if source is not None else Path.cwd()
    _check_sections(table, name)
    kw: dict[str, Any] = {"source": Path(source) if source is not None else None}
    kw.update(_lens_section(table.get("lens", {}), name), lens_given="lens" in table)
    kw.update(_head_section(table.get("head", {}), name))
    kw.update(_grey_card_section(table.get("grey_card", {}), name))
    kw.update(_vignetting_section(table.get("vignetting", {}), name, base))
    over = table.get("overflow", {})
    if "threshold_cdm2" in over:
        kw["overflow_threshold_cdm2"] = _number(
            over["threshold_cdm2"], f"{name}: [overflow] threshold_cdm2", positive=True
        )
    kw["nd_factor"] = _number(
        table.get("filter", {}).get("nd_factor", 1.0), f"{name}: [filter] nd_factor", lo=1.0
    )
    kw.update(_panorama_section(table.get("panorama", {}), name))
    return CameraSetup(**kw)


def _check_sections(table: dict[str, Any], name: str) -> None:
    """Refuse unknown sections and keys, naming the known ones."""
    for section, entries in table.items():
        if section not in _SECTIONS:
            raise SetupError(f"{name}: unknown section [{section}]; known: {sorted(_SECTIONS)}")
        if not isinstance(entries, dict):
            raise SetupError(f"{name}: [{section}] must be a table")
        unknown = set(entries) - _SECTIONS[section]
        if unknown:
            raise SetupError(
                f"{name}: unknown key(s) {sorted(unknown)} in [{section}]; "
                f"known: {sorted(_SECTIONS[section])}"
            )


def _lens_section(lens: dict[str, Any], name: str) -> dict[str, Any]:
    projection = lens.get("projection", "equidistant")
    if projection not in PROJECTIONS:
        raise SetupError(
            f"{name}: [lens] projection {projection!r} is not one of {sorted(PROJECTIONS)}"
        )
    fov = _number(lens.get("fov_deg", 180.0), f"{name}: [lens] fov_deg", positive=True)
    if fov > PROJECTIONS[projection]:
        raise SetupError(
            f"{name}: [lens] fov_deg {fov:g} exceeds {PROJECTIONS[projection]:g} deg for the "
            f"{projection} projection"
        )
    kw: dict[str, Any] = {"projection": projection, "fov_deg": fov}
    circle = lens.get("circle", "inscribed")
    if isinstance(circle, str):
        if circle not in ("inscribed", "auto"):
            raise SetupError(f"{name}: [lens] circle must be 'inscribed', 'auto' or a table")
        kw["circle"] = circle
    elif isinstance(circle, dict):
        if set(circle) != {"centre_px", "radius_px"}:
            raise SetupError(f"{name}: [lens] circle table needs exactly centre_px and radius_px")
        cx, cy = _numbers(circle["centre_px"], f"{name}: [lens] circle.centre_px", 2)
        radius = _number(circle["radius_px"], f"{name}: [lens] circle.radius_px", positive=True)
        kw["circle"] = ((cx, cy), radius)
    else:
        raise SetupError(f"{name}: [lens] circle must be 'inscribed', 'auto' or a table")
    return kw


def _head_section(head: dict[str, Any], name: str) -> dict[str, Any]:
    heading = _number(head.get("heading_deg", 0.0), f"{name}: [head] heading_deg") % 360
    pitch = _number(head.get("pitch_deg", 0.0), f"{name}: [head] pitch_deg")
    if abs(pitch) > 90:
        raise SetupError(f"{name}: [head] pitch_deg {pitch:g} is outside -90..90")
    yaws = _numbers(head.get("yaw_deg", [0.0]), f"{name}: [head] yaw_deg")
    if not yaws:
        raise SetupError(f"{name}: [head] yaw_deg needs at least one angle")
    return {
        "heading_deg": heading,
        "pitch_deg": pitch,
        "yaw_deg": tuple(yaws),
        "set_max_gap_s": _number(
            head.get("set_max_gap_s", 120.0), f"{name}: [head] set_max_gap_s", positive=True
        ),
    }


def _grey_card_section(card: dict[str, Any], name: str) -> dict[str, Any]:
    if "box" in card and "circle" in card:
        raise SetupError(f"{name}: [grey_card] give either box or circle, not both")
    if "box" in card:
        values = _numbers(card["box"], f"{name}: [grey_card] box", 4)
        if any(v != int(v) for v in values):
            raise SetupError(f"{name}: [grey_card] box must be whole pixel numbers")
        x0, y0, x1, y1 = (int(v) for v in values)
        if not (0 <= x0 < x1 and 0 <= y0 < y1):
            raise SetupError(f"{name}: [grey_card] box {values} needs 0 <= x0 < x1, 0 <= y0 < y1")
        return {"grey_card": BoxRegion(x0=x0, y0=y0, x1=x1, y1=y1)}
    if "circle" in card:
        cx, cy, radius = _numbers(card["circle"], f"{name}: [grey_card] circle", 3)
        if radius <= 0:
            raise SetupError(f"{name}: [grey_card] circle radius must be positive")
        return {"grey_card": CircleRegion(cx=cx, cy=cy, radius=radius)}
    return {}


def _vignetting_section(vig: dict[str, Any], name: str, base: Path) -> dict[str, Any]:
    kw: dict[str, Any] = {}
    if "profiles" in vig:
        if not isinstance(vig["profiles"], str) or not vig["profiles"].strip():
            raise SetupError(f"{name}: [vignetting] profiles must be a file name")
        kw["vignetting_profiles"] = (base / vig["profiles"]).resolve()
        if not isinstance(vig.get("lens"), str) or not vig["lens"].strip():
            raise SetupError(f"{name}: [vignetting] lens (the profile's lens name) is needed")
        kw["vignetting_lens"] = vig["lens"].strip()
    elif "lens" in vig or "f_number" in vig:
        raise SetupError(f"{name}: [vignetting] needs profiles = the profile file")
    if "f_number" in vig:
        kw["vignetting_f_number"] = _number(
            vig["f_number"], f"{name}: [vignetting] f_number", positive=True
        )
    return kw


def _panorama_section(pano: dict[str, Any], name: str) -> dict[str, Any]:
    width = _number(pano.get("width_px", 1024), f"{name}: [panorama] width_px", lo=0)
    if width != int(width) or (width and (width < 4 or int(width) % 2)):
        raise SetupError(f"{name}: [panorama] width_px must be 0 or an even number >= 4")
    refine = pano.get("refine", True)
    if not isinstance(refine, bool):
        raise SetupError(f"{name}: [panorama] refine must be true or false")
    dof = pano.get("refine_dof", "yaw")
    if dof not in ("yaw", "full"):
        raise SetupError(f"{name}: [panorama] refine_dof must be 'yaw' or 'full', got {dof!r}")
    return {
        "width_px": int(width),
        "feather_deg": _number(
            pano.get("feather_deg", 10.0), f"{name}: [panorama] feather_deg", positive=True
        ),
        "refine": refine,
        "refine_dof": dof,
        "max_refine_deg": _number(
            pano.get("max_refine_deg", 5.0), f"{name}: [panorama] max_refine_deg", positive=True
        ),
    }


def read_setup(path: str | os.PathLike[str]) -> CameraSetup:
    """Read and check a set-up file (TOML).

    Raises
    ------
    SetupError
        Unreadable file, TOML syntax error, or an unknown or invalid key.
    """
    file_path = Path(path)
    try:
        with open(file_path, "rb") as handle:
            table = tomllib.load(handle)
    except OSError as error:
        raise SetupError(f"{file_path}: cannot read the set-up file: {error.strerror}") from None
    except tomllib.TOMLDecodeError as error:
        raise SetupError(f"{file_path}: not valid TOML: {error}") from None
    except UnicodeDecodeError as error:
        raise SetupError(f"{file_path}: not UTF-8 text (TOML files are UTF-8): {error}") from None
    return setup_from_dict(table, file_path)


def setup_to_dict(setup: CameraSetup) -> dict[str, Any]:
    """JSON-ready summary of a set-up (stored with each calibration as provenance)."""
    out = dataclasses.asdict(setup)
    out["grey_card"] = None if setup.grey_card is None else dataclasses.asdict(setup.grey_card)
    out["grey_card_kind"] = type(setup.grey_card).__name__ if setup.grey_card else None
    for key in ("vignetting_profiles", "source"):
        out[key] = None if out[key] is None else str(out[key])
    out["yaw_deg"] = list(setup.yaw_deg)
    return out
