"""Equirectangular panoramas from fisheye captures taken on a panoramic head.

Contents
--------
:func:`stitch_fisheyes`
    N >= 1 calibrated fisheye pictures at known yaw angles -> one panorama in the project
    convention (:mod:`ndfield.units`), north-aligned from the set-up's heading, blended in
    linear units, with a validity mask (a single fisheye leaves its hidden half invalid).
:func:`refine_rotations`
    Small corrections to the head's nominal rotations from features matched where the
    pictures overlap, as :class:`RotationRefinement` asks.
:func:`shot_rotation`, :func:`rotation_angles_deg`
    Camera-to-world rotation matrices of a shot and back to (yaw, pitch, roll).
:class:`StitchResult`
    The panorama and what was done (refined angles, matches, notes).

Method
------
Each shot ``k`` looks along azimuth ``heading + yaw_k`` at elevation ``pitch``; its
camera-to-world rotation ``R_k`` has the columns (right, up, forward) of
:func:`ndfield.geometry.camera_basis`.

*Refinement.*  For every pair of shots whose circles overlap, both pictures are
tone-mapped to 8 bit (log luminance with one common scale, so the same scene looks the
same in both) and resampled with their nominal rotations into an equirectangular proxy
whose pole is the axis between the two lens axes: the overlap band then lies around the
proxy's equator, where it is least distorted.  SIFT features (Lowe 2004) are detected in
the overlap, matched with Lowe's ratio test, and turned into world directions ``d_i``,
``d_j``.  A rotation between each pair is fitted by RANSAC (Kabsch fits of two matches)
to reject wrong matches; then corrections ``Q_k`` (``R_k = Q_k R_k⁰``, ``Q_0 = I``: the
first shot carries the heading) minimise ``Σ |Q_i d_i − Q_j d_j|²`` over all inlier
matches by Gauss-Newton, about the vertical axis only (``dof="yaw"``, the usual error of
a levelled head) or in all three axes (``dof="full"``).  Corrections larger than
``max_refine_deg``, or pairs with too few inliers, are refused and the nominal rotation is
kept, with a note.  This replaces ``cv2.detail``'s bundle adjusters, which model pinhole
cameras; only the 8-bit proxies ever go through OpenCV's feature code, and ``cv2.Stitcher``
is not used at all (its exposure compensation would change the photometry).

*Warping and blending.*  The float pictures are resampled into the panorama with
:func:`ndfield.geometry.fisheye_to_panorama` at their refined orientation
(flux-conserving area averages, no negative values, validity carried).  Where several
shots see a pixel their values are averaged with feathered weights ``w = s²(3 − 2s)``,
``s = clip((θ_max − θ)/feather_deg, 0, 1)``, with ``θ`` the pixel's off-axis angle in
that shot and ``θ_max`` half its field of view: a weight falls smoothly to zero at each
image circle's edge, so no seam shows, and the blend is a weighted mean of estimates of
the same radiance, so the photometry is untouched.

References
----------
D. G. Lowe, "Distinctive image features from scale-invariant keypoints", International
Journal of Computer Vision 60(2) (2004) 91-110. https://doi.org/10.1023/B:VISI.0000029664.99615.94
W. Kabsch, "A solution for the best rotation to relate two sets of vectors", Acta
Crystallographica A32 (1976) 922-923. https://doi.org/10.1107/S0567739476001873
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ndfield.geometry import (
    DEFAULT_LENS,
    FisheyeLens,
    Projection,
    camera_basis,
    direction_from_angles,
    fisheye_pixels_from_directions,
    fisheye_to_panorama,
)
from ndfield.units import luminance_cdm2

__all__ = [
    "StitchResult",
    "stitch_fisheyes",
    "RotationRefinement",
    "refine_rotations",
    "shot_rotation",
    "rotation_angles_deg",
    "auto_panorama_width",
    "MIN_INLIERS",
]

#: Fewest RANSAC inliers for a pair of shots to take part in the refinement.
MIN_INLIERS = 12

_PROXY_MAX_WIDTH = 2048
_PROXY_MIN_WIDTH = 512
_RATIO = 0.75


@dataclasses.dataclass(frozen=True)
class StitchResult:
    """A stitched panorama and how it was made.

    Attributes
    ----------
    pano : ndarray, float32, shape (H, 2H, 3)
        Linear RGB radiance [W sr⁻¹ m⁻²]; zero where ``valid`` is False.
    valid : ndarray of bool, shape (H, 2H)
        Pixels seen by at least one shot.
    yaw_deg, pitch_deg, roll_deg : tuple of float
        Orientation of each shot used for the warp (after refinement) [deg]; yaw in
        degrees east of true north.
    nominal_yaw_deg : tuple of float
        Orientation before refinement (heading + head yaw) [deg east of north].
    corrections_deg : tuple of float
        Angle of each shot's refinement rotation [deg] (0 for the reference shot).
    inliers : dict
        ``"i-j"`` -> number of inlier feature matches of that pair.
    refined : bool
        Whether feature matching changed the rotations.
    notes : tuple of str
        What was done or refused, one sentence each.
    """

    pano: NDArray[np.float32]
    valid: NDArray[np.bool_]
    yaw_deg: tuple[float, ...]
    pitch_deg: tuple[float, ...]
    roll_deg: tuple[float, ...]
    nominal_yaw_deg: tuple[float, ...]
    corrections_deg: tuple[float, ...]
    inliers: dict[str, int]
    refined: bool
    notes: tuple[str, ...] = ()


# --------------------------------------------------------------------------- rotations
def shot_rotation(yaw_deg: float, pitch_deg: float = 0.0, roll_deg: float = 0.0) -> NDArray:
    """Camera-to-world rotation of a shot: columns (right, up, forward), east-north-up.

    >>> shot_rotation(90.0)[:, 2].round(12).tolist()
    [1.0, 0.0, 0.0]
    """
    return np.stack(camera_basis(yaw_deg, pitch_deg, roll_deg), axis=1)


def rotation_angles_deg(rotation: ArrayLike) -> tuple[float, float, float]:
    """(yaw [deg east of north], pitch [deg], roll [deg]) of a camera-to-world rotation.

    Inverse of :func:`shot_rotation` (roll is undefined looking straight up or down and
    is then folded into the yaw).

    >>> [round(v, 6) for v in rotation_angles_deg(shot_rotation(30.0, 10.0, -5.0))]
    [30.0, 10.0, -5.0]
    """
    rot = np.asarray(rotation, dtype=np.float64)
    right, forward = rot[:, 0], rot[:, 2]
    pitch = math.degrees(math.asin(float(np.clip(forward[2], -1.0, 1.0))))
    if abs(forward[2]) > 1.0 - 1e-12:  # looking along the vertical: yaw from the right vector
        yaw = math.degrees(math.atan2(-right[1], right[0])) % 360.0
        return yaw, pitch, 0.0
    yaw = math.degrees(math.atan2(forward[0], forward[1])) % 360.0
    right0, up0, _ = camera_basis(yaw, pitch, 0.0)
    roll = math.degrees(math.atan2(-float(right @ up0), float(right @ right0)))
    return yaw, pitch, roll


def _axis_angle(vec: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation matrix of a rotation vector (axis × angle [rad]), Rodrigues."""
    mat, _ = cv2.Rodrigues(np.asarray(vec, dtype=np.float64).reshape(3, 1))
    return mat


