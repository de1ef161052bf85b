"""Synthetic campaigns: N different rooms, each a project with a month of calibrated panoramas.

``ndfield synth-campaign OUT --rooms N`` writes::

    OUT/campaign.toml                      the campaign file (see docs/campaign.md)
    OUT/weather/greensboro_723170.epw      the weather every room shares
    OUT/rooms/roomNN/site.toml             the room's site file
    OUT/rooms/roomNN/panoramas/index.csv   its hours, rendered by the synthetic site
                                           (truth luminance, sun patches, sky maps)

The rooms differ in orientation (the window wall's azimuth cycles through
south, east, west, south-east, south-west, north ...), window size, room
width, depth and height, latitude (within 1.5° of the weather station, so the
station stays a fair description of the climate) and furniture (0 to 3 desks
in a row between the camera and the window, cycling: the sun patches fall on
them and their shadows on the floor).

The panoramas are the synthetic truth of each hour, what a perfectly
calibrated capture would hold; ``ndfield demo`` shows the full chain from
the synthetic camera's cards instead.

Public objects
--------------
* :class:`SyntheticRoom` - the parameters of one room
* :func:`synthetic_rooms` - N different rooms
* :func:`write_synthetic_campaign` - write the campaign
"""

from __future__ import annotations

import dataclasses
import os
import shutil
from collections.abc import Callable
from datetime import date
from pathlib import Path

import numpy as np

from ndfield.io.atomic import write_bytes_atomic

__all__ = ["SyntheticRoom", "synthetic_rooms", "write_synthetic_campaign"]

_DATA = Path(__file__).resolve().parents[1] / "data"
_WEATHER = "greensboro_723170.epw"
_STATION_LATITUDE_DEG = 36.10
_LONGITUDE_DEG = -79.95
#: Size of a synthetic desk [m]: width, depth, height.
DESK_SIZE_M = (1.2, 0.7, 0.75)
#: Azimuths of the window wall [deg east of north], in the order rooms take them.
_FRONT_AZIMUTHS_DEG = (180.0, 90.0, 270.0, 135.0, 225.0, 0.0, 160.0, 200.0)


@dataclasses.dataclass(frozen=True)
class SyntheticRoom:
    """One synthetic room.

    Attributes
    ----------
    name : str
    front_azimuth_deg : float
        Azimuth of the window wall's outward normal [deg east of north].
    width_m, depth_m, height_m : float
        Room size [m].
    window_width_m, window_height_m : float
        The one window in the front wall, centred, sill at 0.9 m [m].
    latitude_deg : float
        Site latitude [deg], north positive.
    desks : int
        Desks (1.2 × 0.7 × 0.75 m, reflectance 0.4) in a row at 80 % of the depth.
    """

    name: str
    front_azimuth_deg: float
    width_m: float
    depth_m: float
    height_m: float
    window_width_m: float
    window_height_m: float
    latitude_deg: float
    desks: int = 0

    @property
    def camera_m(self) -> tuple[float, float, float]:
        """Camera position [m]: centred, 40 % of the depth from the window, seated eye height."""
        return (self.width_m / 2, round(0.6 * self.depth_m, 3), 1.2)

    def site_toml(self, weather: str) -> str:
        """The room's site file; ``weather`` is the weather file relative to it."""
        x, y, z = self.camera_m
        offset = (self.width_m - self.window_width_m) / 2
        return f"""# Synthetic room {self.name} (ndfield synth-campaign)
name = "{self.name}"
latitude = {self.latitude_deg:.3f}
longitude = {_LONGITUDE_DEG}
time_zone = "America/New_York"
elevation = 273.0
weather = "{weather}"
ground_reflectance = 0.2

[camera]
position = [{x:g}, {y:g}, {z:g}]
heading = {self.front_azimuth_deg:g}

[room]
width = {self.width_m:g}
depth = {self.depth_m:g}
height = {self.height_m:g}
front_azimuth = {self.front_azimuth_deg:g}

[room.reflectance]
walls = 0.5
ceiling = 0.8
floor = 0.2

[[room.windows]]
name = "window"
wall = "front"
offset = {offset:g}
sill = 0.9
width = {self.window_width_m:g}
height = {self.window_height_m:g}
transmittance = 0.6
""" + "".join(self._desk_toml(k) for k in range(self.desks))

    def _desk_toml(self, k: int) -> str:
        """The k-th desk, centred in its share of the room's width."""
        x = (k + 0.5) * self.width_m / self.desks - DESK_SIZE_M[0] / 2
        y = round(0.8 * self.depth_m - DESK_SIZE_M[1] / 2, 3)
        size = ", ".join(f"{v:g}" for v in DESK_SIZE_M)
        return f"""
[[room.boxes]]
name = "desk {k + 1}"
origin = [{x:.3f}, {y:g}, 0.0]
size = [{size}]
reflectance = 0.4
"""


