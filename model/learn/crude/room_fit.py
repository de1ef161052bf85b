"""The crude model's hardest guesses fitted to the captures: glazing fall-off, buildings outside,
and how the captures' pixels sample the scene.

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

A third belongs to the captures, not the room: **what a pixel holds**.
ndfield's own panoramas are flux-conserving, each pixel the mean luminance
over its solid angle, and the crude render matches them with 2 × 2 rays per
pixel.  Panoramas made elsewhere (a renderer tracing one ray per pixel centre,
a point-sampled remap) hold the luminance at the pixel's centre: at a sun
patch's edge or a sunlit facade's corner the pixel is then all lit or all
dark where a mean is partly lit, hour after hour in another place.  The
captures say which: the render sampled at the pixel centres
(:data:`CENTRES`) is a candidate like the others, tried first.

The month of captures decides each by what it can predict: every candidate
crude model is rendered, the path gains (:mod:`.path_gains`) are fitted on
three quarters of the days and scored (log10 MSE) on the fourth, and a
candidate replaces the given model only where it predicts the held-out days
better by more than :data:`MIN_GAIN` on average (a few per cent is noise) and
better in every one of the four folds.  The search is
coordinate-wise: the sampling, the windows' ``panes`` (0 to :data:`MAX_PANES`), then each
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

__all__ = [
    "CENTRES", "MIN_GAIN", "STEPS_M", "RoomFit", "apply_room_fit", "fit_room", "outside_boxes",
]  # fmt: skip

#: A candidate replaces the model when its held-out log10 MSE is lower by this share [-].
MIN_GAIN = 0.03
#: Steps tried on an outside box's height and distance [m], before a 0.5 m refinement.
STEPS_M = (-2.0, -1.0, 1.0, 2.0)
#: An outside box is kept at least this far from the room and this tall [m].
MIN_GAP_M = 0.5
#: Candidates are scored on at most about this many of the captured hours (every k-th).
MAX_FIT_HOURS = 160
#: Rays per pixel side of a render that samples the pixel centres.
CENTRES = 1

Score = Callable[[RoomModel, int], NDArray[np.float64]]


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
        Held-out log10 MSE of the given model (``"given"``) and the fitted one
        (``"fitted"``), the mean over the four folds; empty when the captures
        span one day (nothing to hold out, nothing fitted).
    given : RoomModel, optional
        The site file's room the fit started from (default: ``room``).
    supersample : int, optional
        Rays per pixel side that render the captures best (``None``: as given).
    """

    room: RoomModel
    changes: tuple[str, ...]
    held_out_mse: dict[str, float]
    given: RoomModel | None = None
    supersample: int | None = None

    def to_dict(self) -> dict:
        """JSON-ready form for the model file (:func:`apply_room_fit` reads it back)."""
        given = self.given if self.given is not None else self.room
        return {
            "changes": list(self.changes),
            "held_out_mse": self.held_out_mse,
            "supersample": self.supersample,
            **_geometry(self.room),
            **{f"given_{key}": value for key, value in _geometry(given).items()},
        }


def _geometry(room: RoomModel) -> dict[str, list]:
    """What the fit may change: every window's panes, every box's origin and size [m]."""
    return {
        "panes": [w.panes for w in room.windows],
        "boxes": [[list(map(float, b.origin_m)), list(map(float, b.size_m))] for b in room.boxes],
    }


def _same_geometry(a: dict[str, list], panes: list, boxes: list) -> bool:
    return a["panes"] == list(panes) and np.allclose(
        np.asarray(a["boxes"], dtype=float), np.asarray(boxes, dtype=float), atol=1e-9
    )


def apply_room_fit(room: RoomModel, fit: dict | None) -> RoomModel:
    """The site file's room with a model file's ``room_fit`` applied (as given without one).

    The site file must hold the room the model was trained with, or the fitted one
    (its fitted values written in): a window or box changed since would be
    overridden by the fit without a word.

    Raises
    ------
    ValueError
        The fit was made for a room with other windows or boxes, or the site file's
        windows' panes or boxes changed since training.
    """
    if not fit or not fit.get("changes"):
        return room
    panes, boxes = fit["panes"], fit["boxes"]
    if len(panes) != len(room.windows) or len(boxes) != len(room.boxes):
        raise ValueError(
            f"the model was fitted to a room with {len(panes)} windows and {len(boxes)} boxes; "
            f"the site file has {len(room.windows)} and {len(room.boxes)}"
        )
    site = _geometry(room)
    trained = (fit.get("given_panes", site["panes"]), fit.get("given_boxes", site["boxes"]))
    if not (_same_geometry(site, *trained) or _same_geometry(site, panes, boxes)):
        raise ValueError(
            "the site file's window panes or boxes differ from those the model was trained "
            "with (and from the fitted ones): train the model again on this site file"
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
    supersample: int = 2,
) -> RoomFit:
    """Fit the sampling, the glazing's ``panes`` and the outside boxes' height and distance
    (module docstring).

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
    supersample : int
        Rays per pixel side of the given render (2: pixel means).
    """

    if len(np.unique(day)) < 2:  # nothing to hold out: the site file's model stands
        return RoomFit(room, (), {}, given=room)
    step = max(1, int(np.ceil(len(day) / MAX_FIT_HOURS)))
    hours = np.arange(0, len(day), step)  # every step-th hour: each day keeps some
    chosen = conditions.subset(hours)
    captured, use, days = captured_cdm2[hours], usable[hours], day[hours]

    def score(candidate: RoomModel, rays: int) -> NDArray[np.float64]:
        crude = CrudeRender.for_room(candidate, camera_m, width, supersample=rays)
        parts = crude.components(chosen)
        return held_out_log_mse(parts, captured, use, pixel_surfaces(crude), days)

    search = _Search(room, score, supersample)
    search.sampling()
    search.panes()
    if search.boxes() and search.panes():  # a wrong building can hide the glazing's
        search.boxes()  # fall-off, and the fall-off the building's height
    fitted = {"given": float(np.mean(search.given)), "fitted": float(np.mean(search.folds))}
    changes = _changes(room, search.room)
    if search.supersample != supersample:
        changes.insert(0, _SAMPLING_CHANGE)
    return RoomFit(search.room, tuple(changes), fitted, given=room, supersample=search.supersample)


