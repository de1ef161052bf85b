"""A crude room model written by hand: a box room, window openings and boxes.

The sun-patch renderer (:mod:`ndfield.model.inputs.sunpatch`) traces this model; it can
also be written out as a Radiance scene (:func:`room_to_radiance`) and, for those
who have a real Radiance model, :class:`RadianceScene` names ``.rad`` files that
are rendered through the Radiance binaries shipped by ``pyradiance``.

Room coordinates
----------------
Right-handed, metres, origin at the floor corner where the back wall meets the
left wall:

* ``+y`` points out of the **front** wall (the room's depth axis, from the back
  wall at ``y = 0`` to the front wall at ``y = depth``); ``front_azimuth_deg``
  is the azimuth of this axis, i.e. of the front wall's outward normal
  [degrees east of north]: 180 means the front wall faces south.
* ``+x`` points to the right of someone inside the room who faces the front
  wall (azimuth ``front_azimuth_deg + 90``); the left wall is at ``x = 0``, the
  right wall at ``x = width``.
* ``+z`` points up; the floor is at ``z = 0``, the ceiling at ``z = height``.
  The outside ground is the plane ``z = -floor_height`` (a room on an upper
  storey has ``floor_height > 0``).

World coordinates (used for Radiance scenes) are X east, Y north, Z up, with the
same origin: ``world = R @ room`` with ``R`` a rotation about Z.

A window is a rectangle in one of the four walls, placed as seen from inside the
room facing that wall: ``offset`` from the wall's left edge and ``sill`` above
the floor.  Walls have no thickness; glazing has one visible transmittance at
normal incidence, the same at every angle unless the window names its uncoated
panes (``panes``; :mod:`~ndfield.model.inputs.glazing`).

Public objects
--------------
:class:`RoomModel`, :class:`Window`, :class:`Box`, :class:`RadianceScene`,
:class:`RoomModelError`, :data:`WALLS`, :func:`room_to_radiance`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ndfield.model.inputs.glazing import (
    MAX_PANES,
    glazing_transmittance,
    pane_transmittance,
    radiance_glass_transmissivity,
)

__all__ = [
    "WALLS",
    "Box",
    "RadianceScene",
    "RoomModel",
    "RoomModelError",
    "Window",
    "room_to_radiance",
]

#: Wall names, in the order of their surface ids (left x=0, right x=width,
#: back y=0, front y=depth).
WALLS: tuple[str, ...] = ("left", "right", "back", "front")
#: Gap between the panes of a multi-pane window in Radiance scenes [m] (outwards).
PANE_SPACING_M = 0.012


class RoomModelError(ValueError):
    """A room description that cannot be built (the message names the key)."""


@dataclass(frozen=True)
class Window:
    """A rectangular opening in a wall.

    Parameters
    ----------
    wall : {"front", "back", "left", "right"}
        Wall that holds the window.
    offset_m : float
        Distance of the window's left edge from the wall's left edge, seen from
        inside the room facing the wall [m].
    sill_m : float
        Height of the window's bottom edge above the floor [m].
    width_m, height_m : float
        Size of the opening [m].
    transmittance : float
        Visible transmittance of the glazing at normal incidence, 0 to 1
        (1 = open opening) [-].
    name : str
        Label used in messages.
    panes : int
        Uncoated glass panes, whose Fresnel reflection lowers the transmittance
        at grazing angles (:func:`~ndfield.model.inputs.glazing.glazing_transmittance`);
        0 (the default) keeps it the same at every angle.
    """

    wall: str
    offset_m: float
    sill_m: float
    width_m: float
    height_m: float
    transmittance: float = 1.0
    name: str = ""
    panes: int = 0

    @property
    def normal_axis(self) -> int:
        """Room axis of the window's normal: 0 (x) for the left/right walls, 1 (y) otherwise."""
        return 0 if self.wall in ("left", "right") else 1

    def transmittance_at(self, cos_incidence: ArrayLike) -> NDArray[np.float64]:
        """Transmittance [-] of rays at these cosines to the window's normal."""
        return glazing_transmittance(self.transmittance, cos_incidence, self.panes)


