"""Daylight Glare Probability for every hour and view direction of a prediction store.

A year of predicted panoramas (:mod:`ndfield.model.learn.predict`) becomes a table of
DGP (Wienold & Christoffersen 2006, computed as evalglare does; see
:mod:`ndfield.model.glare.dgp`) per hour and per horizontal view.  The panoramas
are read chunk by chunk and ``chunk`` hours at a time are cut into fisheye
views and evaluated in one batch, so memory stays bounded by
``chunk × views × size_px²`` float32 values whatever the period.

A view that cannot be evaluated (no valid pixel, a failed projection, NaN or
negative luminance) raises :class:`~ndfield.model.glare.dgp.GlareViewError`
naming the store, the hour and the view; it is never written as a DGP of 0.

Table file (``PROJECT/glare/dgp.csv``), one row per hour and view, written
atomically::

    hour,time,yaw_deg,dgp,ev_lux,glare_class,extrapolated,sun_at_edge
    0,2026-01-01T08:30:00-05:00,0,0.2153,812.4,imperceptible,0,0

``hour`` is the store's hour number, ``time`` ISO 8601 with its UTC offset,
``yaw_deg`` the view azimuth [deg east of north], ``ev_lux`` the vertical
illuminance at the eye [lux], ``extrapolated`` 1 where the prediction lies
outside the training conditions (:mod:`ndfield.model.learn.coverage`),
``sun_at_edge`` 1 where the camera's line to the sun passes a window's edge
within a hand-written model's tolerance, so that whether the sun is seen, and
the hour's glare with it, rests on the site file's edge positions
(:mod:`ndfield.model.inputs.sun_edges`; tables written before it lack the column).

Public objects
--------------
* :class:`GlareTable` - DGP and Ev per hour (T) and view (V)
* :func:`glare_for_store` - evaluate a prediction store
* :func:`glare_for_project` - evaluate ``PROJECT/predictions`` and write ``PROJECT/glare/dgp.csv``
* :func:`write_glare_csv`, :func:`read_glare_csv` - the table file
* :data:`GLARE_COLUMNS`

References
----------
.. [1] J. Wienold, J. Christoffersen, "Evaluation methods and development of a
   new glare prediction model for daylight environments with the use of CCD
   cameras", Energy and Buildings 38 (2006) 743-757,
   doi:10.1016/j.enbuild.2006.03.017.
"""

from __future__ import annotations

import csv
import dataclasses
import os
from collections.abc import Callable
from datetime import datetime
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ndfield.io.atomic import atomic_path
from ndfield.model.glare.dgp import GlareViewError, default_view_yaws_deg, dgp_class
from ndfield.model.glare.panorama_dgp import dgp_panoramas
from ndfield.model.learn.predict import PredictionStore

__all__ = [
    "GLARE_COLUMNS",
    "GlareTable",
    "GlareTableError",
    "glare_for_store",
    "glare_for_project",
    "glare_csv_path",
    "write_glare_csv",
    "read_glare_csv",
]

#: Columns of ``dgp.csv``.
GLARE_COLUMNS = (
    "hour",
    "time",
    "yaw_deg",
    "dgp",
    "ev_lux",
    "glare_class",
    "extrapolated",
    "sun_at_edge",
)
#: Columns a table must have (``sun_at_edge`` came later; tables without it read as 0).
_REQUIRED_COLUMNS = GLARE_COLUMNS[:-1]


class GlareTableError(ValueError):
    """A ``dgp.csv`` that cannot be read (names the file, the line and the problem) or a
    table that must not be written (empty, non-finite values)."""


@dataclasses.dataclass
class GlareTable:
    """DGP per hour and view.

    Attributes
    ----------
    hour : ndarray of int, shape (T,)
        Hour numbers of the prediction store.
    times : list of datetime, length T
        Tz-aware times of the hours.
    yaw_deg : ndarray, shape (V,)
        View azimuths [deg east of north].
    dgp : ndarray, shape (T, V)
        Daylight Glare Probability [-].
    ev_lux : ndarray, shape (T, V)
        Vertical illuminance at the eye [lux].
    extrapolated : ndarray of bool, shape (T,)
        Hours whose prediction lies outside the training conditions.
    sun_at_edge : ndarray of bool, shape (T,), optional
        Hours whose sun passes a window's edge within the crude model's tolerance
        (default: none).
    """

    hour: NDArray[np.int64]
    times: list[datetime]
    yaw_deg: NDArray[np.float64]
    dgp: NDArray[np.float64]
    ev_lux: NDArray[np.float64]
    extrapolated: NDArray[np.bool_]
    sun_at_edge: NDArray[np.bool_] | None = None

    def __post_init__(self) -> None:
        t, v = len(self.times), self.yaw_deg.size
        if self.sun_at_edge is None:
            object.__setattr__(self, "sun_at_edge", np.zeros(t, dtype=bool))
        if self.dgp.shape != (t, v) or self.ev_lux.shape != (t, v):
            raise ValueError(
                f"dgp {self.dgp.shape} and ev_lux {self.ev_lux.shape} must be ({t}, {v})"
            )
        if any(a.shape != (t,) for a in (self.hour, self.extrapolated, self.sun_at_edge)):
            raise ValueError(f"hour, extrapolated and sun_at_edge must have {t} entries")

    @property
    def n_hours(self) -> int:
        return len(self.times)

    @property
    def n_views(self) -> int:
        return int(self.yaw_deg.size)

    @property
    def glare_class(self) -> NDArray[np.str_]:
        """Class name per hour and view, shape (T, V)."""
        return dgp_class(self.dgp)

    def view_label(self, v: int) -> str:
        """Short name of view ``v``, e.g. ``"view 3 (yaw 108°)"``."""
        return f"view {v} (yaw {self.yaw_deg[v]:g}°)"


