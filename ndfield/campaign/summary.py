"""The campaign report: one page and one table comparing every room.

``CAMPAIGN/summary/`` holds

* ``summary.csv`` - one row per room and view (:data:`SUMMARY_CSV_COLUMNS`):
  glare autonomy, the shares of occupied daylight hours in each DGP class,
  the DGP exceeded in 5 % of occupied hours and its EN 17037-style rating,
  the predicted and extrapolated hours, the model's validation loss, and the
  room's own report; a room without a report has one row saying why;
* ``rooms.png`` - the rooms side by side: glare autonomy of each view, and
  the DGP class shares averaged over the views;
* ``index.html`` - the table, the figure, links to every room's report and
  the rooms that failed with their error.

Everything is read back from the rooms' outputs (``report/glare_summary.csv``,
``predictions/``, ``model.ndmodel``), so a summary of rooms skipped on a
rerun is the same as the first one.

Public objects
--------------
* :class:`RoomSummary` - what the summary shows of one room
* :func:`summarize_room` - read a room's outputs
* :func:`write_campaign_summary` - write the folder
* :data:`SUMMARY_CSV_COLUMNS`
"""

from __future__ import annotations

import csv
import dataclasses
import html
import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ndfield.campaign.config import RoomSpec
from ndfield.io.atomic import atomic_path
from ndfield.model.glare.report import CLASS_COLOURS
from ndfield.model.glare.summary import CLASS_NAMES

__all__ = ["RoomSummary", "summarize_room", "write_campaign_summary", "SUMMARY_CSV_COLUMNS"]

#: Columns of ``summary.csv``.
SUMMARY_CSV_COLUMNS = (
    ("room", "view", "yaw_deg", "occupied_hours", "glare_autonomy")
    + tuple(f"occupied_{c}" for c in CLASS_NAMES)
    + ("dgp_5pct", "en17037_rating", "predicted_hours", "extrapolated_hours")
    + ("sun_at_edge_hours", "validation_loss", "report", "status")
)
_VIEW_KEYS = ("view", "yaw_deg", "occupied_hours", "glare_autonomy") + tuple(
    f"occupied_{c}" for c in CLASS_NAMES
)


@dataclasses.dataclass
class RoomSummary:
    """What the campaign report shows of one room.

    Attributes
    ----------
    name : str
    views : list of dict
        Rows of the room's ``glare_summary.csv`` (text values).
    predicted_hours, extrapolated_hours : int or None
        Hours in the prediction store, and those flagged as extrapolated.
    validation_loss : float or None
        Best validation loss of the training (the network's loss on the
        held-out captured hours) [-].
    report : Path or None
        The room's ``report/index.html``.
    status : str
        ``ok``, or why the room has no results.
    sun_at_edge_hours : int or None
        Predicted hours whose sun passes a window's edge within the crude model's
        tolerance (:mod:`ndfield.model.inputs.sun_edges`).
    """

    name: str
    views: list[dict[str, str]]
    predicted_hours: int | None
    extrapolated_hours: int | None
    validation_loss: float | None
    report: Path | None
    status: str
    sun_at_edge_hours: int | None = None


def _store_counts(project: Path) -> tuple[int | None, int | None, int | None]:
    from ndfield.model.learn.predict import PredictionStore

    try:
        store = PredictionStore(project / "predictions")
    except FileNotFoundError:
        return None, None, None
    return len(store), int(store.extrapolated.sum()), int(store.sun_at_edge.sum())


def _validation_loss(project: Path) -> float | None:
    from ndfield.model.learn.model_file import ModelFileError, TrainedModel

    path = project / "model.ndmodel"
    if not path.exists():
        return None
    try:
        value = TrainedModel.load(path).info.get("best_validation_loss")
    except ModelFileError:
        return None
    return float(value) if value is not None else None


def summarize_room(room: RoomSpec, error: str | None = None) -> RoomSummary:
    """Read what the summary shows of ``room`` (``error``: why it failed, if it did)."""
    project = room.project
    report = project / "report" / "index.html"
    views: list[dict[str, str]] = []
    table = project / "report" / "glare_summary.csv"
    if table.exists():
        with open(table, newline="") as handle:
            views = list(csv.DictReader(handle))
    predicted, extrapolated, at_edge = _store_counts(project)
    status = error or ("ok" if views else "no report (run the report step)")
    return RoomSummary(
        room.name,
        views,
        predicted,
        extrapolated,
        _validation_loss(project),
        report if report.exists() else None,
        status,
        at_edge,
    )


def _number(text: str | None) -> float:
    try:
        return float(text) if text not in (None, "") else math.nan
    except ValueError:
        return math.nan


def _link(target: Path | None, folder: Path) -> str:
    return os.path.relpath(target, folder) if target is not None else ""


def _csv_rows(rooms: Sequence[RoomSummary], folder: Path) -> list[list[str]]:
    rows = []
    for room in rooms:
        common = [
            "" if room.predicted_hours is None else str(room.predicted_hours),
            "" if room.extrapolated_hours is None else str(room.extrapolated_hours),
            "" if room.sun_at_edge_hours is None else str(room.sun_at_edge_hours),
            "" if room.validation_loss is None else f"{room.validation_loss:.5g}",
            _link(room.report, folder),
            room.status,
        ]
        for view in room.views or [{}]:
            per_view = [view.get(key, "") for key in _VIEW_KEYS]
            rating = [view.get("dgp_5pct", ""), view.get("en17037_rating", "")]
            rows.append([room.name, *per_view, *rating, *common])
    return rows


