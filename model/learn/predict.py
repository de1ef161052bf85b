"""Predict luminance panoramas for any list of hours, streamed to disk in chunks.

Prediction store layout (a folder)::

    PRED/meta.json              resolution, model file, layout version, units
    PRED/index.csv              one row per hour: hour, time (ISO 8601 with offset),
                                altitude_deg, azimuth_deg, dni_wm2, dhi_wm2,
                                distance, extrapolated, sun_edge_m, sun_at_edge,
                                chunk, offset
    PRED/chunks/lum_00000.npy   float32 luminance [cd/m²], shape (n, H, W),
                                panorama convention of ndfield.units
    PRED/valid.png              8-bit mask of the pixels the model predicts (255);
                                the others (no data in the captures) are 0 in the chunks

Chunks are plain ``.npy`` files (``numpy.load(..., mmap_mode="r")`` reads
them lazily); ``ndfield export`` (:mod:`ndfield.model.glare.export`) writes any hour
as a Radiance ``.hdr`` panorama or fisheye view for Radiance tools.  Memory stays
bounded by one chunk whatever the period.

A store is only ever replaced by a complete new one.  The new store is built
beside the old, in ``.PRED.building/`` (each chunk written atomically, the index
last), then swapped in: the old store is renamed to ``.PRED.old/``, the new one
to ``PRED/``, and the old one removed.  A run killed while building leaves the
old store untouched, and the next run resumes the build at the first missing
chunk (a build for other hours or another model is discarded); a run killed
between the two renames is repaired when the store is next opened (the old store
comes back).  Chunks that a store already holds for the same model, hours and
settings are hard-linked into the new build instead of being predicted again.
A request with no hours raises :class:`PredictionError` before anything is
touched.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import json
import os
import shutil
from collections.abc import Callable, Iterator
from datetime import datetime
from pathlib import Path

import cv2
import numpy as np
import torch
from numpy.typing import NDArray

from ndfield.io.atomic import atomic_path, fsync_dir, write_bytes_atomic
from ndfield.model.inputs.conditions import HourConditions
from ndfield.model.inputs.sun_edges import SunEdges
from ndfield.model.learn.dataset import build_feature_table
from ndfield.model.learn.model_file import TrainedModel
from ndfield.model.learn.train import predict_table

__all__ = [
    "PredictionError",
    "predict_hours",
    "predict_arrays",
    "PredictionStore",
    "InputsFunction",
    "INDEX_COLUMNS",
    "recover_store",
]

#: ``inputs(conditions) -> (skymap_cdm2, sunpatch_cdm2)``, each (n, H, W) [cd/m²].
InputsFunction = Callable[[HourConditions], tuple[NDArray[np.float32], NDArray[np.float32]]]
#: ``sun_disc(conditions) -> sun_disc_cdm2``, (n, H, W) [cd/m²].
SunDiscFunction = Callable[[HourConditions], NDArray[np.float32]]
#: ``sun_edges(conditions) -> SunEdges``: the sun's line against the window edges.
SunEdgesFunction = Callable[[HourConditions], SunEdges]

INDEX_COLUMNS = (
    "hour",
    "time",
    "altitude_deg",
    "azimuth_deg",
    "dni_wm2",
    "dhi_wm2",
    "distance",
    "extrapolated",
    "sun_edge_m",
    "sun_at_edge",
    "chunk",
    "offset",
)
LAYOUT_VERSION = 1


class PredictionError(ValueError):
    """A prediction that would produce nothing, or an ``out_dir`` that is not a store."""


def predict_hours(
    model: TrainedModel,
    conditions: HourConditions,
    inputs: InputsFunction,
    out_dir: str | os.PathLike[str],
    *,
    chunk_hours: int = 256,
    device: torch.device | None = None,
    on_chunk: Callable[[int, int], None] | None = None,
    precision: str = "float32",
    sun_disc: SunDiscFunction | None = None,
    crude_base: SunDiscFunction | None = None,
    sun_edges: SunEdgesFunction | None = None,
) -> PredictionStore:
    """Predict every hour of ``conditions`` into a prediction store at ``out_dir``.

    Parameters
    ----------
    model : TrainedModel
        The trained model.
    conditions : HourConditions
        Hours to predict (daylight hours; sun altitude > 0).
    inputs : callable
        Returns the Perez sky maps and crude-model sun patches of a chunk of hours.
    chunk_hours : int
        Hours per chunk file (bounds memory).
    on_chunk : callable, optional
        ``on_chunk(done_hours, total_hours)`` progress callback.
    precision : str
        Network arithmetic, one of :data:`ndfield.model.learn.train.PRECISIONS`.
    sun_disc : callable, optional
        The sun disc seen through the windows of a chunk of hours (added to
        the prediction, never learned; :meth:`ModelInputs.sun_disc`).
    crude_base : callable, optional
        The crude render of a chunk of hours without the sun disc [cd/m²],
        re-weighted by the model's path gains when it has them, needed by every
        model but an absolute one (:class:`~ndfield.model.learn.crude.base.CrudeBase`).
    sun_edges : callable, optional
        The sun's line against the windows' edges (:meth:`ModelInputs.sun_edges`):
        ``index.csv``'s ``sun_edge_m`` [m] and ``sun_at_edge`` (1 where whether the
        sun is seen rests on edge positions within a hand-written model's tolerance);
        blank and 0 without it.
    """
    root = Path(out_dir)
    if len(conditions) == 0:
        raise PredictionError(
            f"{root}: no hours to predict (no daylight hours in the period asked for); "
            "nothing was written and any existing store is kept"
        )
    _check_replaceable(root)
    width, height = model.resolution
    meta = {
        "layout_version": LAYOUT_VERSION,
        "width": width,
        "height": height,
        "units": "cd/m2",
        "dtype": "float32",
        "panorama": "equirectangular; column u -> azimuth (u+0.5)/W*360 deg east of north; "
        "row v -> elevation 90-(v+0.5)/H*180 deg",
        "model": model.info,
        "hours": len(conditions),
        "chunk_hours": chunk_hours,
        "precision": precision,
        "inputs_sha256": _inputs_fingerprint(
            model, conditions, sun_disc is not None, _scene_text(inputs, crude_base)
        ),
    }
    building = _start_build(root, meta)
    ok, png = cv2.imencode(".png", model.valid.astype(np.uint8) * 255)
    if not ok:
        raise RuntimeError("could not encode the validity mask")
    write_bytes_atomic(building / "valid.png", png.tobytes())
    previous = root if _same_build(root, meta) else None
    distance, flag = model.coverage.assess(conditions, model.ranges)
    edges = sun_edges(conditions) if sun_edges is not None else None
    net_mask = model.network_pixels
    rows: list[dict[str, object]] = []
    total = len(conditions)
    for chunk_id, start in enumerate(range(0, total, chunk_hours)):
        index = np.arange(start, min(start + chunk_hours, total))
        chunk_path = building / "chunks" / f"lum_{chunk_id:05d}.npy"
        if not _reuse_chunk(chunk_path, previous, len(index), height, width):
            part = conditions.subset(index)
            # a model without a network needs neither sky maps nor sun patches
            skymap, sunpatch = (None, None) if model.net is None else inputs(part)
            disc = None if sun_disc is None else sun_disc(part)
            base = None if crude_base is None else crude_base(part)
            lum = _predict_chunk(
                model, part, skymap, sunpatch, net_mask, device, precision, disc, base
            )
            with atomic_path(chunk_path) as tmp:
                with open(tmp, "wb") as handle:
                    np.save(handle, lum)
        rows += _index_rows(conditions, index, (distance, flag, edges), chunk_path.name)
        if on_chunk is not None:
            on_chunk(int(index[-1]) + 1, total)
    with atomic_path(building / "index.csv") as tmp:
        with open(tmp, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=INDEX_COLUMNS)
            writer.writeheader()
            writer.writerows(rows)
    _swap_in(building, root)
    return PredictionStore(root)


def _index_rows(
    conditions: HourConditions,
    index: NDArray[np.int64],
    flags: tuple[NDArray[np.float64], NDArray[np.bool_], SunEdges | None],
    chunk_name: str,
) -> list[dict[str, object]]:
    """``index.csv`` rows of the hours ``index`` stored in chunk ``chunk_name``;
    ``flags`` holds the coverage distance, the extrapolation flag and the sun's edges."""
    distance, flag, edges = flags
    return [
        {
            "hour": int(hour),
            "time": conditions.times[hour].isoformat(),
            "altitude_deg": f"{conditions.altitude_deg[hour]:.4f}",
            "azimuth_deg": f"{conditions.azimuth_deg[hour]:.4f}",
            "dni_wm2": f"{conditions.dni_wm2[hour]:.2f}",
            "dhi_wm2": f"{conditions.dhi_wm2[hour]:.2f}",
            "distance": f"{distance[hour]:.5f}",
            "extrapolated": int(flag[hour]),
            **_edge_columns(edges, hour),
            "chunk": chunk_name,
            "offset": offset,
        }
        for offset, hour in enumerate(index)
    ]


