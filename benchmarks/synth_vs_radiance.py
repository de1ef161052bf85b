"""The synthetic site's physics against Radiance ``rtrace -ab 4``.

    python -m benchmarks.synth_vs_radiance            # 6 hours, -ad 1024
    python -m benchmarks.synth_vs_radiance --quick    # 2 hours, -ad 256
    python -m benchmarks.synth_vs_radiance --quick --furniture  # three desks, a building

``--furniture`` furnishes the room with :data:`FURNITURE` (three desks in a
row 6 m from the back wall and a 9 m high building 20 m across the street) and
writes its own section, so that the radiosity with furniture and outside
obstructions is measured against the same ``rtrace -ab 4``.

The embedded demo site (``ndfield/data/demo_site.toml``: a 6 x 14 x 4.5 m
south-facing office, one window of transmittance 0.6, camera at (3, 10, 1.2) m)
is rendered for a few hours of the Greensboro typical year chosen to cover an
overcast sky, an intermediate sky, clear skies with a sun patch on the floor
(equinox and winter noon, a summer late morning) and a low winter sun (the
quick run: the overcast hour and the winter noon), by

* **ours**: :class:`ndfield.synthetic.site.RoomRenderer` (64 x 32 px,
  2 x 2 rays per pixel, 0.5 m radiosity patches), with the hours' Perez
  parameters built with ``normalisation="gendaylit"`` so that both sides use
  the same sky scale (``gendaylit``'s sky integrates to 97-99 % of the nominal
  diffuse illuminance; our default ``"exact"`` normalisation is 1-3 % brighter);
* **Radiance**: :func:`ndfield.model.inputs.room.room_to_radiance` (Lambertian
  ``plastic`` surfaces, glazing as ``trans`` with full specular transmission, a
  400 m ground polygon) plus ``gendaylit -ang ALT AZ -W DNI DHI -g RHO`` (the same
  sun position as ours, irradiances scaled by k = E0(day 0) / E0(day) and the
  result divided by k, because ``-ang`` uses the orbit eccentricity of day 0)
  with ``skyfunc glow`` sky and ground hemispheres, ``oconv`` and ``rtrace
  -ab 4``.  By default rtrace traces exactly our 2 x 2 sub-rays of each pixel
  and averages them, so that pixels straddling a sun-patch or window edge are
  compared like for like; ``--radiance-supersample 1`` traces the pixel centres
  of the project's panorama convention instead.

Material equivalence: ``trans`` with spec 0, rough 0, trans 1, tspec 1 and grey
colour tau is a pure specular transmitter of tau at every angle, for view,
ambient and shadow rays alike, with no reflection - exactly the constant
transmittance and the absorbing (non-reflecting) openings ``RoomRenderer``
assumes; ``glass`` would add Fresnel reflection and an angle-dependent
transmittance, which ``RoomRenderer`` leaves out on purpose.  Walls, floor and
ceiling are ``plastic`` with spec 0 and rough 0, i.e. Lambertian with the same
reflectances.

Per hour it reports the median and 90th percentile of the absolute log10 error
|log10 L_ours - log10 L_radiance| over the pixels with L >= 1 cd/m2 in both,
separately for the pixels wholly inside the window, the pixels wholly on the
room's surfaces (pixels straddling a window edge and the pixel holding the
sun disc are left out), and the signed median (our bias).  It also checks the
direct sun alone (``rtrace -ab 0`` against our sun-patch layer) and the sky
parameters (``gendaylit``'s printed coefficients against ours).
"""

from __future__ import annotations

import argparse
import dataclasses
import subprocess
import tempfile
import time
from datetime import date
from pathlib import Path

import numpy as np