def _hour_label(store_root: Path, row: dict[str, str]) -> str:
    return f"{store_root}: hour {row['hour']} ({row['time']})"


def glare_for_store(
    store: PredictionStore | str | os.PathLike[str],
    *,
    yaw_deg: ArrayLike | None = None,
    pitch_deg: float = 0.0,
    size_px: int = 256,
    chunk: int = 16,
    valid: ArrayLike | None = None,
    on_chunk: Callable[[int, int], None] | None = None,
    **options,
) -> GlareTable:
    """DGP of every hour and view of a prediction store.

    Parameters
    ----------
    store : PredictionStore or path
        The prediction store (or its folder).
    yaw_deg : array_like, shape (V,), optional
        View azimuths [deg east of north]; default 10 views at 36° steps
        (:func:`~ndfield.model.glare.dgp.default_view_yaws_deg`).
    pitch_deg : float
        View elevation [deg].
    size_px : int
        Fisheye side [px]; larger keeps the sun's solid angle closer to the
        truth at a quadratic cost in time.
    chunk : int
        Hours evaluated per batch (memory ≈ ``chunk · V · size_px² · 5`` bytes).
    valid : array_like of bool, shape (H, W), optional
        Panorama pixels holding data (others are ignored by the DGP).
    on_chunk : callable, optional
        ``on_chunk(done_hours, total_hours)`` after each batch.
    **options
        Passed to :func:`~ndfield.model.glare.dgp.dgp_batch_wienold2006`
        (threshold, search radius, peak extraction, low-light correction).

    Returns
    -------
    GlareTable

    Raises
    ------
    GlareViewError
        If a view cannot be evaluated; the message names the store, hour and view.
    """
    if not isinstance(store, PredictionStore):
        store = PredictionStore(store)
    if len(store) == 0:
        raise GlareTableError(f"{store.root}: the prediction store holds no hours; nothing to do")
    if chunk < 1:
        raise ValueError(f"chunk must be at least 1 hour, got {chunk}")
    yaws = default_view_yaws_deg() if yaw_deg is None else np.atleast_1d(np.asarray(yaw_deg, float))
    n_hours, n_views = len(store), yaws.size
    dgp = np.zeros((n_hours, n_views))
    ev = np.zeros((n_hours, n_views))
    done = np.zeros(n_hours, dtype=bool)
    count = 0
    for positions, lum in store.iter_chunks():
        for start in range(0, len(positions), chunk):
            part = positions[start : start + chunk]
            labels = [_hour_label(store.root, store.index[p]) for p in part]
            block = np.asarray(lum[start : start + len(part)], dtype=np.float32)
            bad = ~np.isfinite(block) | (block < 0)
            if valid is not None:
                bad &= np.asarray(valid, dtype=bool)
            bad_hours = np.flatnonzero(bad.any(axis=(1, 2)))
            if bad_hours.size:
                k = int(bad_hours[0])
                raise GlareViewError(
                    f"{labels[k]}, every view: the panorama holds {int(bad[k].sum())} NaN, "
                    "infinite or negative luminance values"
                )
            try:
                batch = dgp_panoramas(
                    block, yaws, pitch_deg, size_px, valid=valid, hour_labels=labels, **options
                )
            except GlareViewError:
                raise
            except ValueError as error:
                raise GlareViewError(f"{labels[0]} ... {labels[-1]}: {error}") from error
            dgp[part] = batch.dgp.reshape(len(part), n_views)
            ev[part] = batch.ev_lux.reshape(len(part), n_views)
            done[part] = True
            count += len(part)
            if on_chunk is not None:
                on_chunk(count, n_hours)
    if not done.all():
        missing = int(np.flatnonzero(~done)[0])
        raise GlareViewError(f"{_hour_label(store.root, store.index[missing])}: no panorama read")
    return GlareTable(
        hour=np.array([int(row["hour"]) for row in store.index], dtype=np.int64),
        times=store.times,
        yaw_deg=yaws.astype(np.float64),
        dgp=dgp,
        ev_lux=ev,
        extrapolated=store.extrapolated.astype(bool),
        sun_at_edge=store.sun_at_edge,
    )


def glare_csv_path(project: str | os.PathLike[str]) -> Path:
    """``PROJECT/glare/dgp.csv``."""
    return Path(project) / "glare" / "dgp.csv"