@dataclass(frozen=True)
class Box:
    """An opaque axis-aligned box (furniture inside, an obstruction outside).

    Parameters
    ----------
    origin_m : tuple of 3 float
        Corner with the smallest x, y, z in room coordinates [m].
    size_m : tuple of 3 float
        Extent along x, y, z [m], each > 0.
    reflectance : float
        Diffuse reflectance of all its faces, 0 to 1 [-].
    name : str
        Label used in messages.
    """

    origin_m: tuple[float, float, float]
    size_m: tuple[float, float, float]
    reflectance: float = 0.3
    name: str = ""

    @property
    def lo_m(self) -> NDArray[np.float64]:
        """Smallest corner [m]."""
        return np.asarray(self.origin_m, dtype=np.float64)

    @property
    def hi_m(self) -> NDArray[np.float64]:
        """Largest corner [m]."""
        return self.lo_m + np.asarray(self.size_m, dtype=np.float64)


@dataclass(frozen=True)
class RoomModel:
    """A box room with windows, boxes and diffuse reflectances.

    Parameters
    ----------
    width_m : float
        Extent along x, the front wall's length [m].
    depth_m : float
        Extent along y, from the back wall to the front wall [m].
    height_m : float
        Floor to ceiling [m].
    front_azimuth_deg : float
        Azimuth of the front wall's outward normal (the +y axis) [degrees east
        of north].
    windows : tuple of Window
        Openings in the walls (they may not overlap).
    boxes : tuple of Box
        Opaque boxes inside or outside the room.
    walls_reflectance, ceiling_reflectance, floor_reflectance : float
        Diffuse reflectances of the room's surfaces, 0 to 1 [-].
    ground_reflectance : float
        Diffuse reflectance of the outside ground, 0 to 1 [-].
    floor_height_m : float
        Height of the floor above the outside ground [m], >= 0.

    Raises
    ------
    RoomModelError
        On negative or zero sizes, windows that leave their wall or overlap,
        or reflectances / transmittances outside [0, 1].
    """

    width_m: float
    depth_m: float
    height_m: float
    front_azimuth_deg: float = 180.0
    windows: tuple[Window, ...] = ()
    boxes: tuple[Box, ...] = ()
    walls_reflectance: float = 0.5
    ceiling_reflectance: float = 0.8
    floor_reflectance: float = 0.2
    ground_reflectance: float = 0.2
    floor_height_m: float = 0.0
    source: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "windows", tuple(self.windows))
        object.__setattr__(self, "boxes", tuple(self.boxes))
        _validate(self)

    # -- geometry --------------------------------------------------------------
    @property
    def size_m(self) -> NDArray[np.float64]:
        """(width, depth, height) [m]."""
        return np.array([self.width_m, self.depth_m, self.height_m], dtype=np.float64)

    @property
    def rotation(self) -> NDArray[np.float64]:
        """3x3 matrix taking room-coordinate vectors to world (X east, Y north, Z up)."""
        a = math.radians(self.front_azimuth_deg)
        x_axis = [math.cos(a), -math.sin(a), 0.0]  # azimuth a + 90 deg
        y_axis = [math.sin(a), math.cos(a), 0.0]  # azimuth a
        return np.array([x_axis, y_axis, [0.0, 0.0, 1.0]], dtype=np.float64).T

    def to_world(self, xyz_m: ArrayLike) -> NDArray[np.float64]:
        """Room coordinates (..., 3) [m] -> world coordinates (..., 3) [m]."""
        return np.asarray(xyz_m, dtype=np.float64) @ self.rotation.T

    def to_room(self, xyz_m: ArrayLike) -> NDArray[np.float64]:
        """World coordinates (..., 3) [m] -> room coordinates (..., 3) [m]."""
        return np.asarray(xyz_m, dtype=np.float64) @ self.rotation

    def window_rectangle(self, window: Window) -> tuple[int, float, float, float, float, float]:
        """Where a window lies in room coordinates.

        Returns
        -------
        tuple
            ``(surface_id, plane_m, u_lo_m, u_hi_m, z_lo_m, z_hi_m)``: ``surface_id``
            is the wall's index in :data:`WALLS`; the left/right walls are the
            planes ``x = plane_m`` with ``u = y``, the back/front walls the planes
            ``y = plane_m`` with ``u = x``; the opening spans ``u_lo_m..u_hi_m``
            and ``z_lo_m..z_hi_m`` [m].
        """
        w, d = self.width_m, self.depth_m
        s, ww = window.offset_m, window.width_m
        surface = WALLS.index(window.wall)
        if window.wall == "front":
            plane, u_lo = d, s
        elif window.wall == "back":
            plane, u_lo = 0.0, w - s - ww
        elif window.wall == "left":
            plane, u_lo = 0.0, s
        else:  # right
            plane, u_lo = w, d - s - ww
        return (
            surface,
            plane,
            u_lo,
            u_lo + ww,
            window.sill_m,
            window.sill_m + window.height_m,
        )

    def contains(self, xyz_m: ArrayLike, margin_m: float = 0.0) -> bool:
        """Whether a point [m] (room coordinates) lies inside the room."""
        p = np.asarray(xyz_m, dtype=np.float64)
        return bool(np.all(p > margin_m) and np.all(p < self.size_m - margin_m))

    def box_containing(self, xyz_m: ArrayLike) -> Box | None:
        """The first box that contains a point [m], or None."""
        p = np.asarray(xyz_m, dtype=np.float64)
        for box in self.boxes:
            if np.all(p >= box.lo_m) and np.all(p <= box.hi_m):
                return box
        return None

    # -- parsing ---------------------------------------------------------------
    @classmethod
    def from_dict(
        cls,
        d: Mapping[str, Any],
        *,
        ground_reflectance: float | None = None,
        source: str = "",
    ) -> RoomModel:
        """Build a room from the ``[room]`` table of a site file.

        Parameters
        ----------
        d : mapping
            The parsed table (keys documented in ``docs/room-model.md``).
        ground_reflectance : float, optional
            Used when ``d`` has no ``reflectance.ground`` (e.g. the site's own
            ground reflectance) [-].
        source : str
            File name put in front of error messages.

        Raises
        ------
        RoomModelError
            Naming the key and the problem.
        """
        where = f"{source}: [room]" if source else "[room]"
        _check_keys(d, _ROOM_KEYS, where)
        for key in ("width", "depth", "height"):
            if key not in d:
                raise RoomModelError(f"{where}: missing key '{key}' [m]")
        refl = d.get("reflectance", {})
        if not isinstance(refl, Mapping):
            raise RoomModelError(f"{where}.reflectance: expected a table, got {refl!r}")
        _check_keys(refl, {"walls", "ceiling", "floor", "ground"}, f"{where}.reflectance")
        ground_default = 0.2 if ground_reflectance is None else ground_reflectance
        windows = [
            _window_from_dict(wd, f"{where}.windows[{i}]", f"windows[{i}]")
            for i, wd in enumerate(_table_list(d.get("windows", []), f"{where}.windows"))
        ]
        boxes = [
            _box_from_dict(bd, f"{where}.boxes[{i}]", f"boxes[{i}]")
            for i, bd in enumerate(_table_list(d.get("boxes", []), f"{where}.boxes"))
        ]
        return cls(
            width_m=_number(d["width"], f"{where}.width"),
            depth_m=_number(d["depth"], f"{where}.depth"),
            height_m=_number(d["height"], f"{where}.height"),
            front_azimuth_deg=_number(d.get("front_azimuth", 180.0), f"{where}.front_azimuth"),
            windows=tuple(windows),
            boxes=tuple(boxes),
            walls_reflectance=_number(refl.get("walls", 0.5), f"{where}.reflectance.walls"),
            ceiling_reflectance=_number(refl.get("ceiling", 0.8), f"{where}.reflectance.ceiling"),
            floor_reflectance=_number(refl.get("floor", 0.2), f"{where}.reflectance.floor"),
            ground_reflectance=_number(
                refl.get("ground", ground_default), f"{where}.reflectance.ground"
            ),
            floor_height_m=_number(d.get("floor_height", 0.0), f"{where}.floor_height"),
            source=where,
        )