from benchmarks.report import machine_line, markdown_table, update_section
from ndfield.model.inputs.hours import site_daylight_hours
from ndfield.model.inputs.room import Box, RoomModel, room_to_radiance
from ndfield.model.inputs.site import read_site
from ndfield.model.inputs.sky_perez1993 import (
    PerezSkyParameters,
    eccentricity_spencer1971,
    sky_parameters_perez1993,
)
from ndfield.synthetic.site import RoomRenderer
from ndfield.units import luminance_cdm2, panorama_azimuth_deg, panorama_elevation_deg

ROOT = Path(__file__).resolve().parents[1]
SITE = ROOT / "ndfield" / "data" / "demo_site.toml"
WIDTH = 64
SUPERSAMPLE = 2
YEAR = 2026
MIN_LUM_CDM2 = 1.0
RADIANCE_SUPERSAMPLE = 2

#: The boxes of the furnished run (demo room coordinates [m]).
FURNITURE = tuple(
    Box((0.7 + 1.7 * i, 6.0, 0.0), (1.2, 0.8, 0.75), 0.35, f"desk {i + 1}") for i in range(3)
) + (Box((-20.0, 34.0, -0.001), (46.0, 12.0, 9.0), 0.25, "building across the street"),)

#: rtrace ambient settings of the full and the quick run.
RTRACE_FULL = ("-ab", "4", "-ad", "1024", "-as", "512", "-aa", "0.1", "-ar", "1024", "-lw", "1e-4")
RTRACE_QUICK = ("-ab", "4", "-ad", "256", "-as", "128", "-aa", "0.15", "-ar", "512", "-lw", "1e-3")

#: (label, first day, last day, rule) of the hours compared; the rule picks one
#: hour among the daylight hours of the days.
HOUR_CHOICES = (
    ("overcast", date(YEAR, 3, 1), date(YEAR, 4, 30), "overcast"),
    ("clear, winter noon (deep sun patch)", date(YEAR, 12, 10), date(YEAR, 12, 31), "clear_noon"),
    ("intermediate", date(YEAR, 4, 1), date(YEAR, 5, 31), "intermediate"),
    ("clear, equinox noon", date(YEAR, 3, 10), date(YEAR, 3, 31), "clear_noon"),
    ("low winter sun", date(YEAR, 12, 10), date(YEAR, 12, 31), "low_sun"),
    ("clear, summer midday", date(YEAR, 6, 10), date(YEAR, 6, 30), "clear_noon"),
)
#: What the differences are made of, measured once (2026-12-13) on the overcast hour
#: with the commands named; appended to the report.
NOTES = """\
Where the differences come from (diagnosed on the overcast hour, where they are
largest; rerun the commands to check):

* **Sky seen through the window** agrees to < 0.004 in log10 above 10 deg elevation.
  The window's 90th percentile (0.04-0.10) is the row at 2.8 deg: `gendaylit`'s
  `perezlum.cal` blends the sky into the ground brightness near the horizon
  (-11 % at 5 deg, -30 % at 0.7 deg), our Perez sky does not.
* **Direct sun** (sun patches through the glazing) agrees exactly: the same pixels
  are lit and their luminance agrees to < 1e-4 in log10, which also shows that the
  `trans` glazing passes the sun's shadow rays with the transmittance 0.6.
* **Interreflection**: ours is slightly brighter on the room surfaces (signed
  median about +0.02 to +0.03 under overcast and intermediate skies, within
  +-0.01 under clear skies, where the exactly matching sun patches dominate).
  About half of the overcast bias is `rtrace`'s truncation at 4 bounces (ours
  solves all of them): `--hours 0 --ab 8` lowers the room bias from +0.027 to
  +0.013.  Our ground is an infinite plane lit by the whole global horizontal
  illuminance, while Radiance's ground near the facade sees less sky (the
  building hides part of it); with the ground reflectance 0 on both sides
  (`--hours 0 --ab 8 --ground-reflectance 0`) the bias falls to +0.008 (ceiling
  +0.017 -> +0.009).  What remains is on the walls: the front (window) wall,
  +0.04 to +0.05, of which +0.024 is our 0.5 m patch grid interpolating the steep
  gradient beside the window (0.3 m patches change the other surfaces by
  < 0.001), and the side and back walls, +0.02 to +0.05 (5-12 %), not yet
  explained.  It is not Radiance's ambient cache: a tighter `rtrace -ab 6 -ad 1024
  -as 512 -aa 0.05 -ar 4096 -lw 1e-5` gives the same wall biases (room +0.014,
  side walls +0.019, back +0.034), so the suspects are on our side (the
  point-to-area form factors with row normalisation, the 0.2 m window cells of
  the sky irradiance).
* The ground polygon of `room_to_radiance` lies in the floor's plane for a
  ground-floor room; with a floor reflectance different from the ground's,
  Radiance shows either surface.  The demo site has both at 0.2; otherwise this
  benchmark lifts the floor 1 mm on both sides.
"""