def synthetic_rooms(count: int, seed: int = 0) -> list[SyntheticRoom]:
    """``count`` rooms that differ in orientation, window, size and latitude.

    Parameters
    ----------
    count : int
        Rooms [-], at least 1.
    seed : int
        Seed of the sizes and latitudes (orientations cycle regardless).
    """
    if count < 1:
        raise ValueError(f"--rooms must be at least 1, got {count}")
    rng = np.random.default_rng(seed)
    rooms = []
    for i in range(count):
        width = round(float(rng.uniform(4.0, 8.0)), 2)
        height = round(float(rng.uniform(3.0, 4.5)), 2)
        rooms.append(
            SyntheticRoom(
                name=f"room{i + 1:02d}",
                front_azimuth_deg=_FRONT_AZIMUTHS_DEG[i % len(_FRONT_AZIMUTHS_DEG)],
                width_m=width,
                depth_m=round(float(rng.uniform(5.0, 14.0)), 2),
                height_m=height,
                window_width_m=round(width * float(rng.uniform(0.35, 0.9)), 2),
                window_height_m=round(float(rng.uniform(1.2, height - 1.2)), 2),
                latitude_deg=round(_STATION_LATITUDE_DEG + float(rng.uniform(-1.5, 1.5)), 3),
                desks=i % 4,
            )
        )
    return rooms


def _campaign_toml(
    rooms: list[SyntheticRoom], resolution: str, year: int, epochs: int | None
) -> str:
    lines = [
        "# Synthetic campaign (ndfield synth-campaign); see docs/campaign.md",
        'steps = ["train", "predict", "glare", "report"]',
        "",
        "[defaults]",
        f'resolution = "{resolution}"',
        'preset = "fast"',
        f"weather_year = {year}",
    ]
    if epochs is not None:
        lines.append(f"epochs = {epochs}")
    for room in rooms:
        lines += [
            "",
            "[[rooms]]",
            f'name = "{room.name}"',
            f'project = "rooms/{room.name}"',
            f'site = "rooms/{room.name}/site.toml"',
        ]
    return "\n".join(lines) + "\n"


def write_synthetic_campaign(
    out_dir: str | os.PathLike[str],
    rooms: int,
    *,
    width_px: int = 128,
    start: date = date(2026, 3, 1),
    end: date = date(2026, 3, 31),
    year: int = 2026,
    seed: int = 0,
    epochs: int | None = None,
    supersample: int = 3,
    say: Callable[[str], None] | None = None,
) -> Path:
    """Write ``rooms`` synthetic rooms and their campaign file; return ``OUT/campaign.toml``.

    Parameters
    ----------
    out_dir : path
        Output folder.
    rooms : int
        Number of rooms [-].
    width_px : int
        Panorama width [px] (height = width / 2); also the campaign's resolution.
    start, end : date
        Captured period (every daylight hour is rendered).
    year : int
        Calendar year of the hours.
    seed : int
        Seed of the room parameters.
    epochs : int, optional
        ``epochs`` written to the campaign's defaults (default: the preset's).
    supersample : int
        Rays per pixel along each axis of the renderer [-].
    say : callable, optional
        Receives one line per room written.
    """
    from ndfield.model.inputs.hours import site_daylight_hours
    from ndfield.model.inputs.site import read_site
    from ndfield.synthetic.year import render_site_hours

    root = Path(out_dir)
    (root / "weather").mkdir(parents=True, exist_ok=True)
    shutil.copyfile(_DATA / _WEATHER, root / "weather" / _WEATHER)
    chosen = synthetic_rooms(rooms, seed)
    for room in chosen:
        project = root / "rooms" / room.name
        site_path = project / "site.toml"
        write_bytes_atomic(site_path, room.site_toml(f"../../weather/{_WEATHER}").encode())
        site = read_site(site_path)
        hours = site_daylight_hours(site, site.weather(year=year), start=start, end=end)
        render_site_hours(
            site.room(),
            site.camera_position_m,
            hours,
            project / "panoramas",
            width=width_px,
            supersample=supersample,
        )
        if say is not None:
            say(f"{room.name}: {len(hours)} hours, window facing {room.front_azimuth_deg:g}°")
    path = root / "campaign.toml"
    text = _campaign_toml(chosen, f"{width_px}x{width_px // 2}", year, epochs)
    write_bytes_atomic(path, text.encode())
    return path
