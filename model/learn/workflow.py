"""Train on a folder of calibrated panoramas and predict a site's year: the model stage end to end.

"Model only what a scene requires" is decided here, from physics and inputs:

* pixels that see the sky or ground straight through a window are the Perez
  sky map times the glazing transmittance (``sky_from_map``), so the network
  learns only the room;
* the sun-patch branch is dropped when the crude model says direct sun never
  enters the room in any daylight hour of the weather year;
* invalid pixels (no data in the captures) are never trained on or predicted;
* ``target="log_ratio"`` trains the network on the log10 ratio of the captures
  to the crude model's full render of each hour and predicts that render times
  the learned correction (:mod:`ndfield.model.learn.crude.base`); the sky and
  sun-disc pixels above still bypass the network;
* ``target="path_gains"`` fits gains on the crude render's light paths to the
  captures and trains no network (:mod:`ndfield.model.learn.crude.path_gains`);
  ``"path_gains_net"`` trains the log-ratio network on that render.

``benchmarks/model.py`` measures what each choice saves and costs.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable
from datetime import date
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from ndfield.io.panorama_folder import read_index
from ndfield.model.inputs.crude_render import CrudeRender
from ndfield.model.inputs.hour_inputs import ModelInputs
from ndfield.model.inputs.hours import site_daylight_hours
from ndfield.model.inputs.site import Site
from ndfield.model.inputs.sunpatch import direct_sun_reaches_room
from ndfield.model.inputs.weather import WeatherData
from ndfield.model.learn.coverage import TrainingCoverage
from ndfield.model.learn.crude.base import TARGETS, CrudeBase, LogRatioTarget
from ndfield.model.learn.crude.check import CrudeCheck, check_crude_model
from ndfield.model.learn.crude.path_gains import PathGains, fit_path_gains, pixel_surfaces
from ndfield.model.learn.crude.room_fit import RoomFit, apply_room_fit, fit_room
from ndfield.model.learn.dataset import (
    HourConditions,
    TrainingSet,
    split_hours,
)
from ndfield.model.learn.model_file import TrainedModel
from ndfield.model.learn.predict import PredictionStore, predict_hours
from ndfield.model.learn.preprocess import FeatureRanges, LuminanceTransform, choose_gamma
from ndfield.model.learn.selection import select_hours
from ndfield.model.learn.train import PRESETS, TrainingLog, choose_device, train_network
from ndfield.model.learn.training_set import build_training_set, hour_irradiance

__all__ = [
    "TrainOptions",
    "crude_base",
    "train_from_folder",
    "train_model",
    "predict_site",
    "sun_disc_pixels",
]


@dataclasses.dataclass
class TrainOptions:
    """Choices of ``ndfield train`` (see the command's help)."""

    width: int = 128
    preset: str = "fast"
    selection: str | None = None
    start: date | None = None
    end: date | None = None
    budget_s: float | None = None
    max_epochs: int | None = None
    seed: int = 0
    sky_from_map: bool = True
    window_features: bool = True
    drop_unused_sun_branch: bool = True
    validation_fraction: float = 0.2
    device: str | None = None
    checkpoint: Path | None = None
    #: what the captures teach (:data:`~ndfield.model.learn.crude.base.TARGETS`): the crude
    #: render's path gains (no network; the default, best on Radiance rooms it was never tuned
    #: on, docs/benchmarks.md), a network on top of them, a network on the crude render's log
    #: ratio, or a network of the absolute log luminance
    target: str = "path_gains"
    #: fit the glazing's fall-off and the outside boxes' height and distance to the
    #: captures before anything is learned (:mod:`ndfield.model.learn.crude.room_fit`)
    fit_room: bool = True


def sun_disc_pixels(sun_disc_cdm2: NDArray[np.float32], margin_px: int = 1) -> NDArray[np.bool_]:
    """(N, H, W) samples near a visible sun disc: the disc's pixels grown by ``margin_px``.

    The network is not trained on them: the disc comes from physics
    (:meth:`ModelInputs.sun_disc`), and a capture's sun may sit a pixel off the
    crude model's (lens, stitching, the flux spread by the overflow fix).
    """
    near = np.asarray(sun_disc_cdm2) > 0
    if margin_px <= 0 or not near.any():
        return near
    size = 2 * margin_px + 1
    kernel = np.ones((size, size), dtype=np.uint8)
    grown = np.empty_like(near)
    for i, layer in enumerate(near):
        if layer.any():  # columns wrap round the panorama's azimuth
            padded = np.pad(layer.astype(np.uint8), ((0, 0), (margin_px, margin_px)), mode="wrap")
            grown[i] = cv2.dilate(padded, kernel)[:, margin_px:-margin_px] > 0
        else:
            grown[i] = False
    return grown


def train_from_folder(
    folder: str | os.PathLike[str],
    site: Site,
    options: TrainOptions,
    weather: WeatherData | None = None,
    on_epoch: Callable[[int, float, float, float], None] | None = None,
) -> tuple[TrainedModel, TrainingLog]:
    """Train a model on the hours of a panorama folder chosen by ``options``."""
    if options.preset not in PRESETS:
        raise ValueError(f"unknown preset {options.preset!r}; choose from {', '.join(PRESETS)}")
    began = time.perf_counter()
    weather = weather if weather is not None else site.weather()
    records = read_index(folder)
    times = [r.time for r in records]
    sun = site.sun_position(times)
    dni, dhi = hour_irradiance(records, site, weather)
    candidates = HourConditions(times, sun.altitude_deg, sun.azimuth_deg, dni, dhi)
    chosen = select_hours(
        candidates, options.selection, start=options.start, end=options.end, seed=options.seed
    )
    chosen = chosen[sun.altitude_deg[chosen] > 0]
    records = [records[i] for i in chosen]
    room = site.room()
    if site.camera_position_m is None:
        raise ValueError(f"{site.source}: [camera] position is needed")
    inputs = ModelInputs(room, site.camera_position_m, options.width, site.ground_reflectance)
    needs_inputs = options.target != "path_gains"  # no network: no sky maps, no sun patches
    data = build_training_set(records, site, inputs, weather, physics_inputs=needs_inputs)
    year = site_daylight_hours(site, weather).conditions
    model, log = train_model(data, inputs, options, year_conditions=year, on_epoch=on_epoch)
    model.info.update(
        {
            "site": site.name,
            "latitude_deg": site.latitude_deg,
            "longitude_deg": site.longitude_deg,
            "time_zone": site.time_zone,
            "camera_position_m": list(site.camera_position_m),
            # hours of the year whose glare rests on the window edges as written
            "sun_at_edge_hours": int(inputs.sun_edges(year).at_edge.sum()),
            "year_hours": len(year),
            "seconds": time.perf_counter() - began,
        }
    )
    return model, log


def train_model(
    data: TrainingSet,
    inputs: ModelInputs,
    options: TrainOptions,
    *,
    year_conditions: HourConditions | None = None,
    on_epoch: Callable[[int, float, float, float], None] | None = None,
) -> tuple[TrainedModel, TrainingLog]:
    """Train on an in-memory training set whose sky maps and sun patches come from ``inputs``.

    ``year_conditions`` (all daylight hours of the weather year) decide whether
    the sun-patch branch is needed; without them, the training hours decide.
    """
    began = time.perf_counter()
    if options.target not in TARGETS:
        raise ValueError(f"unknown target {options.target!r}; choose from {', '.join(TARGETS)}")
    if options.window_features and not data.conditions.has_window_features:
        data = dataclasses.replace(data, conditions=inputs.annotate(data.conditions))
    if data.learn is None:
        data = dataclasses.replace(data, learn=~sun_disc_pixels(inputs.sun_disc(data.conditions)))
    fit = _room_fit(data, inputs) if options.fit_room else None
    if fit is not None and fit.changes:
        inputs = inputs.with_room(fit.room, fit.supersample)
    sky_pixels = inputs.window.full_pixels() if options.sky_from_map else np.zeros_like(data.valid)
    crude = CapturedCrude.of(data, inputs)
    check = crude.check()
    gains = crude.fit_gains() if options.target.startswith("path_gains") else None
    del crude  # its (N, H, W) light paths are not needed while a network trains
    if options.target == "path_gains":
        model, log = _path_gains_model(data, inputs, options, gains, sky_pixels)
    else:
        use_sun = _needs_sun_branch(data, inputs, options, year_conditions)
        model, log = _network_model(data, inputs, options, gains, sky_pixels, use_sun, on_epoch)
    model.info["crude_check"] = check.to_dict()
    model.info["room_fit"] = fit.to_dict() if fit is not None else None
    model.info["seconds"] = time.perf_counter() - began
    return model, log


def _room_fit(data: TrainingSet, inputs: ModelInputs) -> RoomFit:
    """The crude room's glazing and outside boxes fitted to the captures (:mod:`.room_fit`)."""
    usable, day = _usable_samples(data), _capture_days(data)
    return fit_room(
        inputs.room, inputs.camera_m, inputs.width, data.conditions, data.lum_cdm2, usable, day,
        inputs.supersample,
    )  # fmt: skip


def _usable_samples(data: TrainingSet) -> NDArray[np.bool_]:
    """(N, H, W) samples a fit may use: valid pixels with light, not the sun disc."""
    usable = data.valid[None] & (data.lum_cdm2 > 0)
    return usable & data.learn if data.learn is not None else usable


def _capture_days(data: TrainingSet) -> NDArray[np.int64]:
    """Day (proleptic ordinal) of each captured hour: held-out folds keep days whole."""
    return np.array([t.toordinal() for t in data.conditions.times])


def fitted_inputs(model: TrainedModel, inputs: ModelInputs) -> ModelInputs:
    """``inputs`` for the site file's room with the model's ``room_fit`` applied (the
    room, and how its pixels sample it)."""
    fit = model.info.get("room_fit")
    if not fit or not fit["changes"]:
        return inputs
    return inputs.with_room(apply_room_fit(inputs.room, fit), fit.get("supersample"))


def _network_model(
    data: TrainingSet,
    inputs: ModelInputs,
    options: TrainOptions,
    gains: PathGains | None,
    sky_pixels: NDArray[np.bool_],
    use_sun: bool,
    on_epoch: Callable[[int, float, float, float], None] | None,
) -> tuple[TrainedModel, TrainingLog]:
    """Liu's network on the absolute luminance, or on the log ratio to a crude base."""
    net_pixels = data.valid & ~sky_pixels
    n = len(data.conditions)
    train_idx, val_idx = split_hours(n, options.validation_fraction, options.seed)
    avg = data.average_cdm2(train_idx)
    weights = np.broadcast_to(
        data.solid_angle_sr[net_pixels], (len(train_idx), int(net_pixels.sum()))
    )
    gamma = choose_gamma(data.lum_cdm2[train_idx][:, net_pixels], weights)
    transform = LuminanceTransform(gamma=gamma)
    ranges = FeatureRanges()
    ratio = LogRatioTarget()
    if options.target in ("log_ratio", "path_gains_net"):
        base = crude_base(inputs, gains)(data.conditions)
    else:
        base = None

    def table(index):
        features = data.feature_table(index, net_pixels, avg, transform, ranges)
        if base is None:
            return features
        flat = features.pixel_index
        captured = data.lum_cdm2[index].reshape(len(index), -1)[:, flat]
        target = ratio.forward(captured, base[index].reshape(len(index), -1)[:, flat])
        return dataclasses.replace(features, target=target)

    preset = PRESETS[options.preset]
    if options.max_epochs is not None:
        preset = dataclasses.replace(preset, max_epochs=max(1, options.max_epochs))
    net, log = train_network(
        table(train_idx),
        table(val_idx),
        preset,
        use_sun_branch=use_sun,
        budget_s=options.budget_s,
        seed=options.seed,
        device=choose_device(options.device),
        checkpoint_path=options.checkpoint,
        on_epoch=on_epoch,
    )
    model = TrainedModel(
        net=net.cpu(),
        transform=transform,
        ranges=ranges,
        valid=data.valid,
        sky_pixels=sky_pixels,
        sky_transmittance=inputs.window.transmittance,
        avg_cdm2=avg,
        coverage=TrainingCoverage.from_conditions(data.conditions, ranges),
        target=options.target,
        ratio=ratio,
        path_gains=gains,
        info={
            "resolution": [inputs.width, inputs.height],
            "target": options.target,
            "preset": options.preset,
            "selection": options.selection or f"{options.start}..{options.end}",
            "training_period": _period(data.conditions.subset(train_idx)),
            "captures": n,
            "training_hours": len(train_idx),
            "validation_hours": len(val_idx),
            "gamma": gamma,
            "sun_branch": use_sun,
            "window_features": options.window_features,
            "sky_pixels": int(sky_pixels.sum()),
            "sun_disc": "physics",
            "best_validation_loss": min(log.val_loss) if log.val_loss else None,
            "epochs": len(log.val_loss),
            "stopped_because": log.stopped_because,
        },
    )
    return model, log


def _needs_sun_branch(
    data: TrainingSet,
    inputs: ModelInputs,
    options: TrainOptions,
    year_conditions: HourConditions | None,
) -> bool:
    """Whether the network needs its sun-patch branch: direct sun enters in some hour."""
    if not options.drop_unused_sun_branch:
        return True
    hours = year_conditions if year_conditions is not None else data.conditions
    return bool(data.sunpatch_cdm2.max() > 0) or bool(
        direct_sun_reaches_room(inputs.room, hours.altitude_deg, hours.azimuth_deg).any()
    )


def _period(conditions: HourConditions) -> list[str]:
    """First and last time of the hours (ISO 8601)."""
    return [min(conditions.times).isoformat(), max(conditions.times).isoformat()]


def predict_site(
    model: TrainedModel,
    site: Site,
    out_dir: str | os.PathLike[str],
    *,
    start: date | None = None,
    end: date | None = None,
    weather: WeatherData | None = None,
    chunk_hours: int = 256,
    device: str | None = None,
    on_chunk: Callable[[int, int], None] | None = None,
    precision: str = "float32",
) -> PredictionStore:
    """Predict every daylight hour of the site's weather file (or a date range).

    ``precision`` is the network arithmetic (:data:`ndfield.model.learn.train.PRECISIONS`).
    """
    hours = site_daylight_hours(site, weather, start=start, end=end)
    width, _ = model.resolution
    given = ModelInputs(site.room(), site.camera_position_m, width, site.ground_reflectance)
    inputs = fitted_inputs(model, given)
    conditions = hours.conditions
    if model.info.get("window_features"):
        conditions = inputs.annotate(conditions)
    return predict_hours(
        model,
        conditions,
        inputs,
        out_dir,
        chunk_hours=chunk_hours,
        device=choose_device(device),
        on_chunk=on_chunk,
        precision=precision,
        sun_disc=inputs.sun_disc,
        crude_base=crude_base(inputs, model.path_gains) if model.uses_crude_render else None,
        sun_edges=inputs.sun_edges,
    )


def crude_base(inputs: ModelInputs, gains: PathGains | None = None) -> CrudeBase:
    """The crude render (without the sun disc) of the room, camera and width of ``inputs``,
    its paths re-weighted by ``gains`` when given."""
    camera_m = inputs.sunpatch_renderer.camera_xyz_m
    return CrudeBase(inputs.room, camera_m, inputs.width, gains, inputs.supersample)


@dataclasses.dataclass(frozen=True)
class CapturedCrude:
    """The crude render of the captured hours, split by path, and the samples to compare.

    ``usable`` holds the valid pixels the network could learn from (not the sun
    disc) where the capture has light.
    """

    data: TrainingSet
    render: CrudeRender
    parts: dict[str, NDArray[np.float32]]
    usable: NDArray[np.bool_]

    @classmethod
    def of(cls, data: TrainingSet, inputs: ModelInputs) -> CapturedCrude:
        crude = crude_base(inputs).render
        return cls(data, crude, crude.components(data.conditions), _usable_samples(data))

    def check(self) -> CrudeCheck:
        """The crude model's glazing, surfaces and window views against the captures."""
        return check_crude_model(self.render, self.parts, self.data.lum_cdm2, self.usable)

    def fit_gains(self) -> PathGains:
        """The path gains (:mod:`.path_gains`); the ridge's folds keep each day whole."""
        day = _capture_days(self.data)
        faces = pixel_surfaces(self.render)
        return fit_path_gains(self.parts, self.data.lum_cdm2, self.usable, faces, day)


def _path_gains_model(
    data: TrainingSet,
    inputs: ModelInputs,
    options: TrainOptions,
    gains: PathGains,
    sky_pixels: NDArray[np.bool_],
) -> tuple[TrainedModel, TrainingLog]:
    """A model without a network: the crude render, its paths re-weighted by ``gains``."""
    ranges = FeatureRanges()
    everything = np.arange(len(data.conditions))
    best = gains.fold_mse.get(gains.ridge_h)  # None: one day, nothing held out
    log = TrainingLog(
        val_loss=[] if best is None else [best], best_epoch=0, stopped_because="fitted, no network"
    )
    model = TrainedModel(
        net=None,
        transform=LuminanceTransform(),
        ranges=ranges,
        valid=data.valid,
        sky_pixels=np.zeros_like(sky_pixels),
        sky_transmittance=inputs.window.transmittance,
        avg_cdm2=data.average_cdm2(everything),
        coverage=TrainingCoverage.from_conditions(data.conditions, ranges),
        target="path_gains",
        path_gains=gains,
        info={
            "resolution": [inputs.width, inputs.height],
            "target": "path_gains",
            "selection": options.selection or f"{options.start}..{options.end}",
            "training_period": _period(data.conditions),
            "captures": len(data.conditions),
            "training_hours": len(data.conditions),
            "validation_hours": 0,
            "pooled_gains": gains.pooled,
            "ridge_h": gains.ridge_h,
            "best_validation_loss": best,
            "validation_loss": "log10 MSE on held-out days (4 folds)",
            "epochs": 0,
            "window_features": options.window_features,
            "sun_disc": "physics",
        },
    )
    return model, log