QUICK_CHOICES = (0, 1)
FULL_CHOICES = (0, 1, 2, 3, 4, 5)


@dataclasses.dataclass
class Hour:
    label: str
    time: str
    altitude_deg: float
    azimuth_deg: float
    dni_wm2: float
    dhi_wm2: float
    day_of_year: int


def _pick(site, first: date, last: date, rule: str, label: str) -> Hour:
    """One hour of the typical year among the days ``first..last`` by ``rule``."""
    hours = site_daylight_hours(site, site.weather(year=YEAR), start=first, end=last)
    c = hours.conditions
    local = np.array([t.hour + t.minute / 60 for t in c.times])
    alt, dni, dhi = c.altitude_deg, c.dni_wm2, c.dhi_wm2
    noon = np.abs(local - 12.5) <= 1.5
    eps = hours.sky.epsilon
    if rule == "overcast":
        score = np.where(noon & (dni < 5.0), dhi, -np.inf)
    elif rule == "clear_noon":
        score = np.where(noon & (eps > 4.5), dni, -np.inf)
    elif rule == "intermediate":
        score = np.where(noon & (eps > 1.5) & (eps < 2.8) & (dni > 100), dhi, -np.inf)
    elif rule == "low_sun":
        score = np.where((alt > 8) & (alt < 16) & (eps > 4.5) & (c.azimuth_deg < 180), dni, -np.inf)
    else:
        raise ValueError(f"unknown hour rule {rule!r}")
    if not np.isfinite(score).any():
        raise RuntimeError(f"no hour for {label!r} between {first} and {last}")
    i = int(np.argmax(score))
    t = c.times[i]
    return Hour(
        label,
        t.isoformat(timespec="minutes"),
        float(alt[i]),
        float(c.azimuth_deg[i]),
        float(dni[i]),
        float(dhi[i]),
        t.timetuple().tm_yday,
    )


def _separate_ground(room: RoomModel) -> RoomModel:
    """Lift the floor 1 mm above the ground where the two would be coplanar and differ.

    ``room_to_radiance`` puts the ground polygon at ``z = -floor_height``, which for a
    ground-floor room is the floor's own plane; Radiance then shows either surface
    at random.  Harmless when both have the same reflectance (the demo site), wrong
    otherwise, so both renderers get a 1 mm storey height in that case.
    """
    if room.floor_height_m == 0.0 and room.floor_reflectance != room.ground_reflectance:
        return dataclasses.replace(room, floor_height_m=1e-3)
    return room


def _our_sky(hours: list[Hour], ground_reflectance: float) -> PerezSkyParameters:
    return sky_parameters_perez1993(
        [h.dni_wm2 for h in hours],
        [h.dhi_wm2 for h in hours],
        [h.altitude_deg for h in hours],
        [h.azimuth_deg for h in hours],
        [h.day_of_year for h in hours],
        ground_reflectance=ground_reflectance,
        normalisation="gendaylit",
    )


