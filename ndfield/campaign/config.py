"""Campaign files: the rooms of a study and the steps to run on each.

A campaign file is TOML; paths are relative to the file::

    steps = ["train", "predict", "glare", "report"]   # default: all four, in this order
    summary = "summary"                               # campaign report folder

    [defaults]                 # any room key but name/project/site/panoramas
    preset = "fast"
    resolution = "128x64"

    [[rooms]]
    name = "r01-south"
    project = "rooms/r01"      # project folder (outputs go here)
    site = "rooms/r01/site.toml"
    epochs = 20                # a per-room override

Room keys (:data:`ROOM_KEYS`) and their defaults are those of the single
commands (``ndfield train``, ``predict``, ``glare``, ``report``); see
``docs/campaign.md``.  Unknown keys, bad values and duplicate room names are
errors naming the file and the key.

Public objects
--------------
* :class:`RoomSpec` - one room and its options
* :class:`Campaign` - the parsed file
* :class:`CampaignError` - a campaign file that cannot be used
* :func:`read_campaign` - read and check a campaign file
* :data:`STEPS`, :data:`ROOM_KEYS`
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the tomli backport has the same API
    import tomli as tomllib

__all__ = ["RoomSpec", "Campaign", "CampaignError", "read_campaign", "STEPS", "ROOM_KEYS"]

#: The steps of a room, in the order they run.
STEPS = ("train", "predict", "glare", "report")


class CampaignError(ValueError):
    """A campaign file that cannot be used; the message names the file and the key."""


@dataclasses.dataclass(frozen=True)
class RoomSpec:
    """One room of a campaign and the options of its steps.

    Attributes
    ----------
    name : str
        Room name, unique in the campaign (used in messages and the summary).
    project : Path
        Project folder; the model, predictions, glare table and report go here.
    site : Path
        Site file (TOML) of the room.
    panoramas : Path or None
        Panorama folder with an ``index.csv`` (default ``PROJECT/panoramas``
        when it holds an index, else ``PROJECT``).
    preset : str
        Network preset: ``fast``, ``balanced`` or ``paper``.
    target : str
        What the captures teach, as ``ndfield train --target`` (default ``path_gains``).
    keep_room : bool
        Keep the site file's glazing fall-off and outside boxes as written, as
        ``ndfield train --keep-room`` (default: fitted to the captures).
    training_set : str or None
        Training hours, as ``ndfield train --set`` (``month:M``, ``9day``,
        ``kmeans:N`` ...); default every captured hour.
    resolution : str
        Panorama size ``WxH`` [px] (W = 2H).
    epochs : int or None
        At most this many epochs (default: the preset's).
    budget_s : float or None
        Training wall-clock budget [s] (a budget makes training depend on speed).
    seed : int
        Random seed of the training.
    weather_year : int or None
        Calendar year given to the weather records (default: the file's).
    predict_from, predict_to : date or None
        Predicted period (default: the whole weather year).
    views : int
        Horizontal views at equal yaw steps from north.
    glare_size_px : int
        Fisheye side for the DGP [px].
    schedule : str
        Occupancy schedule, as ``ndfield report --schedule`` (in the site's zone).
    fisheye_px : int
        Fisheye side of the report's falsecolor figures [px].
    worst : int
        Falsecolor figures of the N worst hours.
    """

    name: str
    project: Path
    site: Path
    panoramas: Path | None = None
    preset: str = "fast"
    target: str = "path_gains"
    keep_room: bool = False
    training_set: str | None = None
    resolution: str = "128x64"
    epochs: int | None = None
    budget_s: float | None = None
    seed: int = 0
    weather_year: int | None = None
    predict_from: dt.date | None = None
    predict_to: dt.date | None = None
    views: int = 10
    glare_size_px: int = 256
    schedule: str = "mon-fri 8-18"
    fisheye_px: int = 256
    worst: int = 3

    @property
    def width_px(self) -> int:
        """Panorama width [px] of :attr:`resolution`."""
        return int(self.resolution.lower().split("x")[0])

    @property
    def panorama_folder(self) -> Path:
        """The panorama folder the room trains on."""
        if self.panoramas is not None:
            return self.panoramas
        candidate = self.project / "panoramas"
        return candidate if (candidate / "index.csv").exists() else self.project


#: Keys a room (or ``[defaults]``) may set, with their types.
ROOM_KEYS: dict[str, type | tuple[type, ...]] = {
    "name": str,
    "project": str,
    "site": str,
    "panoramas": str,
    "preset": str,
    "target": str,
    "keep_room": bool,
    "training_set": str,
    "resolution": str,
    "epochs": int,
    "budget_s": (int, float),
    "seed": int,
    "weather_year": int,
    "predict_from": (str, dt.date),
    "predict_to": (str, dt.date),
    "views": int,
    "glare_size_px": int,
    "schedule": str,
    "fisheye_px": int,
    "worst": int,
}
_PATH_KEYS = ("project", "site", "panoramas")
_PRESETS = ("fast", "balanced", "paper")
_TARGETS = ("path_gains", "path_gains_net", "log_ratio", "absolute")


@dataclasses.dataclass(frozen=True)
class Campaign:
    """A parsed campaign file.

    Attributes
    ----------
    path : Path
        The file read.
    rooms : tuple of RoomSpec
    steps : tuple of str
        Steps to run on every room, in :data:`STEPS` order.
    summary_dir : Path
        Folder of the campaign report (``summary/`` next to the file by default).
    """

    path: Path
    rooms: tuple[RoomSpec, ...]
    steps: tuple[str, ...] = STEPS
    summary_dir: Path = Path("summary")


def read_campaign(path: str | os.PathLike[str]) -> Campaign:
    """Read and check a campaign file.

    Parameters
    ----------
    path : path
        The campaign file (TOML).

    Returns
    -------
    Campaign

    Raises
    ------
    CampaignError
        For a missing or malformed file, an unknown key, a bad value or a
        duplicate room name; the message names the file and the key.
    """
    source = Path(path)
    try:
        table = tomllib.loads(source.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CampaignError(f"{source}: no such campaign file") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        raise CampaignError(f"{source}: not a readable TOML file: {error}") from None
    unknown = sorted(set(table) - {"steps", "summary", "defaults", "rooms"})
    if unknown:
        raise CampaignError(f"{source}: unknown key {unknown[0]!r}")
    steps = _steps(table.get("steps", list(STEPS)), source)
    defaults = table.get("defaults", {})
    if not isinstance(defaults, Mapping):
        raise CampaignError(f"{source}: [defaults] must be a table")
    rooms_table = table.get("rooms", [])
    if not isinstance(rooms_table, list) or not rooms_table:
        raise CampaignError(f"{source}: needs at least one [[rooms]] table")
    rooms = tuple(
        _room({**defaults, **room}, source, f"rooms[{i}]") for i, room in enumerate(rooms_table)
    )
    names = [room.name for room in rooms]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise CampaignError(f"{source}: room name {repeated[0]!r} is used twice")
    summary = table.get("summary", "summary")
    if not isinstance(summary, str):
        raise CampaignError(f"{source}: key 'summary': expected a folder name")
    return Campaign(source, rooms, steps, source.parent / summary)


def _steps(value: Any, source: Path) -> tuple[str, ...]:
    if not isinstance(value, list) or not value or not all(isinstance(s, str) for s in value):
        raise CampaignError(f"{source}: key 'steps': expected a list of {', '.join(STEPS)}")
    bad = [s for s in value if s not in STEPS]
    if bad:
        raise CampaignError(
            f"{source}: key 'steps': unknown step {bad[0]!r} (choose from {', '.join(STEPS)})"
        )
    return tuple(s for s in STEPS if s in value)


def _room(table: Any, source: Path, where: str) -> RoomSpec:
    if not isinstance(table, Mapping):
        raise CampaignError(f"{source}: {where} must be a table")
    for key, value in table.items():
        if key not in ROOM_KEYS:
            raise CampaignError(f"{source}: {where}: unknown key {key!r}")
        wanted = ROOM_KEYS[key]
        if not isinstance(value, wanted) or (isinstance(value, bool) and wanted is not bool):
            raise CampaignError(f"{source}: {where}: key {key!r}: unexpected value {value!r}")
    for key in ("project", "site"):
        if key not in table:
            raise CampaignError(f"{source}: {where}: key {key!r} is required")
    values = dict(table)
    for key in _PATH_KEYS:
        if key in values:
            values[key] = source.parent / values[key]
    values.setdefault("name", values["project"].name)
    for key in ("predict_from", "predict_to"):
        if isinstance(values.get(key), str):
            try:
                values[key] = dt.date.fromisoformat(values[key])
            except ValueError:
                raise CampaignError(
                    f"{source}: {where}: key {key!r}: expected YYYY-MM-DD, got {values[key]!r}"
                ) from None
    room = RoomSpec(**values)
    _check_room(room, source, f"{where} ({room.name})")
    return room


def _check_room(room: RoomSpec, source: Path, where: str) -> None:
    if room.preset not in _PRESETS:
        raise CampaignError(
            f"{source}: {where}: key 'preset': choose from {', '.join(_PRESETS)}, "
            f"got {room.preset!r}"
        )
    if room.target not in _TARGETS:
        raise CampaignError(
            f"{source}: {where}: key 'target': choose from {', '.join(_TARGETS)}, "
            f"got {room.target!r}"
        )
    try:
        width, height = (int(x) for x in room.resolution.lower().split("x"))
    except ValueError:
        width = height = 0
    if height < 2 or width != 2 * height:
        raise CampaignError(
            f"{source}: {where}: key 'resolution': expected WxH with W = 2H, "
            f"got {room.resolution!r}"
        )
    minimum = {"views": 1, "glare_size_px": 8, "fisheye_px": 8, "worst": 0, "epochs": 1}
    for key, least in minimum.items():
        value = getattr(room, key)
        if value is not None and value < least:
            raise CampaignError(f"{source}: {where}: key {key!r}: must be >= {least}")
    if room.budget_s is not None and not room.budget_s > 0:
        raise CampaignError(f"{source}: {where}: key 'budget_s': must be > 0")
