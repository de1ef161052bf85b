"""Daylight coefficients fitted to the captures: the crude render's light paths, re-weighted.

The crude render of an hour is a sum over the paths the light takes
(:meth:`CrudeRender.components <ndfield.model.inputs.crude_render.CrudeRender.components>`)::

    L_crude = diffuse + sun_bounce + sun_direct + sun_disc              [cd/m²]

each linear in the hour's sky and sun.  A hand-written crude model gets the
*size* of each path wrong (glazing transmittance, reflectances, a missing
desk) far more than its *shape* in time, which is set by the sky, the sun and
the window's geometry.  So the month of captures fits gains on the paths, not a
new model of the room::

    L = g_diffuse(px) · diffuse + g_bounce(px) · sun_bounce + g_direct(face) · sun_direct
        + sun_disc

* ``g_diffuse`` and ``g_bounce`` are per pixel (the light that reaches a pixel
  by those paths is smooth over the room and over the year);
* ``g_direct`` is per surface the pixel shows (a face of the room or of a
  box): a sun patch moves with the season, so what the captures can say about
  it is the sunlit surface's brightness (its reflectance × the glazing), which
  holds wherever the patch falls in the months the captures never saw (a gain
  per pixel was tried: on the validation room south36 with a crude model
  written by eye, pixels whose March patches the captures never showed learned
  gains near 0, and the sun patches of the other months there went missing:
  DGP r² fell from 0.994 to 0.973);
* the sun disc stays physics;
* the sunlit outside seen through a window (a building's facade across the
  street, pixels that show no surface of the room) shares its pixel's
  diffuse gain: both come through the same glass from the same outside
  surface, so what the captures say about one holds for the other.  The
  room's sun-patch gains say nothing about it (on the validation room west55
  the facade's DGP fell from r² 0.993 with physics to 0.94 with the room's
  pooled gain), and a gain of its own trades against the diffuse gain of the
  same pixels (r² 0.96); kept at 1, a glazing guessed wrong stays wrong in
  those pixels' sunlit hours.

Every gain is non-negative and pulled toward the room's pooled gain of its
path by a ridge penalty of strength ``λ`` (in hours in which the path carries
all of a pixel's light), so a pixel or a surface the captures say little about
keeps the pooled value, and a path the captures never show keeps the crude
model's (gain 1).  The pooled gains are a fit of their own: one gain per path
over the whole room, weighted relative to their own prediction (weighted
relative to each pixel's, a pixel whose gain is ten times the room's would
weigh a hundred times more: on the validation room deep_east written by eye
the pooled diffuse gain came out 0.04, the pixels' own about 0.55).

A pixel's diffuse and sun-bounce gains are also pulled toward each other
(:data:`TIE_H` hours of evidence that they are equal; not where a pixel sees
out, which has no sun bounce).  Both paths reach a room surface through the
same glazing and are reflected by the same surfaces, so a hand-written
model's transmittance and reflectances are off by the same factor on both;
but in a month the sky's light and the sun's rise and fall together, and
alone the fit trades one against the other: with the exact crude models of
south36 and deep_east it put the bounce gain at 0.76–0.81 and the diffuse
one at 1.0, and the rest of the year came out 5.6e-3 and 5.9e-3 (log10 MSE)
instead of 4.7e-3 and 5.0e-3 with the pull.  Each surface's sun-patch gain
is fitted given its pixels' current diffuse and bounce gains.

``λ`` is chosen from the captures alone: the days are split into four folds,
every candidate is fitted on three and scored (log10 MSE) on the fourth, and
the best is refitted on all. The fit is least squares on the log10 error:
iteratively reweighted least squares from the crude model (gains 1), each
sample weighted relative to the current prediction (each step a convex problem
whose fixed point is the fit in log luminance) and by Huber weights (residuals
beyond 0.1 decade count linearly: a sun patch the crude model puts a few
centimetres off is an outlier, not a gain), each step in closed form per pixel:
seconds for a month at 128 × 64. Whole hours are weighted the same way on their
median residual (beyond 0.05 decade, about the 10 % to which an HDR capture is
calibrated, an hour counts linearly), so that a few captures whose overall
level is off (a grey card misread, a meter reading taken as a cloud passed) do
not shift every gain: on the validation room south36, whose training renders
carry such whole-render errors, this took the year's log10 MSE from 6.8e-3 to
4.6e-3 with the exact crude model and from 1.40e-2 to 1.21e-2 with the one
written by eye.

References
----------
Tregenza, P. R., & Waters, I. M. (1983). Daylight coefficients. *Lighting
Research and Technology*, 15(2), 65-71. https://doi.org/10.1177/096032718301500201
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from ndfield.model.inputs.crude_render import CrudeRender

__all__ = [
    "FITTED_PATHS",
    "RIDGE_STRENGTHS_H",
    "TIE_H",
    "PathGains",
    "fit_path_gains",
    "held_out_log_mse",
    "pixel_surfaces",
]

#: The paths whose gains are fitted (the sun disc is physics).
FITTED_PATHS = ("diffuse", "sun_bounce", "sun_direct")
#: Candidate ridge strengths [hours of full-path evidence].
RIDGE_STRENGTHS_H = (2.0, 10.0, 50.0)
_FOLDS = 4
_ITERATIONS = 6
#: Evidence [hours] that a surface pixel's diffuse and sun-bounce gains are equal (see the
#: module): a prior, not fitted (a month cannot tell the two paths apart).
TIE_H = 50.0
#: Residuals beyond this many decades count linearly, not squared (Huber).
_HUBER_DECADES = 0.1
#: An hour whose median residual lies further than this from the hours' median counts
#: linearly (Huber on the hour): about the 10 % of an HDR capture's calibration [decades].
_HOUR_HUBER_DECADES = 0.05


@dataclasses.dataclass(frozen=True)
class PathGains:
    """Fitted gains of the crude render's paths, each (H, W) float32 [-].

    Attributes
    ----------
    gains : dict
        ``"diffuse"``, ``"sun_bounce"``, ``"sun_direct"`` -> (H, W) gains.
    pooled : dict
        The room's pooled gain of each path (what the ridge pulls toward).
    ridge_h : float
        The ridge strength the captures chose [hours].
    fold_mse : dict
        log10 MSE on the held-out days for each candidate strength.
    """

    gains: dict[str, NDArray[np.float32]]
    pooled: dict[str, float]
    ridge_h: float
    fold_mse: dict[float, float]

    def apply(self, parts: dict[str, NDArray[np.float32]]) -> NDArray[np.float32]:
        """Corrected luminance (N, H, W) [cd/m²] from the crude render's paths (disc included)."""
        lum = sum(self.gains[key][None] * parts[key] for key in FITTED_PATHS)
        return np.maximum(lum + parts["sun_disc"], 0.0).astype(np.float32)


