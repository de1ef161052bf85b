"""Fisheye views of many panoramas at once, through a cached sparse resampling operator.

Cutting the same views out of every hour of a year is one linear map per view
(a fisheye pixel is a weighted mean of panorama pixels), the same for every
hour.  :class:`FisheyeViewProjector` builds it once - ``s × s`` sub-samples per
fisheye pixel, each a bilinear read of the panorama (columns wrap, rows stop at
the poles), weighted by the equidistant fisheye's solid angle per unit image
area - and applies it to any number of panoramas as a sparse matrix product
(torch), so a year of 4400 hours × 10 views costs seconds, not hours.

The mapping follows :func:`ndfield.projections.panorama_to_fisheye`
(equidistant ``-vta`` fisheye, image circle inscribed in the square, row 0 at
the top, the camera basis of :func:`ndfield.projections.camera_basis`); for
panoramas no finer than the fisheye (each fisheye pixel smaller than a
panorama pixel) it agrees with that function, which also handles shrinking
by exact block means.
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator

import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray

from ndfield.projections import camera_basis, equirect_pixels_from_directions

__all__ = ["FisheyeViewProjector"]


@contextlib.contextmanager
def _one_thread() -> Iterator[None]:
    """Run torch on one thread inside the block, restoring the previous setting."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


class FisheyeViewProjector:
    """Equidistant 180° fisheye views of equirectangular panoramas of one size.

    Parameters
    ----------
    width : int
        Panorama width [px] (height = width / 2).
    size_px : int
        Fisheye side [px].
    supersample : int
        Sub-samples per fisheye pixel side.
    """

    def __init__(self, width: int, size_px: int, supersample: int = 3) -> None:
        if width < 4 or width % 2:
            raise ValueError(f"panorama width must be even and >= 4, got {width}")
        self.width, self.height, self.size_px = width, width // 2, size_px
        self.supersample = supersample
        self._operators: dict[tuple[float, float], tuple[torch.Tensor, NDArray[np.bool_]]] = {}

    def _operator(self, yaw_deg: float, pitch_deg: float) -> tuple[torch.Tensor, NDArray]:
        key = (round(float(yaw_deg), 9), round(float(pitch_deg), 9))
        if key not in self._operators:
            self._operators[key] = self._build(*key)
        return self._operators[key]

    def _build(self, yaw_deg: float, pitch_deg: float) -> tuple[torch.Tensor, NDArray]:
        s, n, w, h = self.supersample, self.size_px, self.width, self.height
        sub = (np.arange(s) + 0.5) / s
        coords = (np.arange(n)[:, None] + sub[None]).ravel()
        x, y = np.meshgrid(coords, coords)  # (n*s, n*s), continuous pixel coordinates
        centre = radius = n / 2.0
        dx, dy = x - centre, centre - y
        rho = np.hypot(dx, dy)
        theta = rho / radius * (np.pi / 2.0)
        inside = rho <= radius
        safe = np.where(rho > 0, rho, 1.0)
        sin_t = np.sin(theta)
        cam = np.stack([sin_t * dx / safe, sin_t * dy / safe, np.cos(theta)], axis=-1)
        world = cam @ np.stack(camera_basis(yaw_deg, pitch_deg), axis=0)
        sx, sy = equirect_pixels_from_directions(world, w)
        # solid angle per unit image area of an equidistant fisheye: sin(theta) / theta
        density = np.where(theta > 0, sin_t / np.where(theta > 0, theta, 1.0), 1.0) * inside
        fx, fy = sx - 0.5, np.clip(sy - 0.5, 0.0, h - 1.0)
        x0, y0 = np.floor(fx), np.floor(fy)
        ax, ay = fx - x0, fy - y0
        x0 = x0.astype(np.int64) % w
        x1 = (x0 + 1) % w
        y0 = y0.astype(np.int64)
        y1 = np.minimum(y0 + 1, h - 1)
        pixel = np.arange(n)[:, None, None, None] * n + np.arange(n)[None, None, :, None]
        pixel = np.broadcast_to(pixel, (n, s, n, s)).reshape(n * s, n * s)
        rows, cols, vals = [], [], []
        for yy, xx, ww in (
            (y0, x0, (1 - ax) * (1 - ay)),
            (y0, x1, ax * (1 - ay)),
            (y1, x0, (1 - ax) * ay),
            (y1, x1, ax * ay),
        ):
            rows.append(pixel.ravel())
            cols.append((yy * w + xx).ravel())
            vals.append((ww * density).ravel())
        rows_a, cols_a, vals_a = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
        keep = vals_a > 0
        rows_a, cols_a, vals_a = rows_a[keep], cols_a[keep], vals_a[keep]
        norm = np.bincount(rows_a, weights=vals_a, minlength=n * n)
        circle = (
            np.bincount(pixel.ravel(), weights=inside.ravel().astype(float), minlength=n * n)
            >= 0.5 * s * s
        )
        vals_a = vals_a / np.where(norm[rows_a] > 0, norm[rows_a], 1.0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # torch's beta notice for sparse CSR
            operator = (
                torch.sparse_coo_tensor(
                    torch.from_numpy(np.stack([rows_a, cols_a])),
                    torch.from_numpy(vals_a.astype(np.float32)),
                    size=(n * n, w * h),
                    check_invariants=False,
                )
                .coalesce()
                .to_sparse_csr()
            )
        return operator, circle.reshape(n, n)

    def project(
        self,
        lum_cdm2: ArrayLike,
        yaw_deg: float,
        pitch_deg: float = 0.0,
        valid: ArrayLike | None = None,
    ) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
        """Views of T panoramas (T, H, W) -> (T, S, S) luminance and (T, S, S) validity."""
        pano = np.asarray(lum_cdm2, dtype=np.float32)
        single = pano.ndim == 2
        if single:
            pano = pano[None]
        if pano.shape[1:] != (self.height, self.width):
            raise ValueError(f"expected panoramas of {self.width}x{self.height}, got {pano.shape}")
        operator, circle = self._operator(yaw_deg, pitch_deg)
        flat = torch.from_numpy(np.array(pano.reshape(len(pano), -1).T, order="C"))
        with _one_thread():  # torch's sparse product is several times slower on 2 threads
            views = (operator @ flat).T.numpy().reshape(len(pano), self.size_px, self.size_px)
        ok = np.broadcast_to(circle, views.shape).copy()
        if valid is not None:
            bad = (~np.broadcast_to(np.asarray(valid, bool), pano.shape)).astype(np.float32)
            leak = (
                (operator @ torch.from_numpy(np.ascontiguousarray(bad.reshape(len(pano), -1).T)))
                .T.numpy()
                .reshape(views.shape)
            )
            ok &= leak < 0.5
        views = np.where(ok, np.maximum(views, 0.0), 0.0).astype(np.float32)
        return (views[0], ok[0]) if single else (views, ok)

    def __call__(
        self,
        pano: ArrayLike,
        yaw_deg: float,
        pitch_deg: float,
        size_px: int,
        valid: ArrayLike | None = None,
    ) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
        """The ``projector`` interface of :func:`ndfield.model.glare.dgp_panoramas`."""
        if size_px != self.size_px:
            raise ValueError(f"this projector makes {self.size_px} px views, not {size_px}")
        return self.project(pano, yaw_deg, pitch_deg, valid)
