"""Camera response recovery from an exposure bracket (Debevec & Malik 1997).

* :class:`CameraResponse` - the inverse log response ``g(z)`` of each channel,
  with its camera and provenance, stored as a ``.rsp`` JSON text file.
* :func:`response_debevec1997` - recover ``g`` from 8-bit frames of a static
  scene taken at known relative exposures.
* :func:`linear_response` - the response of linear 8-bit data.
* :func:`stratified_samples` - the pixel sampling used by the recovery.

Convention
----------
``g(z) = ln(E·H)`` is the natural logarithm of the relative sensor exposure
(scene radiance ``E`` times relative exposure ``H``) that produces the 8-bit
code value ``z``, fixed by ``g(128) = 0``.  A radiance of 1 in ndfield's
relative units therefore means "the radiance that reaches code value 128 at a
relative exposure of ``H = 1``" (1 s, ISO 100, f/1); the absolute scale is
set later by a grey-card or luminance-meter calibration.

The ``.rsp`` file format (UTF-8 JSON)::

    {"format": "ndfield-camera-response", "version": 1,
     "camera": "Canon EOS 5D Mark IV #012345",
     "convention": "g(z) = ln relative exposure, g(128) = 0",
     "log_inverse": {"r": [256 floats], "g": [256 floats], "b": [256 floats]},
     "provenance": {...}}

References
----------
Debevec, P. E. and Malik, J. (1997). Recovering high dynamic range radiance
maps from photographs. Proc. SIGGRAPH 97, 369-378. doi:10.1145/258734.258884
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ndfield.io import atomic_path

try:
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover - threadpoolctl comes with scikit-learn
    threadpool_limits = None

__all__ = [
    "CameraResponse",
    "ResponseFormatError",
    "response_debevec1997",
    "linear_response",
    "stratified_samples",
    "hat_weights",
    "RSP_FORMAT",
]

#: The ``format`` key of a ``.rsp`` file.
RSP_FORMAT = "ndfield-camera-response"
_RSP_VERSION = 1
_CHANNELS = ("r", "g", "b")


class ResponseFormatError(ValueError):
    """A ``.rsp`` file that cannot be read as a camera response."""


@dataclass
class CameraResponse:
    """Inverse log response of a camera, one curve per channel.

    Attributes
    ----------
    log_inverse : ndarray, shape (3, 256), float64
        ``g(z)`` for R, G, B: natural log of the relative exposure that gives code
        value ``z`` [ln(relative exposure)], with ``g(128) = 0``.
    camera : str
        Camera body the curve belongs to (make, model and body serial number).
    provenance : dict
        How the curve was made (method, frames, exposures, samples, smoothness, date).
    """

    log_inverse: NDArray[np.float64]
    camera: str = ""
    provenance: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        curve = np.asarray(self.log_inverse, dtype=np.float64)
        if curve.shape != (3, 256):
            raise ValueError(f"log_inverse must have shape (3, 256), got {curve.shape}")
        if not np.all(np.isfinite(curve)):
            raise ValueError("log_inverse contains NaN or Inf")
        self.log_inverse = curve

    def linear_lut(self) -> NDArray[np.float32]:
        """``exp(g(z))``: relative exposure of each code value, shape (3, 256)."""
        return np.exp(self.log_inverse).astype(np.float32)

    def to_json(self) -> str:
        """The ``.rsp`` text (see the module docstring)."""
        doc = {
            "format": RSP_FORMAT,
            "version": _RSP_VERSION,
            "camera": self.camera,
            "convention": "g(z) = ln relative exposure, g(128) = 0",
            "log_inverse": {
                name: [round(float(v), 7) for v in self.log_inverse[c]]
                for c, name in enumerate(_CHANNELS)
            },
            "provenance": self.provenance,
        }
        return json.dumps(doc, indent=1) + "\n"

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the curve to ``path`` (``.rsp`` JSON) atomically; return the path."""
        final = Path(path)
        with atomic_path(final) as tmp:
            tmp.write_text(self.to_json(), encoding="utf-8")
        return final

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> CameraResponse:
        """Read a ``.rsp`` file written by :meth:`save`.

        Raises
        ------
        ResponseFormatError
            If the file is not valid JSON or lacks a finite (3, 256) curve.
        """
        try:
            doc = json.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
            raise ResponseFormatError(f"{path}: cannot read camera response: {error}") from None
        if not isinstance(doc, dict) or doc.get("format") != RSP_FORMAT:
            raise ResponseFormatError(f"{path}: not an {RSP_FORMAT} file")
        try:
            curve = np.array([doc["log_inverse"][name] for name in _CHANNELS], dtype=np.float64)
            return cls(curve, str(doc.get("camera", "")), dict(doc.get("provenance", {})))
        except (KeyError, TypeError, ValueError) as error:
            raise ResponseFormatError(f"{path}: bad log_inverse curve: {error}") from None


