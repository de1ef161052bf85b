"""The model file: network weights plus everything needed to use them correctly.

A ``.ndmodel`` file (a torch ``save`` of plain Python and tensors, loaded with
``weights_only=True``) records the architecture, the pre-processing (fixed
ranges, luminance floor and maximum, the chosen gamma), the resolution, the
valid-pixel mask, which pixels are taken from the sky map instead of the
network, the per-pixel training average, the site, the training period and the
sun-position/sky coverage of the training data, and what the network predicts
(``target``: absolute luminance, or the log10 ratio to the crude render,
:mod:`ndfield.model.learn.crude.base`; a file without it is absolute), and the
path gains fitted to the captures (:mod:`ndfield.model.learn.crude.path_gains`) when
the target uses them; a ``path_gains`` model has no network.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from ndfield.io.atomic import atomic_path
from ndfield.model.learn.coverage import TrainingCoverage
from ndfield.model.learn.crude.base import TARGETS, LogRatioTarget
from ndfield.model.learn.crude.path_gains import PathGains
from ndfield.model.learn.network import NetworkShape, TwoBranchDense
from ndfield.model.learn.preprocess import FeatureRanges, LuminanceTransform

__all__ = ["TrainedModel", "ModelFileError"]

FORMAT_VERSION = 2  # 2: path gains, a model without a network


class ModelFileError(ValueError):
    """A model file that cannot be used (names the file and the problem)."""


@dataclasses.dataclass
class TrainedModel:
    """A trained network and its pre-processing.

    Attributes
    ----------
    net : TwoBranchDense or None
        The network (best validation weights); None for a ``path_gains`` model.
    transform : LuminanceTransform
        Luminance transform with the gamma chosen for this room.
    ranges : FeatureRanges
        Fixed feature ranges.
    valid : ndarray (H, W) bool
        Pixels the model predicts.
    sky_pixels : ndarray (H, W) bool
        Pixels that see the sky or ground straight through a window; they take
        the sky map (times the glazing transmittance) instead of the network.
    sky_transmittance : ndarray (H, W) float32
        Visible transmittance applied to ``sky_pixels``.
    avg_cdm2 : ndarray (H, W)
        Mean luminance of the training captures [cd/m²].
    coverage : TrainingCoverage
        Conditions the training hours covered (extrapolation flags).
    info : dict
        Site, training period, preset, losses - free-form provenance.
    target : {"absolute", "log_ratio", "path_gains", "path_gains_net"}
        What the network predicts: ``transform``-scaled luminance, or the
        log10 ratio to the crude render (``ratio``), or to the path-gains
        render; ``path_gains``: no network, the path-gains render itself.
    ratio : LogRatioTarget
        Floor [cd/m²] and span [decades] of the log-ratio target.
    path_gains : PathGains or None
        The crude render's path gains fitted to the captures.
    """

    net: TwoBranchDense | None
    transform: LuminanceTransform
    ranges: FeatureRanges
    valid: NDArray[np.bool_]
    sky_pixels: NDArray[np.bool_]
    sky_transmittance: NDArray[np.float32]
    avg_cdm2: NDArray[np.float32]
    coverage: TrainingCoverage
    info: dict[str, Any] = dataclasses.field(default_factory=dict)
    target: str = "absolute"
    ratio: LogRatioTarget = LogRatioTarget()
    path_gains: PathGains | None = None

    def __post_init__(self) -> None:
        if self.target not in TARGETS:
            raise ValueError(f"target must be one of {', '.join(TARGETS)}; got {self.target!r}")
        if self.target.startswith("path_gains") and self.path_gains is None:
            raise ValueError(f"a {self.target} model needs its path gains")
        if (self.net is None) != (self.target == "path_gains"):
            raise ValueError(f"a {self.target} model {'has no' if self.net else 'needs a'} network")

    @property
    def uses_crude_render(self) -> bool:
        """Whether prediction needs the crude render of each hour."""
        return self.target != "absolute"

    @property
    def resolution(self) -> tuple[int, int]:
        """(width, height) of the panoramas [px]."""
        height, width = self.valid.shape
        return width, height

    @property
    def network_pixels(self) -> NDArray[np.bool_]:
        """Pixels the network predicts (valid and not taken from the sky map)."""
        return self.valid & ~self.sky_pixels

    def save(self, path: str | os.PathLike[str]) -> Path:
        payload = {
            "format": "ndfield-model",
            "version": FORMAT_VERSION,
            "shape": None if self.net is None else self.net.shape.to_dict(),
            "state_dict": None if self.net is None else self.net.state_dict(),
            "transform": dataclasses.asdict(self.transform),
            "ranges": {k: list(v) for k, v in dataclasses.asdict(self.ranges).items()},
            "valid": torch.from_numpy(self.valid.astype(np.uint8)),
            "sky_pixels": torch.from_numpy(self.sky_pixels.astype(np.uint8)),
            "sky_transmittance": torch.from_numpy(self.sky_transmittance.astype(np.float32)),
            "avg_cdm2": torch.from_numpy(self.avg_cdm2.astype(np.float32)),
            "coverage": self.coverage.to_dict(),
            "info": self.info,
            "target": self.target,
            "ratio": dataclasses.asdict(self.ratio),
            "path_gains": None if self.path_gains is None else _gains_payload(self.path_gains),
        }
        final = Path(path)
        with atomic_path(final) as tmp:
            torch.save(payload, tmp)
        return final

    @classmethod
    def load(cls, path: str | os.PathLike[str], device: torch.device | None = None) -> TrainedModel:
        source = Path(path)
        try:
            payload = torch.load(source, map_location="cpu", weights_only=True)
        except Exception as error:  # torch raises several unrelated types
            raise ModelFileError(f"{source}: not a readable model file ({error})") from None
        if not isinstance(payload, dict) or payload.get("format") != "ndfield-model":
            raise ModelFileError(f"{source}: not an ndfield model file")
        if payload["version"] > FORMAT_VERSION:
            raise ModelFileError(f"{source}: written by a newer ndfield (v{payload['version']})")
        net = None
        if payload["shape"] is not None:
            net = TwoBranchDense(NetworkShape(**payload["shape"]))
            net.load_state_dict(payload["state_dict"])
            net.eval()
            if device is not None:
                net.to(device)
        ranges = FeatureRanges(**{k: tuple(v) for k, v in payload["ranges"].items()})
        target = payload.get("target", "absolute")  # files before the log-ratio target
        if target not in TARGETS:
            raise ModelFileError(f"{source}: unknown target {target!r}")
        return cls(
            net=net,
            transform=LuminanceTransform(**payload["transform"]),
            ranges=ranges,
            valid=payload["valid"].numpy().astype(bool),
            sky_pixels=payload["sky_pixels"].numpy().astype(bool),
            sky_transmittance=payload["sky_transmittance"].numpy(),
            avg_cdm2=payload["avg_cdm2"].numpy(),
            coverage=TrainingCoverage.from_dict(payload["coverage"]),
            info=payload["info"],
            target=target,
            ratio=LogRatioTarget(**payload.get("ratio", {})),
            path_gains=_gains_from_payload(payload.get("path_gains")),
        )


def _gains_payload(gains: PathGains) -> dict[str, Any]:
    return {
        "gains": {k: torch.from_numpy(v.astype(np.float32)) for k, v in gains.gains.items()},
        "pooled": dict(gains.pooled),
        "ridge_h": gains.ridge_h,
        "fold_mse": {str(k): v for k, v in gains.fold_mse.items()},
    }


def _gains_from_payload(payload: dict[str, Any] | None) -> PathGains | None:
    if payload is None:
        return None
    return PathGains(
        gains={k: v.numpy() for k, v in payload["gains"].items()},
        pooled=dict(payload["pooled"]),
        ridge_h=float(payload["ridge_h"]),
        fold_mse={float(k): float(v) for k, v in payload["fold_mse"].items()},
    )