_ROOM_KEYS = {
    "width",
    "depth",
    "height",
    "front_azimuth",
    "floor_height",
    "reflectance",
    "windows",
    "boxes",
}
_WINDOW_KEYS = {"wall", "offset", "sill", "width", "height", "transmittance", "panes", "name"}


def _window_from_dict(wd: Mapping[str, Any], at: str, default_name: str) -> Window:
    """One ``[[room.windows]]`` table; ``at`` names it in error messages."""
    _check_keys(wd, _WINDOW_KEYS, at)
    for key in ("wall", "offset", "sill", "width", "height"):
        if key not in wd:
            raise RoomModelError(f"{at}: missing key '{key}'")
    return Window(
        wall=str(wd["wall"]),
        offset_m=_number(wd["offset"], f"{at}.offset"),
        sill_m=_number(wd["sill"], f"{at}.sill"),
        width_m=_number(wd["width"], f"{at}.width"),
        height_m=_number(wd["height"], f"{at}.height"),
        transmittance=_number(wd.get("transmittance", 1.0), f"{at}.transmittance"),
        panes=_panes(wd.get("panes", 0), f"{at}.panes"),
        name=str(wd.get("name", default_name)),
    )


def _box_from_dict(bd: Mapping[str, Any], at: str, default_name: str) -> Box:
    """One ``[[room.boxes]]`` table; ``at`` names it in error messages."""
    _check_keys(bd, {"origin", "size", "reflectance", "name"}, at)
    for key in ("origin", "size"):
        if key not in bd:
            raise RoomModelError(f"{at}: missing key '{key}' (3 numbers [m])")
    return Box(
        origin_m=_triple(bd["origin"], f"{at}.origin"),
        size_m=_triple(bd["size"], f"{at}.size"),
        reflectance=_number(bd.get("reflectance", 0.3), f"{at}.reflectance"),
        name=str(bd.get("name", default_name)),
    )


