"""The annual glare report of a project: an HTML page with PNG figures and CSV tables.

:func:`write_report` reads a project's prediction store (``PROJECT/predictions``)
and its glare table (``PROJECT/glare/dgp.csv``, computed with
:func:`ndfield.model.glare.annual.glare_for_project` when missing or stale) and
writes a folder (default ``PROJECT/report``)::

    index.html            self-contained page (inline style, relative links)
    class_shares.png      per view: share of daylight hours in each DGP class
    glare_polar.png       share of daylight hours with glare, by view direction
    dgp_heatmaps.png      DGP by day of year and hour of day, one panel per view
    extrapolation.png     coverage distance and extrapolation flags by day and hour
    captures_vs_predictions.png   DGP from captures against predictions (if captures)
    falsecolor_*.png      panorama and fisheye views, log scale 1-10,000 cd/m²
    dgp.csv               DGP per hour and view
    glare_summary.csv     per view: class shares, glare autonomy, EN 17037-style rating
    captures_dgp.csv      DGP from captures and predictions per captured hour and view

Figures use matplotlib's Agg backend; every file is written atomically.

Captures: a panorama folder (:mod:`ndfield.io.panorama_folder`, default
``PROJECT/panoramas`` when it holds an ``index.csv``).  Each capture is matched
to the predicted hour within 30 minutes of it; both are evaluated on the same
views at the same fisheye size.  r² is the coefficient of determination of
the predictions against the captures, 1 − Σ(p − c)² / Σ(c − c̄)², and MSE
the mean of (p − c)².

Public objects
--------------
* :func:`write_report` - the whole report
* :func:`falsecolor_figure` - one hour's falsecolor panorama and fisheyes
* :func:`match_hours` - times given by the user -> store positions
* :func:`compare_captures` - DGP of captures and predictions for the captured hours
* :func:`site_time_zone` - the time zone of ``PROJECT/site.toml``
"""

from __future__ import annotations

import csv
import dataclasses
import html
import math
import os
from collections.abc import Callable, Sequence
from datetime import datetime, timedelta
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ndfield.io.atomic import atomic_path
from ndfield.model.glare.annual import (
    GlareTable,
    GlareTableError,
    glare_csv_path,
    glare_for_project,
    read_glare_csv,
    write_glare_csv,
)
from ndfield.model.glare.dgp import DGP_CLASS_LIMITS
from ndfield.model.glare.panorama_dgp import dgp_panoramas
from ndfield.model.glare.summary import (
    CLASS_NAMES,
    OccupancySchedule,
    ViewSummary,
    summarize_views,
    write_summary_csv,
)
from ndfield.model.learn.predict import PredictionStore

__all__ = [
    "write_report",
    "falsecolor_figure",
    "match_hours",
    "compare_captures",
    "site_time_zone",
    "CaptureComparison",
    "CLASS_COLOURS",
    "LUMINANCE_RANGE_CDM2",
]

#: Colours of the DGP classes in the figures.
CLASS_COLOURS = ("#4daf4a", "#ffd92f", "#ff7f00", "#e41a1c")
#: Falsecolor range [cd/m²] (log scale).
LUMINANCE_RANGE_CDM2 = (1.0, 1.0e4)
_MATCH_TOLERANCE = timedelta(minutes=30)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    _plt().close(fig)
    return path


# --------------------------------------------------------------------------- hours
def match_hours(specs: Sequence[str | datetime], times: Sequence[datetime]) -> list[int]:
    """Positions in ``times`` of given times (datetimes or ISO 8601, e.g. ``2026-03-20T12:30``).

    A time without a UTC offset is compared with the wall-clock time each
    entry carries.  The nearest entry within 30 minutes is taken.

    Raises
    ------
    ValueError
        For a spec that is not a time or has no entry within 30 minutes.
    """
    out = []
    for spec in specs:
        try:
            want = spec if isinstance(spec, datetime) else datetime.fromisoformat(spec.strip())
        except ValueError:
            raise ValueError(
                f"hour {spec!r} is not an ISO 8601 time (e.g. 2026-03-20T12:30)"
            ) from None
        if want.tzinfo is None:
            gaps = [abs(t.replace(tzinfo=None) - want) for t in times]
        else:
            gaps = [abs(t - want) for t in times]
        if not gaps or min(gaps) > _MATCH_TOLERANCE:
            raise ValueError(f"hour {spec!r}: no predicted hour within 30 minutes")
        out.append(int(np.argmin(gaps)))
    return out