def glare_for_project(
    project: str | os.PathLike[str],
    *,
    predictions: str | os.PathLike[str] | None = None,
    n_views: int = 10,
    size_px: int = 256,
    chunk: int = 16,
    on_chunk: Callable[[int, int], None] | None = None,
    **options,
) -> tuple[GlareTable, Path]:
    """Evaluate ``PROJECT/predictions`` (or ``predictions``) and write ``PROJECT/glare/dgp.csv``.

    Parameters
    ----------
    project : path
        Project folder.
    predictions : path, optional
        Prediction store; default ``PROJECT/predictions``.
    n_views : int
        Horizontal views at equal yaw steps starting at north.
    size_px, chunk, on_chunk, **options
        See :func:`glare_for_store`.

    Returns
    -------
    table : GlareTable
    path : Path
        The CSV written.
    """
    root = Path(predictions) if predictions is not None else Path(project) / "predictions"
    table = glare_for_store(
        root,
        yaw_deg=default_view_yaws_deg(n_views),
        size_px=size_px,
        chunk=chunk,
        on_chunk=on_chunk,
        **options,
    )
    return table, write_glare_csv(table, glare_csv_path(project))


def write_glare_csv(table: GlareTable, path: str | os.PathLike[str]) -> Path:
    """Write a :class:`GlareTable` as CSV (one row per hour and view), atomically.

    The file is replaced only by a complete table: an empty table, or one with
    non-finite values, raises :class:`GlareTableError` and leaves it untouched.
    """
    if table.n_hours == 0 or table.n_views == 0:
        raise GlareTableError(f"{path}: refusing to replace the table with an empty one")
    if not (np.isfinite(table.dgp).all() and np.isfinite(table.ev_lux).all()):
        raise GlareTableError(f"{path}: refusing to write non-finite DGP or Ev values")
    classes = table.glare_class
    out = Path(path)
    with atomic_path(out) as tmp:
        with open(tmp, "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(GLARE_COLUMNS)
            for t in range(table.n_hours):
                when = table.times[t].isoformat()
                flags = int(table.extrapolated[t]), int(table.sun_at_edge[t])
                for v in range(table.n_views):
                    writer.writerow(
                        [
                            int(table.hour[t]),
                            when,
                            f"{table.yaw_deg[v]:g}",
                            f"{table.dgp[t, v]:.5f}",
                            f"{table.ev_lux[t, v]:.2f}",
                            classes[t, v],
                            *flags,
                        ]
                    )
    return out


def read_glare_csv(path: str | os.PathLike[str]) -> GlareTable:
    """Read a ``dgp.csv`` written by :func:`write_glare_csv`.

    Every hour must have a row for each view; rows may come in any order.
    """
    src = Path(path)
    try:
        handle = open(src, newline="")
    except FileNotFoundError:
        raise GlareTableError(f"{src}: no glare table (run 'ndfield glare PROJECT')") from None
    hours: dict[int, tuple[datetime, bool, bool]] = {}
    values: dict[tuple[int, float], tuple[float, float]] = {}
    with handle:
        reader = csv.DictReader(handle)
        if reader.fieldnames is None or not set(_REQUIRED_COLUMNS) <= set(reader.fieldnames):
            raise GlareTableError(f"{src}: needs the columns {', '.join(_REQUIRED_COLUMNS)}")
        for line, row in enumerate(reader, start=2):
            try:
                hour = int(row["hour"])
                time = datetime.fromisoformat(row["time"])
                yaw = float(row["yaw_deg"])
                dgp = float(row["dgp"])
                ev = float(row["ev_lux"])
                flag = row["extrapolated"].strip() == "1"
                edge = (row.get("sun_at_edge") or "0").strip() == "1"
            except (TypeError, ValueError) as error:
                raise GlareTableError(f"{src}: line {line}: {error}") from None
            if not (np.isfinite(dgp) and np.isfinite(ev)):
                raise GlareTableError(f"{src}: line {line}: non-finite dgp or ev_lux")
            if time.tzinfo is None:
                raise GlareTableError(f"{src}: line {line}: time {row['time']!r} has no UTC offset")
            hours.setdefault(hour, (time, flag, edge))
            values[(hour, yaw)] = (dgp, ev)
    if not hours:
        raise GlareTableError(f"{src}: no rows")
    order = sorted(hours, key=lambda h: (hours[h][0], h))
    yaws = np.array(sorted({yaw for _, yaw in values}))
    dgp_arr = np.zeros((len(order), yaws.size))
    ev_arr = np.zeros((len(order), yaws.size))
    for t, hour in enumerate(order):
        for v, yaw in enumerate(yaws):
            try:
                dgp_arr[t, v], ev_arr[t, v] = values[(hour, float(yaw))]
            except KeyError:
                raise GlareTableError(f"{src}: hour {hour} has no row for yaw {yaw:g}") from None
    return GlareTable(
        hour=np.array(order, dtype=np.int64),
        times=[hours[h][0] for h in order],
        yaw_deg=yaws,
        dgp=dgp_arr,
        ev_lux=ev_arr,
        extrapolated=np.array([hours[h][1] for h in order], dtype=bool),
        sun_at_edge=np.array([hours[h][2] for h in order], dtype=bool),
    )