def _edge_columns(edges: SunEdges | None, hour: int) -> dict[str, object]:
    if edges is None or not np.isfinite(edges.margin_m[hour]):
        return {"sun_edge_m": "", "sun_at_edge": 0}
    return {
        "sun_edge_m": f"{edges.margin_m[hour]:.4f}",
        "sun_at_edge": int(edges.at_edge[hour]),
    }


def _scene_text(inputs: object, crude_base: object) -> str:
    """The crude room and camera the inputs and the base render come from (their reprs)."""
    parts = [repr(getattr(inputs, "room", None))]
    render = getattr(crude_base, "render", None)
    if render is not None:
        parts += [repr(render.room), repr(np.asarray(render.camera).tolist())]
    return "|".join(parts)


def _inputs_fingerprint(
    model: TrainedModel, conditions: HourConditions, disc: bool, scene: str = ""
) -> str:
    """SHA-256 of what decides the chunks: the model, the crude room and the hours."""
    digest = hashlib.sha256(scene.encode())
    state = {} if model.net is None else model.net.state_dict()
    for name, tensor in sorted(state.items()):
        digest.update(name.encode())
        digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    if model.path_gains is not None:
        for name, gains in sorted(model.path_gains.gains.items()):
            digest.update(name.encode())
            digest.update(np.ascontiguousarray(gains, dtype=np.float32).tobytes())
    digest.update(",".join(t.isoformat() for t in conditions.times).encode())
    for values in (
        conditions.altitude_deg,
        conditions.azimuth_deg,
        conditions.dni_wm2,
        conditions.dhi_wm2,
        conditions.window_sky_lux,
        conditions.window_sun_lux,
    ):
        if values is not None:
            digest.update(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    digest.update(b"sun disc" if disc else b"no sun disc")
    return digest.hexdigest()


def _sibling(root: Path, what: str) -> Path:
    return root.parent / f".{root.name}.{what}"


def _check_replaceable(root: Path) -> None:
    """Refuse an ``out_dir`` that holds something other than a prediction store."""
    recover_store(root)
    if root.exists() and not root.is_dir():
        raise PredictionError(f"{root}: exists and is not a folder; give another output folder")
    if root.is_dir() and any(root.iterdir()) and not (root / "meta.json").is_file():
        raise PredictionError(
            f"{root}: holds files but is not a prediction store (no meta.json); refusing to "
            "replace it - give another output folder"
        )


def _read_meta(folder: Path) -> dict | None:
    try:
        meta = json.loads((folder / "meta.json").read_text())
    except (OSError, ValueError):
        return None
    return meta if isinstance(meta, dict) else None


def _same_build(folder: Path, meta: dict) -> bool:
    """Whether ``folder`` holds (part of) a store with exactly these settings."""
    return folder.is_dir() and _read_meta(folder) == json.loads(json.dumps(meta))


def _start_build(root: Path, meta: dict) -> Path:
    """The build folder beside ``root``: a killed build with the same settings, or a new one."""
    building = _sibling(root, "building")
    if building.exists() and not _same_build(building, meta):
        shutil.rmtree(building)
    (building / "chunks").mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(building / "meta.json", json.dumps(meta, indent=2).encode())
    return building


def _reuse_chunk(path: Path, previous: Path | None, hours: int, height: int, width: int) -> bool:
    """Whether ``path`` holds a complete chunk: already built, or linked from ``previous``."""
    if _chunk_complete(path, hours, height, width):
        return True
    if previous is None:
        return False
    source = previous / "chunks" / path.name
    if not _chunk_complete(source, hours, height, width):
        return False
    with contextlib.suppress(FileNotFoundError):
        path.unlink()
    try:
        os.link(source, path)
    except OSError:
        shutil.copy2(source, path)
    return True


def _swap_in(building: Path, root: Path) -> None:
    """Replace ``root`` by the complete store ``building`` (two renames, then clean up)."""
    old = _sibling(root, "old")
    if old.exists():
        shutil.rmtree(old)
    if root.exists():
        os.rename(root, old)
    os.rename(building, root)
    fsync_dir(root.parent)
    shutil.rmtree(old, ignore_errors=True)


def recover_store(root: str | os.PathLike[str]) -> None:
    """Repair a swap cut between its two renames: bring the old store back to ``root``."""
    root = Path(root)
    old = _sibling(root, "old")
    if not old.is_dir():
        return
    if root.exists():
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.rename(old, root)


def _chunk_complete(path: Path, hours: int, height: int, width: int) -> bool:
    if not path.exists():
        return False
    try:
        existing = np.load(path, mmap_mode="r")
    except (ValueError, OSError):
        return False
    return existing.shape == (hours, height, width)


def predict_arrays(
    model: TrainedModel,
    conditions: HourConditions,
    skymap: NDArray[np.float32],
    sunpatch: NDArray[np.float32],
    device: torch.device | None = None,
    precision: str = "float32",
    sun_disc_cdm2: NDArray[np.float32] | None = None,
    crude_cdm2: NDArray[np.float32] | None = None,
) -> NDArray[np.float32]:
    """Predicted luminance (N, H, W) [cd/m²] of hours whose inputs are in memory.

    ``sun_disc_cdm2`` (N, H, W), the sun disc seen through the windows, is added;
    ``crude_cdm2`` (N, H, W), the crude render without it, is the base a
    log-ratio model corrects.
    """
    net_mask = model.network_pixels
    return _predict_chunk(
        model, conditions, skymap, sunpatch, net_mask, device, precision, sun_disc_cdm2, crude_cdm2
    )


def _predict_chunk(
    model: TrainedModel,
    part: HourConditions,
    skymap: NDArray[np.float32] | None,
    sunpatch: NDArray[np.float32] | None,
    net_mask: NDArray[np.bool_],
    device: torch.device | None,
    precision: str = "float32",
    sun_disc_cdm2: NDArray[np.float32] | None = None,
    crude_cdm2: NDArray[np.float32] | None = None,
) -> NDArray[np.float32]:
    n = len(part)
    height, width = model.valid.shape
    if model.net is None:
        return _physics_luminance(model, crude_cdm2, sun_disc_cdm2, n)
    expected = model.net.shape.room_inputs - 4
    given = 6 if part.has_window_features else 4
    if given != expected:
        raise ValueError(
            f"the model takes {expected} hour features but the hours have {given}: "
            "annotate them with ModelInputs.annotate (window features)"
        )
    if skymap.shape != (n, height, width) or sunpatch.shape != (n, height, width):
        raise ValueError(
            f"inputs must be ({n}, {height}, {width}); got {skymap.shape} and {sunpatch.shape}"
        )
    table = build_feature_table(
        net_mask,
        part,
        skymap,
        sunpatch,
        model.avg_cdm2,
        np.ones((height, width)),
        model.transform,
        model.ranges,
    )
    units = predict_table(model.net, table, device, precision=precision)
    lum = np.zeros((n, height * width), dtype=np.float32)
    lum[:, table.pixel_index] = _network_luminance(model, units, crude_cdm2, table.pixel_index)
    lum = lum.reshape(n, height, width)
    if model.sky_pixels.any():
        # the sky seen through a window: the base render where the model has one (its path
        # gains correct the glazing), else the sky map times the glazing's transmittance
        sky = skymap * model.sky_transmittance[None] if crude_cdm2 is None else crude_cdm2
        lum[:, model.sky_pixels] = sky[:, model.sky_pixels]
    if sun_disc_cdm2 is not None:
        if sun_disc_cdm2.shape != lum.shape:
            raise ValueError(f"sun disc must be {lum.shape}; got {sun_disc_cdm2.shape}")
        lum += np.where(model.valid[None], sun_disc_cdm2, 0.0).astype(np.float32)
    return lum


def _physics_luminance(
    model: TrainedModel,
    base_cdm2: NDArray[np.float32] | None,
    sun_disc_cdm2: NDArray[np.float32] | None,
    n: int,
) -> NDArray[np.float32]:
    """A model without a network: the path-gains render plus the sun disc, on valid pixels."""
    shape = (n, *model.valid.shape)
    if base_cdm2 is None or base_cdm2.shape != shape:
        got = None if base_cdm2 is None else base_cdm2.shape
        raise ValueError(f"a {model.target} model needs its crude render {shape}; got {got}")
    lum = np.array(base_cdm2, dtype=np.float32)
    if sun_disc_cdm2 is not None:
        lum += sun_disc_cdm2
    return np.where(model.valid[None], lum, 0.0).astype(np.float32)


def _network_luminance(
    model: TrainedModel,
    units: NDArray[np.float32],
    crude_cdm2: NDArray[np.float32] | None,
    pixel_index: NDArray[np.int64],
) -> NDArray[np.float32]:
    """(N, P) luminance [cd/m²] of the network's output at the flat ``pixel_index``."""
    if model.target == "absolute":
        return model.transform.inverse(units)
    n = units.shape[0]
    height, width = model.valid.shape
    if crude_cdm2 is None or crude_cdm2.shape != (n, height, width):
        got = None if crude_cdm2 is None else crude_cdm2.shape
        raise ValueError(
            f"a log-ratio model needs the crude render ({n}, {height}, {width}); got {got}"
        )
    base = crude_cdm2.reshape(n, height * width)[:, pixel_index]
    return model.ratio.apply(units, base)


class PredictionStore:
    """Read a prediction store written by :func:`predict_hours`."""

    def __init__(self, root: str | os.PathLike[str]) -> None:
        self.root = Path(root)
        with contextlib.suppress(OSError):
            recover_store(self.root)
        try:
            self.meta = json.loads((self.root / "meta.json").read_text())
            with open(self.root / "index.csv", newline="") as handle:
                self.index = list(csv.DictReader(handle))
        except FileNotFoundError as error:
            raise FileNotFoundError(f"{self.root}: not a prediction store ({error})") from None
        self._cache: tuple[str, NDArray[np.float32]] | None = None

    def __len__(self) -> int:
        return len(self.index)

    @property
    def times(self) -> list[datetime]:
        return [datetime.fromisoformat(row["time"]) for row in self.index]

    @property
    def valid(self) -> NDArray[np.bool_]:
        """(H, W) pixels holding predictions (all pixels for stores without a mask)."""
        path = self.root / "valid.png"
        if not path.exists():
            return np.ones((self.meta["height"], self.meta["width"]), dtype=bool)
        mask = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if mask is None:
            raise ValueError(f"{path}: not a readable mask")
        return mask > 0

    @property
    def extrapolated(self) -> NDArray[np.bool_]:
        return np.array([row["extrapolated"] == "1" for row in self.index])

    @property
    def sun_at_edge(self) -> NDArray[np.bool_]:
        """Hours whose sun passes a window's edge within the crude model's tolerance
        (all False for stores written without the column)."""
        return np.array([row.get("sun_at_edge") == "1" for row in self.index])

    def read(self, i: int) -> NDArray[np.float32]:
        """Luminance panorama of hour ``i`` [cd/m²], (H, W)."""
        row = self.index[i]
        return np.asarray(self._chunk(row["chunk"])[int(row["offset"])])

    def iter_chunks(self) -> Iterator[tuple[list[int], NDArray[np.float32]]]:
        """Yield (hour positions, luminance (n, H, W)) chunk by chunk."""
        by_chunk: dict[str, list[int]] = {}
        for position, row in enumerate(self.index):
            by_chunk.setdefault(row["chunk"], []).append(position)
        for name, positions in by_chunk.items():
            yield positions, np.asarray(self._chunk(name))

    def _chunk(self, name: str) -> NDArray[np.float32]:
        if self._cache is None or self._cache[0] != name:
            self._cache = (name, np.load(self.root / "chunks" / name, mmap_mode="r"))
        return self._cache[1]