def _grid(times: Sequence[datetime], values: NDArray) -> NDArray[np.float64]:
    """(24, 366) day-of-year x hour-of-day grid, NaN where no hour."""
    grid = np.full((24, 366), np.nan)
    for t, v in zip(times, values, strict=True):
        grid[t.hour, t.timetuple().tm_yday - 1] = v
    return grid


# --------------------------------------------------------------------------- figures
def _class_shares_figure(summaries: Sequence[ViewSummary], path: Path) -> Path:
    plt = _plt()
    n = len(summaries)
    fig, ax = plt.subplots(figsize=(max(6.0, 0.7 * n + 2.5), 4.2), layout="constrained")
    x = np.arange(n)
    bottom = np.zeros(n)
    for k, name in enumerate(CLASS_NAMES):
        share = np.array([100 * s.daylight_shares[k] for s in summaries])
        ax.bar(x, share, bottom=bottom, color=CLASS_COLOURS[k], label=name, edgecolor="0.3")
        bottom += share
    ax.set_xticks(x, [f"{s.yaw_deg:g}°" for s in summaries])
    ax.set_xlabel("view direction (yaw) [deg east of north]")
    ax.set_ylabel("share of daylight hours [%]")
    ax.set_ylim(0, 100)
    ax.set_title(f"DGP classes per view ({summaries[0].daylight_hours} daylight hours)")
    ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), title="DGP class")
    return _save(fig, path)


def _polar_figure(summaries: Sequence[ViewSummary], path: Path) -> Path:
    plt = _plt()
    fig = plt.figure(figsize=(6.0, 5.4), layout="constrained")
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    theta = np.radians([s.yaw_deg for s in summaries])
    width = 2 * np.pi / max(len(summaries), 1) * 0.8
    bottom = np.zeros(len(summaries))
    for k in (1, 2, 3):
        share = np.array([100 * s.daylight_shares[k] for s in summaries])
        ax.bar(
            theta,
            share,
            width=width,
            bottom=bottom,
            color=CLASS_COLOURS[k],
            edgecolor="0.3",
            label=CLASS_NAMES[k],
        )
        bottom += share
    top = max(5.0, float(bottom.max()) * 1.15) if bottom.size else 5.0
    ax.set_ylim(0, top)
    ax.set_xticks(np.radians(np.arange(0, 360, 45)), ["N", "NE", "E", "SE", "S", "SW", "W", "NW"])
    ax.set_rlabel_position(112)
    ax.set_title("Share of daylight hours with DGP > 0.35 [%], by view direction")
    ax.legend(loc="lower left", bbox_to_anchor=(-0.1, -0.12), fontsize=8, ncols=3)
    return _save(fig, path)