def pixel_surfaces(crude: CrudeRender) -> NDArray[np.int64]:
    """(H, W) the surface (face id) most of each pixel's rays hit; -1 where most see out."""
    rays = crude.rays
    face = np.where(rays.through, -1, rays.face) + 1
    counts = np.zeros((crude.height * crude.width, int(face.max()) + 1), dtype=np.int64)
    np.add.at(counts, (rays.pixel, face), 1)
    return (counts.argmax(axis=1) - 1).reshape(crude.height, crude.width)


def fit_path_gains(
    parts: dict[str, NDArray[np.float32]],
    captured_cdm2: NDArray[np.float32],
    usable: NDArray[np.bool_],
    pixel_face: NDArray[np.int64],
    day: NDArray[np.int64],
    *,
    floor_cdm2: float = 1.0,
    strengths_h: tuple[float, ...] = RIDGE_STRENGTHS_H,
) -> PathGains:
    """Fit the path gains to captures (see the module docstring).

    Parameters
    ----------
    parts : dict
        The crude render's components of the N captured hours, each (N, H, W) [cd/m²].
    captured_cdm2 : ndarray (N, H, W)
        Calibrated captures of those hours [cd/m²].
    usable : ndarray (N, H, W) bool
        Samples the fit may use (valid pixels, not the sun disc).
    pixel_face : ndarray (H, W) int
        The surface each pixel shows (any id; -1 for pixels that show no surface).
    day : ndarray (N,) int
        Day of each hour (the folds keep days whole).
    floor_cdm2 : float
        Luminances are floored here for the relative weights [cd/m²].
    strengths_h : tuple of float
        Candidate ridge strengths [hours].

    Raises
    ------
    ValueError
        For mismatched shapes or no usable sample.
    """
    captured = np.asarray(captured_cdm2, dtype=np.float64)
    shape = captured.shape
    for key in (*FITTED_PATHS, "sun_disc"):
        if parts[key].shape != shape:
            raise ValueError(f"component {key!r} has shape {parts[key].shape}, expected {shape}")
    if usable.shape != shape or not usable.any():
        raise ValueError("no usable (hour, pixel) sample to fit the path gains to")
    days = np.unique(day)
    scores = {
        strength: _held_out(parts, captured, usable, pixel_face, day, floor_cdm2, strength)
        for strength in (strengths_h if len(days) >= 2 else ())  # one day: nothing to hold out
    }
    middle = sorted(strengths_h)[len(strengths_h) // 2]
    best = min(scores, key=scores.get) if scores else middle
    everything = np.ones(shape[0], dtype=bool)
    gains, pooled = _fit(parts, captured, usable, pixel_face, everything, floor_cdm2, best)
    return PathGains(gains, pooled, best, scores)


def held_out_log_mse(
    parts: dict[str, NDArray[np.float32]],
    captured_cdm2: NDArray[np.float32],
    usable: NDArray[np.bool_],
    pixel_face: NDArray[np.int64],
    day: NDArray[np.int64],
    *,
    floor_cdm2: float = 1.0,
    strength_h: float = sorted(RIDGE_STRENGTHS_H)[len(RIDGE_STRENGTHS_H) // 2],
) -> NDArray[np.float64]:
    """log10 MSE of the path gains on each fold of held-out days (four, days kept whole).

    How well a crude render's light paths, re-weighted by gains fitted on the other
    days, predict the captures of days the fit never saw: the measure by which
    :mod:`.room_fit` compares crude models.  Parameters as :func:`fit_path_gains`;
    with one day only, the in-sample error (one value).
    """
    captured = np.asarray(captured_cdm2, dtype=np.float64)
    if len(np.unique(day)) < 2:
        everything = np.ones(len(day), dtype=bool)
        gains, _ = _fit(parts, captured, usable, pixel_face, everything, floor_cdm2, strength_h)
        return np.array([_log_mse(gains, parts, captured, usable, everything, floor_cdm2)])
    return _fold_errors(parts, captured, usable, pixel_face, day, floor_cdm2, strength_h)


def _held_out(parts, captured, usable, pixel_face, day, floor, strength) -> float:
    """Mean over the folds of the log10 MSE on each fold's days, fitted on the others."""
    errors = _fold_errors(parts, captured, usable, pixel_face, day, floor, strength)
    return float(np.nanmean(errors))


def _fold_errors(parts, captured, usable, pixel_face, day, floor, strength) -> NDArray[np.float64]:
    """log10 MSE on each fold's days, fitted on the other folds."""
    days = np.unique(day)
    fold = np.searchsorted(days, day) % _FOLDS
    errors = []
    for k in range(min(_FOLDS, len(days))):
        train, test = fold != k, fold == k
        gains, _ = _fit(parts, captured, usable, pixel_face, train, floor, strength)
        errors.append(_log_mse(gains, parts, captured, usable, test, floor))
    return np.asarray(errors, dtype=np.float64)


def _fit(parts, captured, usable, pixel_face, hours, floor, strength):
    """Gains fitted on the chosen hours with one ridge strength (robust IRLS, see the module)."""
    sel = {key: parts[key][hours].astype(np.float32) for key in (*FITTED_PATHS, "sun_disc")}
    use = usable[hours]
    lum = np.maximum(captured[hours], floor).astype(np.float32)
    gains = {key: np.ones(pixel_face.shape, dtype=np.float32) for key in FITTED_PATHS}
    pooled = dict.fromkeys(FITTED_PATHS, 1.0)
    outside = pixel_face < 0
    tie = np.where(outside, 0.0, TIE_H)  # what is seen out has no sun bounce to tie to
    for _ in range(_ITERATIONS):
        # the pooled gains are a fit of their own (one gain per path over the room), weighted
        # relative to their own prediction: a pixel whose gain is far from the room's would
        # otherwise weigh by the square of that ratio
        pooled_gains = {k: np.full(pixel_face.shape, pooled[k], np.float32) for k in pooled}
        design = _design(sel, lum, use, outside, _render(pooled_gains, sel), floor)
        pooled = _pooled_gains(*design, tie_h=TIE_H * float((~outside).sum()))
        x, y = _design(sel, lum, use, outside, _render(gains, sel), floor)
        direct = _face_gains(x, y, gains, pooled, pixel_face, strength)
        rest = y - direct[None] * x["sun_direct"]
        diffuse, bounce = _pixel_gains(x["diffuse"], x["sun_bounce"], rest, pooled, strength, tie)
        direct = np.where(outside, diffuse, direct)
        gains = {"diffuse": diffuse, "sun_bounce": bounce, "sun_direct": direct}
        gains = {k: v.astype(np.float32) for k, v in gains.items()}
    return gains, pooled


def _design(sel, lum, use, outside, pred, floor) -> tuple[dict[str, NDArray], NDArray]:
    """Weighted least-squares design (x per path, y) of one IRLS step about ``pred``.

    Relative to the current prediction, so that each step is a convex least-squares
    problem whose fixed point is the least-squares fit in log luminance; Huber
    weights: a sun patch the crude model puts a few cm off is an outlier, not a gain.
    """
    pred = np.maximum(pred, floor)
    signed = np.log10(lum / pred)
    huber = np.minimum(1.0, _HUBER_DECADES / np.maximum(np.abs(signed), 1e-12))
    huber = huber * _hour_weights(signed, use)[:, None, None]
    weight = (np.sqrt(np.where(use, huber, 0.0)) / pred).astype(np.float32)
    x = {k: sel[k] * weight for k in FITTED_PATHS}
    # the sunlit outside seen through a window shares its pixel's diffuse gain: both
    # come through the same glass from the same outside surface
    x["diffuse"] = x["diffuse"] + x["sun_direct"] * outside
    x["sun_direct"] = x["sun_direct"] * ~outside
    return x, (lum - sel["sun_disc"]) * weight


def _hour_weights(signed: NDArray, use: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Huber weight of each hour on its median log residual, about the hours' median."""
    masked = np.where(use, signed, np.nan).reshape(len(signed), -1)
    seen = np.isfinite(masked).any(axis=1)
    per_hour = np.zeros(len(signed))
    per_hour[seen] = np.nanmedian(masked[seen], axis=1)
    spread = np.abs(per_hour - np.median(per_hour[seen])) if seen.any() else per_hour
    return np.minimum(1.0, _HOUR_HUBER_DECADES / np.maximum(spread, 1e-12))


def _render(gains: dict[str, NDArray], parts: dict[str, NDArray]) -> NDArray[np.float32]:
    return sum(gains[k][None] * parts[k] for k in FITTED_PATHS) + parts["sun_disc"]


def _pooled_gains(x: dict, y: NDArray, tie_h: float) -> dict[str, float]:
    """One non-negative gain per path over the whole room, ridged toward 1 (the crude model).

    Non-negative least squares on the 3 × 3 normal equations (through their
    Cholesky factor, the same minimum as on the full design, without forming it).
    """
    from scipy.optimize import nnls

    prior = 1.0  # hours of evidence behind the crude model's gain 1
    cols = [x[key] for key in FITTED_PATHS]
    gram = np.array([[float(np.vdot(a, b)) for b in cols] for a in cols]) + prior * np.eye(3)
    gram[:2, :2] += tie_h * np.array([[1.0, -1.0], [-1.0, 1.0]])  # the pixels' ties, summed
    rhs = np.array([float(np.vdot(a, y)) for a in cols]) + prior
    upper = np.linalg.cholesky(gram).T
    g, _ = nnls(upper, np.linalg.solve(upper.T, rhs))
    return dict(zip(FITTED_PATHS, (float(v) for v in g), strict=True))


def _face_gains(x, y, gains, pooled, pixel_face, strength) -> NDArray[np.float64]:
    """Per-surface gain of the sharp sun, expanded to (H, W), given the pixels' current
    diffuse and bounce gains."""
    rest = y - gains["diffuse"][None] * x["diffuse"] - gains["sun_bounce"][None] * x["sun_bounce"]
    xs = x["sun_direct"]
    sxx = (xs * xs).sum(axis=0)
    sxy = (xs * rest).sum(axis=0)
    out = np.full(pixel_face.shape, pooled["sun_direct"])
    for face in np.unique(pixel_face[pixel_face >= 0]):
        on = pixel_face == face
        g = (sxy[on].sum() + strength * pooled["sun_direct"]) / (sxx[on].sum() + strength)
        out[on] = max(g, 0.0)
    return out


def _pixel_gains(xd, xb, rest, pooled, strength, tie) -> tuple[NDArray, NDArray]:
    """Per-pixel (diffuse, bounce) gains: a 2 × 2 ridge system per pixel, clipped at 0."""
    a11 = (xd * xd).sum(axis=0) + strength + tie
    a22 = (xb * xb).sum(axis=0) + strength + tie
    a12 = (xd * xb).sum(axis=0) - tie
    b1 = (xd * rest).sum(axis=0) + strength * pooled["diffuse"]
    b2 = (xb * rest).sum(axis=0) + strength * pooled["sun_bounce"]
    det = a11 * a22 - a12 * a12
    gd = (a22 * b1 - a12 * b2) / det
    gb = (a11 * b2 - a12 * b1) / det
    # a negative gain: that path off, the other refitted alone
    gd_alone, gb_alone = np.maximum(b1 / a11, 0.0), np.maximum(b2 / a22, 0.0)
    neg_d, neg_b = gd < 0, gb < 0
    diffuse = np.where(neg_b, gd_alone, np.where(neg_d, 0.0, gd))
    bounce = np.where(neg_b, 0.0, np.where(neg_d, gb_alone, gb))
    return diffuse, bounce


def _log_mse(gains, parts, captured, usable, hours, floor) -> float:
    pred = sum(gains[key][None] * parts[key][hours] for key in FITTED_PATHS)
    pred = pred + parts["sun_disc"][hours]
    use = usable[hours]
    if not use.any():
        return float("nan")
    err = np.log10(np.maximum(pred, floor)) - np.log10(np.maximum(captured[hours], floor))
    return float(np.mean(err[use] ** 2))
