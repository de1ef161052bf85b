"""Radiance truth for rooms the project has never seen: renders of a month and a test year.

    python -m benchmarks.validation_rooms render              # every room, resumable
    python -m benchmarks.validation_rooms render --room south36 --limit 20
    python -m benchmarks.validation_rooms refine --every-test-hour  # test hours at the reference
    python -m benchmarks.validation_rooms pack                # hour files -> renders.npz
    python -m benchmarks.validation_rooms status

Three rooms that differ in what matters for annual daylight, each described
twice: a **truth** scene rendered by Radiance, and the **crude models** a field
researcher would write for ndfield, one exact (everything the site file can
express, measured right) and one written by eye.

==========  ==========================  ============================================
room        site                        what it tests
==========  ==========================  ============================================
south36     Greensboro NC, 36.1° N      south window, two desks and a shelf that
            (TMY3 as EPW)               take sun patches, window mullion
west55      Sand Point AK, 55.3° N      west window, an outside building across the
            (TMY3 CSV)                  street, a desk by the window, low sun
deep_east   Miami FL, 25.8° N (TMY2)    east window, 10 m deep room, camera 8 m from
                                        the window, a partition, tinted glazing
==========  ==========================  ============================================

The truth differs from the crude models as a real room differs from the one
written for it: the glazing is one pane of Radiance ``glass`` (Fresnel
reflection and the angle-dependent transmittance of the given normal
transmittance; the exact crude model says ``panes = 1``, the by-eye one leaves
it out, so its transmittance is the same at every angle), each window has a
mullion the crude models leave out, and the by-eye model also gets the
reflectances 0.05–0.1 off, window edges 5–10 cm off, the transmittance 0.05–0.1
high and some furniture left out (the exact differences are in ``ROOMS``).

Hours, per room, from its weather file: every hour of **March** with the sun
above 5° (the training month, as ``ndfield train --set month:3`` would use
it), **150 test hours** from the other months, stratified by month and
time of day (seeded), and the hours of Liu's **9-day set** that neither
holds (Jun 20-22, Dec 20-22; role ``nine_day``), rendered last.  ``render
--month 6`` (or 12) renders the rest of **June** (or **December**), to train on
instead of March (roles ``june`` and ``december``: the hours no other role holds).

Rendering: ``gendaylit -ang ALT AZ -W DNI DHI -g RHO`` (the sun of our solar
position, E0 compensated as in :mod:`benchmarks.synth_vs_radiance`), glow sky
and ground hemispheres, ``oconv`` and ``rtrace`` with ``RTRACE`` (``-ab 4``) at
the pixel centres of a 128 × 64 panorama (the project's convention).  The sun
disc (0.533°, far smaller than a 2.8° pixel) is integrated separately: the
pixels its disc overlaps are traced with a dense grid of ``-ab 0`` rays, and
each pixel gets its share of the transmitted sun flux, so that glare from a sun
seen through the window is in the truth whatever the pixel grid.

Each hour is written to ``--work`` as it completes (a killed run resumes);
``pack`` gathers them into ``benchmarks/data/rooms/ROOM/renders.npz``
(float16 log10 luminance [log10 cd/m²], about 16 kB per hour before
compression, 6 kB after LZMA), which is kept in the repository: the renders
take hours and are never made again in CI.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import subprocess
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

from ndfield.geometry import equirect_directions
from ndfield.model.inputs.hours import SiteHours, site_daylight_hours
from ndfield.model.inputs.room import Box, RoomModel, room_to_radiance
from ndfield.model.inputs.site import Site, read_site
from ndfield.model.inputs.sky_perez1993 import eccentricity_spencer1971
from ndfield.model.plan import SHORT_PERIODS
from ndfield.units import luminance_cdm2

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "benchmarks" / "data" / "rooms"
WIDTH = 128
MIN_ALTITUDE_DEG = 5.0
N_TEST_HOURS = 150
TRAIN_MONTH = 3
#: Further training months rendered on demand (``render --month M``), by their role in the pack.
MONTH_ROLES = {6: "june", 12: "december"}
SEED = 20261217
#: rtrace ambient settings of the truth renders, and the tighter ones they are checked against
#: (``check``: median |log10| difference 0.012 on a sunny hour, 11x faster).
#: The fast settings (about 13 s an hour at 128 x 64 on one core).  Their ambient cache
#: makes a render noisy as a whole, not pixel by pixel: two renders of one overcast
#: March hour of south36 gave interior means of 124 and 73 cd/m² (reference: 74), and
#: most outliers are too bright.  Good enough for the training month (captures are
#: noisy too), not for the scores: ``refine --every-test-hour`` renders every test
#: hour again with ``RTRACE_REFERENCE`` (about 65 s an hour).
RTRACE = ("-ab", "4", "-ad", "512", "-as", "256", "-aa", "0.15", "-ar", "256", "-lw", "2e-4")
RTRACE_REFERENCE = (
    "-ab", "4", "-ad", "1024", "-as", "512", "-aa", "0.1", "-ar", "512", "-lw", "1e-4",
)  # fmt: skip
#: Beams meeting the window beyond this angle of incidence [deg] are rendered again with
#: ``RTRACE_REFERENCE`` (:func:`grazing_sun`).
GRAZING_DEG = 75.0
#: Sun disc: dense -ab 0 rays per overlapped pixel, along each axis.
SUN_GRID = 24
#: Traced values above this luminance [cd/m²] are the sun disc itself.
SUN_THRESHOLD_CDM2 = 1e7
SUN_DIAMETER_DEG = 0.533


@dataclasses.dataclass(frozen=True)
class ValidationRoom:
    """A truth room and the crude models written for it.

    ``site_toml`` is the exact crude model (what a site file can express);
    ``by_eye`` replaces parts of its text to make the by-eye model; the truth
    adds ``mullions``.  ``furnished`` holds the boxes a researcher adds to the
    by-eye model, measured by eye, after ``ndfield train`` warned of furniture
    it lacks (the ``"by_eye_furnished"`` crude model; empty when no warning).
    """

    name: str
    site_toml: str
    by_eye: tuple[tuple[str, str], ...]
    mullions: tuple[Box, ...]
    furnished: str = ""


def _weather(name: str) -> str:
    """Absolute path of a public weather file shipped with ndfield or pvlib."""
    if name.endswith(".epw"):
        return (ROOT / "ndfield" / "data" / name).as_posix()
    import pvlib

    return (Path(pvlib.__file__).parent / "data" / name).as_posix()


ROOMS: dict[str, ValidationRoom] = {
    "south36": ValidationRoom(
        name="south36",
        site_toml=f"""