def _heatmap_figure(table: GlareTable, path: Path) -> Path:
    plt = _plt()
    from matplotlib.colors import BoundaryNorm, ListedColormap

    n = table.n_views
    cols = 2 if n > 1 else 1
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(
        rows,
        cols,
        figsize=(6.4 * cols, 2.3 * rows + 0.9),
        squeeze=False,
        layout="constrained",
        sharex=True,
        sharey=True,
    )
    cmap = ListedColormap(CLASS_COLOURS).with_extremes(bad="0.92")
    norm = BoundaryNorm([0.0, *DGP_CLASS_LIMITS, 1.0], cmap.N)
    image = None
    for v in range(rows * cols):
        ax = axes[v // cols][v % cols]
        if v >= n:
            ax.set_visible(False)
            continue
        grid = np.ma.masked_invalid(_grid(table.times, table.dgp[:, v]))
        image = ax.imshow(
            grid,
            aspect="auto",
            origin="lower",
            cmap=cmap,
            norm=norm,
            extent=(0.5, 366.5, -0.5, 23.5),
            interpolation="nearest",
        )
        ax.set_title(table.view_label(v), fontsize=10)
        ax.set_yticks([0, 6, 12, 18, 23])
        if v % cols == 0:
            ax.set_ylabel("hour of day")
        if v // cols == rows - 1 or v + cols >= n:
            ax.set_xlabel("day of year")
    bar = fig.colorbar(image, ax=axes, shrink=0.6, ticks=[0.175, 0.375, 0.425, 0.725])
    bar.ax.set_yticklabels(
        [
            "imperceptible\n≤ 0.35",
            "perceptible\n≤ 0.40",
            "disturbing\n≤ 0.45",
            "intolerable\n> 0.45",
        ]
    )
    bar.set_label("DGP class")
    offset = table.times[0].strftime("%z") if table.times else ""
    fig.suptitle(
        f"Annual DGP per view (hours in UTC{offset[:3]}:{offset[3:]}; grey: not predicted, night)"
    )
    return _save(fig, path)


def _extrapolation_figure(store: PredictionStore, path: Path) -> Path:
    plt = _plt()
    times = store.times
    distance = np.array([float(row["distance"]) for row in store.index])
    flags = store.extrapolated.astype(float)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True, layout="constrained")
    im = ax1.imshow(
        np.ma.masked_invalid(_grid(times, distance)),
        aspect="auto",
        origin="lower",
        extent=(0.5, 366.5, -0.5, 23.5),
        cmap="viridis",
        interpolation="nearest",
    )
    fig.colorbar(im, ax=ax1, label="distance to nearest training hour [-]")
    ax1.set_ylabel("hour of day")
    ax1.set_title("Distance of each predicted hour from the training conditions")
    from matplotlib.colors import ListedColormap

    im2 = ax2.imshow(
        np.ma.masked_invalid(_grid(times, flags)),
        aspect="auto",
        origin="lower",
        extent=(0.5, 366.5, -0.5, 23.5),
        cmap=ListedColormap(["#9ecae1", "#de2d26"]),
        vmin=0,
        vmax=1,
        interpolation="nearest",
    )
    bar = fig.colorbar(im2, ax=ax2, ticks=[0.25, 0.75])
    bar.ax.set_yticklabels(["within", "extrapolated"])
    ax2.set_ylabel("hour of day")
    ax2.set_xlabel("day of year")
    share = 100 * flags.mean() if flags.size else 0.0
    ax2.set_title(f"Extrapolation flags: {int(flags.sum())} of {flags.size} hours ({share:.1f} %)")
    for ax in (ax1, ax2):
        ax.set_yticks([0, 6, 12, 18, 23])
    return _save(fig, path)


