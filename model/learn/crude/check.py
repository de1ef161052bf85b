"""The crude model's guesses checked against the captures: glazing, surfaces, window views.

A hand-written crude model guesses the glazing's transmittance, the surfaces'
reflectances and where the windows are.  The month of captures shows the real
room, so before anything is learned the two are compared pixel by pixel, as
the median over the captured hours of ``log10(L_captured / L_crude)``:

* **glazing** - over the pixels that, by the model's geometry, see the sky
  straight through a window, that log ratio is the error of the window's
  transmittance alone (nothing else lies on the path): ``τ_fitted = τ_given ·
  10^median``.  The angular fall-off of the glazing (``panes``) is kept, so
  the figure is the normal-incidence transmittance;
* **window views** - pixels of such a window that are far darker in the
  captures than the rest of its view (by more than :data:`DARK_VIEW_DECADES`)
  show something the model lacks there: a frame, a blind, an obstruction,
  or the window drawn in the wrong place;
* **sun patches** - in the hours where the crude model puts a sun patch in
  a pixel (the sharp sun is most of its light), a capture far darker (by
  more than :data:`DARK_VIEW_DECADES`) says something the model lacks
  stands in front of that spot or over it (a desk, a cupboard, a
  partition, or outside, a building taller than the model has it): the
  warning says where, in room coordinates, so that a box can be added;
* **surfaces** - over the pixels wholly on one surface (the walls, the floor,
  the ceiling, each box), the log ratio less the glazing's is the error of
  the light that surface reflects: ``ρ_apparent = ρ_given · 10^(median −
  glazing)``.  It lumps the surface's own reflectance with what the model
  gets wrong about the light reaching it, hence *apparent*.

The sun disc is not checked: the captures clip it, and the illuminance
meter's overflow correction carries it (:mod:`ndfield.calibrate`).  The
findings are reported (``ndfield train``'s summary, the model file's
``crude_check``); strong disagreements become warnings, which name what to
look at in the site file.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from ndfield.model.inputs.crude_render import CrudeRender

__all__ = [
    "DARK_VIEW_DECADES",
    "CrudeCheck",
    "SunPatchCheck",
    "SurfaceCheck",
    "WindowCheck",
    "check_crude_model",
]

#: A window pixel this many decades darker than the window's median view is "not window".
DARK_VIEW_DECADES = 0.5
#: Share of a window's sky pixels that may be dark before the check warns [-].
MAX_DARK_SHARE = 0.15
#: Fitted/given transmittance beyond this factor either way is a warning [-].
MAX_GLAZING_FACTOR = 1.5
#: Apparent/given reflectance beyond this factor either way is a warning [-].
MAX_SURFACE_FACTOR = 2.0
#: Luminance below which a capture or render sample is not compared [cd/m²].
MIN_LUM_CDM2 = 1.0
#: A group of missing sun-patch pixels is reported from this share of the lit ones [-] ...
MIN_REGION_SHARE = 0.1
#: ... and this many pixels.
MIN_REGION_PIXELS = 4
#: A pixel needs this many compared hours to have a median [-].
MIN_HOURS = 3


@dataclasses.dataclass(frozen=True)
class WindowCheck:
    """One window's transmittance as the captures see it."""

    name: str
    transmittance_given: float
    transmittance_fitted: float | None
    sky_pixels: int
    dark_share: float

    def line(self) -> str:
        if self.transmittance_fitted is None:
            return f"glazing {self.name!r}: {self.transmittance_given:.2f} given, not seen"
        return (
            f"glazing {self.name!r}: {self.transmittance_given:.2f} given, "
            f"{self.transmittance_fitted:.2f} fitted ({self.sky_pixels} sky pixels)"
        )


@dataclasses.dataclass(frozen=True)
class SurfaceCheck:
    """One surface group's reflectance as the captures see it."""

    name: str
    reflectance_given: float
    reflectance_apparent: float | None
    pixels: int

    def line(self) -> str:
        if self.reflectance_apparent is None:
            return f"{self.name} {self.reflectance_given:.2f} given, not seen"
        return (
            f"{self.name} {self.reflectance_given:.2f} given, "
            f"{self.reflectance_apparent:.2f} apparent"
        )


@dataclasses.dataclass(frozen=True)
class SunPatchCheck:
    """Where the crude model's sun patches are missing from the captures.

    Attributes
    ----------
    pixels : int
        Pixels in which the crude model shows a sun patch in enough hours.
    missing : int
        Of those, the pixels whose captures are far darker in those hours.
    regions : list of dict
        The large connected groups of missing pixels (at least
        :data:`MIN_REGION_SHARE` of ``pixels``), largest first: ``pixels`` and
        ``lo_m``, ``hi_m``, the bounding box (x, y, z) in room coordinates [m]
        of where their patches fall in the crude model.
    """

    pixels: int
    missing: int
    regions: list[dict]

    @property
    def missing_share(self) -> float:
        return self.missing / self.pixels if self.pixels else 0.0

    def line(self) -> str:
        if not self.pixels:
            return "sun patches: none in the captured hours"
        return (
            f"sun patches: {self.missing} of the {self.pixels} pixels the crude model lights "
            "are dark in the captures"
        )


