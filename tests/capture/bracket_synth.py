"""A small known-truth bracket generator for the response and merge tests.

The camera has a per-channel analytic response (an offset power law with a
finite slope at black, like sRGB's linear toe, and a soft shoulder), so its
inverse log response is known exactly:

``u = ((x + k)^(1/γ_c) − k^(1/γ_c)) / ((1 + k)^(1/γ_c) − k^(1/γ_c))``,
``y = u (1 + a) / (u + a)``, code ``z = round(255 y)``,
where ``x = E · H`` is the relative sensor exposure clipped to [0, 1].
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

GAMMAS = (2.0, 2.2, 2.5)
SHOULDER = 0.6
TOE = 0.004


def _forward(x: NDArray[np.float64], gamma: float) -> NDArray[np.float64]:
    lo, hi = TOE ** (1.0 / gamma), (1.0 + TOE) ** (1.0 / gamma)
    u = ((x + TOE) ** (1.0 / gamma) - lo) / (hi - lo)
    return u * (1.0 + SHOULDER) / (u + SHOULDER)


def _inverse(y: NDArray[np.float64], gamma: float) -> NDArray[np.float64]:
    lo, hi = TOE ** (1.0 / gamma), (1.0 + TOE) ** (1.0 / gamma)
    u = SHOULDER * y / (1.0 + SHOULDER - y)
    return (u * (hi - lo) + lo) ** gamma - TOE


def true_log_inverse() -> NDArray[np.float64]:
    """``ln x(z)`` per channel (3, 256), shifted so ``g(128) = 0``; -inf at z = 0."""
    y = np.arange(256) / 255.0
    with np.errstate(divide="ignore"):
        out = np.stack([np.log(np.maximum(_inverse(y, g), 0.0)) for g in GAMMAS])
    return out - out[:, 128:129]


def expose(
    radiance: NDArray[np.floating],
    exposure: float,
    rng: np.random.Generator | None = None,
    noise: float = 0.002,
) -> NDArray[np.uint8]:
    """8-bit frame of ``radiance`` (H, W, 3) [relative] at relative exposure ``exposure``."""
    x = np.asarray(radiance, dtype=np.float64) * exposure
    if rng is not None and noise > 0:
        x = x + rng.normal(size=x.shape) * noise * np.sqrt(np.clip(x, 0, 1) + 1e-4)
    x = np.clip(x, 0.0, 1.0)
    out = np.empty(x.shape, np.uint8)
    for c, g in enumerate(GAMMAS):
        y = _forward(x[..., c], g)
        out[..., c] = np.clip(np.rint(255.0 * y), 0, 255)
    return out


def expose_linear(
    radiance: NDArray[np.floating],
    exposure: float,
    rng: np.random.Generator | None = None,
    bits: int = 14,
) -> NDArray[np.float32]:
    """Linear frame in [0, 1] (fraction of white level), with shot noise and quantisation."""
    full = 2**bits - 1
    electrons = np.asarray(radiance, dtype=np.float64) * exposure * full
    if rng is not None:
        electrons = electrons + rng.normal(size=electrons.shape) * np.sqrt(electrons + 4.0)
    return (np.clip(np.rint(electrons), 0, full) / full).astype(np.float32)


def scene(
    height: int = 64, width: int = 96, lo: float = 1e-3, hi: float = 3e2, seed: int = 1
) -> NDArray[np.float32]:
    """Radiance (H, W, 3) [relative] spanning ``lo`` .. ``hi`` log-uniformly, with tints."""
    rng = np.random.default_rng(seed)
    ramp = np.exp(np.linspace(np.log(lo), np.log(hi), height * width))
    ramp = rng.permutation(ramp).reshape(height, width)
    tint = rng.uniform(0.5, 1.5, size=(height, width, 3))
    tint /= tint.mean(axis=2, keepdims=True)
    return (ramp[..., None] * tint).astype(np.float32)


def exposures(n: int = 7, step_ev: float = 2.0, longest: float = 2.0) -> list[float]:
    """``n`` relative exposures ``step_ev`` stops apart, longest first [s]."""
    return [longest * 2.0 ** (-step_ev * k) for k in range(n)]