name = "Validation room south36: south office, Greensboro NC"
latitude = 36.10
longitude = -79.95
time_zone = "America/New_York"
weather = "{_weather("greensboro_723170.epw")}"
ground_reflectance = 0.2

[camera]
position = [2.5, 2.6, 1.2]
heading = 180.0

[room]
width = 5.0
depth = 6.0
height = 3.0
front_azimuth = 180.0

[room.reflectance]
walls = 0.62
ceiling = 0.82
floor = 0.25

[[room.windows]]
name = "south window"
wall = "front"
offset = 0.8
sill = 0.8
width = 3.4
height = 1.6
transmittance = 0.70
panes = 1

[[room.boxes]]
name = "left desk"
origin = [0.6, 3.8, 0.0]
size = [1.4, 0.7, 0.75]
reflectance = 0.45

[[room.boxes]]
name = "right desk"
origin = [3.0, 3.8, 0.0]
size = [1.4, 0.7, 0.75]
reflectance = 0.45

[[room.boxes]]
name = "shelf"
origin = [0.2, 0.05, 0.0]
size = [1.2, 0.35, 1.9]
reflectance = 0.35
""",
        by_eye=(
            ("walls = 0.62", "walls = 0.55"),
            ("ceiling = 0.82", "ceiling = 0.75"),
            ("floor = 0.25", "floor = 0.32"),
            ("offset = 0.8\n", "offset = 0.9\n"),
            ("width = 3.4", "width = 3.35"),
            ("transmittance = 0.70\npanes = 1", "transmittance = 0.80"),
            (
                '[[room.boxes]]\nname = "right desk"\norigin = [3.0, 3.8, 0.0]\n'
                "size = [1.4, 0.7, 0.75]\nreflectance = 0.45\n",
                "",
            ),
            (
                '[[room.boxes]]\nname = "shelf"\norigin = [0.2, 0.05, 0.0]\n'
                "size = [1.2, 0.35, 1.9]\nreflectance = 0.35\n",
                "",
            ),
        ),
        mullions=(Box((2.47, 5.94, 0.8), (0.06, 0.06, 1.6), 0.6, "mullion"),),
        # the warning: patches missing at x 2.9-5.0 m, y 3.6-5.9 m, z 0-0.7 m
        furnished="""