def _pixel_directions(width: int, supersample: int = 1) -> np.ndarray:
    """World unit vectors (H*W, S*S, 3) of each pixel's rays.

    ``supersample = 1``: the pixel centres of the project's panorama convention.
    More: the sub-rays :class:`RoomRenderer` itself traces (uniform in azimuth and
    in sin(elevation) within the pixel, so of equal solid angle).
    """
    height, s = width // 2, supersample
    if s == 1:
        el = np.radians(panorama_elevation_deg(height))[:, None, None]
        az = np.radians(panorama_azimuth_deg(width))[None, :, None]
        sin_el, cos_el = np.sin(el), np.cos(el)
    else:
        sub = (np.arange(s) + 0.5) / s
        edges = np.sin(np.radians(90.0 - np.arange(height + 1) * 180.0 / height))
        sin_row = edges[:-1, None] + (edges[1:] - edges[:-1])[:, None] * sub[None]  # (H, s)
        az_col = np.radians((np.arange(width)[:, None] + sub[None]) / width * 360.0)  # (W, s)
        sin_el = np.repeat(sin_row, s, axis=1)[:, None, :]  # (H, 1, s*s): row sub-index slow
        az = np.tile(az_col, (1, s))[None, :, :]  # (1, W, s*s): column sub-index fast
        cos_el = np.sqrt(np.clip(1.0 - sin_el**2, 0.0, 1.0))
    dirs = np.stack(np.broadcast_arrays(cos_el * np.sin(az), cos_el * np.cos(az), sin_el), axis=-1)
    return dirs.reshape(height * width, s * s, 3)


def _centre_faces(room: RoomModel, camera: np.ndarray, dirs_world: np.ndarray) -> np.ndarray:
    """Room surface id (0 left, 1 right, 2 back, 3 front, 4 floor, 5 ceiling) of each ray."""
    d = room.to_room(dirs_world)
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.where(d > 0, room.size_m, 0.0)
        t = np.where(d != 0, (bound - camera) / d, np.inf)
    t = np.where(t < 0, np.inf, t)
    axis = np.argmin(t, axis=1)
    positive = d[np.arange(d.shape[0]), axis] > 0
    return 2 * axis + positive