def falsecolor_figure(
    lum_cdm2: NDArray[np.floating],
    yaw_deg: Sequence[float],
    path: str | os.PathLike[str],
    *,
    title: str = "",
    dgp: Sequence[float] | None = None,
    fisheye_px: int = 256,
) -> Path:
    """Falsecolor panorama and fisheye views of one hour (log scale 1-10,000 cd/m²).

    Parameters
    ----------
    lum_cdm2 : ndarray, shape (H, 2H)
        Luminance panorama [cd/m²].
    yaw_deg : sequence of float
        View azimuths of the fisheyes [deg east of north].
    path : path
        PNG to write.
    title : str
        Figure title.
    dgp : sequence of float, optional
        DGP of each view, shown in its title.
    fisheye_px : int
        Side of the fisheye views [px].
    """
    from matplotlib.colors import LogNorm

    from ndfield.geometry import panorama_to_fisheye

    plt = _plt()
    pano = np.asarray(lum_cdm2, dtype=np.float32)
    n = len(yaw_deg)
    cols = min(5, max(n, 1))
    rows = math.ceil(n / cols)
    fig = plt.figure(figsize=(2.3 * cols + 1.2, 2.6 + 2.4 * rows), layout="constrained")
    grid = fig.add_gridspec(1 + rows, cols, height_ratios=[2.2] + [2.0] * rows)
    turbo = plt.get_cmap("turbo")
    cmap = turbo.with_extremes(bad="black", under=turbo(0.0), over=turbo(1.0))
    norm = LogNorm(*LUMINANCE_RANGE_CDM2, clip=False)
    ax = fig.add_subplot(grid[0, :])
    shown = np.ma.masked_less_equal(pano, 0.0)
    image = ax.imshow(shown, cmap=cmap, norm=norm, extent=(0, 360, -90, 90), aspect="auto")
    ax.set_xticks(range(0, 361, 45), ["N", "NE", "E", "SE", "S", "SW", "W", "NW", "N"])
    ax.set_yticks([-90, -45, 0, 45, 90])
    ax.set_xlabel("azimuth")
    ax.set_ylabel("elevation [deg]")
    ax.set_title("panorama")
    fish_cmap = cmap.with_extremes(bad="white")  # outside the image circle
    for v, yaw in enumerate(yaw_deg):
        # Display only: a light supersampling is enough (the DGP uses its own projection).
        fish, ok = panorama_to_fisheye(pano, float(yaw), 0.0, fisheye_px, supersample=2)
        axv = fig.add_subplot(grid[1 + v // cols, v % cols])
        axv.imshow(np.ma.masked_where(~ok, fish), cmap=fish_cmap, norm=norm)
        label = f"yaw {yaw:g}°"
        if dgp is not None:
            label += f": DGP {dgp[v]:.2f}"
        axv.set_title(label, fontsize=9)
        axv.set_axis_off()
    bar = fig.colorbar(image, ax=fig.axes, shrink=0.8, extend="both")
    bar.set_label("luminance [cd/m²] (log scale)")
    if title:
        fig.suptitle(title)
    return _save(fig, Path(path))


# --------------------------------------------------------------------------- captures
@dataclasses.dataclass
class CaptureComparison:
    """DGP of captured hours from the captures and from the predictions.

    Attributes
    ----------
    times : list of datetime
        Capture times (matched to a predicted hour).
    yaw_deg : ndarray, shape (V,)
    captured, predicted : ndarray, shape (n, V)
        DGP [-].
    unmatched : int
        Captures with no predicted hour within 30 minutes.
    """

    times: list[datetime]
    yaw_deg: NDArray[np.float64]
    captured: NDArray[np.float64]
    predicted: NDArray[np.float64]
    unmatched: int

    @property
    def mse(self) -> float:
        """Mean squared DGP difference [-²]."""
        if self.captured.size == 0:
            return math.nan
        return float(np.mean((self.predicted - self.captured) ** 2))

    @property
    def r2(self) -> float:
        """Coefficient of determination of the predictions against the captures."""
        c, p = self.captured.ravel(), self.predicted.ravel()
        total = float(((c - c.mean()) ** 2).sum()) if c.size else 0.0
        if c.size < 2 or total <= 0:
            return math.nan
        return 1.0 - float(((p - c) ** 2).sum()) / total


def compare_captures(
    captures: str | os.PathLike[str],
    store: PredictionStore,
    yaw_deg: Sequence[float],
    *,
    size_px: int = 256,
    **options,
) -> CaptureComparison:
    """DGP from a folder of captured panoramas and from the predictions of the same hours."""
    from ndfield.io.panorama_folder import read_index, read_luminance

    records = read_index(captures)
    times = store.times
    yaws = np.asarray(yaw_deg, dtype=np.float64)
    got_t, got_c, got_p = [], [], []
    unmatched = 0
    for record in records:
        gaps = [abs(t - record.time) for t in times]
        if not gaps or min(gaps) > _MATCH_TOLERANCE:
            unmatched += 1
            continue
        i = int(np.argmin(gaps))
        valid = None
        if record.valid is not None:
            from PIL import Image

            valid = np.asarray(Image.open(record.valid)) > 0
            if valid.ndim == 3:
                valid = valid[..., 0]
        captured = dgp_panoramas(
            read_luminance(record.file),
            yaws,
            0.0,
            size_px,
            valid=valid,
            hour_labels=[f"{record.file}"],
            **options,
        )
        predicted = dgp_panoramas(
            store.read(i),
            yaws,
            0.0,
            size_px,
            hour_labels=[f"{store.root}: hour {store.index[i]['hour']}"],
            **options,
        )
        got_t.append(record.time)
        got_c.append(captured.dgp)
        got_p.append(predicted.dgp)
    shape = (len(got_t), yaws.size)
    return CaptureComparison(
        times=got_t,
        yaw_deg=yaws,
        captured=np.array(got_c).reshape(shape),
        predicted=np.array(got_p).reshape(shape),
        unmatched=unmatched,
    )


def _fmt(x: float, digits: int = 3) -> str:
    return f"{x:.{digits}f}" if math.isfinite(x) else "n/a"


def _comparison_figure(cmp: CaptureComparison, path: Path) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.6, 5.2), layout="constrained")
    lo = float(min(cmp.captured.min(), cmp.predicted.min(), 0.15))
    hi = float(max(cmp.captured.max(), cmp.predicted.max(), 0.55))
    for limit in DGP_CLASS_LIMITS:
        ax.axvline(limit, color="0.85", lw=0.8)
        ax.axhline(limit, color="0.85", lw=0.8)
    ax.plot([lo, hi], [lo, hi], color="0.4", lw=1, label="1:1")
    sc = ax.scatter(
        cmp.captured.ravel(),
        cmp.predicted.ravel(),
        s=14,
        c=np.repeat(cmp.yaw_deg[None], cmp.captured.shape[0], 0).ravel(),
        cmap="twilight",
        vmin=0,
        vmax=360,
    )
    fig.colorbar(sc, ax=ax, label="view yaw [deg east of north]")
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_xlabel("DGP from captures [-]")
    ax.set_ylabel("DGP from predictions [-]")
    ax.set_title(
        f"{len(cmp.times)} captured hours × {cmp.yaw_deg.size} views: "
        f"r² = {_fmt(cmp.r2)}, MSE = {cmp.mse:.2e}",
        fontsize=10,
    )
    ax.legend(loc="upper left")
    return _save(fig, path)


