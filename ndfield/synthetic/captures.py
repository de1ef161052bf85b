"""Feed the synthetic site to the synthetic camera: cards and meter logs of a field campaign.

For each chosen daylight hour, the true luminance panorama of the site's room
(:class:`~ndfield.synthetic.site.RoomRenderer`, at a resolution finer than
the model's) is cut into a fisheye view for every shot of the panoramic head
(default one shot facing the camera heading; e.g. ``(heading, heading + 180)``
for two back-to-back fisheyes), and each view is shot as a bracket by the
synthetic camera (:func:`ndfield.synthetic.card.write_card`: real
EXIF, the camera's response, vignetting, noise, clipping).  Each hour becomes
one small card folder ``OUT/cards/<time>/DCIM/100NDCAM/...``, as a researcher
who swaps cards would have; ``ndfield ingest OUT/cards`` reads them all.

Beside the cards, ``OUT/meters.csv`` holds what the two meters would have read
before and after each capture (the format of ``ndfield log --import-csv``):
the luminance of a grey target (a floor patch of the first shot, given by its
circle in that shot's pixels, see :attr:`GREY_TARGET`) and the vertical
illuminance at the lens of the first shot, both from the truth, with a small
random meter error.  The camera clock is the site's **standard time** (the
protocol in docs/user-guide.md); ingest with the matching fixed zone.
"""

from __future__ import annotations

import csv
import dataclasses
import os
from datetime import timedelta
from pathlib import Path

import numpy as np

from ndfield.calibrate.illuminance import ev_fisheye_lux
from ndfield.geometry import fisheye_pixels_from_directions
from ndfield.io.atomic import atomic_path
from ndfield.model.glare.view_projector import FisheyeViewProjector
from ndfield.model.inputs.hours import SiteHours
from ndfield.model.inputs.room import RoomModel
from ndfield.synthetic.card import write_card
from ndfield.synthetic.scene import FISHEYE_VIEW, SyntheticScene
from ndfield.synthetic.site import RoomRenderer
from ndfield.synthetic.year import time_stem
from ndfield.units import radiance_from_luminance

__all__ = [
    "GreyTarget",
    "CampaignFiles",
    "write_campaign",
    "write_uniform_field_card",
    "grey_target_for",
]


@dataclasses.dataclass(frozen=True)
class GreyTarget:
    """The grey target seen in the first shot: circle centre (x, y) and radius [px]."""

    centre_px: tuple[float, float]
    radius_px: float


@dataclasses.dataclass
class CampaignFiles:
    """Where a synthetic campaign was written."""

    cards: Path
    meters_csv: Path
    grey_target: GreyTarget
    hours: int


def grey_target_for(size_px: int, down_deg: float = 35.0, radius_deg: float = 3.0) -> GreyTarget:
    """A floor patch ``down_deg`` below the optical axis of an equidistant 180° fisheye."""
    direction = np.array([0.0, np.cos(np.radians(down_deg)), -np.sin(np.radians(down_deg))])
    x, y = fisheye_pixels_from_directions(direction[None], size_px)[:2]
    radius = radius_deg / 180.0 * size_px
    return GreyTarget((float(np.ravel(x)[0]), float(np.ravel(y)[0])), float(radius))