_SAMPLING_CHANGE = (
    "pixels sampled at their centres, not averaged over their area (the captures' edges are sharp)"
)


class _Search:
    """Coordinate-wise search: a candidate replaces the room when it predicts better."""

    def __init__(self, room: RoomModel, score: Score, supersample: int) -> None:
        self.room, self.score, self.supersample = room, score, supersample
        self.given = self.folds = score(room, supersample)

    def _beats(self, folds: NDArray[np.float64], min_gain: float) -> bool:
        """Better by ``min_gain`` on the mean and on every fold of held-out days."""
        better = np.mean(folds) < np.mean(self.folds) * (1.0 - min_gain)
        return bool(better and np.all(folds < self.folds))

    def _try(self, candidates: list[RoomModel], min_gain: float = MIN_GAIN) -> bool:
        """Score the candidates; keep the best one if it beats the room (:meth:`_beats`)."""
        scored = [(self.score(r, self.supersample), r) for r in candidates]
        if not scored:
            return False
        folds, room = min(scored, key=lambda s: float(np.mean(s[0])))
        if not self._beats(folds, min_gain):
            return False
        self.room, self.folds = room, folds
        return True

    def sampling(self) -> bool:
        """Pixel centres instead of the given sampling, if they predict better."""
        if self.supersample == CENTRES:
            return False
        folds = self.score(self.room, CENTRES)
        if not self._beats(folds, MIN_GAIN):
            return False
        self.supersample, self.folds = CENTRES, folds
        return True

    def panes(self) -> bool:
        """Try every number of panes on all the windows at once."""
        given = {w.panes for w in self.room.windows}
        candidates = [
            dataclasses.replace(
                self.room, windows=tuple(dataclasses.replace(w, panes=p) for w in self.room.windows)
            )
            for p in range(MAX_PANES + 1)
            if self.room.windows and given != {p}
        ]
        return self._try(candidates)

    def boxes(self) -> bool:
        """Each outside box's height, then its distance from the room."""
        changed = False
        for k, axis, sign in outside_boxes(self.room):
            changed |= self._steps(lambda d, k=k: self._raised(k, d))
            changed |= self._steps(lambda d, k=k, a=axis, s=sign: self._moved(k, a, s, d))
        return changed

    def _raised(self, k: int, dz: float) -> RoomModel | None:
        box = self.room.boxes[k]
        if box.size_m[2] + dz < MIN_GAP_M:
            return None
        size = (*box.size_m[:2], box.size_m[2] + dz)
        return self._with_box(k, dataclasses.replace(box, size_m=size))

    def _moved(self, k: int, axis: int, sign: float, dd: float) -> RoomModel | None:
        box = self.room.boxes[k]
        if _gap_m(self.room, box, axis, sign) + dd < MIN_GAP_M:
            return None
        origin = list(box.origin_m)
        origin[axis] += sign * dd
        return self._with_box(k, dataclasses.replace(box, origin_m=tuple(origin)))

    def _steps(self, make: Callable[[float], RoomModel | None]) -> bool:
        """Try :data:`STEPS_M`, then half a metre either side of the step taken (kept if
        it predicts any better: the step itself has already beaten the room before it)."""
        before = self.room
        made = {d: m for d in STEPS_M if (m := make(d)) is not None}
        if not self._try(list(made.values())):
            return False
        taken = next(d for d, m in made.items() if m is self.room)
        stepped, self.room = self.room, before  # the finer steps, from the room before
        finer = [m for d in (taken - 0.5, taken + 0.5) if (m := make(d)) is not None]
        self.room = stepped
        self._try(finer, min_gain=0.0)
        return True

    def _with_box(self, k: int, box: Box) -> RoomModel:
        boxes = tuple(box if i == k else b for i, b in enumerate(self.room.boxes))
        return dataclasses.replace(self.room, boxes=boxes)


def _gap_m(room: RoomModel, box: Box, axis: int, sign: float) -> float:
    """Distance from the room's wall to an outside box along ``axis`` [m]."""
    return float(box.lo_m[axis] - room.size_m[axis] if sign > 0 else -box.hi_m[axis])


def _changes(given: RoomModel, fitted: RoomModel) -> list[str]:
    """What the fit changed, in words, against the site file's room."""
    lines = []
    was = [w.panes for w in given.windows]
    now = [w.panes for w in fitted.windows]
    if was != now:
        lines.append(
            f"glazing panes {'/'.join(map(str, was))} given, {'/'.join(map(str, now))} "
            "fitted (the fall-off at grazing incidence)"
        )
    for k, axis, sign in outside_boxes(given):
        old, new = given.boxes[k], fitted.boxes[k]
        name = _name(old, k)
        if old.hi_m[2] != new.hi_m[2]:
            lines.append(f"{name}: top {old.hi_m[2]:.1f} m given, {new.hi_m[2]:.1f} m fitted")
        gap_old, gap_new = _gap_m(given, old, axis, sign), _gap_m(fitted, new, axis, sign)
        if gap_old != gap_new:
            lines.append(f"{name}: {gap_old:.1f} m from the room given, {gap_new:.1f} m fitted")
    return lines


def _name(box: Box, k: int) -> str:
    return box.name or f"boxes[{k}]"
