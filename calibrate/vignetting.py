"""Vignetting: characterise a lens + aperture profile V(θ), then correct pictures with it.

Contents
--------
:class:`VignettingProfile`
    ``V(θ) = Σ c_k θ^k`` (θ = off-axis angle [deg], ``c_0 = 1`` so ``V(0) = 1``), with the
    lens, f-number and fit provenance.
:func:`fit_vignetting_series`
    Characterise from a target's luminance measured at several off-axis angles (the camera
    is turned so the target crosses the field, as in Inanici 2006).
:func:`characterise_vignetting_uniform`
    Characterise from captures of a uniform field (integrating sphere, uniform overcast
    dome): radial medians of relative luminance.
:func:`vignetting_correction_map`, :func:`correct_vignetting`
    ``1 / V(θ)`` for every pixel, and its application.
:func:`profile_key`, :func:`save_profile`, :func:`load_profiles`, :func:`load_profile`
    Profiles stored in one JSON file keyed by lens + aperture (written atomically).

Vignetting depends on the individual lens copy and on the aperture; no generic profile is
shipped, because published curves differ by tens of percent between copies and apertures:
measure each lens at each f-number used.

References
----------
M. Inanici, "Evaluation of high dynamic range photography as a luminance data acquisition
system", Lighting Research & Technology 38(2) (2006) 123-136.
https://doi.org/10.1191/1365782806li164oa
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import warnings
from collections.abc import Sequence
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ndfield.calibrate.illuminance import luminance_map
from ndfield.geometry import DEFAULT_LENS, FisheyeLens, fisheye_off_axis_deg
from ndfield.io import write_bytes_atomic

__all__ = [
    "VignettingProfile",
    "fit_vignetting_series",
    "characterise_vignetting_uniform",
    "vignetting_correction_map",
    "correct_vignetting",
    "profile_key",
    "save_profile",
    "load_profiles",
    "load_profile",
    "PROFILE_FORMAT",
]

#: Format tag written into profile files.
PROFILE_FORMAT = "ndfield-vignetting-1"

_MIN_V = 0.02  # a fitted fall-off below this is treated as a failed fit


def profile_key(lens: str, f_number: float) -> str:
    """Key of a lens + aperture in a profile file, e.g. ``"Sigma 8mm F3.5 EX DG @ f/11"``.

    >>> profile_key("Sigma 8mm", 11.0)
    'Sigma 8mm @ f/11'
    """
    if not lens.strip():
        raise ValueError("lens name is empty")
    if not (f_number > 0 and math.isfinite(f_number)):
        raise ValueError(f"f-number must be positive, got {f_number}")
    return f"{lens.strip()} @ f/{f_number:g}"


@dataclasses.dataclass(frozen=True)
class VignettingProfile:
    """Relative illumination of a lens at one aperture as a polynomial in off-axis angle.

    Attributes
    ----------
    lens : str
        Lens (and camera body) description.
    f_number : float
        Aperture the profile was measured at.
    coefficients : tuple of float
        ``(1, c_1, ..., c_n)``: ``V(θ) = Σ c_k θ^k`` with θ in degrees.
    theta_max_deg : float
        Largest off-axis angle covered by the calibration data [deg]; beyond it ``V`` is
        held at ``V(theta_max_deg)``.
    rms_residual : float
        Root-mean-square residual of the fit (relative luminance, dimensionless).
    n_points : int
        Number of samples the fit used.
    method : str
        ``"target series"`` or ``"uniform field"``.
    created : str
        ISO 8601 time the profile was fitted (UTC).
    notes : str
        Free text: camera serial, date and place of the measurement, etc.
    """

    lens: str
    f_number: float
    coefficients: tuple[float, ...]
    theta_max_deg: float
    rms_residual: float
    n_points: int
    method: str
    created: str = ""
    notes: str = ""

    @property
    def key(self) -> str:
        """Storage key (see :func:`profile_key`)."""
        return profile_key(self.lens, self.f_number)

    def relative_illumination(self, theta_deg: ArrayLike) -> NDArray[np.float64]:
        """``V(θ)`` for off-axis angles ``theta_deg`` [deg] (held constant past the data)."""
        theta = np.clip(np.asarray(theta_deg, dtype=np.float64), 0.0, self.theta_max_deg)
        return np.polynomial.polynomial.polyval(theta, np.asarray(self.coefficients))

    def to_dict(self) -> dict:
        """JSON-ready dictionary."""
        out = dataclasses.asdict(self)
        out["coefficients"] = list(self.coefficients)
        return out

    @classmethod
    def from_dict(cls, data: dict) -> VignettingProfile:
        """Inverse of :meth:`to_dict`."""
        fields = {f.name for f in dataclasses.fields(cls)}
        missing = {"lens", "f_number", "coefficients", "theta_max_deg"} - set(data)
        if missing:
            raise ValueError(f"vignetting profile lacks {sorted(missing)}")
        kwargs = {k: v for k, v in data.items() if k in fields}
        kwargs["coefficients"] = tuple(float(c) for c in data["coefficients"])
        kwargs.setdefault("rms_residual", float("nan"))
        kwargs.setdefault("n_points", 0)
        kwargs.setdefault("method", "")
        return cls(**kwargs)


def _fit(
    theta_deg: NDArray[np.float64],
    relative: NDArray[np.float64],
    degree: int,
    lens: str,
    f_number: float,
    method: str,
    notes: str,
    weights: NDArray[np.float64] | None = None,
) -> VignettingProfile:
    if degree < 1:
        raise ValueError(f"polynomial degree must be >= 1, got {degree}")
    ok = np.isfinite(theta_deg) & np.isfinite(relative) & (relative > 0) & (theta_deg >= 0)
    theta, rel = theta_deg[ok], relative[ok]
    w = None if weights is None else np.asarray(weights, np.float64)[ok]
    if len(theta) < degree + 2:
        raise ValueError(
            f"need at least {degree + 2} valid samples for a degree-{degree} vignetting fit, "
            f"got {len(theta)}"
        )
    theta_max = float(theta.max())
    scale = max(theta_max, 1.0)
    fit = np.polynomial.polynomial.Polynomial.fit(
        theta / scale, rel, degree, domain=[0.0, 1.0], window=[0.0, 1.0], w=w
    )
    coef_scaled = fit.coef
    if not coef_scaled[0] > 0:
        raise ValueError("vignetting fit gives a non-positive on-axis value; check the data")
    coef_scaled = coef_scaled / coef_scaled[0]
    coefficients = tuple(float(c / scale**k) for k, c in enumerate(coef_scaled))
    coefficients = (1.0,) + coefficients[1:]
    profile = VignettingProfile(
        lens=lens,
        f_number=float(f_number),
        coefficients=coefficients,
        theta_max_deg=theta_max,
        rms_residual=0.0,
        n_points=int(len(theta)),
        method=method,
        created=datetime.now(timezone.utc).isoformat(timespec="seconds"),
        notes=notes,
    )
    grid = np.linspace(0.0, theta_max, 181)
    if np.any(profile.relative_illumination(grid) < _MIN_V):
        raise ValueError(
            f"vignetting fit falls below {_MIN_V} inside 0-{theta_max:.1f} deg; use a lower "
            "degree or more samples"
        )
    scale0 = np.polynomial.polynomial.polyval(0.0, fit.coef)
    resid = rel / scale0 - profile.relative_illumination(theta)
    return dataclasses.replace(profile, rms_residual=float(np.sqrt(np.mean(resid**2))))


def fit_vignetting_series(
    theta_deg: ArrayLike,
    lum_cdm2: ArrayLike,
    *,
    lens: str,
    f_number: float,
    degree: int = 4,
    notes: str = "",
) -> VignettingProfile:
    """Fit ``V(θ)`` to a target's luminance recorded at several off-axis angles.

    The same target (constant luminance) is photographed at angles ``theta_deg`` from the
    lens axis; the recorded luminance relative to the on-axis value is the relative
    illumination.  A polynomial of ``degree`` is fitted by least squares (with a free
    constant) and divided by its value at 0, so ``V(0) = 1`` whether or not an on-axis
    sample was taken.

    Parameters
    ----------
    theta_deg : array_like
        Off-axis angle of each sample [deg].
    lum_cdm2 : array_like
        Luminance the camera recorded for the target at each angle [cd/m²] (any common
        scale; only ratios matter).
    lens : str
        Lens description.
    f_number : float
        Aperture of the series.
    degree : int
        Polynomial degree.
    notes : str
        Provenance stored with the profile.

    Returns
    -------
    VignettingProfile

    Raises
    ------
    ValueError
        Too few valid samples, or a fit that drops to (almost) zero inside the data range.
    """
    theta = np.asarray(theta_deg, dtype=np.float64).ravel()
    lum = np.asarray(lum_cdm2, dtype=np.float64).ravel()
    if theta.shape != lum.shape:
        raise ValueError(f"{theta.size} angles but {lum.size} luminance values")
    return _fit(theta, lum, degree, lens, f_number, "target series", notes)


def characterise_vignetting_uniform(
    images: Sequence[ArrayLike],
    *,
    lens: str,
    f_number: float,
    fisheye: FisheyeLens = DEFAULT_LENS,
    degree: int = 4,
    bin_deg: float = 2.0,
    primaries: str = "srgb",
    notes: str = "",
) -> VignettingProfile:
    """Fit ``V(θ)`` from fisheye captures of a uniform luminance field.

    Each capture is divided by its own on-axis median (pixels within ``bin_deg`` of the
    axis); the medians of all captures' relative luminance in rings of ``bin_deg`` are then
    fitted (weighted by the number of pixels per ring).

    Parameters
    ----------
    images : sequence of array_like, each (H, W, 3) or (H, W)
        Linear RGB radiance [W sr⁻¹ m⁻²] or luminance [cd/m²], all with the same geometry.
    lens, f_number, degree, notes
        As in :func:`fit_vignetting_series`.
    fisheye : FisheyeLens
        Projection, field of view and image circle of the captures
        (:class:`ndfield.geometry.FisheyeLens`; ``lens`` names the lens model).
    bin_deg : float
        Ring width [deg].
    primaries : {"srgb", "radiance"}
        Primaries of RGB input.

    Returns
    -------
    VignettingProfile
    """
    if len(images) == 0:
        raise ValueError("no uniform-field captures given")
    first = luminance_map(images[0], primaries)
    theta, inside = fisheye_off_axis_deg(first.shape, fisheye)
    ring = np.floor(theta / bin_deg).astype(int)
    n_rings = int(ring[inside].max()) + 1
    rel_all, ring_all = [], []
    for index, image in enumerate(images):
        lum = first if index == 0 else luminance_map(image, primaries)
        if lum.shape != first.shape:
            raise ValueError(f"capture {index} has shape {lum.shape}, expected {first.shape}")
        usable = inside & np.isfinite(lum) & (lum > 0)
        axis = usable & (ring == 0)
        if not np.any(axis):
            raise ValueError(f"capture {index} has no usable pixels on the lens axis")
        rel_all.append(lum[usable] / np.median(lum[axis]))
        ring_all.append(ring[usable])
    rel = np.concatenate(rel_all)
    rings = np.concatenate(ring_all)
    order = np.argsort(rings, kind="stable")
    rel, rings = rel[order], rings[order]
    starts = np.searchsorted(rings, np.arange(n_rings))
    stops = np.searchsorted(rings, np.arange(n_rings), side="right")
    theta_c, med, counts = [], [], []
    for k in range(n_rings):
        if stops[k] > starts[k]:
            theta_c.append((k + 0.5) * bin_deg)
            med.append(np.median(rel[starts[k] : stops[k]]))
            counts.append(stops[k] - starts[k])
    theta_c = np.minimum(np.asarray(theta_c), fisheye.fov_deg / 2.0)
    weights = np.sqrt(np.asarray(counts, dtype=np.float64))
    return _fit(theta_c, np.asarray(med), degree, lens, f_number, "uniform field", notes, weights)


def vignetting_correction_map(
    profile: VignettingProfile,
    size_px: int | tuple[int, int],
    lens: FisheyeLens = DEFAULT_LENS,
) -> NDArray[np.float32]:
    """Per-pixel correction factor ``1 / V(θ)`` (1 outside the image circle).

    Parameters
    ----------
    profile : VignettingProfile
        Lens + aperture profile.
    size_px, lens
        Picture geometry (:class:`ndfield.geometry.FisheyeLens`).

    Returns
    -------
    ndarray, shape (H, W)
        Multiplicative correction, float32.

    Warns
    -----
    UserWarning
        If the image circle reaches more than 1° past the profile's calibrated range.
    """
    if lens.fov_deg / 2.0 > profile.theta_max_deg + 1.0:
        warnings.warn(
            f"vignetting profile {profile.key!r} was measured to {profile.theta_max_deg:.1f} deg "
            f"off axis but the picture reaches {lens.fov_deg / 2.0:.1f} deg; V is held constant "
            "beyond the measured range",
            stacklevel=2,
        )
    theta, inside = fisheye_off_axis_deg(size_px, lens)
    corr = 1.0 / np.maximum(profile.relative_illumination(theta), _MIN_V)
    return np.where(inside, corr, 1.0).astype(np.float32)


def correct_vignetting(
    image: ArrayLike,
    profile: VignettingProfile,
    lens: FisheyeLens = DEFAULT_LENS,
) -> NDArray[np.float32]:
    """Divide a fisheye picture by the lens's relative illumination ``V(θ)``.

    Parameters
    ----------
    image : array_like, shape (H, W, 3) or (H, W)
        Linear RGB radiance [W sr⁻¹ m⁻²] or luminance [cd/m²].
    profile, lens
        As in :func:`vignetting_correction_map`.

    Returns
    -------
    ndarray, float32
        Corrected picture, same shape.
    """
    data = np.asarray(image, dtype=np.float32)
    corr = vignetting_correction_map(profile, data.shape[:2], lens)
    return data * (corr[..., None] if data.ndim == 3 else corr)


def load_profiles(path: str | os.PathLike[str]) -> dict[str, VignettingProfile]:
    """All profiles in a profile file, keyed by :func:`profile_key` (empty if no file)."""
    file = Path(path)
    if not file.exists():
        return {}
    try:
        data = json.loads(file.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{file}: not a JSON vignetting profile file ({exc})") from exc
    if not isinstance(data, dict) or data.get("format") != PROFILE_FORMAT:
        raise ValueError(f"{file}: not an {PROFILE_FORMAT} file")
    try:
        return {
            key: VignettingProfile.from_dict(entry)
            for key, entry in data.get("profiles", {}).items()
        }
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{file}: bad vignetting profile ({exc})") from exc


def load_profile(path: str | os.PathLike[str], lens: str, f_number: float) -> VignettingProfile:
    """The profile of ``lens`` at ``f_number`` from a profile file.

    Raises
    ------
    KeyError
        If the file holds no such profile (the message lists the ones it holds).
    """
    profiles = load_profiles(path)
    key = profile_key(lens, f_number)
    if key not in profiles:
        held = ", ".join(sorted(profiles)) or "none"
        raise KeyError(
            f"{path}: no vignetting profile for {key!r} (file holds: {held}); measure one "
            "with fit_vignetting_series or characterise_vignetting_uniform"
        )
    return profiles[key]


def save_profile(path: str | os.PathLike[str], profile: VignettingProfile) -> Path:
    """Add or replace ``profile`` in a profile file (created if missing), atomically."""
    file = Path(path)
    profiles = load_profiles(file)
    profiles[profile.key] = profile
    payload = {
        "format": PROFILE_FORMAT,
        "profiles": {key: p.to_dict() for key, p in sorted(profiles.items())},
    }
    write_bytes_atomic(file, (json.dumps(payload, indent=2) + "\n").encode())
    return file
