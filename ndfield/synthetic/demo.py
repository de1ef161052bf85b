"""``ndfield demo``: the whole toolkit on the embedded default site, start to finish.

1. **field campaign** - the synthetic site (a south-facing office, Greensboro
   NC weather) is shot hour by hour for a month by the synthetic camera with
   a fisheye lens, with grey-card and illuminance meter readings
   (:mod:`ndfield.synthetic.captures`);
2. ``ndfield ingest`` - cards -> merged HDR captures and the catalog;
3. ``ndfield log --import-csv`` - the meter readings into the catalog;
4. ``ndfield calibrate`` - grey-card scaling, overflow fix, panoramas;
5. ``ndfield train`` - the crude render's path gains fitted to the month (the default
   target; no network);
6. ``ndfield predict`` - every daylight hour of the year;
7. ``ndfield glare`` and ``ndfield report`` - DGP per hour and view, the report;
8. a comparison of the predictions with the synthetic truth on held-out hours.

Each step is the command a researcher would run, called in-process.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import time
from collections.abc import Callable, Iterator
from datetime import date
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ndfield.io.atomic import write_bytes_atomic

if TYPE_CHECKING:
    from ndfield.synthetic.captures import CampaignFiles

__all__ = ["DemoSettings", "run_demo", "DEMO_SITE_PATH"]

DEMO_SITE_PATH = Path(__file__).resolve().parents[1] / "data" / "demo_site.toml"
DEMO_YEAR = 2026


@dataclasses.dataclass
class DemoSettings:
    """Sizes of the demo (the defaults finish in minutes on a 2-core laptop)."""

    capture_from: date = date(DEMO_YEAR, 3, 1)
    capture_to: date = date(DEMO_YEAR, 3, 31)
    fisheye_px: int = 128
    shot_yaws_deg: tuple[float, ...] = (0.0, 180.0)  # back-to-back, from the heading
    panorama_px: int = 128
    resolution: str = "128x64"
    train_budget: str = "4m"
    train_epochs: int | None = None
    glare_size_px: int = 128
    evaluate_every: int = 10
    seed: int = 0


class DemoError(RuntimeError):
    """A step of the demo failed (names the step)."""


LENS_NAME = "Synthetic 8mm f/3.5 Circular Fisheye"  # the synthetic camera's EXIF LensModel


def _setup_toml(target, heading_deg: float, yaws_deg: tuple[float, ...], width_px: int) -> str:
    x, y = target.centre_px
    yaws = ", ".join(f"{yaw:g}" for yaw in yaws_deg)
    return f"""# Camera set-up of the demo campaign (see docs/setup.md)
[lens]
projection = "equidistant"
fov_deg = 180.0

[head]
heading_deg = {heading_deg:g}
yaw_deg = [{yaws}]
set_max_gap_s = 120.0

[grey_card]
circle = [{x:.3f}, {y:.3f}, {target.radius_px:.3f}]

[vignetting]
profiles = "vignetting.json"
lens = "{LENS_NAME}"

[panorama]
width_px = {width_px}
refine = false
"""


def _vignetting_profile(root: Path, settings: DemoSettings, camera_zone: str) -> Path:
    """Shoot a uniform field, ingest it, fit the lens's vignetting profile and store it."""
    from ndfield.calibrate.vignetting import characterise_vignetting_uniform, save_profile
    from ndfield.capture.ingest import ingest
    from ndfield.io import read_exr
    from ndfield.synthetic.captures import write_uniform_field_card

    card = write_uniform_field_card(
        root / "field" / "vignetting-card", fisheye_px=settings.fisheye_px, seed=settings.seed
    )
    project = root / "vignetting"
    summary = ingest(card, project, tz=camera_zone, quiet=True, progress=False)
    if summary.exit_code != 0:
        raise DemoError(f"vignetting series: ingest failed:\n{summary.report()}")
    images = [read_exr(path)[0] for path in sorted((project / "captures").glob("*.exr"))]
    profile = characterise_vignetting_uniform(
        images, lens=LENS_NAME, f_number=11.0, notes="demo: uniform field, 2 luminances"
    )
    return save_profile(root / "vignetting.json", profile)


def run_demo(
    out_dir: str | Path,
    settings: DemoSettings | None = None,
    say: Callable[[str], None] = print,
) -> dict[str, object]:
    """Run every stage; returns the evaluation summary (also written as JSON)."""
    from ndfield.model.inputs.hours import site_daylight_hours
    from ndfield.model.inputs.site import read_site
    from ndfield.synthetic.captures import write_campaign

    settings = settings or DemoSettings()
    root = Path(out_dir)
    project = root / "project"
    site = read_site(DEMO_SITE_PATH)
    weather = site.weather(year=DEMO_YEAR)
    offset_h = -site.standard_offset(DEMO_YEAR).total_seconds() / 3600
    camera_zone = f"Etc/GMT{offset_h:+.0f}"  # the camera clock keeps standard time
    steps = _DemoSteps(root / "logs", say)
    hours = site_daylight_hours(site, weather, start=settings.capture_from, end=settings.capture_to)
    campaign = steps.run(
        "field campaign (synthetic camera and meters)",
        lambda: write_campaign(
            site.room(),
            site.camera_position_m,
            site.camera_heading_deg,
            hours,
            root / "field",
            fisheye_px=settings.fisheye_px,
            pano_width=2 * settings.fisheye_px,
            seed=settings.seed,
            yaws_deg=tuple(site.camera_heading_deg + yaw for yaw in settings.shot_yaws_deg),
        ),
    )
    steps.run(
        "vignetting profile (uniform-field series)",
        lambda: _vignetting_profile(root, settings, camera_zone),
    )
    setup = root / "setup.toml"
    write_bytes_atomic(
        setup,
        _setup_toml(
            campaign.grey_target,
            site.camera_heading_deg,
            settings.shot_yaws_deg,
            settings.panorama_px,
        ).encode(),
    )
    for name, argv in _command_steps(project, setup, campaign, camera_zone, settings):
        steps.command(name, argv)
    summary = steps.run(
        "compare with the synthetic truth",
        lambda: _evaluate(project, site, weather, settings),
    )
    summary["seconds"] = steps.timings
    write_bytes_atomic(root / "evaluation.json", json.dumps(summary, indent=2).encode())
    return summary