@dataclasses.dataclass(frozen=True)
class CrudeCheck:
    """What the captures say about the crude model (see the module docstring)."""

    windows: tuple[WindowCheck, ...]
    surfaces: tuple[SurfaceCheck, ...]
    warnings: tuple[str, ...]
    sun_patches: SunPatchCheck = SunPatchCheck(0, 0, [])

    def lines(self) -> list[str]:
        """Human-readable findings, one per line (no warnings)."""
        reflect = "; ".join(s.line() for s in self.surfaces)
        out = [w.line() for w in self.windows]
        out += [f"reflectances: {reflect}"] if reflect else []
        return out + [self.sun_patches.line()]

    @classmethod
    def from_dict(cls, data: dict) -> CrudeCheck:
        """Inverse of :meth:`to_dict`."""
        return cls(
            tuple(WindowCheck(**w) for w in data["windows"]),
            tuple(SurfaceCheck(**s) for s in data["surfaces"]),
            tuple(data["warnings"]),
            SunPatchCheck(**data["sun_patches"]) if "sun_patches" in data else cls.sun_patches,
        )

    def to_dict(self) -> dict:
        """JSON-ready form (for the model file's info)."""
        return {
            "windows": [dataclasses.asdict(w) for w in self.windows],
            "surfaces": [dataclasses.asdict(s) for s in self.surfaces],
            "warnings": list(self.warnings),
            "sun_patches": dataclasses.asdict(self.sun_patches),
        }


def check_crude_model(
    crude: CrudeRender,
    parts: dict[str, NDArray[np.float32]],
    captured_cdm2: NDArray[np.float32],
    usable: NDArray[np.bool_],
) -> CrudeCheck:
    """Compare the crude render of the captured hours with the captures.

    Parameters
    ----------
    crude : CrudeRender
        The crude model's operator (its rays say what each pixel sees).
    parts : dict
        Its components of the N captured hours, each (N, H, W) [cd/m²].
    captured_cdm2 : ndarray (N, H, W)
        Calibrated captures of those hours [cd/m²].
    usable : ndarray (N, H, W) bool
        Samples that may be compared (valid pixels, not the sun disc).
    """
    rendered = sum(parts.values())
    ratio = _median_log_ratio(rendered, captured_cdm2, usable)
    rays = crude.rays
    windows, glazing_logs, warnings = [], [], []
    for w, window in enumerate(crude.room.windows):
        name = window.name or f"windows[{w}]"
        sky = rays.pixel_mean((rays.sky & (rays.window == w)).astype(np.float64)) >= 1.0 - 1e-9
        seen = sky & np.isfinite(ratio)
        if not seen.any():
            windows.append(WindowCheck(name, window.transmittance, None, 0, 0.0))
            continue
        median = float(np.median(ratio[seen]))
        dark = float(np.mean(ratio[seen] < median - DARK_VIEW_DECADES))
        check = WindowCheck(
            name, window.transmittance, window.transmittance * 10.0**median, int(seen.sum()), dark
        )
        windows.append(check)
        glazing_logs.append((median, int(seen.sum())))
        warnings += _window_warnings(check)
    glazing = _weighted_mean(glazing_logs)
    surfaces = _surface_checks(crude, ratio, glazing)
    warnings += [_surface_warning(s) for s in surfaces if _surface_off(s)]
    patches = _sun_patch_check(crude, parts["sun_direct"], rendered, captured_cdm2, usable)
    warnings += [_sun_patch_warning(r, patches.pixels) for r in patches.regions]
    return CrudeCheck(tuple(windows), tuple(surfaces), tuple(warnings), patches)


def _median_log_ratio(rendered, captured, usable) -> NDArray[np.float64]:
    """(H, W) median over hours of log10(captured / rendered); NaN with too few hours."""
    captured = np.asarray(captured, dtype=np.float64)
    rendered = np.asarray(rendered, dtype=np.float64)
    ok = usable & np.isfinite(captured) & (captured >= MIN_LUM_CDM2) & (rendered >= MIN_LUM_CDM2)
    with np.errstate(divide="ignore", invalid="ignore"):
        logs = np.where(ok, np.log10(captured / rendered), np.nan)
    enough = ok.sum(axis=0) >= MIN_HOURS
    out = np.full(enough.shape, np.nan)
    if enough.any():
        out[enough] = np.nanmedian(logs[:, enough], axis=0)
    return out