[[room.boxes]]
name = "right desk, added after the warning"
origin = [3.1, 3.75, 0.0]
size = [1.3, 0.75, 0.72]
reflectance = 0.5
""",
    ),
    "west55": ValidationRoom(
        name="west55",
        site_toml=f"""
name = "Validation room west55: west office facing a building, Sand Point AK"
latitude = 55.32
longitude = -160.52
time_zone = "America/Anchorage"
weather = "{_weather("703165TY.csv")}"
ground_reflectance = 0.2

[camera]
position = [2.0, 2.0, 1.2]
heading = 270.0

[room]
width = 4.0
depth = 5.0
height = 2.8
front_azimuth = 270.0
floor_height = 3.0

[room.reflectance]
walls = 0.55
ceiling = 0.80
floor = 0.15

[[room.windows]]
name = "west window"
wall = "front"
offset = 0.5
sill = 0.9
width = 3.0
height = 1.5
transmittance = 0.65
panes = 1

[[room.boxes]]
name = "desk by the window"
origin = [0.3, 3.9, 0.0]
size = [1.6, 0.8, 0.74]
reflectance = 0.5

[[room.boxes]]
name = "building across the street"
origin = [-12.0, 17.0, -3.0]
size = [28.0, 10.0, 12.0]
reflectance = 0.3
""",
        by_eye=(
            ("walls = 0.55", "walls = 0.65"),
            ("ceiling = 0.80", "ceiling = 0.85"),
            ("floor = 0.15", "floor = 0.22"),
            ("sill = 0.9", "sill = 0.95"),
            ("width = 3.0\n", "width = 3.08\n"),
            ("transmittance = 0.65\npanes = 1", "transmittance = 0.72"),
            ("origin = [-12.0, 17.0, -3.0]", "origin = [-12.0, 18.0, -3.0]"),
            ("size = [28.0, 10.0, 12.0]", "size = [28.0, 10.0, 10.5]"),
            ("origin = [0.3, 3.9, 0.0]", "origin = [0.4, 3.7, 0.0]"),
        ),
        mullions=(Box((1.97, 4.94, 0.9), (0.06, 0.06, 1.5), 0.6, "mullion"),),
    ),
    "deep_east": ValidationRoom(
        name="deep_east",
        site_toml=f"""
name = "Validation room deep_east: deep east office, Miami FL"
latitude = 25.80
longitude = -80.27
time_zone = "America/New_York"
weather = "{_weather("12839.tm2")}"
ground_reflectance = 0.2

[camera]
position = [2.5, 2.0, 1.2]
heading = 90.0

[room]
width = 5.0
depth = 10.0
height = 3.2
front_azimuth = 90.0

[room.reflectance]
walls = 0.50
ceiling = 0.75
floor = 0.30

[[room.windows]]
name = "east window"
wall = "front"
offset = 0.5
sill = 1.0
width = 4.0
height = 1.8
transmittance = 0.50
panes = 1

[[room.boxes]]
name = "desk 1"
origin = [0.5, 7.5, 0.0]
size = [1.6, 0.8, 0.74]
reflectance = 0.45

[[room.boxes]]
name = "desk 2"
origin = [2.9, 7.5, 0.0]
size = [1.6, 0.8, 0.74]
reflectance = 0.45

[[room.boxes]]
name = "partition"
origin = [0.3, 5.0, 0.0]
size = [2.0, 0.05, 1.4]
reflectance = 0.5
""",
        by_eye=(
            ("walls = 0.50", "walls = 0.58"),
            ("ceiling = 0.75", "ceiling = 0.85"),
            ("floor = 0.30", "floor = 0.22"),
            ("offset = 0.5\n", "offset = 0.58\n"),
            ("height = 1.8", "height = 1.75"),
            ("transmittance = 0.50\npanes = 1", "transmittance = 0.60"),
            (
                '[[room.boxes]]\nname = "partition"\norigin = [0.3, 5.0, 0.0]\n'
                "size = [2.0, 0.05, 1.4]\nreflectance = 0.5\n",
                "",
            ),
            (
                '[[room.boxes]]\nname = "desk 2"\norigin = [2.9, 7.5, 0.0]\n'
                "size = [1.6, 0.8, 0.74]\nreflectance = 0.45\n",
                "",
            ),
        ),
        mullions=(
            Box((1.47, 9.94, 1.0), (0.06, 0.06, 1.8), 0.6, "mullion 1"),
            Box((2.97, 9.94, 1.0), (0.06, 0.06, 1.8), 0.6, "mullion 2"),
        ),
        # the warning: patches missing at x 0.0-2.3 m, y 2.0-9.9 m, z 0-1.5 m; the
        # partition stands there (desk 2, outside that region, stays left out)
        furnished="""
