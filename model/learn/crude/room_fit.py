"""The crude model's hardest guesses fitted to the captures: glazing fall-off, buildings outside.

Two things a researcher writing a site file by eye cannot measure in the room
shape the light of every hour, not only its level:

* **the glazing's fall-off at grazing incidence** (``panes``): a datasheet
  gives the normal transmittance, and a site file written without ``panes``
  keeps it at every angle.  Real glass transmits far less at grazing
  incidence, so a sun low beside the window's normal comes in too bright,
  and by more the lower it is: gains fitted on a month cannot carry that to
  the months whose sun comes in lower;
* **a building outside** (an obstruction box): its height and its distance
  across the street, guessed from the window, set how much sky the room sees
  and which hours the facade is sunlit.

The month of captures decides both by what it can predict: every candidate
crude model is rendered, the path gains (:mod:`.path_gains`) are fitted on
three quarters of the days and scored (log10 MSE) on the fourth, and a
candidate replaces the given model only where it predicts the held-out days
better by more than :data:`MIN_GAIN` (a few per cent is noise).  The search is
coordinate-wise: the windows' ``panes`` (0 to :data:`MAX_PANES`), then each
outside box's top height and its distance from the room, in steps of
:data:`STEPS_M` and a half-metre refinement, then the panes again if only
the boxes moved (a building's error can hide the glazing's).  Each candidate costs one crude
render of the month and four path-gain fits, on every k-th captured hour
(at most :data:`MAX_FIT_HOURS`): a few seconds at 128 × 64.

On the validation room west55 written by eye (glazing without fall-off, the
building across the street 1.5 m lower and 1 m farther than it is), getting
both right took the year's DGP r² from 0.963 to 0.987; either alone gave
0.962 and 0.973.

The fit is reported (``ndfield train``'s summary, the model file's
``room_fit``) and applied wherever the model renders the room
(:func:`apply_room_fit`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ndfield.model.inputs.conditions import HourConditions
from ndfield.model.inputs.crude_render import CrudeRender
from ndfield.model.inputs.glazing import MAX_PANES
from ndfield.model.inputs.room import Box, RoomModel
from ndfield.model.learn.crude.path_gains import held_out_log_mse, pixel_surfaces

__all__ = ["MIN_GAIN", "STEPS_M", "RoomFit", "apply_room_fit", "fit_room", "outside_boxes"]

#: A candidate replaces the model when its held-out log10 MSE is lower by this share [-].
MIN_GAIN = 0.03
#: Steps tried on an outside box's height and distance [m], before a 0.5 m refinement.
STEPS_M = (-2.0, -1.0, 1.0, 2.0)
#: An outside box is kept at least this far from the room and this tall [m].
MIN_GAP_M = 0.5
#: Candidates are scored on at most about this many of the captured hours (every k-th).
MAX_FIT_HOURS = 160

Score = Callable[[RoomModel], float]


@dataclasses.dataclass(frozen=True)
class RoomFit:
    """The crude room after the fit, what changed, and the held-out error of each step.

    Attributes
    ----------
    room : RoomModel
        The fitted room (the given one where nothing predicted better).
    changes : tuple of str
        What the fit changed, in words (empty: the given model stood).
    held_out_mse : dict
        Held-out log10 MSE of the given model (``"given"``) and after each change.
    """

    room: RoomModel
    changes: tuple[str, ...]
    held_out_mse: dict[str, float]

    def to_dict(self) -> dict:
        """JSON-ready form for the model file (:func:`apply_room_fit` reads it back)."""
        return {
            "changes": list(self.changes),
            "held_out_mse": self.held_out_mse,
            "panes": [w.panes for w in self.room.windows],
            "boxes": [[list(b.origin_m), list(b.size_m)] for b in self.room.boxes],
        }


def apply_room_fit(room: RoomModel, fit: dict | None) -> RoomModel:
    """The site file's room with a model file's ``room_fit`` applied (as given without one).

    Raises
    ------
    ValueError
        The fit was made for a room with other windows or boxes.
    """
    if not fit or not fit.get("changes"):
        return room
    panes, boxes = fit["panes"], fit["boxes"]
    if len(panes) != len(room.windows) or len(boxes) != len(room.boxes):
        raise ValueError(
            f"the model was fitted to a room with {len(panes)} windows and {len(boxes)} boxes; "
            f"the site file has {len(room.windows)} and {len(room.boxes)}"
        )
    pairs = zip(room.windows, panes, strict=True)
    windows = tuple(dataclasses.replace(w, panes=int(p)) for w, p in pairs)
    moved = tuple(
        dataclasses.replace(b, origin_m=tuple(map(float, o)), size_m=tuple(map(float, s)))
        for b, (o, s) in zip(room.boxes, boxes, strict=True)
    )
    return dataclasses.replace(room, windows=windows, boxes=moved)


def outside_boxes(room: RoomModel) -> list[tuple[int, int, float]]:
    """Boxes wholly outside the room: (index, axis away from the room, sign along it)."""
    size = np.asarray(room.size_m, dtype=np.float64)
    found = []
    for k, box in enumerate(room.boxes):
        gaps = np.concatenate([box.lo_m - size, -box.hi_m])  # beyond the far / near walls
        if gaps.max() <= 0:
            continue  # inside or overlapping the room: furniture
        j = int(np.argmax(gaps))
        found.append((k, j % 3, 1.0 if j < 3 else -1.0))
    return found


def fit_room(
    room: RoomModel,
    camera_m: ArrayLike,
    width: int,
    conditions: HourConditions,
    captured_cdm2: NDArray[np.float32],
    usable: NDArray[np.bool_],
    day: NDArray[np.int64],
) -> RoomFit:
    """Fit the glazing's ``panes`` and the outside boxes' height and distance (module docstring).

    Parameters
    ----------
    room : RoomModel
        The crude model as the site file gives it.
    camera_m : (x, y, z)
        Camera position in room coordinates [m].
    width : int
        Panorama width of the captures [px].
    conditions : HourConditions
        The captured hours.
    captured_cdm2 : ndarray (N, H, W)
        Calibrated captures [cd/m²].
    usable : ndarray (N, H, W) bool
        Samples the fit may use (valid pixels, not the sun disc, with light).
    day : ndarray (N,) int
        Day of each hour (held-out folds keep days whole).
    """

    step = max(1, int(np.ceil(len(day) / MAX_FIT_HOURS)))
    hours = np.arange(0, len(day), step)  # every step-th hour: each day keeps some
    chosen = conditions.subset(hours)
    captured, use, days = captured_cdm2[hours], usable[hours], day[hours]

    def score(candidate: RoomModel) -> float:
        crude = CrudeRender.for_room(candidate, camera_m, width)
        parts = crude.components(chosen)
        return held_out_log_mse(parts, captured, use, pixel_surfaces(crude), days)

    search = _Search(room, score)
    search.panes()
    for k, axis, sign in outside_boxes(room):
        search.box_height(k)
        search.box_distance(k, axis, sign)
    if search.changes and not search.changes[0].startswith("glazing"):
        search.panes()  # a wrong building outside can hide the glazing's fall-off
    return RoomFit(search.room, tuple(search.changes), search.mse)


class _Search:
    """Coordinate-wise search: a candidate replaces the room when it predicts better."""

    def __init__(self, room: RoomModel, score: Score) -> None:
        self.room, self.score = room, score
        self.best = score(room)
        self.mse: dict[str, float] = {"given": self.best}
        self.changes: list[str] = []

    def _try(self, candidates: list[tuple[RoomModel, str]], min_gain: float = MIN_GAIN) -> bool:
        """Score the candidates; keep the best one if it beats the room by ``min_gain``."""
        scored = [(self.score(r), r, label) for r, label in candidates]
        if not scored:
            return False
        mse, room, label = min(scored, key=lambda s: s[0])
        if mse >= self.best * (1.0 - min_gain):
            return False
        self.room, self.best = room, mse
        self.changes.append(label)
        self.mse[label] = mse
        return True

    def panes(self) -> None:
        given = {w.panes for w in self.room.windows}
        if not self.room.windows:
            return
        candidates = []
        for p in range(MAX_PANES + 1):
            if given == {p}:
                continue
            windows = tuple(dataclasses.replace(w, panes=p) for w in self.room.windows)
            was = "/".join(str(w.panes) for w in self.room.windows)
            label = f"glazing panes {was} given, {p} fitted (the fall-off at grazing incidence)"
            candidates.append((dataclasses.replace(self.room, windows=windows), label))
        self._try(candidates)

    def box_height(self, k: int) -> None:
        box = self.room.boxes[k]
        top = float(box.hi_m[2])

        def raised(dz: float) -> tuple[RoomModel, str] | None:
            if box.size_m[2] + dz < MIN_GAP_M:
                return None
            size = (box.size_m[0], box.size_m[1], box.size_m[2] + dz)
            label = f"{_name(box, k)}: top {top:.1f} m given, {top + dz:.1f} m fitted"
            return self._with_box(k, dataclasses.replace(box, size_m=size)), label

        self._steps(raised)

    def box_distance(self, k: int, axis: int, sign: float) -> None:
        box = self.room.boxes[k]
        gap = float(box.lo_m[axis] - self.room.size_m[axis] if sign > 0 else -box.hi_m[axis])

        def moved(dd: float) -> tuple[RoomModel, str] | None:
            if gap + dd < MIN_GAP_M:
                return None
            origin = list(box.origin_m)
            origin[axis] += sign * dd
            label = f"{_name(box, k)}: {gap:.1f} m from the room given, {gap + dd:.1f} m fitted"
            return self._with_box(k, dataclasses.replace(box, origin_m=tuple(origin))), label

        self._steps(moved)

    def _steps(self, make: Callable[[float], tuple[RoomModel, str] | None]) -> None:
        """Try :data:`STEPS_M`, then half a metre either side of the step taken (kept if
        it predicts any better: the step itself has already beaten the given model)."""
        made = {d: m for d in STEPS_M if (m := make(d)) is not None}
        if not self._try(list(made.values())):
            return
        taken = next(d for d, m in made.items() if m[1] == self.changes[-1])
        finer = [m for d in (taken - 0.5, taken + 0.5) if (m := make(d)) is not None]
        step_label = self.changes[-1]
        if self._try(finer, min_gain=0.0):
            self.changes.remove(step_label)
            self.mse.pop(step_label)

    def _with_box(self, k: int, box: Box) -> RoomModel:
        boxes = tuple(box if i == k else b for i, b in enumerate(self.room.boxes))
        return dataclasses.replace(self.room, boxes=boxes)


def _name(box: Box, k: int) -> str:
    return box.name or f"boxes[{k}]"