class _DemoSteps:
    """Runs the demo's steps one by one: a log file each, timed, announced by ``say``."""

    def __init__(self, logs: Path, say: Callable[[str], None]) -> None:
        logs.mkdir(parents=True, exist_ok=True)
        self.logs, self.say = logs, say
        self.timings: dict[str, float] = {}

    def run(self, name: str, action: Callable[[], Any]) -> Any:
        """Run a library call as a step; returns its result."""
        with self._logged(name):
            return action()

    def command(self, name: str, argv: list[str]) -> None:
        """Run ``ndfield ARGV`` as a step; a non-zero exit is a :class:`DemoError`."""
        from ndfield.cli import main

        with self._logged(name) as log_path:
            print("$ ndfield " + " ".join(argv), flush=True)
            code = main(argv)
        if code != 0:
            raise DemoError(
                f"step '{name}' failed: ndfield {' '.join(argv)} exited {code} (see {log_path})"
            )

    @contextlib.contextmanager
    def _logged(self, name: str) -> Iterator[Path]:
        self.say(f"[demo] {name} ...")
        began = time.perf_counter()
        slug = name.split(" (")[0].replace(" ", "-")
        log_path = self.logs / f"{len(self.timings) + 1:02d}-{slug}.log"
        with open(log_path, "w") as log, contextlib.redirect_stdout(log):
            yield log_path
        self.timings[name] = time.perf_counter() - began
        self.say(f"[demo] {name} done in {self.timings[name]:.0f} s")


def _command_steps(
    project: Path, setup: Path, campaign: CampaignFiles, camera_zone: str, settings: DemoSettings
) -> list[tuple[str, list[str]]]:
    """The ``ndfield`` commands a researcher would run, in order, on the campaign."""
    site_path = str(DEMO_SITE_PATH)
    epochs = ["--epochs", str(settings.train_epochs)] if settings.train_epochs else []
    return [
        (
            "ingest",
            ["ingest", str(campaign.cards), "--out", str(project), "--tz", camera_zone, "--quiet"],
        ),
        ("meter readings", ["log", str(project), "--import-csv", str(campaign.meters_csv)]),
        ("calibrate", ["calibrate", str(project), "--setup", str(setup), "--quiet"]),
        (
            "train",
            [
                "train",
                str(project),
                "--site",
                site_path,
                "--resolution",
                settings.resolution,
                "--budget",
                settings.train_budget,
                "--quiet",
                "--seed",
                str(settings.seed),
                *epochs,
            ],
        ),
        (
            "predict the year",
            [
                "predict",
                str(project),
                "--site",
                site_path,
                "--weather-year",
                str(DEMO_YEAR),
                "--quiet",
            ],
        ),
        ("glare", ["glare", str(project), "--size", str(settings.glare_size_px), "--quiet"]),
        ("report", ["report", str(project)]),
    ]


def _evaluate(project: Path, site, weather, settings: DemoSettings) -> dict[str, object]:
    """Predictions vs truth on every n-th predicted hour outside the captured period."""
    from ndfield.geometry import equirect_solid_angles
    from ndfield.model.glare.panorama_dgp import dgp_panoramas
    from ndfield.model.inputs.hours import site_daylight_hours
    from ndfield.model.learn.metrics import log10_errors
    from ndfield.model.learn.predict import PredictionStore
    from ndfield.synthetic.site import RoomRenderer

    store = PredictionStore(project / "predictions")
    year = site_daylight_hours(site, weather)
    captured = {
        t for t in year.conditions.times if settings.capture_from <= t.date() <= settings.capture_to
    }
    positions = [i for i, t in enumerate(store.times) if t not in captured]
    positions = positions[:: settings.evaluate_every]
    by_time = {t: i for i, t in enumerate(year.conditions.times)}
    hour_index = np.array([by_time[store.times[i]] for i in positions])
    width = store.meta["width"]
    renderer = RoomRenderer(site.room(), site.camera_position_m, width=width, supersample=3)
    truth = renderer.render(year.sky.select(hour_index)).lum_cdm2
    pred = np.stack([store.read(i) for i in positions])
    valid = store.valid
    errors = log10_errors(pred, truth, equirect_solid_angles(width), valid)
    summary: dict[str, object] = {"hours_compared": len(positions), **errors}
    dgp_true = dgp_panoramas(truth, size_px=settings.glare_size_px, valid=valid).dgp
    dgp_pred = dgp_panoramas(pred, size_px=settings.glare_size_px, valid=valid).dgp
    residual = float(((dgp_pred - dgp_true) ** 2).sum())
    total = float(((dgp_true - dgp_true.mean()) ** 2).sum())
    summary.update(
        {
            "dgp_r2": 1 - residual / max(total, 1e-30),
            "dgp_mse": residual / dgp_true.size,
            "dgp_views_compared": int(dgp_true.size),
        }
    )
    return summary