def _angle_deg(rot: NDArray[np.float64]) -> float:
    return math.degrees(math.acos(float(np.clip((np.trace(rot) - 1.0) / 2.0, -1.0, 1.0))))


def _kabsch(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation ``S`` minimising ``Σ |S a − b|²`` (rows are vectors)."""
    u, _, vt = np.linalg.svd(a.T @ b)
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    return vt.T @ np.diag([1.0, 1.0, d]) @ u.T


# --------------------------------------------------------------------------- proxies
def _tone_map_8bit(images: Sequence[NDArray], valids: Sequence[NDArray]) -> list[NDArray]:
    """Log-luminance 8-bit proxies with one scale for all pictures."""
    logs = [np.log10(np.maximum(luminance_cdm2(img), 1e-6)) for img in images]
    pooled = np.concatenate([lg[v] for lg, v in zip(logs, valids, strict=True)])
    if pooled.size == 0:
        return [np.zeros(lg.shape, np.uint8) for lg in logs]
    lo, hi = np.percentile(pooled, [1.0, 99.5])
    span = max(hi - lo, 1e-6)
    return [
        np.where(v, np.clip((lg - lo) / span * 255.0, 0, 255), 0).astype(np.uint8)
        for lg, v in zip(logs, valids, strict=True)
    ]


def _pair_frame(f_i: NDArray, f_j: NDArray) -> NDArray | None:
    """Rows of a frame whose third axis (the proxy's pole) is along ``f_i − f_j``."""
    pole = f_i - f_j
    norm = np.linalg.norm(pole)
    if norm < 1e-3:
        return None
    pole = pole / norm
    mid = f_i + f_j
    if np.linalg.norm(mid) < 1e-6:  # back to back: any vector perpendicular to the pole
        helper = np.array([0.0, 0.0, 1.0]) if abs(pole[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        mid = helper - pole * (helper @ pole)
    x_axis = mid / np.linalg.norm(mid)
    y_axis = np.cross(pole, x_axis)
    return np.stack([x_axis, y_axis, pole], axis=1)  # columns: local x, y, z in world


@dataclasses.dataclass(frozen=True)
class _Lens:
    """One shot's picture size and lens, with its image circle resolved [px]."""

    shape: tuple[int, int]
    projection: Projection
    fov_deg: float
    centre_px: tuple[float, float]
    radius_px: float

    def fisheye(self) -> FisheyeLens:
        return FisheyeLens(self.projection, self.fov_deg, self.centre_px, self.radius_px)


def _proxy_pair(
    proxies: Sequence[NDArray[np.uint8]],
    rotations: Sequence[NDArray],
    lenses: Sequence[_Lens],
    valids: Sequence[NDArray],
    i: int,
    j: int,
    proxy_width: int,
    margin_deg: float,
) -> tuple[NDArray, NDArray, NDArray, NDArray] | None:
    """Both shots resampled into the pair's equator-centred proxy; overlap mask; frame."""
    frame = _pair_frame(rotations[i][:, 2], rotations[j][:, 2])
    if frame is None:
        return None
    height = proxy_width // 2
    az = (np.arange(proxy_width) + 0.5) / proxy_width * 360.0
    el = 90.0 - (np.arange(height) + 0.5) / height * 180.0
    local = direction_from_angles(az[None, :], el[:, None])
    world = local @ frame.T
    out, masks = [], []
    for k in (i, j):
        lens = lenses[k]
        x, y, inside = _camera_pixels(world, lens, rotations[k])
        cos_t = world @ rotations[k][:, 2]
        t_deg = np.degrees(np.arccos(np.clip(cos_t, -1.0, 1.0)))
        inside &= t_deg <= lens.fov_deg / 2.0 - margin_deg
        map_x = np.where(inside, x - 0.5, -10).astype(np.float32)
        map_y = np.where(inside, y - 0.5, -10).astype(np.float32)
        img = cv2.remap(proxies[k], map_x, map_y, cv2.INTER_LINEAR, borderValue=0)
        ok = cv2.remap(valids[k].astype(np.uint8), map_x, map_y, cv2.INTER_NEAREST, borderValue=0)
        out.append(img)
        masks.append(inside & (ok > 0))
    overlap = masks[0] & masks[1] & (np.abs(el)[:, None] < 70.0)
    overlap = cv2.erode(overlap.astype(np.uint8) * 255, np.ones((5, 5), np.uint8))
    return out[0], out[1], overlap, frame


def _proxy_px_to_world(pts: NDArray, width: int, frame: NDArray) -> NDArray:
    height = width // 2
    az = pts[:, 0] / width * 360.0
    el = 90.0 - pts[:, 1] / height * 180.0
    return direction_from_angles(az, el) @ frame.T


def _match_pair(
    img_a: NDArray[np.uint8], img_b: NDArray[np.uint8], mask: NDArray[np.uint8]
) -> tuple[NDArray, NDArray]:
    """SIFT matches (Lowe ratio test, mutual) between two proxies: pixel coordinates."""
    if int(np.count_nonzero(mask)) < 64:
        return np.empty((0, 2)), np.empty((0, 2))
    sift = cv2.SIFT_create(nfeatures=4000)
    kp_a, des_a = sift.detectAndCompute(img_a, mask)
    kp_b, des_b = sift.detectAndCompute(img_b, mask)
    if des_a is None or des_b is None or len(kp_a) < 2 or len(kp_b) < 2:
        return np.empty((0, 2)), np.empty((0, 2))
    matcher = cv2.BFMatcher(cv2.NORM_L2)
    forward = matcher.knnMatch(des_a, des_b, k=2)
    backward = {m.queryIdx: m.trainIdx for m in matcher.match(des_b, des_a)}
    pairs = [
        (m.queryIdx, m.trainIdx)
        for m, n in (p for p in forward if len(p) == 2)
        if m.distance < _RATIO * n.distance and backward.get(m.trainIdx) == m.queryIdx
    ]
    if not pairs:
        return np.empty((0, 2)), np.empty((0, 2))
    pts_a = np.array([kp_a[a].pt for a, _ in pairs], dtype=np.float64)
    pts_b = np.array([kp_b[b].pt for _, b in pairs], dtype=np.float64)
    return pts_a, pts_b


def _ransac_rotation(
    d_a: NDArray, d_b: NDArray, threshold_rad: float, rng: np.random.Generator, iters: int = 300
) -> NDArray[np.bool_]:
    """Inliers of the best rotation ``S d_a ≈ d_b`` (minimal samples of two matches)."""
    n = len(d_a)
    best = np.zeros(n, dtype=bool)
    if n < 2:
        return best
    cos_thr = math.cos(threshold_rad)
    for _ in range(iters):
        pick = rng.choice(n, size=2, replace=False)
        if abs(float(d_a[pick[0]] @ d_a[pick[1]])) > 0.9999:
            continue
        rot = _kabsch(d_a[pick], d_b[pick])
        inl = np.sum((d_a @ rot.T) * d_b, axis=1) >= cos_thr
        if inl.sum() > best.sum():
            best = inl
    if best.sum() >= 3:  # refit on the inliers, then re-select once
        rot = _kabsch(d_a[best], d_b[best])
        best = np.sum((d_a @ rot.T) * d_b, axis=1) >= cos_thr
    return best


def _solve_corrections(
    pairs: list[tuple[int, int, NDArray, NDArray]], n_shots: int, dof: str, iterations: int = 10
) -> list[NDArray]:
    """Gauss-Newton over rotation corrections ``Q_k`` (``Q_0 = I``) for matched directions."""
    q = [np.eye(3) for _ in range(n_shots)]
    per = 3 if dof == "full" else 1
    z_axis = np.array([0.0, 0.0, 1.0])
    for _ in range(iterations):
        rows_j, rows_r = [], []
        for i, j, d_i, d_j in pairs:
            a, b = d_i @ q[i].T, d_j @ q[j].T
            resid = (a - b).reshape(-1)
            jac = np.zeros((len(a) * 3, n_shots * per))
            for k, vec, sign in ((i, a, 1.0), (j, b, -1.0)):
                if dof == "full":  # d(exp([δ]x) v)/dδ = -[v]x
                    block = np.zeros((len(vec), 3, 3))
                    block[:, 0, 1], block[:, 0, 2] = vec[:, 2], -vec[:, 1]
                    block[:, 1, 0], block[:, 1, 2] = -vec[:, 2], vec[:, 0]
                    block[:, 2, 0], block[:, 2, 1] = vec[:, 1], -vec[:, 0]
                    jac[:, k * 3 : k * 3 + 3] += sign * block.reshape(-1, 3)
                else:
                    jac[:, k] += sign * np.cross(z_axis, vec).reshape(-1)
            rows_j.append(jac)
            rows_r.append(resid)
        jac_all = np.concatenate(rows_j)[:, per:]  # shot 0 is the reference
        res_all = np.concatenate(rows_r)
        step, *_ = np.linalg.lstsq(jac_all, -res_all, rcond=None)
        step = np.concatenate([np.zeros(per), step])
        for k in range(1, n_shots):
            delta = step[k * 3 : k * 3 + 3] if dof == "full" else step[k] * z_axis
            q[k] = _axis_angle(delta) @ q[k]
        if np.max(np.abs(step)) < 1e-9:
            break
    return q


@dataclasses.dataclass(frozen=True)
class RotationRefinement:
    """How a panoramic head's rotations are refined by feature matching.

    Attributes
    ----------
    dof : {"yaw", "full"}
        Refine rotations about the vertical only, or about all three axes.
    max_deg : float
        Largest correction accepted [deg]; larger ones are refused (nominal kept).
    proxy_width : int, optional
        Width of the 8-bit matching proxies [px]; default from the fisheye resolution.
    seed : int
        Seed of the RANSAC sampling (results are reproducible).
    """

    dof: str = "yaw"
    max_deg: float = 5.0
    proxy_width: int | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if self.dof not in ("yaw", "full"):
            raise ValueError(f"dof must be 'yaw' or 'full', got {self.dof!r}")


def refine_rotations(
    images: Sequence[ArrayLike],
    rotations: Sequence[ArrayLike],
    lens: FisheyeLens | Sequence[FisheyeLens] = DEFAULT_LENS,
    *,
    valid: Sequence[ArrayLike | None] | None = None,
    options: RotationRefinement = RotationRefinement(),
) -> tuple[list[NDArray[np.float64]], dict[str, int], list[str]]:
    """Refine a panoramic head's rotations by feature matching in the overlaps.

    Parameters
    ----------
    images : sequence of array_like, shape (H, W, 3)
        Fisheye pictures, linear RGB radiance [W sr⁻¹ m⁻²].
    rotations : sequence of array_like, shape (3, 3)
        Nominal camera-to-world rotations (:func:`shot_rotation`); the first is kept.
    lens : FisheyeLens or sequence of FisheyeLens
        Projection, field of view and image circle: one lens for every shot, or one per
        shot (:class:`ndfield.geometry.FisheyeLens`; a circle left ``None`` is inscribed).
    valid : sequence of array_like of bool, optional
        Usable pixels of each shot.
    options : RotationRefinement
        Degrees of freedom, largest correction, proxy width and seed.

    Returns
    -------
    rotations : list of ndarray (3, 3)
        Refined camera-to-world rotations (the nominal ones where refused).
    inliers : dict
        ``"i-j"`` -> inlier matches per pair considered.
    notes : list of str
        What was done or refused.
    """
    imgs = [np.asarray(img, dtype=np.float32) for img in images]
    rots = [np.asarray(r, dtype=np.float64) for r in rotations]
    n = len(imgs)
    if n != len(rots):
        raise ValueError(f"{n} images but {len(rots)} rotations")
    lenses = _lenses(imgs, lens)
    valids = _valids(imgs, lenses, valid)
    notes: list[str] = []
    inliers: dict[str, int] = {}
    if n < 2:
        return rots, inliers, ["a single shot: nothing to refine"]
    proxy_width = options.proxy_width
    if proxy_width is None:
        px_per_deg = max(lens.radius_px / (lens.fov_deg / 2.0) for lens in lenses)
        proxy_width = int(np.clip(360.0 * px_per_deg, _PROXY_MIN_WIDTH, _PROXY_MAX_WIDTH))
    proxy_width += proxy_width % 2
    small = _matching_proxies(imgs, lenses, valids, proxy_width)
    pairs, inliers, notes = _matched_pairs(small, rots, proxy_width, options.seed)
    if not pairs:
        notes.append("no overlap with enough feature matches: nominal rotations kept")
        return rots, inliers, notes
    linked = _linked_to_reference(pairs)
    pairs = [p for p in pairs if p[0] in linked and p[1] in linked]
    if len(linked) == 1:
        notes.append("no matched overlap links the reference shot: nominal rotations kept")
        return rots, inliers, notes
    corrections = _solve_corrections(pairs, n, options.dof)
    out = list(rots)
    for k in range(1, n):
        if k not in linked:
            notes.append(f"shot {k}: not linked to the reference by matches; nominal kept")
            continue
        angle = _angle_deg(corrections[k])
        if angle > options.max_deg:
            notes.append(
                f"shot {k}: feature matching suggests a {angle:.2f} deg correction, more than "
                f"the {options.max_deg:g} deg allowed; nominal rotation kept"
            )
            continue
        out[k] = corrections[k] @ rots[k]
        notes.append(f"shot {k}: rotation refined by {angle:.3f} deg ({options.dof})")
    return out, inliers, notes


_Proxies = tuple[list[NDArray[np.uint8]], list[_Lens], list[NDArray[np.bool_]]]
_MatchedPair = tuple[int, int, NDArray[np.float64], NDArray[np.float64]]


def _matching_proxies(
    imgs: list[NDArray[np.float32]],
    lenses: list[_Lens],
    valids: list[NDArray[np.bool_]],
    proxy_width: int,
) -> _Proxies:
    """8-bit tone-mapped shots, big fisheyes shrunk to the proxy's resolution.

    Returns the proxies with their lenses (scaled with them) and valid masks.
    """
    proxies = _tone_map_8bit(imgs, valids)
    small, small_lenses, small_valid = [], [], []
    for proxy, lens, ok in zip(proxies, lenses, valids, strict=True):
        factor = max(1.0, (lens.radius_px / (lens.fov_deg / 2.0)) / (proxy_width / 360.0))
        if factor > 1.5:
            size = (max(1, round(lens.shape[1] / factor)), max(1, round(lens.shape[0] / factor)))
            proxy = cv2.resize(proxy, size, interpolation=cv2.INTER_AREA)
            ok = cv2.resize(ok.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST) > 0
            fx, fy = size[0] / lens.shape[1], size[1] / lens.shape[0]
            lens = _Lens(
                (size[1], size[0]),
                lens.projection,
                lens.fov_deg,
                (lens.centre_px[0] * fx, lens.centre_px[1] * fy),
                lens.radius_px * fx,
            )
        small.append(proxy)
        small_lenses.append(lens)
        small_valid.append(ok)
    return small, small_lenses, small_valid


def _matched_pairs(
    proxies: _Proxies, rots: list[NDArray[np.float64]], proxy_width: int, seed: int
) -> tuple[list[_MatchedPair], dict[str, int], list[str]]:
    """Feature matches in every overlapping pair of shots, as world directions.

    Returns the pairs with at least :data:`MIN_INLIERS` RANSAC inliers (shot
    indices and the matched directions of each), the inlier count of every pair
    tried (``"i-j"``) and a note per pair with too few.
    """
    small, small_lenses, small_valid = proxies
    rng = np.random.default_rng(seed)
    threshold = math.radians(3.0 * 360.0 / proxy_width)
    pairs: list[_MatchedPair] = []
    inliers: dict[str, int] = {}
    notes: list[str] = []
    for i, j in itertools.combinations(range(len(small)), 2):
        made = _proxy_pair(small, rots, small_lenses, small_valid, i, j, proxy_width, 1.0)
        if made is None or not made[2].any():
            continue
        img_a, img_b, mask, frame = made
        pts_a, pts_b = _match_pair(img_a, img_b, mask)
        d_a = _proxy_px_to_world(pts_a, proxy_width, frame)
        d_b = _proxy_px_to_world(pts_b, proxy_width, frame)
        inl = _ransac_rotation(d_a, d_b, threshold, rng)
        inliers[f"{i}-{j}"] = int(inl.sum())
        if inl.sum() >= MIN_INLIERS:
            pairs.append((i, j, d_a[inl], d_b[inl]))
        else:
            notes.append(
                f"shots {i} and {j}: {int(inl.sum())} consistent feature matches (fewer "
                f"than {MIN_INLIERS}); their overlap does not constrain the rotation"
            )
    return pairs, inliers, notes


def _linked_to_reference(pairs: list[_MatchedPair]) -> set[int]:
    """Shots joined to shot 0 through a chain of matched pairs."""
    linked = {0}
    grew = True
    while grew:
        grew = False
        for i, j, _, _ in pairs:
            if (i in linked) != (j in linked):
                linked |= {i, j}
                grew = True
    return linked


# --------------------------------------------------------------------------- warping
def _camera_pixels(
    world: NDArray[np.float64], lens: _Lens, rotation: NDArray
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Fisheye coordinates [px] of world directions for any camera-to-world rotation."""
    cam = world @ rotation  # components along (right, up, forward)
    # the same components as world directions of a camera looking north at the horizon,
    # whose (right, up, forward) are (east, up, north)
    return fisheye_pixels_from_directions(cam[..., [0, 2, 1]], lens.shape, lens.fisheye())


def _lenses(imgs: Sequence[NDArray], lens: FisheyeLens | Sequence[FisheyeLens]) -> list[_Lens]:
    per_shot = [lens] * len(imgs) if isinstance(lens, FisheyeLens) else list(lens)
    if len(per_shot) != len(imgs):
        raise ValueError(f"{len(imgs)} pictures but {len(per_shot)} lenses")
    out = []
    for k, (img, shot_lens) in enumerate(zip(imgs, per_shot, strict=True)):
        if img.ndim != 3 or img.shape[2] != 3:
            raise ValueError(f"shot {k}: expected an (H, W, 3) picture, got shape {img.shape}")
        if not isinstance(shot_lens, FisheyeLens):
            raise TypeError(f"shot {k}: expected a FisheyeLens, got {shot_lens!r}")
        h, w = img.shape[:2]
        cx, cy, radius = shot_lens.circle(h, w)
        out.append(_Lens((h, w), shot_lens.projection, shot_lens.fov_deg, (cx, cy), radius))
    return out


def _valids(
    imgs: Sequence[NDArray], lenses: Sequence[_Lens], valid: Sequence[ArrayLike | None] | None
) -> list[NDArray[np.bool_]]:
    out = []
    for k, (img, lens) in enumerate(zip(imgs, lenses, strict=True)):
        y, x = np.mgrid[0 : lens.shape[0], 0 : lens.shape[1]] + 0.5
        inside = np.hypot(x - lens.centre_px[0], y - lens.centre_px[1]) <= lens.radius_px
        ok = inside & np.all(np.isfinite(img) & (img >= 0), axis=-1)
        given = None if valid is None else valid[k]
        if given is not None:
            given = np.asarray(given, dtype=bool)
            if given.shape != lens.shape:
                raise ValueError(f"shot {k}: valid mask {given.shape} vs picture {lens.shape}")
            ok &= given
        out.append(ok)
    return out


def _warp(
    img: NDArray[np.float32],
    ok: NDArray[np.bool_],
    lens: _Lens,
    rotation: NDArray,
    width: int,
    supersample: int | None,
) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
    """Resample one fisheye into the panorama (flux-conserving) with its rotation."""
    yaw, pitch, roll = rotation_angles_deg(rotation)
    return fisheye_to_panorama(
        img,
        width,
        lens.fisheye(),
        yaw_deg=yaw,
        pitch_deg=pitch,
        roll_deg=roll,
        valid=ok,
        supersample=supersample,
    )


def _feather(width: int, rotation: NDArray, fov_deg: float, feather_deg: float) -> NDArray:
    height = width // 2
    az = (np.arange(width) + 0.5) / width * 360.0
    el = 90.0 - (np.arange(height) + 0.5) / height * 180.0
    cos_t = direction_from_angles(az[None, :], el[:, None]) @ rotation[:, 2]
    theta = np.degrees(np.arccos(np.clip(cos_t, -1.0, 1.0)))
    s = np.clip((fov_deg / 2.0 - theta) / feather_deg, 0.0, 1.0)
    return np.maximum(s * s * (3.0 - 2.0 * s), 1e-6)


def auto_panorama_width(
    shape: tuple[int, int], fov_deg: float, radius_px: float | None = None, max_width: int = 8192
) -> int:
    """Panorama width [px] with about the angular resolution of a fisheye's centre.

    >>> auto_panorama_width((1000, 1000), 180.0)
    2000
    """
    radius = min(shape) / 2.0 if radius_px is None else float(radius_px)
    width = int(round(360.0 * radius / (fov_deg / 2.0) / 2.0)) * 2
    return int(np.clip(width, 4, max_width))


def stitch_fisheyes(
    images: Sequence[ArrayLike],
    yaw_deg: Sequence[float],
    width: int,
    lens: FisheyeLens | Sequence[FisheyeLens] = DEFAULT_LENS,
    *,
    heading_deg: float = 0.0,
    pitch_deg: float = 0.0,
    valid: Sequence[ArrayLike | None] | None = None,
    refine: RotationRefinement | None = RotationRefinement(),
    feather_deg: float = 10.0,
    supersample: int | None = None,
) -> StitchResult:
    """Stitch fisheye shots taken at known yaw angles into one north-aligned panorama.

    Parameters
    ----------
    images : sequence of array_like, shape (H, W, 3)
        Calibrated fisheye pictures, linear RGB radiance [W sr⁻¹ m⁻²] (one or more).
    yaw_deg : sequence of float
        Yaw of each shot on the head relative to ``heading_deg`` [deg, clockwise from
        above].
    width : int
        Panorama width [px] (even; height = width / 2).
    lens : FisheyeLens or sequence of FisheyeLens
        Projection, field of view (above 180° allowed) and image circle: one lens for
        every shot, or one per shot (:class:`ndfield.geometry.FisheyeLens`; a circle left
        ``None`` is inscribed).
    heading_deg : float
        Azimuth the yaw-0 shot looks at [deg east of true north].
    pitch_deg : float
        Elevation of the lens axes [deg].
    valid : sequence of array_like of bool, optional
        Usable pixels of each shot.
    refine : RotationRefinement, optional
        How the rotations are refined by feature matching (:func:`refine_rotations`);
        ``None`` keeps the nominal ones.
    feather_deg : float
        Width of the weight ramp inside each circle's edge [deg].
    supersample : int, optional
        Sub-samples per panorama pixel side (see
        :func:`ndfield.geometry.resample_conserving_flux`).

    Returns
    -------
    StitchResult

    Raises
    ------
    ValueError
        No image, a yaw count that differs from the image count, or bad geometry.
    """
    imgs = [np.asarray(img, dtype=np.float32) for img in images]
    if not imgs:
        raise ValueError("no fisheye picture to stitch")
    if len(yaw_deg) != len(imgs):
        raise ValueError(f"{len(imgs)} pictures but {len(yaw_deg)} yaw angles")
    if not feather_deg > 0:
        raise ValueError(f"feather_deg must be positive, got {feather_deg}")
    height = width // 2
    if width < 4 or width % 2:
        raise ValueError(f"panorama width must be an even number >= 4, got {width}")
    lenses = _lenses(imgs, lens)
    valids = _valids(imgs, lenses, valid)
    nominal = [shot_rotation((heading_deg + y) % 360.0, pitch_deg) for y in yaw_deg]
    rotations, inliers, notes = list(nominal), {}, []
    if refine is not None and len(imgs) > 1:
        lens_list = [shot.fisheye() for shot in lenses]
        rotations, inliers, notes = refine_rotations(
            imgs, nominal, lens_list, valid=valids, options=refine
        )
    elif len(imgs) == 1:
        notes.append("single fisheye: the part of the sphere it does not see is marked invalid")
    acc = np.zeros((height, width, 3), dtype=np.float64)
    wsum = np.zeros((height, width), dtype=np.float64)
    for img, ok, lens, rot in zip(imgs, valids, lenses, rotations, strict=True):
        part, part_ok = _warp(img, ok, lens, rot, width, supersample)
        w = _feather(width, rot, lens.fov_deg, feather_deg) * part_ok
        acc += part * w[..., None]
        wsum += w
    covered = wsum > 0
    pano = np.where(covered[..., None], acc / np.where(covered, wsum, 1.0)[..., None], 0.0)
    angles = [rotation_angles_deg(r) for r in rotations]
    return StitchResult(
        pano=np.maximum(pano, 0.0).astype(np.float32),
        valid=covered,
        yaw_deg=tuple(a[0] for a in angles),
        pitch_deg=tuple(a[1] for a in angles),
        roll_deg=tuple(a[2] for a in angles),
        nominal_yaw_deg=tuple((heading_deg + y) % 360.0 for y in yaw_deg),
        corrections_deg=tuple(
            0.0 if np.array_equal(r, n) else _angle_deg(r @ n.T)
            for r, n in zip(rotations, nominal, strict=True)
        ),
        inliers=inliers,
        refined=any(not np.array_equal(r, n) for r, n in zip(rotations, nominal, strict=True)),
        notes=tuple(notes),
    )