def hat_weights(black: float = 4.0, saturation: float = 250.0) -> NDArray[np.float64]:
    """Triangular weight of each 8-bit code value, peak 1 midway, 0 outside (black, saturation).

    Parameters
    ----------
    black : float
        Code values at or below this are near black and get weight 0 [8-bit code].
    saturation : float
        Code values at or above this are near saturation and get weight 0 [8-bit code].

    Returns
    -------
    ndarray, shape (256,)
        Weights in [0, 1].

    Examples
    --------
    >>> w = hat_weights(4, 250)
    >>> float(w[4]), float(w[127]), float(w[250])
    (0.0, 1.0, 0.0)
    """
    if not 0 <= black < saturation <= 255:
        raise ValueError(f"need 0 <= black < saturation <= 255, got {black}, {saturation}")
    z = np.arange(256, dtype=np.float64)
    half = 0.5 * (saturation - black)
    mid = 0.5 * (saturation + black)
    w = 1.0 - np.abs(z - mid) / half
    return np.clip(w, 0.0, 1.0)


def linear_response(camera: str = "linear") -> CameraResponse:
    """Response of linear 8-bit data: ``g(z) = ln(z / 128)`` (``z = 0`` taken as 0.5).

    Parameters
    ----------
    camera : str
        Name recorded in the response.
    """
    z = np.maximum(np.arange(256, dtype=np.float64), 0.5)
    curve = np.tile(np.log(z / 128.0), (3, 1))
    return CameraResponse(curve, camera, {"method": "linear"})


def stratified_samples(
    frames: Sequence[NDArray[np.uint8]],
    channel: int,
    samples: int,
    rng: np.random.Generator,
    *,
    bins: int = 32,
    pool: int = 1 << 19,
) -> NDArray[np.intp]:
    """Flat pixel indices that cover the tonal range of every frame in one channel.

    For each frame the 8-bit values are split into ``bins`` equal intensity bins
    and up to ``ceil(samples / (frames · bins))`` pixels are drawn at random from
    each bin, so rare tones (dark corners, bright sky) are represented as well as
    common ones, and the picks are spread over the whole image.  Pixels are used
    at full resolution: nothing is averaged or downsampled.  Images larger than
    ``pool`` pixels draw from a random pool of ``pool`` pixels.

    Parameters
    ----------
    frames : sequence of ndarray (H, W, 3) uint8
        The bracket [8-bit code].
    channel : int
        Channel index (0 R, 1 G, 2 B).
    samples : int
        Target number of pixels.
    rng : numpy.random.Generator
        Random source.
    bins : int
        Intensity bins per frame (a power of two up to 256).
    pool : int
        Largest number of candidate pixels examined.

    Returns
    -------
    ndarray of intp
        Unique flat pixel indices (row-major over H x W).
    """
    if bins < 1 or bins > 256 or bins & (bins - 1):
        raise ValueError(f"bins must be a power of two up to 256, got {bins}")
    candidates = _candidates(frames, rng, pool)
    candidates = candidates[rng.permutation(candidates.size)]
    values = np.stack([f.reshape(-1, 3)[candidates, channel] for f in frames])
    return candidates[_stratify(values, samples, bins)]


def _candidates(
    frames: Sequence[NDArray[np.uint8]], rng: np.random.Generator, pool: int
) -> NDArray[np.intp]:
    """Candidate pixels (sorted flat indices): all pixels, or ``pool`` random ones.

    Sorted (and unique) so that gathering them from the frames reads memory in
    order; shuffle before :func:`_stratify`, which takes the first pixels of each bin.
    """
    n_pix = frames[0].shape[0] * frames[0].shape[1]
    if n_pix <= pool:
        return np.arange(n_pix)
    return np.unique(rng.integers(0, n_pix, size=pool))  # sorted, without repeats