[[room.boxes]]
name = "partition, added after the warning"
origin = [0.25, 4.95, 0.0]
size = [2.1, 0.06, 1.45]
reflectance = 0.45
""",
    ),
}


# -- the files a user would write ------------------------------------------------------


def crude_site_text(room: ValidationRoom, variant: str) -> str:
    """The site file of the ``"exact"`` or ``"by_eye"`` crude model."""
    if variant == "exact":
        return room.site_toml
    if variant == "by_eye_furnished":
        return crude_site_text(room, "by_eye").rstrip("\n") + "\n" + room.furnished
    if variant != "by_eye":
        raise ValueError(
            f"unknown crude-model variant {variant!r} (exact, by_eye, by_eye_furnished)"
        )
    text = room.site_toml
    for old, new in room.by_eye:
        if old not in text:
            raise ValueError(f"{room.name}: by-eye edit {old!r} matches nothing")
        text = text.replace(old, new, 1)
    return text


def write_site(room: ValidationRoom, variant: str, folder: Path) -> Path:
    """Write the crude model's site file into ``folder``; return its path."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{room.name}_{variant}.toml"
    path.write_text(crude_site_text(room, variant))
    return path


def truth_scene(room: ValidationRoom, crude: RoomModel) -> str:
    """Radiance scene of the truth: the exact room (one pane of ``glass``) and its mullions."""
    with_mullions = dataclasses.replace(crude, boxes=crude.boxes + room.mullions)
    return room_to_radiance(with_mullions)


# -- the hours ------------------------------------------------------------------------


def room_hours(site: Site) -> tuple[SiteHours, np.ndarray, np.ndarray]:
    """All daylight hours, and the indices of the training month and the test hours."""
    hours = site_daylight_hours(site, min_altitude_deg=MIN_ALTITUDE_DEG)
    months = np.array([t.month for t in hours.conditions.times])
    train = np.flatnonzero(months == TRAIN_MONTH)
    rest = np.flatnonzero(months != TRAIN_MONTH)
    clock = np.array([t.hour for t in hours.conditions.times])[rest]
    strata = months[rest] * 100 + np.digitize(clock, [10, 13, 16])
    rng = np.random.default_rng(SEED)
    groups = [rest[strata == s] for s in np.unique(strata)]
    per_group = int(np.ceil(N_TEST_HOURS / len(groups)))
    picked = np.concatenate([rng.permutation(g)[:per_group] for g in groups])
    test = np.sort(rng.permutation(picked)[:N_TEST_HOURS])
    return hours, train, test


def nine_day_hours(hours: SiteHours) -> np.ndarray:
    """Indices of the daylight hours of Liu's 9-day set (Mar 19-21, Jun 20-22, Dec 20-22)."""
    times = hours.conditions.times
    inside = [
        any(t.month == m and first <= t.day <= last for m, first, last in SHORT_PERIODS["9-day"])
        for t in times
    ]
    return np.flatnonzero(inside)


def month_hours(hours: SiteHours, month: int) -> np.ndarray:
    """Indices of the daylight hours of one month."""
    return np.flatnonzero([t.month == month for t in hours.conditions.times])


def _month_only(hours: SiteHours, month: int, train: np.ndarray, test: np.ndarray) -> np.ndarray:
    """The month's hours that neither the training month, the test hours nor the 9-day set hold."""
    return np.setdiff1d(
        month_hours(hours, month), np.concatenate([train, test, nine_day_hours(hours)])
    )


def grazing_sun(site: Site, hours: SiteHours) -> np.ndarray:
    """Hours whose beam meets the window at more than :data:`GRAZING_DEG` or from behind.

    In those hours the room is lit by the sky and the sunlit ground through the
    glass at grazing angles, and the circumsolar sky is seen by few ambient
    rays: ``RTRACE`` is bimodal there (measured on south36, 2026-04-30 16:00:
    four renders gave mean luminances 261, 235, 160 and 155 cd/m², the
    ``RTRACE_REFERENCE`` render 152), so ``refine`` renders them again with the
    reference settings.
    """
    from ndfield.geometry import direction_from_angles

    c = hours.conditions
    room = site.room()
    sun = room.to_room(direction_from_angles(c.azimuth_deg, c.altitude_deg))
    cos_max = np.zeros(len(c)) - 1.0
    for window in room.windows:
        outward = np.zeros(3)
        outward[window.normal_axis] = 1.0 if window.wall in ("front", "right") else -1.0
        cos_max = np.maximum(cos_max, sun @ outward)
    return (cos_max < np.cos(np.radians(GRAZING_DEG))) & (c.dni_wm2 > 0)