def write_campaign(
    room: RoomModel,
    camera_m: tuple[float, float, float],
    heading_deg: float,
    hours: SiteHours,
    out_dir: str | os.PathLike[str],
    *,
    fisheye_px: int = 256,
    yaws_deg: tuple[float, ...] | None = None,
    pano_width: int = 512,
    meter_error: float = 0.01,
    seed: int = 0,
) -> CampaignFiles:
    """Shoot every hour of ``hours`` with the synthetic camera; write cards and meter log."""
    root = Path(out_dir)
    cards = root / "cards"
    cards.mkdir(parents=True, exist_ok=True)
    yaws = tuple(yaws_deg) if yaws_deg else (heading_deg,)
    renderer = RoomRenderer(room, camera_m, width=pano_width, supersample=2)
    projector = FisheyeViewProjector(pano_width, fisheye_px)
    target = grey_target_for(fisheye_px)
    rng = np.random.default_rng(seed)
    rows: list[dict[str, str]] = []
    for start in range(0, len(hours), 32):
        index = np.arange(start, min(start + 32, len(hours)))
        panoramas = renderer.render(hours.sky.select(index)).lum_cdm2
        for k, hour in enumerate(index):
            time = hours.conditions.times[hour]
            scenes = [_scene(panoramas[k], yaw, projector, hours, hour) for yaw in yaws]
            card = cards / time_stem(time)
            clock = time.replace(tzinfo=None)  # the camera clock: standard time, no zone
            if not (card / "truth" / "manifest.json").exists():
                write_card(
                    card,
                    brackets=len(yaws),
                    start=clock,
                    every=timedelta(minutes=1),
                    scene=lambda i, _t, scenes=scenes: scenes[i],
                    size_px=fisheye_px,
                    seed=seed + int(hour),
                )
            lum = scenes[0].luminance_cdm2()
            yy, xx = np.mgrid[:fisheye_px, :fisheye_px]
            disc = (xx - target.centre_px[0]) ** 2 + (yy - target.centre_px[1]) ** 2
            grey = float(lum[disc <= target.radius_px**2].mean())
            ev = ev_fisheye_lux(lum)
            end = time + timedelta(minutes=len(yaws))
            for phase, when in (("before", time - timedelta(seconds=30)), ("after", end)):
                for kind, value in (("grey_cdm2", grey), ("ev_lux", ev)):
                    reading = value * (1.0 + meter_error * rng.standard_normal())
                    rows.append(
                        {
                            "time": when.isoformat(),
                            "kind": kind,
                            "value": f"{reading:.6g}",
                            "phase": phase,
                            "note": "synthetic",
                        }
                    )
    meters = root / "meters.csv"
    with atomic_path(meters) as tmp:
        with open(tmp, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=["time", "kind", "value", "phase", "note"])
            writer.writeheader()
            writer.writerows(rows)
    return CampaignFiles(cards, meters, target, len(hours))


def _scene(
    pano_cdm2: np.ndarray,
    yaw_deg: float,
    projector: FisheyeViewProjector,
    hours: SiteHours,
    hour: int,
) -> SyntheticScene:
    fisheye, valid = projector.project(pano_cdm2, yaw_deg)
    radiance = radiance_from_luminance(np.maximum(fisheye, 0.0)) * valid[..., None]
    return SyntheticScene(
        radiance=radiance.astype(np.float32),
        valid_mask=valid,
        sun_mask=fisheye > 1e6,
        sun_xy_px=None,
        sun_altitude_deg=float(hours.conditions.altitude_deg[hour]),
        sun_azimuth_deg=float(hours.conditions.azimuth_deg[hour]),
        projection="fisheye",
        view=FISHEYE_VIEW,
        window_azimuth_deg=float(yaw_deg),
    )


def write_uniform_field_card(
    out_dir: str | os.PathLike[str],
    *,
    fisheye_px: int = 256,
    lum_cdm2: tuple[float, ...] = (200.0, 2000.0),
    seed: int = 0,
) -> Path:
    """A vignetting calibration series: brackets of a uniform luminance field (an
    integrating sphere or a uniformly lit dome), one per luminance, shot with the same
    camera, lens and aperture as the campaign.  Returns the card folder.
    """
    from datetime import datetime

    from ndfield.synthetic.scene import uniform_scene

    scenes = [uniform_scene(fisheye_px, value) for value in lum_cdm2]
    card = Path(out_dir)
    if not (card / "truth" / "manifest.json").exists():
        write_card(
            card,
            brackets=len(scenes),
            start=datetime(2026, 2, 27, 10, 0),
            every=timedelta(minutes=5),
            scene=lambda i, _t: scenes[i],
            size_px=fisheye_px,
            seed=seed,
        )
    return card