def _write_csv(rows: list[list[str]], path: Path) -> Path:
    with atomic_path(path) as tmp:
        with open(tmp, "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(SUMMARY_CSV_COLUMNS)
            writer.writerows(rows)
    return path


def _figure(rooms: Sequence[RoomSummary], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown = [room for room in rooms if room.views]
    n = max(1, len(shown))
    fig, (left, right) = plt.subplots(
        1, 2, figsize=(max(8.0, 1.1 * n + 4.0), 4.2), layout="constrained"
    )
    x = np.arange(len(shown))
    for i, room in enumerate(shown):
        autonomy = np.array([100 * _number(v.get("glare_autonomy")) for v in room.views])
        left.scatter(np.full(autonomy.size, i), autonomy, color="0.3", s=14, zorder=3)
        left.plot([i, i], [np.nanmin(autonomy), np.nanmax(autonomy)], color="0.6", zorder=2)
    left.set_xticks(x, [room.name for room in shown], rotation=30, ha="right")
    left.set_ylim(0, 102)
    left.set_ylabel("glare autonomy per view [% occupied h]")
    left.set_title("Glare autonomy (DGP < 0.40)")
    bottom = np.zeros(len(shown))
    for k, name in enumerate(CLASS_NAMES):
        share = np.array(
            [
                100 * np.nanmean([_number(v.get(f"occupied_{name}")) for v in room.views])
                for room in shown
            ]
        )
        right.bar(x, share, bottom=bottom, color=CLASS_COLOURS[k], label=name, edgecolor="0.3")
        bottom += np.nan_to_num(share)
    right.set_xticks(x, [room.name for room in shown], rotation=30, ha="right")
    right.set_ylim(0, 100)
    right.set_ylabel("occupied daylight hours [%], mean of views")
    right.set_title("DGP classes")
    right.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), title="DGP class")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    plt.close(fig)
    return path


_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px; color: #222;
       padding: 0 1em; line-height: 1.4; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: right; }
th { background: #f0f0f0; } td:first-child, th:first-child { text-align: left; }
img { max-width: 100%; height: auto; border: 1px solid #ddd; } .failed { color: #b00; }
"""


def _html_table(rooms: Sequence[RoomSummary], folder: Path) -> str:
    header = ["room", "view (yaw)", "glare autonomy %"]
    header += [f"{c} %" for c in CLASS_NAMES]
    header += ["DGP 5 %", "EN 17037-style", "extrapolated h", "validation loss", "report"]
    body = []
    for room in rooms:
        if not room.views:
            continue
        link = html.escape(_link(room.report, folder))
        report = f'<a href="{link}">report</a>' if room.report else ""
        extrapolated = (
            f"{room.extrapolated_hours} of {room.predicted_hours}"
            if room.predicted_hours is not None
            else ""
        )
        loss = "" if room.validation_loss is None else f"{room.validation_loss:.3g}"
        for view in room.views:
            cells = [room.name, f"{view['view']} ({view['yaw_deg']}°)"]
            cells += [f"{100 * _number(view['glare_autonomy']):.1f}"]
            cells += [f"{100 * _number(view[f'occupied_{c}']):.1f}" for c in CLASS_NAMES]
            cells += [view["dgp_5pct"], view["en17037_rating"], extrapolated, loss]
            row = "".join(f"<td>{html.escape(c)}</td>" for c in cells)
            body.append(f"<tr>{row}<td>{report}</td></tr>")
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _problems(rooms: Sequence[RoomSummary]) -> str:
    failed = [room for room in rooms if room.status != "ok"]
    if not failed:
        return ""
    items = "".join(
        f"<li><strong>{html.escape(r.name)}</strong>: {html.escape(r.status)}</li>" for r in failed
    )
    return f'<h2>Rooms without results</h2><ul class="failed">{items}</ul>'


def write_campaign_summary(rooms: Sequence[RoomSummary], folder: str | os.PathLike[str]) -> Path:
    """Write ``summary.csv``, ``rooms.png`` and ``index.html`` into ``folder``; return the page."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    _write_csv(_csv_rows(rooms, out), out / "summary.csv")
    _figure(rooms, out / "rooms.png")
    ok = sum(room.status == "ok" for room in rooms)
    page = (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>Campaign glare summary</title><style>{_STYLE}</style></head><body>"
        "<h1>Campaign glare summary</h1>"
        f"<p>{ok} of {len(rooms)} rooms with results. Glare autonomy: share of occupied "
        "daylight hours with DGP &lt; 0.40; class shares are of occupied daylight hours; "
        "EN 17037-style rating of the DGP exceeded in no more than 5 % of occupied hours "
        "(≤ 0.35 high, ≤ 0.40 medium, ≤ 0.45 minimum). Extrapolated hours lie outside the "
        "conditions the room's captures covered. The validation loss is the network's "
        "loss on held-out captured hours.</p>"
        '<figure><img src="rooms.png" alt="glare autonomy and DGP classes of every room">'
        "</figure>"
        + _html_table(rooms, out)
        + _problems(rooms)
        + '<p>Table: <a href="summary.csv">summary.csv</a> (one row per room and view).</p>'
        "</body></html>\n"
    )
    index = out / "index.html"
    with atomic_path(index) as tmp:
        tmp.write_text(page, encoding="utf-8")
    return index
