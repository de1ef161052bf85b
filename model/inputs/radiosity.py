"""Diffuse light transport in a crude room with furniture: patches, form factors, radiosity.

The crude room (:mod:`ndfield.model.inputs.room`) is cut into square-ish patches
on its six surfaces **and on the faces of the boxes inside it** (furniture);
boxes outside the room (obstructions) get no patches but block the sky, the
ground and the sun seen through the windows.  Everything here is linear in the
light arriving from outside, so it is computed once per room and camera:

* :func:`room_faces` and :func:`make_patches`: the patch grid (window openings
  are patches of reflectance 0: light leaving through them is lost);
* :func:`form_factors`: point-to-area form factors from each patch centre to
  2 × 2 sub-samples of every other patch, with **visibility** (a segment that
  crosses a box contributes nothing), rows normalised to 1 so that a closed
  room conserves energy (see :func:`radiosity_operator`);
* :func:`radiosity_operator`: ``(I − ρF)⁻¹ ρ``, which turns the irradiance a
  patch receives from outside into its exitance after all interreflections
  [lm/m² per lux];
* :func:`window_transfer`: the pairs (patch sub-sample, window cell) through
  which outside light arrives, each with its geometric weight
  ``τ cos θ_r cos θ_w A / r²`` (so that ``E = Σ w · L(direction)``) and what
  the ray meets outside (the sky and ground, or an obstruction box);
  :meth:`WindowTransfer.binned` turns them into a matrix over any sky
  subdivision;
* :func:`sun_irradiance_lux`: direct-sun illuminance at surface points, with
  the beam passing through a window and no box (inside or outside) in the way;
* :func:`view_rays`: the camera's panorama rays and what each one meets first
  (a room surface, a furniture face, or, through a window, an obstruction,
  the ground or the sky), with the bilinear weights that read the patch
  exitance at the hit point.

Outside obstruction faces are lit, for the diffuse part, by the unobstructed
sky and ground their orientation faces (:func:`obstruction_irradiance_weights`,
:func:`ground_view_weight_sr`: luminance ``ρ E / π``), less the sunlit ground
for faces that look away from the sun (:func:`shaded_ground_cdm2`: that ground
lies in their own shadow); their sunlit parts are traced per ray by the
callers, and the sunlight they reflect into the room enters through
:func:`sunlit_obstructions` (cells of the faces the patches see, each traced
to the sun per hour).  Specular reflection is left out.

All geometry uses the room coordinates of :mod:`ndfield.model.inputs.room`; the
camera rays follow the panorama convention of :mod:`ndfield.units` (column
``u`` at azimuth ``(u + 0.5) / W · 360°`` east of north, row ``v`` at elevation
``90° − (v + 0.5) / H · 180°``), each pixel traced by ``k × k`` sub-rays of equal
solid angle (uniform in azimuth and in sin(elevation)).

Public objects
--------------
:data:`SURFACES`, :class:`Face`, :class:`Patches`, :class:`WindowTransfer`,
:class:`ViewRays`, :func:`room_faces`, :func:`make_patches`,
:func:`form_factors`, :func:`radiosity_operator`, :func:`window_transfer`,
:func:`sun_irradiance_lux`, :func:`patch_sun_lux`, :class:`SunlitObstructions`,
:func:`sunlit_obstructions`, :class:`ShadedGround`, :func:`shaded_ground`,
:func:`view_rays`, :func:`view_sun_cdm2`,
:func:`obstruction_targets`, :func:`obstruction_irradiance_weights`,
:func:`ground_view_weight_sr`, :func:`shaded_ground_cdm2`, :func:`ground_sun_cdm2`,
:func:`obstruction_reflectance`,
:func:`face_normal`,
:func:`interior_boxes`, :func:`check_camera`.

References
----------
Cohen, M. F., & Wallace, J. R. (1993). *Radiosity and Realistic Image
Synthesis*. Academic Press (point-to-area form factors, ch. 4).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import sparse

from ndfield.model.inputs.room import Box, RoomModel
from ndfield.model.inputs.sky_perez1993 import PerezSkyParameters
from ndfield.model.inputs.sunpatch import _safe, _slab  # the sun-patch tracer's ray/box tests

__all__ = [
    "SURFACES",
    "check_camera",
    "Face",
    "Patches",
    "ViewRays",
    "WindowTransfer",
    "form_factors",
    "interior_boxes",
    "make_patches",
    "face_normal",
    "ground_view_weight_sr",
    "obstruction_irradiance_weights",
    "obstruction_reflectance",
    "obstruction_targets",
    "patch_sun_lux",
    "radiosity_operator",
    "room_faces",
    "shaded_ground_cdm2",
    "ground_sun_cdm2",
    "sun_irradiance_lux",
    "SunlitObstructions",
    "sunlit_obstructions",
    "ShadedGround",
    "shaded_ground",
    "view_rays",
    "view_sun_cdm2",
    "window_transfer",
]

#: The six room surfaces, in face-id order: (name, axis, at max side?).
SURFACES: tuple[tuple[str, int, bool], ...] = (
    ("left", 0, False),
    ("right", 0, True),
    ("back", 1, False),
    ("front", 1, True),
    ("floor", 2, False),
    ("ceiling", 2, True),
)
#: (u axis, v axis) spanning a face whose fixed axis is the index.
_UV_OF_AXIS = ((1, 2), (0, 2), (0, 1))
_TINY = 1e-12
_T_EPS = 1e-7  # segment parameter below which a touching box does not block
#: Outward normal sign of the walls' windows, by surface id (room coordinates).
_OUTWARD = (-1.0, 1.0, -1.0, 1.0)


@dataclasses.dataclass(frozen=True)
class Face:
    """One planar rectangle carrying patches: a room surface or a box face.

    Attributes
    ----------
    name : str
    axis : int
        The coordinate fixed on the face (0 x, 1 y, 2 z).
    plane_m : float
        Its value [m].
    normal_sign : float
        +1 or -1: the face's normal is ``normal_sign`` along ``axis`` (into the
        room for room surfaces, out of the box for box faces).
    u_range_m, v_range_m : (float, float)
        Extent along the face's u and v axes (:data:`_UV_OF_AXIS`) [m].
    reflectance : float
        Diffuse reflectance [-].
    box : int
        Index into ``room.boxes``, or -1 for a room surface.
    """

    name: str
    axis: int
    plane_m: float
    normal_sign: float
    u_range_m: tuple[float, float]
    v_range_m: tuple[float, float]
    reflectance: float
    box: int = -1

    @property
    def uv(self) -> tuple[int, int]:
        """(u axis, v axis) of the face."""
        return _UV_OF_AXIS[self.axis]

    @property
    def normal(self) -> NDArray[np.float64]:
        """Unit normal (3,) in room coordinates."""
        n = np.zeros(3)
        n[self.axis] = self.normal_sign
        return n


@dataclasses.dataclass
class Patches:
    """The patch grid of a room (P patches, S sub-samples each; all room coordinates [m]).

    Attributes
    ----------
    face : (P,) int, index into :attr:`faces`
    centre, normal : (P, 3)
    area : (P,) [m²]
    reflectance : (P,) [-], 0 for window openings
    opening : (P,) bool, the patch lies in a window
    samples : (P, S, 3) sub-sample points
    grid : per face, (first patch, nu, nv, du [m], dv [m])
    faces : the faces, room surfaces first (ids 0-5 as :data:`SURFACES`)
    """

    face: NDArray[np.int64]
    centre: NDArray[np.float64]
    normal: NDArray[np.float64]
    area: NDArray[np.float64]
    reflectance: NDArray[np.float64]
    opening: NDArray[np.bool_]
    samples: NDArray[np.float64]
    grid: list[tuple[int, int, int, float, float]]
    faces: list[Face]

    def __len__(self) -> int:
        return int(self.face.size)


def _box_inside(room: RoomModel, box: Box, tol_m: float = 1e-9) -> bool:
    return bool(np.all(box.lo_m >= -tol_m) and np.all(box.hi_m <= room.size_m + tol_m))


def _box_outside(room: RoomModel, box: Box, tol_m: float = 1e-9) -> bool:
    return bool(np.any(box.hi_m <= tol_m) or np.any(box.lo_m >= room.size_m - tol_m))


def interior_boxes(room: RoomModel) -> tuple[list[int], list[int]]:
    """Indices of the boxes inside the room (furniture) and outside it (obstructions).

    Raises
    ------
    ValueError
        For a box that crosses a wall, floor or ceiling (naming it): split it
        into its inside and outside parts.
    """
    inside, outside = [], []
    for k, box in enumerate(room.boxes):
        if _box_inside(room, box):
            inside.append(k)
        elif _box_outside(room, box):
            outside.append(k)
        else:
            name = box.name or f"boxes[{k}]"
            raise ValueError(
                f"[room] {name}: the box crosses the room's walls (origin {box.origin_m}, "
                f"size {box.size_m} m in a {room.width_m:g} x {room.depth_m:g} x "
                f"{room.height_m:g} m room); split it into a part inside and a part outside"
            )
    return inside, outside


def _surface_reflectance(room: RoomModel, face: int) -> float:
    if face == 4:
        return room.floor_reflectance
    if face == 5:
        return room.ceiling_reflectance
    return room.walls_reflectance


def room_faces(room: RoomModel) -> list[Face]:
    """The six room surfaces (ids 0-5, :data:`SURFACES`), then the furniture's faces.

    A box face lying on a room surface (a desk's bottom on the floor, a
    cupboard's back against a wall) is left out: no light reaches it.
    """
    size = room.size_m
    faces = []
    for f, (name, axis, at_max) in enumerate(SURFACES):
        ua, va = _UV_OF_AXIS[axis]
        faces.append(
            Face(
                name,
                axis,
                float(size[axis]) if at_max else 0.0,
                -1.0 if at_max else 1.0,
                (0.0, float(size[ua])),
                (0.0, float(size[va])),
                _surface_reflectance(room, f),
            )
        )
    for k in interior_boxes(room)[0]:
        box = room.boxes[k]
        lo, hi = box.lo_m, box.hi_m
        for axis in range(3):
            ua, va = _UV_OF_AXIS[axis]
            for sign, plane in ((-1.0, lo[axis]), (1.0, hi[axis])):
                if abs(plane) < 1e-9 or abs(plane - size[axis]) < 1e-9:
                    continue
                faces.append(
                    Face(
                        f"{box.name or f'boxes[{k}]'} {'-+'[sign > 0]}{'xyz'[axis]}",
                        axis,
                        float(plane),
                        sign,
                        (float(lo[ua]), float(hi[ua])),
                        (float(lo[va]), float(hi[va])),
                        box.reflectance,
                        k,
                    )
                )
    return faces


def _window_rectangles(room: RoomModel) -> list[tuple[int, float, float, float, float, float]]:
    return [room.window_rectangle(w) for w in room.windows]


def window_at(room: RoomModel, face: NDArray, point: NDArray) -> NDArray[np.int64]:
    """Index of the window containing each point on its face (room surface id), or -1."""
    index = np.full(face.shape, -1, dtype=np.int64)
    for k, (surface, _, u_lo, u_hi, z_lo, z_hi) in enumerate(_window_rectangles(room)):
        u = point[..., 1] if surface in (0, 1) else point[..., 0]
        z = point[..., 2]
        inside = (face == surface) & (u >= u_lo) & (u <= u_hi) & (z >= z_lo) & (z <= z_hi)
        index = np.where(inside & (index < 0), k, index)
    return index


def make_patches(room: RoomModel, patch_m: float, faces: list[Face] | None = None) -> Patches:
    """Cut the faces into patches at most ``patch_m`` on a side [m], with 2 × 2 sub-samples."""
    if not (math.isfinite(patch_m) and patch_m > 0):
        raise ValueError(f"patch size must be a positive length [m], got {patch_m}")
    faces = room_faces(room) if faces is None else faces
    cols: dict[str, list] = {k: [] for k in ("face", "centre", "normal", "area", "refl", "open")}
    samples, grid = [], []
    sub = (np.arange(2) + 0.5) / 2.0
    su, sv = np.meshgrid(sub, sub, indexing="ij")
    for f, face in enumerate(faces):
        ua, va = face.uv
        (u0, u1), (v0, v1) = face.u_range_m, face.v_range_m
        nu = max(1, math.ceil((u1 - u0) / patch_m))
        nv = max(1, math.ceil((v1 - v0) / patch_m))
        du, dv = (u1 - u0) / nu, (v1 - v0) / nv
        grid.append((len(cols["face"]), nu, nv, du, dv))
        for iv in range(nv):
            for iu in range(nu):
                centre = np.zeros(3)
                centre[face.axis] = face.plane_m
                centre[ua], centre[va] = u0 + (iu + 0.5) * du, v0 + (iv + 0.5) * dv
                pts = np.repeat(centre[None], 4, axis=0)
                pts[:, ua] = u0 + (iu + su.ravel()) * du
                pts[:, va] = v0 + (iv + sv.ravel()) * dv
                is_open = f < 4 and window_at(room, np.array([f]), centre[None])[0] >= 0
                cols["face"].append(f)
                cols["centre"].append(centre)
                cols["normal"].append(face.normal)
                cols["area"].append(du * dv)
                cols["refl"].append(0.0 if is_open else face.reflectance)
                cols["open"].append(is_open)
                samples.append(pts)
    return Patches(
        np.array(cols["face"]),
        np.array(cols["centre"]),
        np.array(cols["normal"]),
        np.array(cols["area"]),
        np.array(cols["refl"]),
        np.array(cols["open"]),
        np.array(samples),
        grid,
        faces,
    )


# -- ray / box geometry -----------------------------------------------------------------


def _blocked(
    origin: NDArray[np.float64],
    direction: NDArray[np.float64],
    boxes: list[tuple[NDArray[np.float64], NDArray[np.float64]]],
    t_max: float = np.inf,
) -> NDArray[np.bool_]:
    """Whether any box (lo, hi) crosses ``origin + t·direction`` for ``_T_EPS < t < t_max``.

    A ray that passes farther from a box's centre than its circumscribed
    sphere's radius cannot meet it; only the others get the exact slab test.
    """
    origin, direction = np.broadcast_arrays(origin, direction)
    hit = np.zeros(origin.shape[:-1], dtype=bool)
    if not boxes:
        return hit
    length2 = np.maximum(np.einsum("...c,...c->...", direction, direction), _TINY)
    length = np.sqrt(length2)
    for lo, hi in boxes:
        centre, radius = 0.5 * (lo + hi), 0.5 * float(np.linalg.norm(hi - lo))
        rel = centre - origin
        t_c = np.einsum("...c,...c->...", rel, direction) / length2
        perp2 = np.einsum("...c,...c->...", rel, rel) - t_c**2 * length2
        reach = radius / length
        near = (perp2 <= radius**2) & (t_c + reach > _T_EPS) & (t_c - reach < t_max) & ~hit
        if not near.any():
            continue
        sel = np.nonzero(near)
        t_in, t_out, _ = _slab(origin[sel], 1.0 / _safe(direction[sel]), lo, hi)
        hit[sel] = (t_in < t_out) & (t_out > _T_EPS) & (t_in < t_max - _T_EPS)
    return hit


def _box_bounds(room: RoomModel, indices: list[int]) -> list[tuple[NDArray, NDArray]]:
    return [(room.boxes[k].lo_m, room.boxes[k].hi_m) for k in indices]


# -- form factors and the radiosity operator ----------------------------------------------


def form_factors(room: RoomModel, patches: Patches) -> NDArray[np.float64]:
    """Point-to-area form factors (P, P) with box visibility, rows normalised to 1.

    ``F[i, j]`` is the share of the light leaving patch ``j`` ... seen from the
    centre of patch ``i``: the sum over ``j``'s sub-samples of
    ``cos θ_i cos θ_j A_s / (π r²)``, zero where a furniture box crosses the
    segment.  A patch whose centre sees nothing (inside a box: the floor under
    a desk) is hidden from all.  Rows are divided by their sum (a closed room:
    every direction from a patch ends on another patch), which turns the
    discretisation error into a redistribution instead of a gain or a loss.
    """
    p = patches
    count = len(p)
    form = np.zeros((count, count))
    pts = p.samples.reshape(-1, 3)  # emitter sub-samples
    owner = np.repeat(np.arange(count), p.samples.shape[1])
    sub_area = np.repeat(p.area / p.samples.shape[1], p.samples.shape[1])
    occluders = _box_bounds(room, interior_boxes(room)[0])
    for i in range(count):
        delta = pts - p.centre[i]
        r2 = np.einsum("ij,ij->i", delta, delta)
        cos_i = delta @ p.normal[i]
        cos_j = -np.einsum("ij,ij->i", delta, p.normal[owner])
        ok = (owner != i) & (p.face[owner] != p.face[i]) & (cos_i > 0) & (cos_j > 0)
        if occluders:
            sel = np.flatnonzero(ok)
            ok[sel] = ~_blocked(p.centre[i], delta[sel], occluders, t_max=1.0)
        contrib = np.where(ok, cos_i * cos_j * sub_area / (np.pi * np.maximum(r2, 1e-9) ** 2), 0)
        form[i] = np.bincount(owner, weights=contrib, minlength=count)
    hidden = form.sum(axis=1) == 0  # inside a box (under a desk): sees and is seen by nothing
    form[:, hidden] = 0.0
    form /= np.maximum(form.sum(axis=1, keepdims=True), 1e-12)  # closed box: rows sum to 1
    return form


def radiosity_operator(patches: Patches, form: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(I − ρF)⁻¹ ρ`` (P, P): irradiance from outside [lux] -> exitance [lm/m²].

    With rows of ``F`` summing to 1 and one reflectance ρ everywhere, a uniform
    outside irradiance ``E`` gives ``M = ρ E / (1 − ρ)`` (the integrating sphere).
    """
    rho = patches.reflectance
    return np.linalg.solve(np.eye(len(patches)) - rho[:, None] * form, np.diag(rho))


# -- outside light arriving through the windows --------------------------------------------


@dataclasses.dataclass
class WindowTransfer:
    """The (patch sub-sample, window cell) pairs through which outside light arrives.

    Attributes
    ----------
    patch : (Q,) int, the receiving patch
    weight : (Q,) [sr·-]: irradiance [lux] it adds to its patch per cd/m² of
        outside luminance in ``direction`` (τ cos θ_r cos θ_w A / r², over the
        patch's sub-samples)
    direction : (Q, 3) world unit vectors, from the patch out through the window
    obstruction : (Q,) int, index into ``room.boxes`` of the obstruction the ray
        meets outside, or -1 (sky or ground)
    count : P, the number of patches
    cell : (Q, 3) the window cell the ray passes, room coordinates [m]
    obstruction_face : (Q,) int, the face of that obstruction the ray meets
        (``2 · axis + (outward normal along +axis)``, room axes), or -1
    obstruction_point : (Q, 3) where the ray meets that face, room coordinates
        [m] (zeros where it meets none)
    """

    patch: NDArray[np.int64]
    weight: NDArray[np.float64]
    direction: NDArray[np.float64]
    obstruction: NDArray[np.int64]
    count: int
    cell: NDArray[np.float64]
    obstruction_face: NDArray[np.int64]
    obstruction_point: NDArray[np.float64]

    def binned(
        self,
        bin_of: Callable[[NDArray[np.float64]], NDArray[np.int64]],
        n_bins: int,
        obstruction_columns: dict[tuple[int, int], int] | None = None,
    ) -> NDArray[np.float64]:
        """Irradiance of each patch per unit luminance of each bin: (P, n_bins + T).

        Parameters
        ----------
        bin_of : callable
            World directions (Q, 3) -> bin index (Q,) in ``0..n_bins-1`` (a sky
            subdivision, ground included).
        n_bins : int
            Number of bins.
        obstruction_columns : dict, optional
            (box index, face) -> extra column (after the bins) for rays that
            meet that face of an obstruction; default: :func:`obstruction_targets`.
        """
        columns = obstruction_columns
        if columns is None:
            columns = {key: k for k, key in enumerate(obstruction_targets(self.obstruction))}
        width = n_bins + len(columns)
        column = np.asarray(bin_of(self.direction), dtype=np.int64)
        for (box, face), extra in columns.items():
            hit = (self.obstruction == box) & (self.obstruction_face == face)
            column = np.where(hit, n_bins + extra, column)
        flat = self.patch * width + column
        out = np.bincount(flat, weights=self.weight, minlength=self.count * width)
        return out.reshape(self.count, width)


def _window_cells(room: RoomModel, cell_m: float) -> list[tuple]:
    """Per window: cell centres (K, 3), outward normal (3,), cell area [m²], window, surface id."""
    cells = []
    for window, (surface, plane, u_lo, u_hi, z_lo, z_hi) in zip(
        room.windows, _window_rectangles(room), strict=True
    ):
        nu = max(2, math.ceil((u_hi - u_lo) / cell_m))
        nz = max(2, math.ceil((z_hi - z_lo) / cell_m))
        uu, zz = np.meshgrid(
            u_lo + (np.arange(nu) + 0.5) * (u_hi - u_lo) / nu,
            z_lo + (np.arange(nz) + 0.5) * (z_hi - z_lo) / nz,
            indexing="ij",
        )
        pts = np.zeros((uu.size, 3))
        axis = 0 if surface in (0, 1) else 1
        pts[:, axis] = plane
        pts[:, 1 - axis] = uu.ravel()
        pts[:, 2] = zz.ravel()
        normal_out = np.zeros(3)
        normal_out[axis] = _OUTWARD[surface]
        area = (u_hi - u_lo) * (z_hi - z_lo) / uu.size
        cells.append((pts, normal_out, area, window, surface))
    return cells


def obstruction_targets(obstruction: NDArray[np.int64]) -> list[tuple[int, int]]:
    """(box, face) of every face of the obstruction boxes named in ``obstruction`` (-1 = none)."""
    return [(int(b), f) for b in np.unique(obstruction[obstruction >= 0]) for f in range(6)]


def _outside_obstruction(
    room: RoomModel, start: NDArray[np.float64], d: NDArray[np.float64], outside: list[int]
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The obstruction box (index) each ray from a window meets first and its face, or -1.

    A ray heading down meets the ground plane ``z = -floor_height`` at some
    distance; a box counts only when it is nearer than that.  The face is
    ``2 · axis + (outward normal along +axis)`` (the ray enters against it).
    """
    found = np.full(d.shape[:-1], -1, dtype=np.int64)
    face = np.full(d.shape[:-1], -1, dtype=np.int64)
    if not outside:
        return found, face
    inv = 1.0 / _safe(d)
    z_ground = -room.floor_height_m
    best = np.where(d[..., 2] < -_TINY, (z_ground - start[..., 2]) * inv[..., 2], np.inf)
    for k in outside:
        t_in, t_out, axis = _slab(start, inv, room.boxes[k].lo_m, room.boxes[k].hi_m)
        t_hit = np.maximum(t_in, 0.0)
        take = (t_in < t_out) & (t_out > _T_EPS) & (t_hit < best)
        along = np.take_along_axis(d, axis[..., None], axis=-1)[..., 0]
        found = np.where(take, k, found)
        face = np.where(take, 2 * axis + (along < 0), face)
        best = np.where(take, t_hit, best)
    return found, face


def window_transfer(room: RoomModel, patches: Patches, cell_m: float = 0.2) -> WindowTransfer:
    """Outside light into the patches: every (sub-sample, window cell) pair that sees out.

    Each window is cut into cells at most ``cell_m`` on a side (at least 2 × 2);
    a pair counts when both cosines are positive, the receiving patch is not
    on the window's own wall and no furniture box crosses the segment.
    """
    receivers = patches.samples  # (P, S, 3)
    n_sub = receivers.shape[1]
    inside, outside = interior_boxes(room)
    occluders = _box_bounds(room, inside)
    parts: dict[str, list] = {
        k: [] for k in ("patch", "weight", "direction", "obstruction", "cell", "face", "point")
    }
    for pts, normal_out, area, window, surface in _window_cells(room, cell_m):
        delta = pts[None, None] - receivers[:, :, None]  # (P, S, K, 3)
        r2 = np.einsum("pskc,pskc->psk", delta, delta)
        direction = delta / np.sqrt(r2)[..., None]
        cos_r = np.einsum("pskc,pc->psk", direction, patches.normal)
        cos_w = direction @ normal_out
        ok = (cos_r > 0) & (cos_w > 0) & (patches.face[:, None, None] != surface)
        if occluders:
            sel = np.nonzero(ok)
            ok[sel] = ~_blocked(receivers[sel[0], sel[1]], delta[sel], occluders, t_max=1.0)
        keep = np.nonzero(ok & (window.transmittance > 0))  # (patch, sub-sample, cell) order
        tau = window.transmittance_at(cos_w[keep])
        weight = tau * cos_r[keep] * cos_w[keep] * area / r2[keep] / n_sub
        start = pts[keep[2]]
        parts["patch"].append(keep[0])
        parts["weight"].append(weight)
        parts["direction"].append(room.to_world(direction[keep]))
        parts["cell"].append(start)
        found, face = _outside_obstruction(room, start, direction[keep], outside)
        parts["obstruction"].append(found)
        parts["face"].append(face)
        parts["point"].append(_obstruction_points(room, start, direction[keep], found)[0])
    if not parts["patch"]:
        empty = np.zeros(0)
        none = np.zeros((0, 3))
        index = empty.astype(np.int64)
        return WindowTransfer(index, empty, none, index, len(patches), none, index, none)
    return WindowTransfer(
        np.concatenate(parts["patch"]),
        np.concatenate(parts["weight"]),
        np.concatenate(parts["direction"]),
        np.concatenate(parts["obstruction"]),
        len(patches),
        np.concatenate(parts["cell"]),
        np.concatenate(parts["face"]),
        np.concatenate(parts["point"]),
    )


def face_normal(face: int) -> NDArray[np.float64]:
    """Outward unit normal (room coordinates) of box face ``2 · axis + positive``."""
    normal = np.zeros(3)
    normal[face // 2] = 1.0 if face % 2 else -1.0
    return normal


def obstruction_irradiance_weights(
    room: RoomModel,
    targets: list[tuple[int, int]],
    directions: NDArray[np.float64],
    solid_angle_sr: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Irradiance of obstruction faces per cd/m² from each outside direction: (M, T) [sr].

    ``Ω · max(ω · n, 0)`` for world directions ``ω`` (M, 3) of solid angle ``Ω``
    and each target face's outward normal ``n``; the outside luminance (sky
    and ground) times these weights is the face's diffuse irradiance, ignoring
    what the room and the other boxes hide from it.
    """
    normals = room.to_world(np.array([face_normal(f) for _, f in targets]).reshape(-1, 3))
    return solid_angle_sr[:, None] * np.maximum(directions @ normals.T, 0.0)


def ground_view_weight_sr(room: RoomModel, targets: list[tuple[int, int]]) -> NDArray[np.float64]:
    """``∫ max(ω · n, 0) dΩ`` over the ground for each target face: ``π (1 − n_z) / 2`` [sr]."""
    n_z = np.array([face_normal(f)[2] for _, f in targets])
    return np.pi * (1.0 - n_z) / 2.0


def ground_sun_cdm2(params: PerezSkyParameters) -> NDArray[np.float64]:
    """The direct sun's share (n,) [cd/m²] of the ground luminance: ``L_g · E_dn sin(h) / E_gh``."""
    beam = params.direct_normal_lux * np.sin(np.radians(params.sun_altitude_deg))
    egh = params.global_horizontal_lux
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(egh > 0, params.ground_lum_cdm2 * beam / np.where(egh > 0, egh, 1), 0.0)


def shaded_ground_cdm2(
    room: RoomModel,
    targets: list[tuple[int, int]],
    params: PerezSkyParameters,
    ground_weight_sr: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Luminance (n, T) [cd/m²] to take off obstruction faces that turn their back on the sun.

    The ground a face sees is mostly the ground beside it; when the face looks
    away from the sun (``n · s ≤ 0``) that ground lies in its box's shadow, so
    the direct sun's part of the ground luminance,
    ``L_g · E_dn sin(altitude) / E_gh``, does not light it: ``−ρ · g · L_g,sun / π``
    with ``g`` the face's ground weight [sr] (:func:`ground_view_weight_sr`).
    """
    ground_sun = ground_sun_cdm2(params)
    normals = room.to_world(np.array([face_normal(f) for _, f in targets]).reshape(-1, 3))
    away = (params.sun_direction @ normals.T) <= 0.0  # (n, T)
    rho = obstruction_reflectance(room, targets)
    return -np.where(away, ground_sun[:, None] * (rho * ground_weight_sr)[None], 0.0) / np.pi


def obstruction_reflectance(room: RoomModel, targets: list[tuple[int, int]]) -> NDArray:
    """Reflectance (T,) of each target face's box [-]."""
    return np.array([room.boxes[b].reflectance for b, _ in targets])


# -- the direct sun ------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class SunlitObstructions:
    """The obstruction faces the patches see through the windows, cut into cells.

    The sun lights an obstruction's face (a building across the street) and the
    face reflects that light into the room: on a clear morning with the sun
    behind the facade it can be most of the room's light.  Each cell's
    luminance ``ρ E_sun / π`` is traced per hour at its centroid
    (:func:`sun_irradiance_lux`, shadows of the room and the boxes included);
    ``weights`` turn the cells' luminance into the patches' irradiance.

    Attributes
    ----------
    points, normals : (G, 3) cell centroids and outward normals, room coordinates
    reflectance : (G,) the obstruction's reflectance
    weights : (P, G) irradiance [lux] of each patch per cd/m² of each cell
    """

    points: NDArray[np.float64]
    normals: NDArray[np.float64]
    reflectance: NDArray[np.float64]
    weights: NDArray[np.float64]

    def patch_lux(
        self, room: RoomModel, sun_room: NDArray[np.float64], edn_lux: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Irradiance of every patch (n, P) [lux] from the sunlit obstruction cells."""
        if not len(self.points):
            return np.zeros((sun_room.shape[0], self.weights.shape[0]))
        exterior = np.ones(len(self.points), dtype=bool)
        e_sun = sun_irradiance_lux(room, self.points, self.normals, sun_room, edn_lux, exterior)
        return (e_sun * (self.reflectance / np.pi)[None]) @ self.weights.T


def sunlit_obstructions(
    room: RoomModel, transfer: WindowTransfer, cell_m: float = 0.5
) -> SunlitObstructions:
    """Group the window rays that meet obstruction faces into ``cell_m`` cells of those faces."""
    hit = np.flatnonzero(transfer.obstruction >= 0)
    box, face = transfer.obstruction[hit], transfer.obstruction_face[hit]
    point, weight = transfer.obstruction_point[hit], transfer.weight[hit]
    axis = face // 2
    in_plane = np.stack([(axis + 1) % 3, (axis + 2) % 3], axis=1)
    uv = np.floor(np.take_along_axis(point, in_plane, axis=1) / cell_m).astype(np.int64)
    keys = np.stack([box, face, uv[:, 0], uv[:, 1]], axis=1)
    _, cell, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    cell = cell.reshape(-1)
    n_cells = counts.size
    total = np.bincount(cell, weight, minlength=n_cells)
    centroid = (
        np.stack(
            [np.bincount(cell, weight * point[:, c], minlength=n_cells) for c in range(3)], axis=1
        )
        / np.maximum(total, 1e-300)[:, None]
    )
    first = np.zeros(n_cells, dtype=np.int64)
    first[cell[::-1]] = np.arange(len(cell))[::-1]
    normals = np.stack([face_normal(int(f)) for f in face[first]]) if n_cells else np.zeros((0, 3))
    reflectance = np.array([room.boxes[int(b)].reflectance for b in box[first]])
    weights = np.zeros((transfer.count, n_cells))
    np.add.at(weights, (transfer.patch[hit], cell), weight)
    return SunlitObstructions(centroid, normals, reflectance.reshape(n_cells), weights)


@dataclasses.dataclass(frozen=True)
class ShadedGround:
    """The ground the room sees through its windows, cut into cells, for its shadows.

    The sky vector gives the ground one luminance, sunlit everywhere.  Near a
    building the ground seen from a window is often in a shadow (of the
    building across the street in the evening, of the room's own building):
    there the direct sun's share of the ground luminance is taken off, per hour
    and per cell, traced from the cell's centroid to the sun.

    Attributes
    ----------
    points : (G, 3) cell centroids on the ground plane, room coordinates [m]
    patch_weights : (P, G) irradiance [lux] of each patch per cd/m² of each cell
        (through the windows)
    pixel_weights : (H·W, G) sparse, each pixel's luminance per cd/m² of each
        cell seen straight through a window (glazing included)
    """

    points: NDArray[np.float64]
    patch_weights: NDArray[np.float64]
    pixel_weights: sparse.csr_matrix

    def correction_cdm2(
        self, room: RoomModel, params: PerezSkyParameters, sun_room: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Luminance (n, G) [cd/m²] to add to each cell: minus the beam's part where shaded."""
        out = np.zeros((len(params), len(self.points)))
        if not len(self.points):
            return out
        edn = params.direct_normal_lux
        up = np.zeros_like(self.points)
        up[:, 2] = 1.0
        exterior = np.ones(len(self.points), dtype=bool)
        lit = sun_irradiance_lux(room, self.points, up, sun_room, edn, exterior) > 0
        return np.where(lit, 0.0, -ground_sun_cdm2(params)[:, None])


def shaded_ground(
    room: RoomModel, transfer: WindowTransfer, rays: ViewRays, cell_rad: float = 0.08
) -> ShadedGround:
    """Group the window rays and camera rays that reach the ground into cells.

    The cells are polar around the room's centre, ``cell_rad`` wide in azimuth
    and in the logarithm of the distance (about 0.4 m at 5 m, 8 m at 100 m): far
    ground is seen at grazing angles, where a shadow's edge moves few pixels.
    """
    z_ground = -room.floor_height_m
    down_t = np.flatnonzero((transfer.obstruction < 0) & (transfer.direction[:, 2] < 0))
    d_t = room.to_room(transfer.direction[down_t])
    p_t = _ground_point(transfer.cell[down_t], d_t, z_ground)
    down_v = np.flatnonzero(rays.through & (rays.obstruction < 0) & (rays.world[:, 2] < 0))
    p_v = _ground_point(rays.point[down_v], room.to_room(rays.world[down_v]), z_ground)
    flat = np.concatenate([p_t, p_v])[:, :2] - 0.5 * room.size_m[:2]
    radius = np.maximum(np.hypot(flat[:, 0], flat[:, 1]), 1e-3)
    keys = np.floor(
        np.stack([np.log(radius), np.arctan2(flat[:, 1], flat[:, 0])], axis=1) / cell_rad
    ).astype(np.int64)
    if not len(keys):
        return ShadedGround(np.zeros((0, 3)), np.zeros((transfer.count, 0)), sparse.csr_matrix(
            (rays.shape[0] * rays.shape[2], 0)))  # fmt: skip
    _, cell = np.unique(keys, axis=0, return_inverse=True)
    cell = cell.reshape(-1)
    n_cells = int(cell.max()) + 1
    points = np.concatenate([p_t, p_v])
    count = np.bincount(cell, minlength=n_cells)
    centroid = (
        np.stack([np.bincount(cell, points[:, c], minlength=n_cells) for c in range(3)], axis=1)
        / count[:, None]
    )
    cell_t, cell_v = cell[: len(down_t)], cell[len(down_t) :]
    patch_weights = np.zeros((transfer.count, n_cells))
    np.add.at(patch_weights, (transfer.patch[down_t], cell_t), transfer.weight[down_t])
    h, k, w, _ = rays.shape
    pixel_weights = sparse.csr_matrix(
        (rays.tau[down_v] / (k * k), (rays.pixel[down_v], cell_v)), shape=(h * w, n_cells)
    )
    return ShadedGround(centroid, patch_weights, pixel_weights)


def _ground_point(
    start: NDArray[np.float64], d: NDArray[np.float64], z_ground: float
) -> NDArray[np.float64]:
    """Where rays heading down (room coordinates) meet the ground plane ``z = z_ground``."""
    t = (z_ground - start[:, 2]) / d[:, 2]
    return start + t[:, None] * d


def sun_irradiance_lux(
    room: RoomModel,
    points: NDArray[np.float64],
    normals: NDArray[np.float64],
    sun_room: NDArray[np.float64],
    edn_lux: NDArray[np.float64],
    exterior: NDArray[np.bool_] | None = None,
) -> NDArray[np.float64]:
    """Direct-sun illuminance [lux] at surface points for n suns: (n, R).

    Parameters
    ----------
    room : RoomModel
    points, normals : (R, 3)
        Surface points and their unit normals, room coordinates [m].
    sun_room : (n, 3)
        Unit vectors toward the sun, room coordinates.
    edn_lux : (n,)
        Direct-normal illuminance [lux] (0: no beam).
    exterior : (R,) bool, optional
        Points outside the room (on obstruction boxes): the beam reaches them
        unless the room or a box is in the way; inside points need the beam
        to come through a window (its transmittance applies) and no box.

    Notes
    -----
    In a convex box a ray from inside leaves through a window exactly when it
    crosses that window's rectangle ahead of its start, so each window is one
    plane test.  Shadow rays start 10⁻⁷ × the room size off the surface.
    """
    out = np.zeros((sun_room.shape[0], points.shape[0]))
    ext = np.zeros(points.shape[0], dtype=bool) if exterior is None else exterior
    occluders = _box_bounds(room, list(range(len(room.boxes))))
    room_box = [(np.zeros(3), room.size_m)]
    offset = points + 1e-7 * float(max(room.size_m.max(), 1.0)) * normals
    for k in np.flatnonzero(edn_lux > 0):
        s = sun_room[k]
        cos = normals @ s
        facing = cos > 0
        if not facing.any():
            continue
        tau = np.zeros(points.shape[0])
        for window, (surface, plane, u_lo, u_hi, z_lo, z_hi) in zip(
            room.windows, _window_rectangles(room), strict=True
        ):
            axis = 0 if surface in (0, 1) else 1
            if abs(s[axis]) < 1e-12:
                continue
            t = (plane - points[:, axis]) / s[axis]
            u = points[:, 1 - axis] + t * s[1 - axis]
            z = points[:, 2] + t * s[2]
            through = (t > 1e-9) & (u >= u_lo) & (u <= u_hi) & (z >= z_lo) & (z <= z_hi)
            tau = np.where(through & (tau == 0), window.transmittance_at(s[axis]), tau)
        tau = np.where(ext, 1.0 if s[2] >= 0 else 0.0, tau)
        lit = facing & (tau > 0)
        if occluders and lit.any():
            sel = np.flatnonzero(lit)
            lit[sel] = ~_blocked(offset[sel], s, occluders)
        if ext.any() and lit.any():
            sel = np.flatnonzero(lit & ext)
            lit[sel] = ~_blocked(offset[sel], s, room_box)
        out[k] = np.where(facing & lit, edn_lux[k] * tau * cos, 0.0)
    return out


# -- the camera's rays ---------------------------------------------------------------------


@dataclasses.dataclass
class ViewRays:
    """The panorama's sub-rays from the camera and what each meets first (R rays).

    Attributes
    ----------
    world : (R, 3) world unit directions
    shape : (H, k, W, k): rays are ordered row, row sub-ray, column, column sub-ray
    pixel : (R,) flat pixel index (row · W + column)
    face : (R,) face id of the surface hit (room surface or furniture face;
        for rays leaving through a window, the wall they leave through)
    point, normal : (R, 3) hit point and its normal (room coordinates)
    rho : (R,) reflectance at the hit (0 for rays that leave through a window)
    window : (R,) index of the window the ray leaves through, or -1
    tau : (R,) glazing transmittance of that window (0 for others)
    obstruction : (R,) outside box the ray meets through the window, or -1
    interp_index, interp_weight : (R, 4) bilinear patches and weights at the hit
    obstruction_point, obstruction_normal : (R, 3) where the obstruction rays
        meet their box, and its face normal (zeros for the other rays)
    obstruction_face : (R,) that face (``2 · axis + positive``), or -1
    """

    world: NDArray[np.float64]
    shape: tuple[int, int, int, int]
    pixel: NDArray[np.int64]
    face: NDArray[np.int64]
    point: NDArray[np.float64]
    normal: NDArray[np.float64]
    rho: NDArray[np.float64]
    window: NDArray[np.int64]
    tau: NDArray[np.float64]
    obstruction: NDArray[np.int64]
    interp_index: NDArray[np.int64]
    interp_weight: NDArray[np.float64]
    obstruction_point: NDArray[np.float64]
    obstruction_normal: NDArray[np.float64]
    obstruction_face: NDArray[np.int64]

    @property
    def through(self) -> NDArray[np.bool_]:
        """Rays that leave through a window (unobstructed inside the room)."""
        return self.window >= 0

    @property
    def sky(self) -> NDArray[np.bool_]:
        """Rays that leave through a window and meet the sky or the ground."""
        return self.through & (self.obstruction < 0)

    def pixel_mean(self, values: NDArray) -> NDArray[np.float64]:
        """Average ray values (..., R) over each pixel's rays -> (..., H, W)."""
        h, s, w, _ = self.shape
        return values.reshape(values.shape[:-1] + (h, s, w, s)).mean(axis=(-3, -1))

    def scatter(self, values: NDArray, rays: NDArray[np.int64]) -> NDArray[np.float32]:
        """Pixel means (n, H·W) of per-ray values (n, R') given for the rays ``rays``."""
        h, s, w, _ = self.shape
        pixel = self.pixel[rays]
        out = np.zeros((values.shape[0], h * w), dtype=np.float32)
        for k in range(values.shape[0]):
            out[k] = np.bincount(pixel, weights=values[k], minlength=h * w)
        return out / np.float32(s * s)

    def interpolation_matrix(self, count: int) -> sparse.csr_matrix:
        """(H·W, P) sparse: pixel mean of the bilinear patch reading of the surface rays."""
        h, s, w, _ = self.shape
        surface = np.flatnonzero(self.window < 0)
        rows = np.repeat(self.pixel[surface], 4)
        cols = self.interp_index[surface].ravel()
        vals = self.interp_weight[surface].ravel() / (s * s)
        return sparse.csr_matrix((vals, (rows, cols)), shape=(h * w, count))


def _ray_directions(width: int, height: int, supersample: int) -> NDArray[np.float64]:
    """World directions (H·k, W·k, 3) of equal solid angle within each pixel."""
    s = supersample
    su = (np.arange(s) + 0.5) / s
    col = (np.arange(width)[:, None] + su[None]).ravel() / width
    az = np.radians(col * 360.0)
    edges = np.sin(np.radians(90.0 - np.arange(height + 1) * 180.0 / height))
    sin_el = (edges[:-1, None] + (edges[1:] - edges[:-1])[:, None] * su[None]).ravel()
    cos_el = np.sqrt(np.clip(1 - sin_el**2, 0, 1))
    return np.stack(
        [
            cos_el[:, None] * np.sin(az)[None],
            cos_el[:, None] * np.cos(az)[None],
            np.repeat(sin_el[:, None], az.size, axis=1),
        ],
        axis=-1,
    )


def _room_exit(size: NDArray, origin: NDArray, direction: NDArray) -> tuple[NDArray, NDArray]:
    """Face id and point where rays from inside the room box leave it."""
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.where(direction > 0, size, 0.0)
        t_axis = np.where(direction != 0, (bound - origin) / direction, np.inf)
    t_axis = np.where(t_axis < 0, np.inf, t_axis)
    axis = np.argmin(t_axis, axis=-1)
    t = np.take_along_axis(t_axis, axis[..., None], axis=-1)
    positive = np.take_along_axis(direction, axis[..., None], axis=-1)[..., 0] > 0
    return 2 * axis + positive.astype(np.int64), origin + t * direction


def _furniture_hits(
    room: RoomModel, faces: list[Face], camera: NDArray, d: NDArray, t_room: NDArray
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Face id (or -1) and distance of the nearest furniture face each ray meets first."""
    face_of = {(f.box, f.axis, f.normal_sign): i for i, f in enumerate(faces) if f.box >= 0}
    best_t = np.array(t_room, dtype=np.float64)
    best_face = np.full(d.shape[0], -1, dtype=np.int64)
    inv = 1.0 / _safe(d)
    for k in interior_boxes(room)[0]:
        t_in, t_out, axis = _slab(camera, inv, room.boxes[k].lo_m, room.boxes[k].hi_m)
        take = (t_in <= t_out) & (t_in > 1e-9) & (t_in < best_t)
        sign = -np.sign(d[np.arange(d.shape[0]), axis])
        pairs = zip(axis[take], sign[take], strict=True)
        ids = np.array([face_of.get((k, int(a), float(g)), -1) for a, g in pairs], dtype=np.int64)
        best_face[take] = ids
        best_t = np.where(take, t_in, best_t)
    return best_face, best_t


def _interpolation(
    patches: Patches, face: NDArray, point: NDArray
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Bilinear patch indices (R, 4) and weights (R, 4) for hit points."""
    index = np.zeros((face.size, 4), dtype=np.int64)
    weight = np.zeros((face.size, 4))
    for f, surf in enumerate(patches.faces):
        sel = np.flatnonzero(face == f)
        if sel.size == 0:
            continue
        first, nu, nv, du, dv = patches.grid[f]
        ua, va = surf.uv
        fu = np.clip((point[sel, ua] - surf.u_range_m[0]) / du - 0.5, 0, nu - 1)
        fv = np.clip((point[sel, va] - surf.v_range_m[0]) / dv - 0.5, 0, nv - 1)
        iu0 = np.minimum(np.floor(fu).astype(np.int64), max(nu - 2, 0))
        iv0 = np.minimum(np.floor(fv).astype(np.int64), max(nv - 2, 0))
        au, av = fu - iu0, fv - iv0
        iu1, iv1 = np.minimum(iu0 + 1, nu - 1), np.minimum(iv0 + 1, nv - 1)
        corners = (
            (iu0, iv0, (1 - au) * (1 - av)),
            (iu1, iv0, au * (1 - av)),
            (iu0, iv1, (1 - au) * av),
            (iu1, iv1, au * av),
        )
        for k, (iu, iv, wk) in enumerate(corners):
            patch = first + iv * nu + iu
            index[sel, k] = patch
            weight[sel, k] = np.where(patches.opening[patch], 0.0, wk)
    total = weight.sum(axis=1, keepdims=True)
    weight = np.where(total > 0, weight / np.maximum(total, 1e-12), 0.0)
    return index, weight


def view_rays(
    room: RoomModel, patches: Patches, camera_m: ArrayLike, width: int, supersample: int
) -> ViewRays:
    """Trace the panorama's ``supersample²`` rays per pixel from the camera once.

    Parameters
    ----------
    room : RoomModel
    patches : Patches
        The room's patch grid (for the faces and the bilinear reading).
    camera_m : (3,)
        Camera position, room coordinates [m], inside the room and no box.
    width : int
        Panorama width [px]; height = width / 2.
    supersample : int
        Rays per pixel along each axis.
    """
    camera = np.asarray(camera_m, dtype=np.float64)
    h, w, s = width // 2, width, supersample
    world = _ray_directions(w, h, s)  # (h*s, w*s, 3)
    room_dirs = room.to_room(world).reshape(-1, 3)
    face, point = _room_exit(room.size_m, np.broadcast_to(camera, room_dirs.shape), room_dirs)
    window = window_at(room, face, point)
    t_room = np.linalg.norm(point - camera, axis=1)
    box_face, box_t = _furniture_hits(room, patches.faces, camera, room_dirs, t_room)
    inner = box_face >= 0
    face = np.where(inner, box_face, face)
    point = np.where(inner[:, None], camera + box_t[:, None] * room_dirs, point)
    window = np.where(inner, -1, window)
    normals = np.array([f.normal for f in patches.faces])[face]
    rho = np.array([f.reflectance for f in patches.faces])[face]
    start = np.where((window >= 0)[:, None], point, camera)
    obstruction, obstruction_face = _outside_obstruction(
        room, start, room_dirs, interior_boxes(room)[1]
    )
    obstruction = np.where(window >= 0, obstruction, -1)
    obstruction_face = np.where(window >= 0, obstruction_face, -1)
    rows = np.arange(h * s)[:, None] // s
    cols = np.arange(w * s)[None, :] // s
    index, weight = _interpolation(patches, face, point)
    obst_point, obst_normal = _obstruction_points(room, camera, room_dirs, obstruction)
    return ViewRays(
        world=world.reshape(-1, 3),
        shape=(h, s, w, s),
        pixel=(rows * w + cols).ravel(),
        face=face,
        point=point,
        normal=normals,
        rho=rho,
        window=window,
        tau=_view_transmittance(room, window, room_dirs),
        obstruction=obstruction,
        interp_index=index,
        interp_weight=weight,
        obstruction_point=obst_point,
        obstruction_normal=obst_normal,
        obstruction_face=obstruction_face,
    )


def _view_transmittance(
    room: RoomModel, window: NDArray[np.int64], room_dirs: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Glazing transmittance (R,) of each ray through a window (0 for the others)."""
    tau = np.zeros(len(window))
    for k, win in enumerate(room.windows):
        sel = np.flatnonzero(window == k)
        if sel.size:
            tau[sel] = win.transmittance_at(room_dirs[sel, win.normal_axis])
    return tau


def _obstruction_points(
    room: RoomModel, origin: NDArray, d: NDArray, obstruction: NDArray[np.int64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Hit points and normals (R, 3) on the obstruction each ray meets (zeros elsewhere).

    ``origin`` is one start point (3,) for every ray or one per ray (R, 3).
    """
    points = np.zeros(d.shape)
    normals = np.zeros(d.shape)
    inv = 1.0 / _safe(d)
    for k in np.unique(obstruction[obstruction >= 0]):
        sel = np.flatnonzero(obstruction == k)
        start = origin if origin.ndim == 1 else origin[sel]
        t_in, _, axis = _slab(start, inv[sel], room.boxes[k].lo_m, room.boxes[k].hi_m)
        points[sel] = start + t_in[:, None] * d[sel]
        normals[sel, axis] = -np.sign(d[sel, axis])
    return points, normals


def patch_sun_lux(
    room: RoomModel, patches: Patches, sun_room: NDArray[np.float64], edn_lux: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Direct-sun illuminance of each patch (n, P) [lux]: the mean over its sub-samples."""
    pts = patches.samples.reshape(-1, 3)
    normals = np.repeat(patches.normal, patches.samples.shape[1], axis=0)
    e_sun = sun_irradiance_lux(room, pts, normals, sun_room, edn_lux)
    return e_sun.reshape(len(sun_room), len(patches), -1).mean(axis=2)


def view_sun_cdm2(
    room: RoomModel, rays: ViewRays, sun_room: NDArray[np.float64], edn_lux: NDArray[np.float64]
) -> NDArray[np.float32]:
    """The sharp direct sun the camera sees, pixel means (n, H·W) [cd/m²].

    Sunlit room and furniture surfaces (``ρ E_sun / π``, ray by ray) and sunlit
    obstruction faces seen through a window (times its transmittance); the sun
    disc is not included.
    """
    opaque = np.flatnonzero(~rays.through)
    e_sun = sun_irradiance_lux(room, rays.point[opaque], rays.normal[opaque], sun_room, edn_lux)
    out = rays.scatter((rays.rho[opaque][None] * e_sun / np.pi).astype(np.float32), opaque)
    idx = np.flatnonzero(rays.obstruction >= 0)
    if idx.size:
        e_sun = sun_irradiance_lux(
            room,
            rays.obstruction_point[idx],
            rays.obstruction_normal[idx],
            sun_room,
            edn_lux,
            exterior=np.ones(idx.size, dtype=bool),
        )
        rho = np.array([b.reflectance for b in room.boxes])[rays.obstruction[idx]]
        lum = e_sun * (rho * rays.tau[idx])[None] / np.pi
        out += rays.scatter(lum.astype(np.float32), idx)
    return out


def check_camera(room: RoomModel, camera: NDArray[np.float64], width: int) -> None:
    """Refuse a camera outside the room or inside a box, and a bad panorama width."""
    if not room.contains(camera, margin_m=1e-3):
        raise ValueError(f"camera position {tuple(camera)} m is not inside the room")
    box = room.box_containing(camera)
    if box is not None:
        raise ValueError(f"camera position {tuple(camera)} m is inside the box {box.name!r}")
    if width < 4 or width % 2:
        raise ValueError(f"panorama width must be even and >= 4, got {width}")