def _write_comparison_csv(cmp: CaptureComparison, path: Path) -> Path:
    with atomic_path(path) as tmp:
        with open(tmp, "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(["time", "yaw_deg", "dgp_captured", "dgp_predicted"])
            for t, time in enumerate(cmp.times):
                for v, yaw in enumerate(cmp.yaw_deg):
                    writer.writerow(
                        [
                            time.isoformat(),
                            f"{yaw:g}",
                            f"{cmp.captured[t, v]:.5f}",
                            f"{cmp.predicted[t, v]:.5f}",
                        ]
                    )
    return path


# --------------------------------------------------------------------------- the report
def _load_table(
    project: Path,
    store: PredictionStore,
    predictions: Path,
    *,
    n_views: int,
    size_px: int,
    recompute: bool,
    on_chunk: Callable[[int, int], None] | None,
    options: dict,
) -> tuple[GlareTable, str]:
    path = glare_csv_path(project)
    if path.exists() and not recompute:
        try:
            table = read_glare_csv(path)
        except GlareTableError:
            table = None
        if table is not None and sorted(table.hour.tolist()) == sorted(
            int(row["hour"]) for row in store.index
        ):
            return table, f"read from {path}"
    table, path = glare_for_project(
        project,
        predictions=predictions,
        n_views=n_views,
        size_px=size_px,
        on_chunk=on_chunk,
        **options,
    )
    return table, f"computed at {size_px} px and written to {path}"


def site_time_zone(project: str | os.PathLike[str]) -> str | None:
    """The IANA zone of ``PROJECT/site.toml``, or None without a readable site file."""
    project = Path(project)
    site_path = project / "site.toml"
    if not site_path.exists():
        return None
    from ndfield.model.inputs.site import SiteError, read_site

    try:
        return read_site(site_path).time_zone
    except (SiteError, OSError, ValueError):
        return None


def _table_html(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in rows
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _img(name: str, alt: str) -> str:
    return f'<figure><img src="{html.escape(name)}" alt="{html.escape(alt)}"></figure>'


_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px; color: #222;
       padding: 0 1em; line-height: 1.4; }
h1 { font-size: 1.6em; } h2 { margin-top: 2em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: right; }
th { background: #f0f0f0; } td:first-child, th:first-child { text-align: left; }
tbody tr:nth-child(even) { background: #fafafa; }
figure { margin: 1em 0; } img { max-width: 100%; height: auto; border: 1px solid #ddd; }
.note { color: #555; font-size: 0.9em; }
"""


def write_report(
    project: str | os.PathLike[str],
    out_dir: str | os.PathLike[str] | None = None,
    *,
    predictions: str | os.PathLike[str] | None = None,
    captures: str | os.PathLike[str] | None = None,
    schedule: OccupancySchedule | None = None,
    hours: Sequence[str | datetime] = (),
    n_worst: int = 3,
    n_views: int = 10,
    size_px: int = 256,
    fisheye_px: int = 256,
    recompute: bool = False,
    on_chunk: Callable[[int, int], None] | None = None,
    **options,
) -> Path:
    """Write the annual glare report of a project; return the path of ``index.html``.

    Parameters
    ----------
    project : path
        Project folder (``predictions/``, optional ``glare/dgp.csv``,
        ``site.toml``, ``panoramas/``).
    out_dir : path, optional
        Report folder; default ``PROJECT/report``.
    predictions : path, optional
        Prediction store; default ``PROJECT/predictions``.
    captures : path, optional
        Panorama folder of calibrated captures; default ``PROJECT/panoramas``
        when it holds an ``index.csv``.
    schedule : OccupancySchedule, optional
        Default weekdays 8:00-18:00 in the site's time zone (``site.toml``), or
        in the offset the predicted times carry.
    hours : sequence of str or datetime
        Extra hours (ISO 8601 times, or datetimes) for falsecolor figures.
    n_worst : int
        Falsecolor figures of the hours with the highest DGP of any view.
    n_views : int
        Views when the glare table is computed here (10 at 36° steps).
    size_px : int
        Fisheye side [px] for DGP computed here (glare table, captures).
    fisheye_px : int
        Fisheye side [px] of the falsecolor figures.
    recompute : bool
        Recompute the glare table even when ``PROJECT/glare/dgp.csv`` is current.
    on_chunk : callable, optional
        Progress of a glare computation, ``on_chunk(done_hours, total_hours)``.
    **options
        DGP options (see :func:`ndfield.model.glare.dgp.dgp_batch_wienold2006`).

    Returns
    -------
    Path
        ``index.html`` of the report.
    """
    project = Path(project)
    out = Path(out_dir) if out_dir is not None else project / "report"
    out.mkdir(parents=True, exist_ok=True)
    pred_root = Path(predictions) if predictions is not None else project / "predictions"
    store = PredictionStore(pred_root)
    if len(store) == 0:
        raise ValueError(f"{pred_root}: the prediction store holds no hours")
    table, table_note = _load_table(
        project,
        store,
        pred_root,
        n_views=n_views,
        size_px=size_px,
        recompute=recompute,
        on_chunk=on_chunk,
        options=options,
    )
    if schedule is None:
        schedule = OccupancySchedule(time_zone=site_time_zone(project))
    summaries = summarize_views(table, schedule)
    write_glare_csv(table, out / "dgp.csv")
    write_summary_csv(summaries, out / "glare_summary.csv")

    capture_root = Path(captures) if captures is not None else project / "panoramas"
    sections = [
        _summary_section(summaries, schedule),
        _view_figures_section(summaries, table, out),
        _extrapolation_section(store, out),
    ]
    if captures is not None or (capture_root / "index.csv").exists():
        sections.append(_captures_section(capture_root, store, table, out, size_px, options))
    chosen = match_hours(list(hours), store.times) if hours else []
    worst_rows = np.argsort(-table.dgp.max(axis=1), kind="stable")[: max(0, n_worst)]
    position = {int(row["hour"]): i for i, row in enumerate(store.index)}
    worst = [position[int(table.hour[t])] for t in worst_rows]
    for title, picks in (("Chosen hours", chosen), ("Worst hours", worst)):
        if picks:
            sections.append(_falsecolor_section(title, picks, store, table, out, fisheye_px))
    intro = _intro(project, pred_root, store, table, table_note)
    index = out / "index.html"
    with atomic_path(index) as tmp:
        tmp.write_text(_page(intro, sections), encoding="utf-8")
    return index


def _summary_section(summaries: list[ViewSummary], schedule: OccupancySchedule) -> str:
    """The annual summary table of every view, as HTML."""
    rows = [
        [f"{s.view} ({s.yaw_deg:g}°)", s.daylight_hours, s.occupied_hours]
        + [_fmt(100 * x, 1) for x in s.occupied_shares]
        + [_fmt(100 * s.glare_autonomy, 1), _fmt(s.dgp_5pct), s.rating, _fmt(s.max_dgp)]
        for s in summaries
    ]
    header = ["view (yaw)", "daylight h", "occupied h"]
    header += [f"{c} %" for c in CLASS_NAMES]
    header += ["glare autonomy %", "DGP exceeded 5 %", "EN 17037-style", "max DGP"]
    return (
        "<h2>Annual summary</h2>"
        f"<p>Occupancy: {html.escape(schedule.describe())}. Shares are of occupied "
        "<em>daylight</em> hours (night hours are not predicted). Glare autonomy: share of "
        "occupied hours with DGP &lt; 0.40 (Jakubiec &amp; Reinhart 2012). EN 17037-style "
        "rating: the DGP exceeded in no more than 5 % of occupied hours, ≤ 0.35 high, "
        "≤ 0.40 medium, ≤ 0.45 minimum.</p>"
        + _table_html(header, rows)
        + '<p class="note">Tables: <a href="glare_summary.csv">glare_summary.csv</a>, '
        '<a href="dgp.csv">dgp.csv</a> (DGP per hour and view).</p>'
    )


def _view_figures_section(summaries: list[ViewSummary], table: GlareTable, out: Path) -> str:
    """Class shares, the polar plot and the annual heatmaps: PNGs and their HTML."""
    _class_shares_figure(summaries, out / "class_shares.png")
    _polar_figure(summaries, out / "glare_polar.png")
    _heatmap_figure(table, out / "dgp_heatmaps.png")
    return (
        "<h2>DGP classes by view direction</h2>"
        + _img("class_shares.png", "share of daylight hours in each DGP class per view")
        + _img("glare_polar.png", "polar plot of glare by view direction")
        + "<h2>Annual DGP by day and hour</h2>"
        + _img("dgp_heatmaps.png", "annual DGP heatmaps per view")
    )


def _extrapolation_section(store: PredictionStore, out: Path) -> str:
    """How many predicted hours are extrapolated, with the flag figure."""
    _extrapolation_figure(store, out / "extrapolation.png")
    n_flag = int(store.extrapolated.sum())
    return (
        "<h2>Extrapolation</h2>"
        f"<p>{n_flag} of {len(store)} predicted hours lie outside the conditions the "
        "training captures covered (distance in scaled sun altitude, azimuth, DNI and DHI "
        "to the nearest training hour); treat their DGP with care.</p>"
        + _sun_at_edge_note(store)
        + _img("extrapolation.png", "extrapolation flags and distance by day and hour")
    )


def _sun_at_edge_note(store: PredictionStore) -> str:
    """How many hours' sun passes a window's edge, whose glare the site file's edges decide."""
    n_edge = int(store.sun_at_edge.sum())
    if n_edge == 0:
        return ""
    return (
        f"<p>In {n_edge} hours the camera's line to the sun passes within 10 cm of a "
        "window's edge: whether the sun is seen then, and with it most of the hour's "
        "glare, rests on the edge positions written in the site file "
        "(<code>sun_at_edge</code> in <code>glare/dgp.csv</code>).</p>"
    )


def _captures_section(
    capture_root: Path,
    store: PredictionStore,
    table: GlareTable,
    out: Path,
    size_px: int,
    options: dict,
) -> str:
    """DGP of the calibrated captures against the predictions of the same hours."""
    cmp = compare_captures(capture_root, store, table.yaw_deg, size_px=size_px, **options)
    if not cmp.times:
        return (
            "<h2>Captures against predictions</h2>"
            f"<p>No capture in {html.escape(str(capture_root))} matches a predicted hour "
            f"({cmp.unmatched} captures).</p>"
        )
    _comparison_figure(cmp, out / "captures_vs_predictions.png")
    _write_comparison_csv(cmp, out / "captures_dgp.csv")
    return (
        "<h2>Captures against predictions</h2>"
        f"<p>{len(cmp.times)} captured hours × {cmp.yaw_deg.size} views "
        f"({cmp.unmatched} captures without a predicted hour): r² = {_fmt(cmp.r2)}, "
        f"MSE = {cmp.mse:.2e}. "
        '<a href="captures_dgp.csv">captures_dgp.csv</a></p>'
        + _img("captures_vs_predictions.png", "DGP from captures against predictions")
    )


def _falsecolor_section(
    title: str,
    picks: list[int],
    store: PredictionStore,
    table: GlareTable,
    out: Path,
    fisheye_px: int,
) -> str:
    """Falsecolor figures of the store's hours at positions ``picks``."""
    row_of = {int(h): t for t, h in enumerate(table.hour)}
    times, extrapolated, at_edge = store.times, store.extrapolated, store.sun_at_edge
    parts = [f"<h2>{title}</h2>"]
    for i in picks:
        hour = int(store.index[i]["hour"])
        dgp = table.dgp[row_of[hour]]
        name = f"falsecolor_{hour:05d}.png"
        when = times[i].isoformat(timespec="minutes")
        falsecolor_figure(
            store.read(i),
            table.yaw_deg,
            out / name,
            dgp=dgp,
            fisheye_px=fisheye_px,
            title=f"{when}: max DGP {dgp.max():.2f}"
            + (" (extrapolated)" if extrapolated[i] else "")
            + (" (sun at a window edge)" if at_edge[i] else ""),
        )
        parts.append(f"<h3>{html.escape(when)}</h3>" + _img(name, f"falsecolor {when}"))
    return "".join(parts)


def _intro(
    project: Path, pred_root: Path, store: PredictionStore, table: GlareTable, table_note: str
) -> str:
    """The report's first paragraph: what was predicted and how DGP was computed."""
    first, last = store.times[0], store.times[-1]
    return (
        f"<p>Project <code>{html.escape(str(project))}</code>; predictions "
        f"<code>{html.escape(str(pred_root))}</code>: {len(store)} daylight hours from "
        f"{html.escape(first.isoformat(timespec='minutes'))} to "
        f"{html.escape(last.isoformat(timespec='minutes'))}; {table.n_views} horizontal views "
        f"(yaw {', '.join(f'{y:g}' for y in table.yaw_deg)}°). DGP (Wienold &amp; "
        f"Christoffersen 2006, as evalglare 3.06) {html.escape(table_note)}.</p>"
    )


def _page(intro: str, sections: list[str]) -> str:
    """The whole HTML page."""
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        "<title>Annual glare report</title>"
        f"<style>{_STYLE}</style></head><body>"
        "<h1>Annual glare report</h1>" + intro + "".join(sections) + "</body></html>\n"
    )