# -- Radiance -------------------------------------------------------------------------


def _radiance():
    from tests.conftest import radiance_env, radiance_tool

    return radiance_env(), radiance_tool


def _sun_pixels(altitude_deg: float, azimuth_deg: float, width: int) -> list[tuple[int, int]]:
    """(row, column) of the pixels the sun disc may overlap."""
    height = width // 2
    r = SUN_DIAMETER_DEG / 2
    el_lo, el_hi = altitude_deg - r, altitude_deg + r
    rows = range(int((90 - el_hi) / 180 * height), int((90 - el_lo) / 180 * height) + 1)
    span = r / max(np.cos(np.radians(altitude_deg)), 1e-3)
    cols = {int(((azimuth_deg + s) % 360) / 360 * width) for s in (-span, 0.0, span)}
    return [(v, u) for v in rows if 0 <= v < height for u in sorted(cols)]


def _dense_rays(pixels: list[tuple[int, int]], width: int) -> np.ndarray:
    """SUN_GRID² directions of equal solid angle inside each pixel, (len, G², 3)."""
    height, g = width // 2, SUN_GRID
    sub = (np.arange(g) + 0.5) / g
    out = []
    for v, u in pixels:
        top, bottom = np.radians(90 - v * 180 / height), np.radians(90 - (v + 1) * 180 / height)
        sin_el = np.sin(top) + (np.sin(bottom) - np.sin(top)) * sub
        az = np.radians((u + sub) / width * 360)
        s, a = np.meshgrid(sin_el, az, indexing="ij")
        c = np.sqrt(1 - s**2)
        out.append(np.stack([c * np.sin(a), c * np.cos(a), s], -1).reshape(-1, 3))
    return np.array(out)


SKYFUNC_GLOW = """
skyfunc glow sky_glow
0
0
4 1 1 1 0

sky_glow source sky
0
0
4 0 0 1 180

skyfunc glow ground_glow
0
0
4 1 1 1 0

ground_glow source ground
0
0
4 0 0 -1 180
"""