@dataclass(frozen=True)
class RadianceScene:
    """A Radiance model of the room, for those who have one.

    Parameters
    ----------
    files : tuple of Path
        ``.rad`` files with materials and geometry, in world coordinates
        (X east, Y north, Z up, metres), **without** any sky or sun: the sun is
        added per hour.  Glazing should be a material that passes shadow rays
        (``glass``, or ``trans`` with full specular transmission).
    """

    files: tuple[Path, ...]

    def __post_init__(self) -> None:
        files = tuple(Path(f) for f in self.files)
        if not files:
            raise RoomModelError("RadianceScene: no .rad files given")
        for f in files:
            if not f.is_file():
                raise RoomModelError(f"RadianceScene: {f}: no such file")
        object.__setattr__(self, "files", files)

    @classmethod
    def from_room(cls, room: RoomModel, path: str | Path) -> RadianceScene:
        """Write ``room`` as a Radiance scene to ``path`` and name it."""
        from ndfield.io import atomic_path

        with atomic_path(path) as tmp:
            Path(tmp).write_text(room_to_radiance(room))
        return cls((Path(path),))


# -- Radiance export ----------------------------------------------------------------


class _SceneText:
    """Radiance scene text being built: materials (each written once) and polygons."""

    def __init__(self, room: RoomModel) -> None:
        self.room = room
        self.materials: dict[str, str] = {}
        self.polygons: list[str] = []

    def material(self, kind: str, value: float) -> str:
        """Name of a ``refl`` (plastic), ``glaze`` (trans) or ``glass`` material of ``value``."""
        name = f"{kind}_{value:.6g}".replace(".", "p")
        if name not in self.materials:
            if kind == "glaze":
                self.materials[name] = (
                    f"void trans {name}\n0\n0\n7 {value:.6g} {value:.6g} {value:.6g} 0 0 1 1"
                )
            elif kind == "glass":
                t = radiance_glass_transmissivity(value)
                self.materials[name] = f"void glass {name}\n0\n0\n3 {t:.6f} {t:.6f} {t:.6f}"
            else:
                self.materials[name] = (
                    f"void plastic {name}\n0\n0\n5 {value:.6g} {value:.6g} {value:.6g} 0 0"
                )
        return name

    def polygon(self, mat: str, name: str, corners_room_m: NDArray[np.float64]) -> None:
        """A polygon of room-frame corners [m], written in world coordinates."""
        world = self.room.to_world(corners_room_m)
        coords = "\n".join(f"  {x:.9g} {y:.9g} {z:.9g}" for x, y, z in world)
        self.polygons.append(f"{mat} polygon {name}\n0\n0\n{3 * len(world)}\n{coords}")

    def surface_materials(self, win: Window | None, wall: str) -> list[str]:
        """Materials of one wall cell: the wall, a constant-transmittance glazing, or its panes."""
        if win is None:
            return [wall]
        if win.panes == 0:
            return [self.material("glaze", win.transmittance)]
        # Radiance's glass sums the interreflections within a pane; between panes it traces them
        t_pane = pane_transmittance(win.transmittance, win.panes)
        return [self.material("glass", t_pane)] * win.panes

    def text(self) -> str:
        lines = ["# ndfield crude room model, world coordinates: X east, Y north, Z up [m]"]
        return "\n\n".join(lines + list(self.materials.values()) + self.polygons) + "\n"


