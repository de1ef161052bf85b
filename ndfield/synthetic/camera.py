"""A synthetic fisheye camera with a known response: the hardware stand-in for tests.

The camera turns scene radiance into what a real body would record:

1. **Exposure.**  The relative sensor exposure of a pixel is

   ``X = L · t · (S / 100) / N² · k · V(θ)``

   with ``L`` the scene radiance [W sr⁻¹ m⁻²] per channel, ``t`` the *actual*
   exposure time [s], ``S`` the ISO speed, ``N`` the f-number, ``k`` the
   ``sensitivity`` [sr m² W⁻¹ s⁻¹] and ``V(θ)`` the vignetting at off-axis angle θ.
   ``X = 1`` fills the sensor (raw white level, JPEG 255).  The default ``k``
   saturates a grey 850 000 cd/m² at 2⁻¹³ s, f/11, ISO 100 (Liu 2019, ch. 2.2).
   The lens passes no light outside its image circle.
2. **Noise.**  Photo-electrons ``X / (S/100) · full_well_e`` get shot noise
   (Poisson below 20 e⁻, Gaussian above) and read noise ``read_noise_e`` [e⁻] (Gaussian);
   the ISO gain then multiplies the signal.  Without a random generator the
   camera is noise-free (exact expected values).
3. **Raw.**  A 14-bit linear RGGB Bayer mosaic:
   ``DN = round(black_level + X · (white_level − black_level))`` clipped to
   ``[0, white_level]``.
4. **JPEG.**  The filmic response ``f`` per channel (a Naka-Rushton curve)
   ``y = (1 + c) X^γ / (X^γ + c)`` for ``0 ≤ X ≤ 1`` (1 above), then
   ``z = round(255 y)``.  Its exact inverse gives the Debevec-Malik log response
   ``g(z) = ln f⁻¹(z / 255)`` (:meth:`SyntheticCamera.inverse_log_response`).

The additive constant of ``g``: ``g(z) = ln X``, so for a frame of time ``t``,
f-number ``N`` and ISO ``S``, ``g(z) − ln t − ln(k S / (100 N²)) = ln(L · V(θ))``;
:meth:`SyntheticCamera.log_exposure_offset` returns ``ln(k S / (100 N²))``.

References
----------
Debevec, P. E., & Malik, J. (1997). Recovering high dynamic range radiance maps
from photographs. SIGGRAPH '97, 369-378. https://doi.org/10.1145/258734.258884

Naka, K. I., & Rushton, W. A. H. (1966). S-potentials from colour units in the
retina of fish. J. Physiol. 185(3), 584-599.
https://doi.org/10.1113/jphysiol.1966.sp008003
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ndfield.units import LUMINOUS_EFFICACY_LM_PER_W

__all__ = [
    "SyntheticCamera",
    "DEFAULT_SENSITIVITY",
    "shift_image",
    "bayer_mosaic_rggb",
]

#: Sensitivity ``k`` [sr m² W⁻¹ s⁻¹] that saturates a grey 850 000 cd/m² at 2⁻¹³ s, f/11, ISO 100.
DEFAULT_SENSITIVITY = 11.0**2 / (850_000.0 / LUMINOUS_EFFICACY_LM_PER_W * 2.0**-13)


def shift_image(image: NDArray[np.floating], dx_px: float, dy_px: float) -> NDArray[np.float32]:
    """Translate an image by ``(dx_px, dy_px)`` pixels (bilinear, zero fill, flux kept).

    Parameters
    ----------
    image : ndarray, shape (H, W) or (H, W, C)
        Image to move.
    dx_px, dy_px : float
        Shift to the right and down [px]; sub-pixel values interpolate bilinearly.

    Returns
    -------
    ndarray, float32
        ``out[y, x] = image[y − dy, x − dx]``; pixels moved in from outside are 0.

    Examples
    --------
    >>> shift_image(np.array([[1.0, 0.0, 0.0]]), 1, 0).tolist()
    [[0.0, 1.0, 0.0]]
    """
    src = np.asarray(image, dtype=np.float32)
    ix, iy = int(np.floor(dx_px)), int(np.floor(dy_px))
    fx, fy = float(dx_px - ix), float(dy_px - iy)
    out = np.zeros_like(src)
    for ox, oy, weight in (
        (ix, iy, (1 - fx) * (1 - fy)),
        (ix + 1, iy, fx * (1 - fy)),
        (ix, iy + 1, (1 - fx) * fy),
        (ix + 1, iy + 1, fx * fy),
    ):
        if weight == 0.0:
            continue
        out += np.float32(weight) * _shift_int(src, ox, oy)
    return out


def _shift_int(src: NDArray[np.float32], ox: int, oy: int) -> NDArray[np.float32]:
    height, width = src.shape[:2]
    out = np.zeros_like(src)
    if abs(ox) >= width or abs(oy) >= height:
        return out
    ys = slice(max(oy, 0), height + min(oy, 0))
    yd = slice(max(-oy, 0), height + min(-oy, 0))
    xs = slice(max(ox, 0), width + min(ox, 0))
    xd = slice(max(-ox, 0), width + min(-ox, 0))
    out[ys, xs] = src[yd, xd]
    return out


@dataclasses.dataclass(frozen=True)
class SyntheticCamera:
    """A fisheye camera body and lens whose every property is known.

    Attributes
    ----------
    make, model, serial : str
        EXIF Make, Model and BodySerialNumber.
    lens_make, lens_model : str
        EXIF LensMake and LensModel.
    focal_length_mm : float
        Focal length [mm] (EXIF FocalLength).
    sensitivity : float
        ``k`` in ``X = L t (S/100) / N² k V(θ)`` [sr m² W⁻¹ s⁻¹].
    response_gamma, response_knee : tuple of 3 floats
        ``γ`` and ``c`` of the JPEG response per channel (R, G, B).
    vignetting_poly : tuple of floats
        ``V(θ) = Σ a_i (θ / 90°)^i`` (ascending powers), ``V(0) = a_0``.
    full_well_e : float
        Photo-electrons at ``X = 1`` and ISO 100 [e⁻].
    read_noise_e : float
        Read noise [e⁻ rms].
    black_level, white_level : int
        Raw black and white (saturation) levels [DN] of the 14-bit sensor.
    circle_diameter_frac : float
        Image-circle diameter as a fraction of the smaller image side.
    """

    make: str = "NDField"
    model: str = "SynthCam S1"
    serial: str = "SC0001234"
    lens_make: str = "NDField Optics"
    lens_model: str = "Synthetic 8mm f/3.5 Circular Fisheye"
    focal_length_mm: float = 8.0
    sensitivity: float = DEFAULT_SENSITIVITY
    response_gamma: tuple[float, float, float] = (0.70, 0.74, 0.78)
    response_knee: tuple[float, float, float] = (0.60, 0.70, 0.80)
    vignetting_poly: tuple[float, ...] = (1.0, 0.0, -0.25, 0.0, -0.15)
    full_well_e: float = 30_000.0
    read_noise_e: float = 4.0
    black_level: int = 512
    white_level: int = 16383
    circle_diameter_frac: float = 1.0

    def __post_init__(self) -> None:
        if self.sensitivity <= 0 or not np.isfinite(self.sensitivity):
            raise ValueError(f"sensitivity must be positive, got {self.sensitivity}")
        if not 0 <= self.black_level < self.white_level <= 65535:
            raise ValueError(
                f"need 0 ≤ black_level < white_level ≤ 65535, got "
                f"{self.black_level}, {self.white_level}"
            )
        for gamma, knee in zip(self.response_gamma, self.response_knee, strict=True):
            if gamma <= 0 or knee <= 0:
                raise ValueError("response_gamma and response_knee must be positive")

    # ------------------------------------------------------------------ geometry

    def off_axis_deg(self, shape: tuple[int, ...]) -> NDArray[np.float64]:
        """Off-axis angle θ of every pixel of an equidistant 180° fisheye [deg].

        The image circle is centred and ``circle_diameter_frac`` × the smaller side
        wide; θ > 90° lies outside it.
        """
        height, width = int(shape[0]), int(shape[1])
        radius = self.circle_diameter_frac * min(height, width) / 2.0
        yy = np.arange(height, dtype=np.float64)[:, None] - (height - 1) / 2.0
        xx = np.arange(width, dtype=np.float64)[None, :] - (width - 1) / 2.0
        return np.hypot(xx, yy) / radius * 90.0

    def vignetting(self, shape: tuple[int, ...]) -> NDArray[np.float32]:
        """Relative illumination ``V(θ)`` of every pixel, 0 outside the image circle.

        The array is cached per shape and read-only.

        Examples
        --------
        >>> v = SyntheticCamera().vignetting((4, 4))
        >>> round(float(v.max()), 3), float(v[0, 0])
        (0.966, 0.0)
        """
        return _vignetting_cached(self, int(shape[0]), int(shape[1]))

    def vignetting_at_deg(self, theta_deg: ArrayLike) -> NDArray[np.float64]:
        """``V(θ)`` at off-axis angles [deg] (no image-circle cut)."""
        rho = np.asarray(theta_deg, dtype=np.float64) / 90.0
        return np.clip(sum(c * rho**p for p, c in enumerate(self.vignetting_poly)), 0.0, None)

    # ------------------------------------------------------------------ exposure

    def log_exposure_offset(self, f_number: float, iso: float) -> float:
        """``ln(k S / (100 N²))``: ``g(z) = ln t + ln(L V) + this`` [ln units]."""
        _check_settings(1.0, f_number, iso)
        return float(np.log(self.sensitivity * (iso / 100.0) / f_number**2))

    def scene_exposure(
        self,
        radiance: NDArray[np.floating],
        exposure_s: float,
        f_number: float,
        iso: float,
        *,
        shift_px: tuple[float, float] = (0.0, 0.0),
    ) -> NDArray[np.float32]:
        """Noise-free relative exposure ``X`` (H, W, 3) of a scene; 1 fills the sensor.

        Parameters
        ----------
        radiance : ndarray, shape (H, W, 3)
            Scene radiance [W sr⁻¹ m⁻²].
        exposure_s : float
            Actual exposure time [s].
        f_number : float
            Actual f-number.
        iso : float
            ISO speed.
        shift_px : (float, float)
            Translation of the scene on the sensor (handheld shake) [px]; the image
            circle and the vignetting stay with the camera.
        """
        _check_settings(exposure_s, f_number, iso)
        rgb = np.asarray(radiance, dtype=np.float32)
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise ValueError(f"expected radiance of shape (H, W, 3), got {rgb.shape}")
        if not np.all(np.isfinite(rgb)) or np.any(rgb < 0):
            raise ValueError("radiance must be finite and non-negative")
        if shift_px[0] or shift_px[1]:
            rgb = shift_image(rgb, shift_px[0], shift_px[1])
        scale = np.float32(exposure_s * (iso / 100.0) / f_number**2 * self.sensitivity)
        return rgb * (self.vignetting(rgb.shape)[..., None] * scale)

    def add_sensor_noise(
        self, x: NDArray[np.float32], iso: float, rng: np.random.Generator | None
    ) -> NDArray[np.float32]:
        """Add shot and read noise to a relative exposure image ``x``, in place.

        Parameters
        ----------
        x : ndarray, float32
            Relative exposure (1 fills the sensor); overwritten block by block.
        iso : float
            ISO speed (the gain between photo-electrons and ``x``).
        rng : numpy.random.Generator or None
            Noise source; None returns ``x`` unchanged.

        Returns
        -------
        ndarray
            ``x`` itself.
        """
        if rng is None:
            return x
        gain = iso / 100.0
        rows_per_block = max(1, 1_000_000 // max(1, x.shape[1] * x.shape[2]))
        for row0 in range(0, x.shape[0], rows_per_block):
            block = x[row0 : row0 + rows_per_block]
            electrons = np.clip(block, 0.0, 4.0 * gain) * np.float32(self.full_well_e / gain)
            read_var = np.float32(self.read_noise_e**2)
            # Shot and read noise together: one Gaussian of variance e + σ_read².
            noise = rng.standard_normal(electrons.shape, np.float32)
            noise *= np.sqrt(electrons + read_var)
            few = (electrons > 0.0) & (electrons < 20.0)
            if np.any(few):  # Poisson shot noise plus Gaussian read noise
                low = electrons[few]
                read = rng.standard_normal(low.shape, np.float32) * np.float32(self.read_noise_e)
                noise[few] = rng.poisson(low) - low + read
            electrons += noise
            block[...] = electrons * np.float32(gain / self.full_well_e)
        return x

    # ------------------------------------------------------------------ response

    def response(self, x: ArrayLike) -> NDArray[np.float64]:
        """JPEG response ``y = f(X)`` in [0, 1] per channel; ``X`` has a last axis of 3."""
        x64 = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
        gamma = np.asarray(self.response_gamma)
        knee = np.asarray(self.response_knee)
        u = x64**gamma
        return (1.0 + knee) * u / (u + knee)

    def inverse_response(self, y: ArrayLike) -> NDArray[np.float64]:
        """Exact inverse ``X = f⁻¹(y)`` per channel for ``y`` in [0, 1] (last axis 3)."""
        y64 = np.clip(np.asarray(y, dtype=np.float64), 0.0, 1.0)
        gamma = np.asarray(self.response_gamma)
        knee = np.asarray(self.response_knee)
        u = knee * y64 / (1.0 + knee - y64)
        return u ** (1.0 / gamma)

    def inverse_log_response(self) -> NDArray[np.float64]:
        """True Debevec-Malik log response ``g(z) = ln X`` for z = 0…255, shape (3, 256).

        ``g(z) = ln f⁻¹(z / 255)`` (the exposure whose noise-free value is exactly
        ``z``), so ``g(255) = 0``.  ``z = 0`` carries no information (every exposure
        below half a level gives it); ``g(0)`` is set to ``ln f⁻¹(0.25 / 255)`` to stay
        finite.  The constant that links ``g`` to radiance is
        :meth:`log_exposure_offset`.  JPEG compression adds a small error on top.

        Examples
        --------
        >>> g = SyntheticCamera().inverse_log_response()
        >>> g.shape, bool(np.all(np.diff(g, axis=1) > 0)), float(g[1, 255])
        ((3, 256), True, 0.0)
        """
        levels = np.arange(256, dtype=np.float64) / 255.0
        levels[0] = 0.25 / 255.0
        return np.log(self.inverse_response(np.repeat(levels[:, None], 3, axis=1))).T

    # ------------------------------------------------------------------ images

    def expose_8bit(
        self,
        radiance: NDArray[np.floating],
        exposure_s: float,
        f_number: float,
        iso: float,
        rng: np.random.Generator | None = None,
        *,
        shift_px: tuple[float, float] = (0.0, 0.0),
    ) -> NDArray[np.uint8]:
        """The 8-bit RGB frame (before JPEG compression) the camera records.

        Parameters
        ----------
        radiance : ndarray, shape (H, W, 3)
            Scene radiance [W sr⁻¹ m⁻²].
        exposure_s : float
            Actual exposure time [s] (include any exposure error here).
        f_number, iso : float
            Actual f-number and ISO speed.
        rng : numpy.random.Generator, optional
            Source of shot and read noise; None gives the noise-free frame.
        shift_px : (float, float)
            Handheld translation of the scene [px].

        Returns
        -------
        ndarray, shape (H, W, 3), uint8
        """
        x = self.add_sensor_noise(
            self.scene_exposure(radiance, exposure_s, f_number, iso, shift_px=shift_px), iso, rng
        )
        return self.quantise_8bit(x)

    def quantise_8bit(self, x: NDArray[np.floating]) -> NDArray[np.uint8]:
        """``z = round(255 f(X))`` per channel for a relative exposure image (…, 3).

        Computed exactly by comparing ``X`` with the level boundaries
        ``f⁻¹((z − ½) / 255)``, which is fast for multi-megapixel frames.
        """
        x32 = np.asarray(x, dtype=np.float32)
        levels = (np.arange(1, 256, dtype=np.float64) - 0.5) / 255.0
        bounds = self.inverse_response(np.repeat(levels[:, None], 3, axis=1)).T
        out = np.empty(x32.shape, dtype=np.uint8)
        for channel in range(3):
            edges = bounds[channel].astype(np.float32)
            out[..., channel] = np.searchsorted(edges, x32[..., channel], side="right")
        return out

    def expose_raw(
        self,
        radiance: NDArray[np.floating],
        exposure_s: float,
        f_number: float,
        iso: float,
        rng: np.random.Generator | None = None,
        *,
        shift_px: tuple[float, float] = (0.0, 0.0),
    ) -> NDArray[np.uint16]:
        """The linear 14-bit RGGB Bayer mosaic (H, W) the sensor records [DN].

        Row 0, column 0 is red; (0, 1) and (1, 0) green; (1, 1) blue.  Values are
        ``black_level + X (white_level − black_level)`` with noise, clipped to
        ``[0, white_level]``.  Parameters as :meth:`expose_8bit`.
        """
        x = self.add_sensor_noise(
            self.scene_exposure(radiance, exposure_s, f_number, iso, shift_px=shift_px), iso, rng
        )
        return self.raw_from_exposure(x)

    def raw_from_exposure(self, x: NDArray[np.floating]) -> NDArray[np.uint16]:
        """Mosaic and quantise a relative exposure image (H, W, 3) into raw [DN]."""
        mosaic = bayer_mosaic_rggb(np.asarray(x, dtype=np.float32))
        span = float(self.white_level - self.black_level)
        dn = np.rint(self.black_level + mosaic * span)
        return np.clip(dn, 0, self.white_level).astype(np.uint16)

    def saturation_radiance(self, exposure_s: float, f_number: float, iso: float) -> float:
        """On-axis radiance that just fills the sensor at these settings [W sr⁻¹ m⁻²]."""
        _check_settings(exposure_s, f_number, iso)
        v0 = float(self.vignetting_at_deg(0.0))
        return f_number**2 / (exposure_s * (iso / 100.0) * self.sensitivity * v0)

    def to_dict(self) -> dict[str, object]:
        """Every parameter, JSON-ready."""
        return {key: _jsonable(value) for key, value in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict[str, object]) -> SyntheticCamera:
        """Rebuild a camera from :meth:`to_dict` output."""
        fields = {f.name for f in dataclasses.fields(cls)}
        kwargs = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items() if k in fields}
        return cls(**kwargs)


def bayer_mosaic_rggb(rgb: NDArray[np.floating]) -> NDArray:
    """Sample an (H, W, 3) image on an RGGB Bayer pattern into (H, W).

    >>> bayer_mosaic_rggb(np.arange(12).reshape(2, 2, 3)).tolist()
    [[0, 4], [7, 11]]
    """
    out = np.empty(rgb.shape[:2], dtype=rgb.dtype)
    out[0::2, 0::2] = rgb[0::2, 0::2, 0]
    out[0::2, 1::2] = rgb[0::2, 1::2, 1]
    out[1::2, 0::2] = rgb[1::2, 0::2, 1]
    out[1::2, 1::2] = rgb[1::2, 1::2, 2]
    return out


@functools.lru_cache(maxsize=4)
def _vignetting_cached(camera: SyntheticCamera, height: int, width: int) -> NDArray[np.float32]:
    radius = camera.circle_diameter_frac * min(height, width) / 2.0
    yy = (np.arange(height, dtype=np.float32) - np.float32((height - 1) / 2.0)) / radius
    xx = (np.arange(width, dtype=np.float32) - np.float32((width - 1) / 2.0)) / radius
    rho = np.sqrt(yy[:, None] ** 2 + xx[None, :] ** 2)  # θ / 90°
    value = np.zeros_like(rho)
    for coeff in reversed(camera.vignetting_poly):  # Horner
        value *= rho
        value += np.float32(coeff)
    np.clip(value, 0.0, None, out=value)
    value[rho > 1.0] = 0.0
    value.setflags(write=False)
    return value


def _check_settings(exposure_s: float, f_number: float, iso: float) -> None:
    for name, value in (("exposure_s", exposure_s), ("f_number", f_number), ("iso", iso)):
        if not np.isfinite(value) or value <= 0:
            raise ValueError(f"{name} must be positive and finite, got {value}")


def _jsonable(value):
    if isinstance(value, tuple):
        return [float(v) for v in value]
    return value