def _sun_patch_check(crude, sun_direct, rendered, captured, usable) -> SunPatchCheck:
    """Pixels whose crude sun patches the captures do not show (see the module docstring)."""
    from scipy import ndimage

    patch_hours = usable & (sun_direct > 0.5 * rendered)
    ratio = _median_log_ratio(rendered, captured, patch_hours)
    lit = np.isfinite(ratio)
    missing = lit & (ratio < -DARK_VIEW_DECADES)
    labels, n = ndimage.label(missing)
    sizes = np.bincount(labels.ravel(), minlength=n + 1)[1:]
    rays = crude.rays
    regions = []
    for k in np.argsort(sizes)[::-1]:
        if sizes[k] < max(MIN_REGION_PIXELS, MIN_REGION_SHARE * lit.sum()):
            break
        on = (labels.ravel() == k + 1)[rays.pixel] & ~rays.through
        where = rays.point[on]
        if not len(where):
            continue
        regions.append(
            {
                "pixels": int(sizes[k]),
                "lo_m": where.min(axis=0).round(2).tolist(),
                "hi_m": where.max(axis=0).round(2).tolist(),
            }
        )
    return SunPatchCheck(int(lit.sum()), int(missing.sum()), regions)


def _sun_patch_warning(region: dict, lit_pixels: int) -> str:
    (x0, y0, z0), (x1, y1, z1) = region["lo_m"], region["hi_m"]
    return (
        f"{region['pixels']} of the {lit_pixels} pixels where the crude model puts a sun patch "
        f"are over {10**DARK_VIEW_DECADES:.0f}x darker in the captures, together; those patches "
        f"fall at x {x0:.1f}-{x1:.1f} m, y {y0:.1f}-{y1:.1f} m, z {z0:.1f}-{z1:.1f} m (room "
        "coordinates): something the model lacks stands there or in front of it (a desk, a "
        "cupboard, a partition?): add it as a [[room.boxes]] (or a window is drawn in the "
        "wrong place, or a building outside stands taller or nearer than the model has it)"
    )


def _weighted_mean(values: list[tuple[float, int]]) -> float:
    """Pixel-weighted mean log ratio of the windows (0 when no window was seen)."""
    if not values:
        return 0.0
    logs, counts = np.array(values, dtype=np.float64).T
    return float((logs * counts).sum() / counts.sum())


def _window_warnings(check: WindowCheck) -> list[str]:
    out = []
    factor = check.transmittance_fitted / check.transmittance_given
    if not 1.0 / MAX_GLAZING_FACTOR <= factor <= MAX_GLAZING_FACTOR:
        out.append(
            f"the captures see the sky through {check.name!r} {factor:.2f}x as bright as the "
            f"crude model (transmittance {check.transmittance_given:.2f} given, "
            f"{check.transmittance_fitted:.2f} fitted): check the window's transmittance in the "
            "site file and the captures' calibration"
        )
    if check.dark_share > MAX_DARK_SHARE:
        out.append(
            f"{check.dark_share:.0%} of the {check.sky_pixels} pixels that see the sky through "
            f"{check.name!r} in the crude model are over {10**DARK_VIEW_DECADES:.0f}x darker in "
            "the captures: a frame, blind or obstruction the model lacks, or the window drawn in "
            "the wrong place (check its offset, sill, width and height)"
        )
    return out


def _surface_groups(crude: CrudeRender) -> list[tuple[str, float, list[int]]]:
    """(name, given reflectance, face ids) of the walls, floor, ceiling and each box."""
    room, faces = crude.room, crude.patches.faces
    groups = [
        ("walls", room.walls_reflectance, [0, 1, 2, 3]),
        ("floor", room.floor_reflectance, [4]),
        ("ceiling", room.ceiling_reflectance, [5]),
    ]
    boxes: dict[int, list[int]] = {}
    for f, face in enumerate(faces[6:], start=6):
        boxes.setdefault(face.box, []).append(f)
    for k, ids in boxes.items():
        box = room.boxes[k]
        groups.append((box.name or f"boxes[{k}]", box.reflectance, ids))
    return groups


def _surface_checks(crude: CrudeRender, ratio, glazing_log: float) -> list[SurfaceCheck]:
    rays = crude.rays
    out = []
    for name, given, ids in _surface_groups(crude):
        on = (~rays.through) & np.isin(rays.face, ids)
        wholly = (rays.pixel_mean(on.astype(np.float64)) >= 1.0 - 1e-9) & np.isfinite(ratio)
        if not wholly.any() or given <= 0:
            out.append(SurfaceCheck(name, given, None, 0))
            continue
        apparent = given * 10.0 ** (float(np.median(ratio[wholly])) - glazing_log)
        out.append(SurfaceCheck(name, given, apparent, int(wholly.sum())))
    return out


def _surface_off(check: SurfaceCheck) -> bool:
    if check.reflectance_apparent is None:
        return False
    factor = check.reflectance_apparent / check.reflectance_given
    return check.reflectance_apparent > 1.0 or not (
        1.0 / MAX_SURFACE_FACTOR <= factor <= MAX_SURFACE_FACTOR
    )


def _surface_warning(check: SurfaceCheck) -> str:
    brighter = check.reflectance_apparent > check.reflectance_given
    return (
        f"the captures see the {check.name} {'brighter' if brighter else 'darker'} than the "
        f"crude model can make it (reflectance {check.reflectance_given:.2f} given, "
        f"{check.reflectance_apparent:.2f} apparent over {check.pixels} pixels): check its "
        "reflectance, and what the model leaves out in front of it or lighting it"
    )