def room_to_radiance(room: RoomModel) -> str:
    """The room as a Radiance scene description in world coordinates.

    Walls, ceiling, floor and boxes are ``plastic`` (grey, no specularity, so
    purely Lambertian), the ground is a large ``plastic`` polygon at
    ``z = -floor_height`` (200 m around the room; 1 mm lower for a ground-floor
    room, so it is never coplanar with the floor), open windows (transmittance
    1) are holes, glazed ones ``trans`` polygons with full specular
    transmission (``trans`` grey, spec 0, rough 0, trans 1, tspec 1: a pure
    specular transmitter of the window's transmittance at every angle, which
    also passes shadow rays), matching the constant transmittance of the
    ndfield tracer.  No sky and no sun: they are added per hour.

    Returns
    -------
    str
        Radiance scene text.
    """
    scene = _SceneText(room)
    _radiance_walls(scene)
    w, d, h = room.width_m, room.depth_m, room.height_m
    scene.polygon(
        scene.material("refl", room.floor_reflectance),
        "floor",
        np.array([[0, 0, 0], [w, 0, 0], [w, d, 0], [0, d, 0]], dtype=np.float64),
    )
    scene.polygon(
        scene.material("refl", room.ceiling_reflectance),
        "ceiling",
        np.array([[0, 0, h], [w, 0, h], [w, d, h], [0, d, h]], dtype=np.float64),
    )
    # 1 mm below the floor's plane for a ground-floor room, so that the floor, not the
    # ground, is what rays from inside hit (coplanar polygons would alias)
    g, zg = 200.0, -room.floor_height_m - (1e-3 if room.floor_height_m < 1e-3 else 0.0)
    scene.polygon(
        scene.material("refl", room.ground_reflectance),
        "ground",
        np.array([[-g, -g, zg], [g, -g, zg], [g, g, zg], [-g, g, zg]], dtype=np.float64),
    )
    for k, box in enumerate(room.boxes):
        _radiance_box(scene, f"box{k}", box)
    return scene.text()