class TruthRenderer:
    """``gendaylit`` + ``oconv`` + ``rtrace`` of any hour of a truth scene.

    Each pixel centre of the panorama is traced with ``options`` (default
    ``RTRACE``); the pixels the sun disc may overlap are then traced again with
    a dense grid of ``-ab 0`` rays, and where any of those rays hits the disc
    the pixel becomes the mean over the grid, the rays that miss the disc
    taking the pixel's full (``-ab 4``) value.  A 0.533° disc is far smaller
    than a 2.8° pixel, so a pixel-centre ray alone would show the sun in a few
    hours at random and miss it in the rest.
    """

    def __init__(
        self,
        scene: str,
        origin_m: np.ndarray,
        ground_reflectance: float,
        width: int = WIDTH,
    ) -> None:
        self.scene, self.origin_m, self.width = scene, origin_m, width
        self.ground_reflectance = ground_reflectance
        self._scratch = tempfile.TemporaryDirectory(prefix="ndfield-truth-")
        self.folder = Path(self._scratch.name)  # this process's scene and octree
        self.env, self.tool = _radiance()
        self.dirs = equirect_directions(width).reshape(-1, 3)

    def sky(self, conditions, i: int) -> tuple[str, float]:
        """gendaylit's sky and sun for hour ``i``, and the E0 factor k."""
        alt, az = float(conditions.altitude_deg[i]), float(conditions.azimuth_deg[i])
        doy = conditions.times[i].timetuple().tm_yday
        # gendaylit -ang takes day 0's orbit eccentricity: scale in, and the result out
        k = float(eccentricity_spencer1971(0)[0] / eccentricity_spencer1971(doy)[0])
        args = [
            self.tool("gendaylit"), "-ang", f"{alt:.6f}", f"{az - 180.0:.6f}",
            "-W", f"{conditions.dni_wm2[i] * k:.6f}", f"{conditions.dhi_wm2[i] * k:.6f}",
            "-g", f"{self.ground_reflectance}",
        ]  # fmt: skip
        done = subprocess.run(args, capture_output=True, text=True, env=self.env, check=True)
        return done.stdout, k

    def render(self, conditions, i: int, options: tuple[str, ...] = RTRACE) -> np.ndarray:
        """Luminance [cd/m²] of hour ``i`` of ``conditions``, shape (H, W)."""
        sky, k = self.sky(conditions, i)
        octree = self._octree(self.scene + "\n" + sky + SKYFUNC_GLOW)
        lum = self._trace(octree, self.dirs, options).reshape(self.width // 2, self.width)
        if conditions.dni_wm2[i] > 0:
            alt, az = float(conditions.altitude_deg[i]), float(conditions.azimuth_deg[i])
            self._integrate_sun_disc(lum, octree, alt, az)
        return lum / k

    def _octree(self, text: str) -> Path:
        rad, octree = self.folder / "hour.rad", self.folder / "hour.oct"
        rad.write_text(text)
        with open(octree, "wb") as handle:
            subprocess.run([self.tool("oconv"), str(rad)], stdout=handle, env=self.env, check=True)
        return octree

    def _trace(self, octree: Path, dirs: np.ndarray, options: tuple[str, ...]) -> np.ndarray:
        """Luminance [cd/m²] of camera rays along ``dirs``."""
        rays = np.concatenate([np.broadcast_to(self.origin_m, dirs.shape), dirs], axis=1)
        out = subprocess.run(
            [self.tool("rtrace"), "-h", "-ff", *options, str(octree)],
            input=rays.astype(np.float32).tobytes(), capture_output=True, env=self.env,
            check=True,
        ).stdout  # fmt: skip
        rgb = np.frombuffer(out, dtype=np.float32).reshape(-1, 3)
        return luminance_cdm2(rgb, "radiance").astype(np.float64)

    def _integrate_sun_disc(self, lum: np.ndarray, octree: Path, alt: float, az: float) -> None:
        """Give the pixels the sun disc overlaps the disc's flux share (see the class)."""
        pixels = _sun_pixels(alt, az, self.width)
        dense = _dense_rays(pixels, self.width)
        values = self._trace(octree, dense.reshape(-1, 3), ("-ab", "0")).reshape(len(pixels), -1)
        for (v, u), vals in zip(pixels, values, strict=True):
            sun = vals >= SUN_THRESHOLD_CDM2
            if not sun.any():
                continue
            if lum[v, u] < SUN_THRESHOLD_CDM2:
                rest = float(lum[v, u])
            else:  # the centre ray hit the disc: the rest of the pixel from -ab 0
                rest = float(vals[~sun].mean()) if (~sun).any() else 0.0
            lum[v, u] = float(np.where(sun, vals, rest).mean())


# -- commands -------------------------------------------------------------------------


def _work_folder(work: Path, room: str) -> Path:
    folder = work / room
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def _truth(
    room_name: str, work: Path, test_first: bool = False, month: int | None = None
) -> tuple[TruthRenderer, SiteHours, np.ndarray]:
    """The room's truth renderer, its daylight hours and the hours to render (in order).

    With ``month``, only that month's hours that no other role holds.
    """
    room = ROOMS[room_name]
    folder = _work_folder(work, room_name)
    site = read_site(write_site(room, "exact", folder))
    crude = site.room()
    hours, train, test = room_hours(site)
    origin = crude.to_world(site.camera_position_m)
    truth = TruthRenderer(truth_scene(room, crude), origin, crude.ground_reflectance)
    if month is not None:
        return truth, hours, _month_only(hours, month, train, test)
    order = [test, train] if test_first else [train, test]
    return truth, hours, np.concatenate([*order, _nine_day_only(hours, train, test)])


def _nine_day_only(hours: SiteHours, train: np.ndarray, test: np.ndarray) -> np.ndarray:
    """The 9-day set's hours that are neither in the training month nor test hours."""
    return np.setdiff1d(nine_day_hours(hours), np.concatenate([train, test]))


def render(
    room_name: str,
    work: Path,
    limit: int | None,
    shard: tuple[int, int] = (0, 1),
    test_first: bool = False,
    month: int | None = None,
) -> int:
    """Render the room's missing hours (training month first, then test hours, then the
    hours of the 9-day set outside both; with ``month``, that month's other hours).

    ``shard = (k, n)`` renders the missing ones of every n-th wanted hour from
    the k-th, so that n processes share a room's hours evenly whenever each
    starts (each hour is its own file); ``test_first`` renders the test hours
    before the training month.
    """
    truth, hours, wanted = _truth(room_name, work, test_first, month)
    folder = _work_folder(work, room_name)
    packed = set(packed_records(room_name))
    # shards split the wanted hours, not the missing ones: a shard that starts a room
    # after another has rendered some of it still takes its own share
    todo = [
        int(i)
        for i in wanted[shard[0] :: shard[1]]
        if not (folder / f"{i:05d}.npy").exists() and int(hours.record[i]) not in packed
    ]
    todo = todo[:limit] if limit is not None else todo
    began = time.perf_counter()
    for n, i in enumerate(todo, 1):
        lum = truth.render(hours.conditions, i)
        part = folder / f"{i:05d}.npy.part"
        with open(part, "wb") as handle:
            np.save(handle, lum.astype(np.float32))
        os.replace(part, folder / f"{i:05d}.npy")
        if n % 10 == 0 or n == len(todo):
            rate = (time.perf_counter() - began) / n
            print(f"{room_name}: {n}/{len(todo)} hours, {rate:.2f} s per hour", flush=True)
    return len(todo)


def refine(
    room_name: str, work: Path, shard: tuple[int, int] = (0, 1), every_test_hour: bool = False
) -> int:
    """Render test hours again with ``RTRACE_REFERENCE`` (``NNNNN.ref.npy``).

    By default the grazing-sun test hours (:func:`grazing_sun`);
    ``every_test_hour`` renders all of them (the reference the scores need:
    ``RTRACE`` is noisy in every hour, see :data:`RTRACE`), grazing ones first.
    """
    room = ROOMS[room_name]
    folder = _work_folder(work, room_name)
    site = read_site(write_site(room, "exact", folder))
    truth, hours, _ = _truth(room_name, work)
    _, _, test = room_hours(site)
    grazing = grazing_sun(site, hours)[test]
    chosen = np.concatenate([test[grazing], test[~grazing]]) if every_test_hour else test[grazing]
    todo = [int(i) for i in chosen if not (folder / f"{int(i):05d}.ref.npy").exists()]
    todo = todo[shard[0] :: shard[1]]
    began = time.perf_counter()
    for n, i in enumerate(todo, 1):
        lum = truth.render(hours.conditions, i, RTRACE_REFERENCE)
        part = folder / f"{i:05d}.ref.npy.part"
        with open(part, "wb") as handle:
            np.save(handle, lum.astype(np.float32))
        os.replace(part, folder / f"{i:05d}.ref.npy")
        rate = (time.perf_counter() - began) / n
        print(f"{room_name}: {n}/{len(todo)} reference hours, {rate:.1f} s per hour", flush=True)
    return len(todo)


def check(room_name: str, work: Path, n_hours: int) -> None:
    """The truth's ``RTRACE`` settings against tighter ones on a few hours."""
    truth, hours, wanted = _truth(room_name, work)
    picks = np.random.default_rng(SEED).choice(wanted, size=n_hours, replace=False)
    for i in picks:
        began = time.perf_counter()
        fast = truth.render(hours.conditions, int(i))
        fast_s = time.perf_counter() - began
        full = truth.render(hours.conditions, int(i), RTRACE_REFERENCE)
        keep = (fast > 1.0) & (full > 1.0)
        err = np.log10(fast[keep]) - np.log10(full[keep])
        when = hours.conditions.times[int(i)].isoformat(timespec="minutes")
        print(
            f"{room_name} {when}: median |log10| {np.median(np.abs(err)):.4f}, "
            f"bias {np.median(err):+.4f}, p90 {np.percentile(np.abs(err), 90):.4f}, "
            f"total flux ratio {np.sum(fast) / np.sum(full):.3f}, {fast_s:.1f} s",
            flush=True,
        )


def packed_records(room_name: str) -> list[int]:
    """Weather records of the hours already packed in the repository."""
    path = DATA / room_name / "renders.npz"
    if not path.exists():
        return []
    with np.load(path) as data:
        return data["record"].tolist()


def pack(room_name: str, work: Path) -> Path | None:
    """Gather the rendered hours into ``DATA/ROOM/renders.npz`` (merging a previous pack)."""
    room = ROOMS[room_name]
    site = read_site(write_site(room, "exact", _work_folder(work, room_name)))
    hours, train, test = room_hours(site)
    out = DATA / room_name / "renders.npz"
    logs: dict[int, np.ndarray] = {}
    reference: set[int] = set()
    if out.exists():
        with np.load(out) as old:
            logs.update(zip(old["record"].tolist(), old["log10_cdm2"], strict=True))
            if "reference" in old:
                reference.update(old["record"][old["reference"]].tolist())
    nine = _nine_day_only(hours, train, test)
    months = {role: _month_only(hours, m, train, test) for m, role in MONTH_ROLES.items()}
    for i in np.concatenate([train, test, nine, *months.values()]):
        for suffix in (".npy", ".ref.npy"):  # a reference render replaces the fast one
            path = work / room_name / f"{i:05d}{suffix}"
            if path.exists():
                lum = np.load(path)
                logs[int(hours.record[i])] = np.log10(np.maximum(lum, 1e-3)).astype(np.float16)
                if suffix == ".ref.npy":
                    reference.add(int(hours.record[i]))
    if not logs:
        return None
    records = np.array(sorted(logs))
    role = np.where(np.isin(records, hours.record[train]), "train", "test")
    role = np.where(np.isin(records, hours.record[nine]), "nine_day", role)
    for name, rows in months.items():
        role = np.where(np.isin(records, hours.record[rows]), name, role)
    out.parent.mkdir(parents=True, exist_ok=True)
    for variant in ("exact", "by_eye", *(("by_eye_furnished",) if room.furnished else ())):
        (out.parent / f"site_{variant}.toml").write_text(
            crude_site_text(room, variant).replace(_weather_path(room), _weather_name(room))
        )
    (out.parent / "truth.rad").write_text(truth_scene(room, site.room()))
    tmp = out.with_suffix(".part.npz")
    _save_npz_lzma(
        tmp,
        record=records,
        role=role,
        log10_cdm2=np.stack([logs[r] for r in records]),
        rtrace=np.array(" ".join(RTRACE)),
        rtrace_reference=np.array(" ".join(RTRACE_REFERENCE)),
        reference=np.isin(records, sorted(reference)),
        width=np.array(WIDTH),
    )
    os.replace(tmp, out)
    return out


def _save_npz_lzma(path: Path, **arrays: np.ndarray) -> None:
    """``np.savez`` with LZMA members: a third smaller than deflate on the float16 renders,
    read by ``np.load`` like any ``.npz``."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_LZMA) as archive:
        for name, array in arrays.items():
            with archive.open(f"{name}.npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(array), allow_pickle=False)


def _weather_path(room: ValidationRoom) -> str:
    return next(line for line in room.site_toml.splitlines() if line.startswith("weather")).split(
        '"'
    )[1]


def _weather_name(room: ValidationRoom) -> str:
    return Path(_weather_path(room)).name


def status(work: Path) -> None:
    for name, room in ROOMS.items():
        site = read_site(write_site(room, "exact", _work_folder(work, name)))
        hours, train, test = room_hours(site)
        files = {int(hours.record[int(f.name[:5])]) for f in (work / name).glob("*.npy")}
        have = files | set(packed_records(name))
        done = len(have & set(hours.record[np.concatenate([train, test])].tolist()))
        refined = sum(1 for _ in (work / name).glob("*.ref.npy"))
        month_records = {
            role: set(hours.record[month_hours(hours, m)].tolist())
            for m, role in MONTH_ROLES.items()
        }
        months = ", ".join(
            f"{len(records & have)} of {len(records)} {role} hours"
            for role, records in month_records.items()
        )
        print(
            f"{name}: {done} of {len(train) + len(test)} hours rendered ({len(train)} in March),"
            f" {refined} of the {len(test)} test hours at the reference settings; {months}"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=("render", "refine", "pack", "status", "check"))
    parser.add_argument("--room", choices=sorted(ROOMS), action="append")
    parser.add_argument("--work", type=Path, default=ROOT / "bench-out" / "validation_rooms")
    parser.add_argument("--limit", type=int, help="render at most this many hours per room")
    parser.add_argument(
        "--shard", default="0/1", help="K/N: render every N-th hour from the K-th (N processes)"
    )
    parser.add_argument(
        "--test-first", action="store_true", help="render the test hours before the month"
    )
    parser.add_argument(
        "--month",
        type=int,
        choices=sorted(MONTH_ROLES),
        help="render: that month's hours, to train on instead of March",
    )
    parser.add_argument(
        "--every-test-hour",
        action="store_true",
        help="refine: every test hour at the reference settings, not only the grazing-sun ones",
    )
    args = parser.parse_args(argv)
    names = args.room or list(ROOMS)
    if args.action == "status":
        status(args.work)
    for name in names:
        if args.action == "render":
            k, n = (int(v) for v in args.shard.split("/"))
            render(name, args.work, args.limit, (k, n), args.test_first, args.month)
        elif args.action == "refine":
            k, n = (int(v) for v in args.shard.split("/"))
            refine(name, args.work, (k, n), args.every_test_hour)
        elif args.action == "check":
            check(name, args.work, args.limit or 2)
        elif args.action == "pack":
            print(pack(name, args.work))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