def _smooth_candidates(
    frames: Sequence[NDArray[np.uint8]], candidates: NDArray[np.intp], edge_codes: float
) -> NDArray[np.intp]:
    """Drop candidates on edges: code range over the pixel and its 4-neighbours > ``edge_codes``.

    Edge pixels mix their neighbours through lens blur, JPEG compression and any
    misalignment, and a clipped neighbour makes that mix exposure dependent, which
    bends the recovered curve near saturation.  The range is taken in every frame
    and channel.  If fewer than a quarter of the candidates pass, the smoothest
    quarter is kept instead.
    """
    h, w = frames[0].shape[:2]
    if h < 3 or w < 3 or not np.isfinite(edge_codes):
        return candidates
    cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
    roughness = np.zeros(candidates.size, np.uint8)
    for frame in frames:
        spread = cv2.morphologyEx(np.ascontiguousarray(frame), cv2.MORPH_GRADIENT, cross)
        np.maximum(roughness, spread.reshape(-1, 3)[candidates].max(axis=1), out=roughness)
    smooth = roughness <= edge_codes
    if smooth.sum() >= candidates.size // 4:
        return candidates[smooth]
    return candidates[np.argsort(roughness, kind="stable")[: max(1, candidates.size // 4)]]


def _stratify(values: NDArray[np.uint8], samples: int, bins: int) -> NDArray[np.intp]:
    """Positions in the (frames, pool) ``values`` picked per intensity bin of each frame."""
    per_bin = max(1, math.ceil(samples / (values.shape[0] * bins)))
    shift = 8 - int(round(math.log2(bins)))
    picked = []
    for row in values:
        b = row >> shift if shift > 0 else row
        order = np.argsort(b, kind="stable")  # keeps the random pool order within a bin
        counts = np.bincount(b, minlength=bins)
        starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
        rank = np.arange(order.size) - np.repeat(starts, counts)
        picked.append(order[rank < per_bin])
    return np.unique(np.concatenate(picked))


def _one_thread():
    if threadpool_limits is None:
        return contextlib.nullcontext()
    return threadpool_limits(limits=1)


def _solve_channel(
    Z: NDArray[np.uint8],
    log_exposure: NDArray[np.float64],
    weight: NDArray[np.float64],
    smoothness: float,
) -> NDArray[np.float64]:
    """Least-squares ``g`` for one channel from samples Z (N, P).

    Minimises ``Σ w(Z_ij)² (g(Z_ij) − ln E_i − ln H_j)² + λ'² Σ_z w_s(z)² (g''(z))²``
    with ``g(128) = 0``.  The per-sample unknowns ``ln E_i`` are eliminated
    (their normal-equation block is diagonal), leaving a 255 x 255 system.
    ``λ'² = λ² · Σ w² / Σ w_s²`` so the balance between data and smoothness does
    not depend on how many samples were drawn.
    """
    s = weight[Z] ** 2  # (N, P)
    seen = (s > 0).sum(axis=1) >= 2
    Z, s = Z[seen], s[seen]
    n = Z.shape[0]
    if n < 16:
        raise ValueError(
            f"only {n} sampled pixels are well exposed in two or more frames; "
            "cannot recover a response curve from this bracket"
        )
    D = s.sum(axis=1)  # (N,)
    P = Z.shape[1]
    zi = Z.astype(np.intp)
    sb = s * log_exposure[None, :]
    rhs_e = -sb.sum(axis=1)  # (N,)
    # Normal equations [[G, B], [B^T, diag(D)]] [g; e] = [rhs_g; rhs_e], with
    # B[z, i] = -sum_j s_ij [Z_ij = z]; B is sparse, so B D^-1 B^T is built from
    # the P x P frame pairs of every sample with bincount instead of a dense product.
    G = np.diag(np.bincount(zi.reshape(-1), weights=s.reshape(-1), minlength=256))
    rhs_g = np.bincount(zi.reshape(-1), weights=sb.reshape(-1), minlength=256)
    s_over_d = s / D[:, None]
    BDBt = np.zeros(256 * 256)
    for j1 in range(P):
        for j2 in range(P):
            BDBt += np.bincount(
                zi[:, j1] * 256 + zi[:, j2], weights=s_over_d[:, j1] * s[:, j2], minlength=65536
            )
    BD_rhs_e = -np.bincount(
        zi.reshape(-1), weights=(s_over_d * rhs_e[:, None]).reshape(-1), minlength=256
    )
    # Smoothness: rows lam * ws(z) * (g[z-1] - 2 g[z] + g[z+1]) for z = 1..254.
    z = np.arange(1, 255)
    ws = np.maximum(np.minimum(z, 255 - z) / 127.5, 1.0 / 127.5)
    lam2 = smoothness**2 * float(s.sum()) / float(np.sum(ws**2))
    L = np.zeros((254, 256))
    L[np.arange(254), z - 1] = ws
    L[np.arange(254), z] = -2 * ws
    L[np.arange(254), z + 1] = ws
    r = rhs_g - BD_rhs_e
    keep = np.arange(256) != 128
    g = np.zeros(256)
    with _one_thread():  # 256 x 256 algebra: BLAS threads only add overhead
        M = G + lam2 * (L.T @ L) - BDBt.reshape(256, 256)
        try:  # symmetric positive definite thanks to the smoothness term
            g[keep] = np.linalg.solve(M[np.ix_(keep, keep)], r[keep])
        except np.linalg.LinAlgError:
            g[keep] = np.linalg.lstsq(M[np.ix_(keep, keep)], r[keep], rcond=None)[0]
    return g


def response_debevec1997(
    frames: Sequence[NDArray[np.uint8]],
    exposures: Sequence[float],
    *,
    samples: int = 5000,
    smoothness: float = 20.0,
    black: float = 4.0,
    saturation: float = 250.0,
    edge_codes: float = 16.0,
    rng: np.random.Generator | int | None = 0,
    camera: str = "",
) -> CameraResponse:
    """Recover the inverse log response of each channel (Debevec & Malik 1997).

    Parameters
    ----------
    frames : sequence of ndarray (H, W, 3) uint8
        Two or more aligned frames of a static scene [8-bit code].
    exposures : sequence of float
        Relative exposure of each frame, ``H = t · (ISO/100) / N²`` [s].
    samples : int
        Pixels sampled per channel (stratified over the tonal range of every
        frame, see :func:`stratified_samples`).
    smoothness : float
        Smoothness weight λ of the paper, normalised by the total data weight so
        its effect does not depend on ``samples`` [-].  The default (20) keeps the
        curvature bias near the dark end and the sampling noise both below
        0.01 ln units on smooth filmic and sRGB-like curves; raise it for noisy,
        lower it for strongly kinked tone curves.
    black, saturation : float
        Code values at or below ``black`` / at or above ``saturation`` carry no
        weight [8-bit code].
    edge_codes : float
        Pixels whose codes span more than this over themselves and their
        4-neighbours, in any frame and channel, are not sampled (edges mix
        neighbours through blur and JPEG compression) [8-bit code]; ``inf``
        samples edges too.
    rng : numpy.random.Generator, int or None
        Random source (or seed) for the sampling.
    camera : str
        Camera body recorded in the result.

    Returns
    -------
    CameraResponse
        ``g(z)`` per channel with ``g(128) = 0``, made monotonic non-decreasing.

    Raises
    ------
    ValueError
        Frames that are not uint8 (H, W, 3) of one size, fewer than two frames,
        non-positive exposures, or too few well-exposed pixels.
    """
    frames = [np.asarray(f) for f in frames]
    exp = np.asarray(exposures, dtype=np.float64)
    if len(frames) < 2 or exp.shape != (len(frames),):
        raise ValueError(f"need two or more frames with one exposure each, got {len(frames)}")
    if not np.all(np.isfinite(exp)) or np.any(exp <= 0):
        raise ValueError(f"exposures must be finite and positive, got {exp.tolist()}")
    shape = frames[0].shape
    for i, f in enumerate(frames):
        if f.dtype != np.uint8 or f.ndim != 3 or f.shape[2] != 3:
            raise ValueError(f"frame {i}: need uint8 (H, W, 3), got {f.dtype} {f.shape}")
        if f.shape != shape:
            raise ValueError(f"frame {i}: size {f.shape} differs from frame 0 {shape}")
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(rng)
    weight = hat_weights(black, saturation)
    log_exp = np.log(exp)
    curves = np.zeros((3, 256))
    used = []
    candidates = _candidates(frames, rng, 1 << 19)
    candidates = _smooth_candidates(frames, candidates, edge_codes)
    pooled = np.stack([f.reshape(-1, 3)[candidates] for f in frames])  # (P, pool, 3)
    shuffle = rng.permutation(candidates.size)  # random order within each tonal bin
    candidates, pooled = candidates[shuffle], pooled[:, shuffle]
    for c in range(3):
        idx = _stratify(pooled[..., c], samples, 32)
        Z = pooled[:, idx, c].T  # (N, P)
        g = _solve_channel(Z, log_exp, weight, smoothness)
        curves[c] = np.maximum.accumulate(g)
        curves[c] -= curves[c][128]
        used.append(int(idx.size))
    provenance = {
        "method": "debevec1997",
        "doi": "10.1145/258734.258884",
        "frames": len(frames),
        "exposures": [float(e) for e in exp],
        "samples_per_channel": used,
        "smoothness": float(smoothness),
        "black": float(black),
        "saturation": float(saturation),
        "edge_codes": float(edge_codes),
        "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }
    return CameraResponse(curves, camera, provenance)