def _radiance_walls(scene: _SceneText) -> None:
    """The four walls, cut into cells at the window edges: wall, glazing or hole."""
    room = scene.room
    # Each wall as (surface id, fixed axis, plane, u axis): u runs along the wall.
    wall_specs = [(0, 0, 0.0, 1), (1, 0, room.width_m, 1), (2, 1, 0.0, 0), (3, 1, room.depth_m, 0)]
    mat_wall = scene.material("refl", room.walls_reflectance)
    for surface, axis, plane, u_axis in wall_specs:
        rects = [room.window_rectangle(win) + (win,) for win in room.windows]
        rects = [r for r in rects if r[0] == surface]
        u_breaks = sorted(
            {0.0, room.size_m[u_axis], *[r[2] for r in rects], *[r[3] for r in rects]}
        )
        z_breaks = sorted({0.0, room.height_m, *[r[4] for r in rects], *[r[5] for r in rects]})
        for i, j in itertools.product(range(len(u_breaks) - 1), range(len(z_breaks) - 1)):
            u0, u1 = u_breaks[i], u_breaks[i + 1]
            z0, z1 = z_breaks[j], z_breaks[j + 1]
            if u1 - u0 < 1e-9 or z1 - z0 < 1e-9:
                continue
            uc, zc = 0.5 * (u0 + u1), 0.5 * (z0 + z1)
            inside = [r for r in rects if r[2] <= uc <= r[3] and r[4] <= zc <= r[5]]
            win = inside[0][6] if inside else None
            if win is not None and win.transmittance >= 1.0:
                continue  # open hole
            corners = np.zeros((4, 3))
            corners[:, u_axis] = [u0, u1, u1, u0]
            corners[:, 2] = [z0, z0, z1, z1]
            outward = 1.0 if plane > 0 else -1.0
            for pane, mat in enumerate(scene.surface_materials(win, mat_wall)):
                corners[:, axis] = plane + outward * PANE_SPACING_M * pane
                suffix = f"_pane{pane}" if pane else ""
                scene.polygon(mat, f"{WALLS[surface]}_{i}_{j}{suffix}", corners)


def _radiance_box(scene: _SceneText, name: str, box: Box) -> None:
    """The six faces of an axis-aligned box."""
    mat = scene.material("refl", box.reflectance)
    lo, hi = box.lo_m, box.hi_m
    for axis in range(3):
        for side, value in ((0, lo[axis]), (1, hi[axis])):
            a1, a2 = [a for a in range(3) if a != axis]
            corners = np.zeros((4, 3))
            corners[:, axis] = value
            corners[:, a1] = [lo[a1], hi[a1], hi[a1], lo[a1]]
            corners[:, a2] = [lo[a2], lo[a2], hi[a2], hi[a2]]
            scene.polygon(mat, f"{name}_{axis}{side}", corners)


# -- validation -----------------------------------------------------------------------