class RadianceRun:
    """gendaylit + oconv + rtrace for one hour of the room."""

    def __init__(
        self, room: RoomModel, camera_m: np.ndarray, folder: Path, width: int, supersample: int
    ) -> None:
        from tests.conftest import radiance_env, radiance_tool

        self.env = radiance_env()
        self.tool = radiance_tool
        self.folder = folder
        self.scene = room_to_radiance(room)
        self.ground_reflectance = room.ground_reflectance
        origin = room.to_world(camera_m)
        dirs = _pixel_directions(width, supersample).reshape(-1, 3)
        rays = np.concatenate([np.broadcast_to(origin, dirs.shape), dirs], axis=1)
        self.rays = rays.astype(np.float32).tobytes()
        self.pixels = width * (width // 2)
        self.count = dirs.shape[0]

    def sky(self, hour: Hour) -> tuple[str, list[float], float]:
        """gendaylit's description of the hour, its parameter line and k."""
        k = float(eccentricity_spencer1971(0)[0] / eccentricity_spencer1971(hour.day_of_year)[0])
        azimuth_radiance = hour.azimuth_deg - 180.0  # degrees west of south
        args = [
            self.tool("gendaylit"), "-ang", f"{hour.altitude_deg:.6f}", f"{azimuth_radiance:.6f}",
            "-W", f"{hour.dni_wm2 * k:.6f}", f"{hour.dhi_wm2 * k:.6f}",
            "-g", f"{self.ground_reflectance}",
        ]  # fmt: skip
        out = subprocess.run(args, capture_output=True, text=True, env=self.env)
        if out.returncode != 0:
            raise RuntimeError(f"gendaylit failed for {hour.time}: {out.stderr.strip()}")
        line = next(x for x in out.stdout.splitlines() if x.startswith("10 "))
        return out.stdout, [float(v) for v in line.split()[1:]], k

    def trace(self, sky_text: str, options: tuple[str, ...], k: float) -> np.ndarray:
        """Luminance [cd/m2] (H*W,) of the pixel centres."""
        glow = (
            "\nskyfunc glow sky_glow\n0\n0\n4 1 1 1 0\n\nsky_glow source sky\n0\n0\n4 0 0 1 180\n"
            "\nskyfunc glow ground_glow\n0\n0\n4 1 1 1 0\n\n"
            "ground_glow source ground\n0\n0\n4 0 0 -1 180\n"
        )
        scene = self.folder / "scene.rad"
        scene.write_text(self.scene + "\n" + sky_text + glow)
        octree = self.folder / "scene.oct"
        with open(octree, "wb") as handle:
            subprocess.run(
                [self.tool("oconv"), str(scene)], stdout=handle, env=self.env, check=True
            )
        out = subprocess.run(
            [self.tool("rtrace"), "-h", "-ff", "-I-", *options, str(octree)],
            input=self.rays,
            capture_output=True,
            env=self.env,
            check=True,
        ).stdout
        rgb = np.frombuffer(out, dtype=np.float32).reshape(self.pixels, -1, 3)
        return luminance_cdm2(rgb, "radiance").astype(np.float64).mean(axis=1) / k


def _errors(ours: np.ndarray, theirs: np.ndarray, mask: np.ndarray) -> dict[str, float]:
    keep = mask & (ours >= MIN_LUM_CDM2) & (theirs >= MIN_LUM_CDM2)
    if not keep.any():
        return {"n": 0, "median": float("nan"), "p90": float("nan"), "bias": float("nan")}
    diff = np.log10(ours[keep]) - np.log10(theirs[keep])
    return {
        "n": int(keep.sum()),
        "median": float(np.median(np.abs(diff))),
        "p90": float(np.percentile(np.abs(diff), 90)),
        "bias": float(np.median(diff)),
        "abs": np.abs(diff),
    }


def _fmt(stats: dict[str, float]) -> str:
    if stats["n"] == 0:
        return "-"
    return f"{stats['median']:.3f} / {stats['p90']:.3f} / {stats['bias']:+.3f} ({stats['n']})"


def _arguments(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 hours, rtrace -ad 256")
    parser.add_argument(
        "--radiance-supersample",
        type=int,
        default=RADIANCE_SUPERSAMPLE,
        help="rtrace rays per pixel along each axis (1 = pixel centres; 2 = our own 2x2 rays)",
    )
    parser.add_argument(
        "--patch-m", type=float, default=0.5, help="our radiosity patch size [m] (default 0.5)"
    )
    parser.add_argument("--ab", type=int, help="override rtrace -ab (diagnosis)")
    parser.add_argument(
        "--ground-reflectance", type=float, help="override the ground reflectance (diagnosis)"
    )
    parser.add_argument(
        "--hours", help="comma-separated indices into HOUR_CHOICES (default: by mode)"
    )
    parser.add_argument(
        "--furniture", action="store_true", help="three desks and a building (own section)"
    )
    parser.add_argument("--no-write", action="store_true", help="print only, do not update docs")
    return parser.parse_args(argv)


def _rtrace_options(args: argparse.Namespace) -> tuple[str, ...]:
    options = RTRACE_QUICK if args.quick else RTRACE_FULL
    if args.ab is not None:
        at = options.index("-ab") + 1
        options = options[:at] + (str(args.ab),) + options[at + 1 :]
    return options


def _command(args: argparse.Namespace) -> str:
    """The command line that reproduces this run."""
    command = "python -m benchmarks.synth_vs_radiance" + (" --quick" if args.quick else "")
    command += " --furniture" if args.furniture else ""
    if args.radiance_supersample != RADIANCE_SUPERSAMPLE:
        command += f" --radiance-supersample {args.radiance_supersample}"
    for flag, value in (
        ("--ab", args.ab),
        ("--ground-reflectance", args.ground_reflectance),
        ("--hours", args.hours),
    ):
        if value is not None:
            command += f" {flag} {value}"
    if args.patch_m != 0.5:
        command += f" --patch-m {args.patch_m:g}"
    return command


@dataclasses.dataclass
class _Ours:
    """Our render of the hours: luminance and sun-patch layer per hour, pixel classes."""

    lum: np.ndarray
    sun: np.ndarray
    window_px: np.ndarray
    room_px: np.ndarray
    fraction: np.ndarray
    faces: np.ndarray
    setup_s: float
    render_s: float


def _render_ours(
    room: RoomModel, camera: np.ndarray, params: PerezSkyParameters, patch_m: float
) -> _Ours:
    start = time.perf_counter()
    renderer = RoomRenderer(
        room, tuple(camera), width=WIDTH, supersample=SUPERSAMPLE, patch_m=patch_m
    )
    setup_s = time.perf_counter() - start
    start = time.perf_counter()
    rendered = renderer.render(params)
    n = params.scale_cdm2.size
    render_s = (time.perf_counter() - start) / n
    fraction = rendered.window_fraction.ravel()
    return _Ours(
        lum=rendered.lum_cdm2.reshape(n, -1).astype(np.float64),
        sun=rendered.sunpatch_cdm2.reshape(n, -1).astype(np.float64),
        window_px=fraction >= 1.0 - 1e-6,
        room_px=fraction <= 1e-6,
        fraction=fraction,
        faces=_centre_faces(room, camera, _pixel_directions(WIDTH)[:, 0]),
        setup_s=setup_s,
        render_s=render_s,
    )


@dataclasses.dataclass
class _Comparison:
    """The tables' rows and the pooled errors, filled hour by hour."""

    rows: list = dataclasses.field(default_factory=list)
    direct_rows: list = dataclasses.field(default_factory=list)
    sky_rows: list = dataclasses.field(default_factory=list)
    pooled: dict = dataclasses.field(default_factory=lambda: {"window": [], "room": [], "all": []})
    face_pooled: dict = dataclasses.field(default_factory=lambda: {f: [] for f in range(6)})
    radiance_s: list = dataclasses.field(default_factory=list)

    def add_sky(self, hour: Hour, params: PerezSkyParameters, i: int, values, k: float) -> None:
        """gendaylit's A1 (x179) and coefficients against ours."""
        a1_ratio = 179.0 * values[0] / k / params.scale_cdm2[i]
        coef_diff = float(np.max(np.abs(np.array(values[2:7]) - params.coefficients[i])))
        ground = params.ground_lum_cdm2[i]
        ground_ratio = f"{179.0 * values[1] / k / ground:.4f}" if ground > 0 else "-"
        self.sky_rows.append([
            hour.label, f"{params.epsilon[i]:.2f}", f"{params.delta[i]:.3f}",
            f"{a1_ratio:.4f}", f"{coef_diff:.1e}", ground_ratio,
        ])  # fmt: skip

    def add_hour(self, hour: Hour, ours: _Ours, i: int, theirs: np.ndarray, direct: np.ndarray):
        """Errors of one hour: window, room and all pixels; by surface; the direct sun."""
        lum, sun = ours.lum[i], ours.sun[i]
        not_sun = ~((sun > 0) & (ours.fraction > 0))
        win = _errors(lum, theirs, ours.window_px & not_sun)
        rm = _errors(lum, theirs, ours.room_px)
        both = _errors(lum, theirs, (ours.window_px & not_sun) | ours.room_px)
        for name, stats in (("window", win), ("room", rm), ("all", both)):
            if stats["n"]:
                self.pooled[name].append(stats["abs"])
        valid = ours.room_px & (lum >= MIN_LUM_CDM2) & (theirs >= MIN_LUM_CDM2)
        signed = np.log10(np.maximum(lum, MIN_LUM_CDM2)) - np.log10(
            np.maximum(theirs, MIN_LUM_CDM2)
        )
        for f in range(6):
            self.face_pooled[f].append(signed[valid & (ours.faces == f)])
        lit = ours.room_px & (sun > 0) & (direct > 0)
        sun_stats = _errors(sun, direct, lit)
        lit_ours = ours.room_px & (sun > 0)
        lit_theirs = ours.room_px & (direct > 0)
        agree = (lit_ours == lit_theirs)[ours.room_px].mean()
        self.rows.append([
            hour.label, hour.time, f"{hour.altitude_deg:.1f} / {hour.azimuth_deg:.1f}",
            f"{hour.dni_wm2:.0f} / {hour.dhi_wm2:.0f}", _fmt(win), _fmt(rm), _fmt(both),
            f"{self.radiance_s[-1]:.1f}",
        ])  # fmt: skip
        self.direct_rows.append([
            hour.label, int(lit_ours.sum()), int(lit_theirs.sum()), f"{agree:.3f}",
            _fmt(sun_stats),
        ])  # fmt: skip
        print(self.rows[-1], self.direct_rows[-1], self.sky_rows[-1], flush=True)

    def overall(self) -> dict[str, float]:
        """Median absolute log10 error pooled over the hours: window, room, all."""
        return {
            k: float(np.median(np.concatenate(v))) if v else float("nan")
            for k, v in self.pooled.items()
        }

    def face_rows(self) -> list[list]:
        rows = []
        for f, name in enumerate(("left", "right", "back", "front", "floor", "ceiling")):
            d = np.concatenate(self.face_pooled[f])
            if d.size:
                rows.append([name, d.size, f"{np.median(np.abs(d)):.3f}", f"{np.median(d):+.3f}"])
        return rows


def main(argv: list[str] | None = None) -> int:
    args = _arguments(argv)
    options = _rtrace_options(args)
    picks = QUICK_CHOICES if args.quick else FULL_CHOICES
    if args.hours:
        picks = tuple(int(v) for v in args.hours.split(","))
    site = read_site(SITE)
    room = site.room()
    if args.furniture:
        room = dataclasses.replace(room, boxes=FURNITURE)
    if args.ground_reflectance is not None:
        room = dataclasses.replace(room, ground_reflectance=args.ground_reflectance)
    room = _separate_ground(room)
    camera = np.asarray(site.camera_position_m, dtype=np.float64)
    hours = [_pick(site, *HOUR_CHOICES[i][1:], HOUR_CHOICES[i][0]) for i in picks]
    params = _our_sky(hours, room.ground_reflectance)
    ours = _render_ours(room, camera, params, args.patch_m)
    result = _Comparison()
    with tempfile.TemporaryDirectory() as folder:
        run = RadianceRun(room, camera, Path(folder), WIDTH, args.radiance_supersample)
        for i, hour in enumerate(hours):
            sky_text, values, k = run.sky(hour)
            result.add_sky(hour, params, i, values, k)
            t0 = time.perf_counter()
            theirs = run.trace(sky_text, options, k)
            result.radiance_s.append(time.perf_counter() - t0)
            direct = run.trace(sky_text, ("-ab", "0"), k)
            result.add_hour(hour, ours, i, theirs, direct)
    print("overall median |dlog10|:", result.overall())
    markdown = _markdown(args, options, len(hours), ours, result)
    print(markdown)
    if not args.no_write:
        update_section("synth-vs-radiance" + ("-furnished" if args.furniture else ""), markdown)
    return 0


def _markdown(
    args: argparse.Namespace,
    options: tuple[str, ...],
    n_hours: int,
    ours: _Ours,
    result: _Comparison,
) -> str:
    overall = result.overall()
    mode = ("quick" if args.quick else "full") + f" ({n_hours} hours)"
    target_met = overall["all"] <= 0.1
    radiance_s = result.radiance_s
    rays_text = (
        "one ray per pixel centre"
        if args.radiance_supersample == 1
        else f"{args.radiance_supersample}x{args.radiance_supersample} rays per pixel, averaged"
        + (", the same rays as ours" if args.radiance_supersample == SUPERSAMPLE else "")
    )
    return "\n".join(
        [
            "## Synthetic site against Radiance rtrace -ab 4 (benchmarks/synth_vs_radiance.py)"
            + (", furnished" if args.furniture else ""),
            "",
            machine_line(),
            f"Mode: {mode}. Reproduce with `{_command(args)}`.",
            "",
            "The demo site (6 x 14 x 4.5 m south-facing office, window transmittance 0.6, camera "
            "(3, 10, 1.2) m"
            + (
                "; three 1.2 x 0.8 x 0.75 m desks of reflectance 0.35 in a row 6 m from the back "
                "wall and a 46 x 12 x 9 m building of reflectance 0.25 from 20 m in front of the "
                "window"
                if args.furniture
                else ""
            )
            + ") rendered by `RoomRenderer` (64x32 px, 2x2 rays per pixel, "
            f"{args.patch_m:g} m "
            'radiosity patches, Perez skies with `normalisation="gendaylit"`) and by '
            "`room_to_radiance` + `gendaylit -ang` (same sun, E0 compensated) + glow sky and "
            f"ground + `rtrace {' '.join(options)}` ({rays_text}).",
            "",
            "Cells: median / 90th percentile / signed median of log10(ours / Radiance) "
            f"(pixel count), over pixels with L >= {MIN_LUM_CDM2:g} cd/m2 in both; *window* = "
            "pixels wholly inside the window (the sun-disc pixel left out), *room* = pixels "
            "wholly on the room surfaces, *all* = both.",
            "",
            markdown_table(
                [
                    "hour",
                    "time",
                    "sun alt / az [deg]",
                    "DNI / DHI [W/m2]",
                    "window",
                    "room",
                    "all",
                    "rtrace [s]",
                ],
                result.rows,
            ),  # fmt: skip
            "",
            f"**Overall median absolute log10 error: {overall['all']:.3f}** "
            f"(window {overall['window']:.3f}, room {overall['room']:.3f}; target <= 0.1: "
            f"{'met' if target_met else 'NOT met'}).",
            "",
            f"Timings: ours {ours.setup_s:.2f} s set-up (patches, form factors, radiosity "
            f"inverse, rays) once per room, then {1000 * ours.render_s:.1f} ms per hour (the "
            "hours rendered in one batch); Radiance "
            f"{np.median(radiance_s):.1f} s per hour (median of the `-ab` runs: oconv + "
            "rtrace, 1 core); "
            f"ratio {np.median(radiance_s) / ours.render_s:.0f}x per hour.",
            "",
            "Room pixels by surface (pooled over the hours): median |log10 error| and "
            "signed median.",
            "",
            markdown_table(["surface", "pixels", "median abs error", "bias"], result.face_rows()),
            "",
            "Direct sun alone: our sun-patch layer against `rtrace -ab 0` (room pixels; lit "
            "counts, share of room pixels whose lit/unlit class agrees, and the log10 error "
            "over pixels lit in both).",
            "",
            markdown_table(
                ["hour", "lit ours", "lit Radiance", "class agreement", "error"],
                result.direct_rows,
            ),  # fmt: skip
            "",
            "Sky parameters: gendaylit's printed A1 x 179 / k and ground brightness A2 x 179 / k "
            "over ours, and the largest difference of the coefficients a..e.",
            "",
            markdown_table(
                ["hour", "epsilon", "Delta", "A1 ratio", "max coef difference", "A2 ratio"],
                result.sky_rows,
            ),
            "",
            "(The ground brightness A2 only matters beyond the 400 m ground polygon.)",
            "",
            "" if args.furniture else NOTES,  # fmt: skip
        ]
    )


if __name__ == "__main__":
    raise SystemExit(main())