def _validate(room: RoomModel) -> None:
    where = room.source or "room"
    for name, value in (
        ("width", room.width_m),
        ("depth", room.depth_m),
        ("height", room.height_m),
    ):
        if not (math.isfinite(value) and value > 0):
            raise RoomModelError(f"{where}: {name} must be a positive length [m], got {value}")
    if not math.isfinite(room.front_azimuth_deg):
        raise RoomModelError(f"{where}: front_azimuth must be finite [deg]")
    if not (math.isfinite(room.floor_height_m) and room.floor_height_m >= 0):
        raise RoomModelError(
            f"{where}: floor_height must be >= 0 [m] (floor above the ground), "
            f"got {room.floor_height_m}"
        )
    for name, value in (
        ("walls", room.walls_reflectance),
        ("ceiling", room.ceiling_reflectance),
        ("floor", room.floor_reflectance),
        ("ground", room.ground_reflectance),
    ):
        _unit_interval(value, f"{where}.reflectance.{name}")
    rects = []
    for i, win in enumerate(room.windows):
        at = f"{where}.windows[{i}]" + (f" ({win.name})" if win.name else "")
        if win.wall not in WALLS:
            raise RoomModelError(f"{at}: wall must be one of {', '.join(WALLS)}, got {win.wall!r}")
        for name, value in (("width", win.width_m), ("height", win.height_m)):
            if not (math.isfinite(value) and value > 0):
                raise RoomModelError(f"{at}: {name} must be a positive length [m], got {value}")
        for name, value in (("offset", win.offset_m), ("sill", win.sill_m)):
            if not (math.isfinite(value) and value >= 0):
                raise RoomModelError(f"{at}: {name} must be >= 0 [m], got {value}")
        _unit_interval(win.transmittance, f"{at}.transmittance")
        if win.panes not in range(MAX_PANES + 1):
            raise RoomModelError(f"{at}: panes must be 0 to {MAX_PANES}, got {win.panes!r}")
        wall_len = room.width_m if win.wall in ("front", "back") else room.depth_m
        tol = 1e-9
        if win.offset_m + win.width_m > wall_len + tol:
            raise RoomModelError(
                f"{at}: window outside its wall: offset {win.offset_m} + width "
                f"{win.width_m} = {win.offset_m + win.width_m:g} m > the {win.wall} wall's "
                f"length {wall_len:g} m"
            )
        if win.sill_m + win.height_m > room.height_m + tol:
            raise RoomModelError(
                f"{at}: window outside its wall: sill {win.sill_m} + height "
                f"{win.height_m} = {win.sill_m + win.height_m:g} m > room height "
                f"{room.height_m:g} m"
            )
        rect = room.window_rectangle(win)
        for j, other in rects:
            if (
                other[0] == rect[0]
                and min(rect[3], other[3]) - max(rect[2], other[2]) > tol
                and min(rect[5], other[5]) - max(rect[4], other[4]) > tol
            ):
                raise RoomModelError(f"{at}: overlaps windows[{j}] on the {win.wall} wall")
        rects.append((i, rect))
    for i, box in enumerate(room.boxes):
        at = f"{where}.boxes[{i}]" + (f" ({box.name})" if box.name else "")
        if len(box.origin_m) != 3 or len(box.size_m) != 3:
            raise RoomModelError(f"{at}: origin and size need 3 numbers each [m]")
        if not all(math.isfinite(v) for v in box.origin_m):
            raise RoomModelError(f"{at}: origin must be finite [m], got {box.origin_m}")
        if not all(math.isfinite(v) and v > 0 for v in box.size_m):
            raise RoomModelError(f"{at}: size must be 3 positive lengths [m], got {box.size_m}")
        _unit_interval(box.reflectance, f"{at}.reflectance")


def _unit_interval(value: float, at: str) -> None:
    if not (math.isfinite(value) and 0.0 <= value <= 1.0):
        raise RoomModelError(f"{at}: must lie in [0, 1], got {value}")


def _check_keys(d: Mapping[str, Any], allowed: set[str], where: str) -> None:
    if not isinstance(d, Mapping):
        raise RoomModelError(f"{where}: expected a table, got {d!r}")
    unknown = sorted(set(d) - allowed)
    if unknown:
        raise RoomModelError(
            f"{where}: unknown key(s) {', '.join(unknown)} (allowed: {', '.join(sorted(allowed))})"
        )


def _number(value: Any, at: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise RoomModelError(f"{at}: expected a number, got {value!r}")
    return float(value)


def _panes(value: Any, at: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_PANES:
        raise RoomModelError(
            f"{at}: expected a whole number of glass panes 0 to {MAX_PANES} "
            f"(0 = the same transmittance at every angle), got {value!r}"
        )
    return value


def _triple(value: Any, at: str) -> tuple[float, float, float]:
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != 3:
        raise RoomModelError(f"{at}: expected 3 numbers [m], got {value!r}")
    x, y, z = (_number(v, f"{at}[{k}]") for k, v in enumerate(value))
    return (x, y, z)


def _table_list(value: Any, at: str) -> list[Mapping[str, Any]]:
    if not isinstance(value, Sequence) or isinstance(value, str):
        raise RoomModelError(f"{at}: expected an array of tables ([[...]]), got {value!r}")
    return list(value)
