"""Radiance view strings (``VIEW=`` header lines, ``-vta -vh 180 -vv 180``), parsed once.

Every stage that reads or writes a view goes through here: ``ndfield ingest --view``
checks its argument with :func:`parse_view`, ``calibrate`` reads the lens of a
capture from its ``VIEW=`` line, ``ndfield dgp`` builds the fisheye geometry of a
picture from it.  Options and defaults are Radiance's own (``rpict``/``rvu``
manual page, ``image.c`` ``sscanview``):

=======  =====================================================  ============
option   meaning                                                default
=======  =====================================================  ============
-vtT     type: v perspective, l parallel, a angular fisheye,    v
         h hemispherical fisheye, s stereographic fisheye,
         c cylindrical panorama
-vp      view point x y z [m]                                   0 0 0
-vd      view direction x y z (not zero)                        0 1 0
-vu      view up x y z (not parallel to -vd)                    0 0 1
-vh/-vv  horizontal / vertical field of view [deg]              45 / 45
-vo/-va  fore / aft clipping distance [m]                       0 / 0
-vs/-vl  view shift / lift [fraction of the picture]            0 / 0
=======  =====================================================  ============

A header may put a program name before the options (``VIEW= rpict -vta ...``);
any other word, a missing or non-finite number, an unknown type or option, a
zero direction or a field of view the type cannot have is a
:class:`RadianceViewError` naming the word.

Public objects
--------------
* :class:`RadianceView` - a parsed view; :meth:`RadianceView.format` writes it back
* :func:`parse_view` - text to :class:`RadianceView`
* :func:`fisheye_view` - the view string of a fisheye lens (projection, field of view)
* :data:`FISHEYE_PROJECTIONS` - Radiance fisheye types and ndfield's projection names
* :class:`RadianceViewError`
"""

from __future__ import annotations

import dataclasses
import math
import shlex

__all__ = [
    "RadianceView",
    "RadianceViewError",
    "parse_view",
    "fisheye_view",
    "FISHEYE_PROJECTIONS",
]

#: Radiance fisheye view types and the lens projections of :mod:`ndfield.geometry`.
FISHEYE_PROJECTIONS = {"a": "equidistant", "h": "orthographic", "s": "stereographic"}
_TYPES = "vlahsc"
#: Largest field of view of each type [deg] (inclusive where ``True``).
_FOV_LIMITS = {
    "v": (180.0, False),
    "l": (math.inf, False),
    "a": (360.0, True),
    "h": (180.0, True),
    "s": (360.0, False),
    "c": (360.0, True),
}
_VECTORS = ("vp", "vd", "vu")
_SCALARS = ("vh", "vv", "vo", "va", "vs", "vl")


class RadianceViewError(ValueError):
    """A view string Radiance would not accept (the message names the word)."""


@dataclasses.dataclass(frozen=True)
class RadianceView:
    """One Radiance view.

    Attributes
    ----------
    type : str
        One of ``v l a h s c`` (see the module table).
    vp, vd, vu : tuple of float
        View point [m], direction and up vector (room or world coordinates).
    vh, vv : float
        Horizontal and vertical field of view [deg] (parallel views: size [m]).
    vo, va : float
        Fore and aft clipping distances [m].
    vs, vl : float
        View shift and lift [fraction of the picture].
    given : frozenset of str
        The options the text set (e.g. ``{"vt", "vh", "vv"}``); the others hold
        Radiance's defaults.
    """

    type: str = "v"
    vp: tuple[float, float, float] = (0.0, 0.0, 0.0)
    vd: tuple[float, float, float] = (0.0, 1.0, 0.0)
    vu: tuple[float, float, float] = (0.0, 0.0, 1.0)
    vh: float = 45.0
    vv: float = 45.0
    vo: float = 0.0
    va: float = 0.0
    vs: float = 0.0
    vl: float = 0.0
    given: frozenset[str] = frozenset()

    @property
    def projection(self) -> str | None:
        """The fisheye lens projection (``"equidistant"`` ...), or None for other types."""
        return FISHEYE_PROJECTIONS.get(self.type)

    def format(self) -> str:
        """The view as Radiance options, the given ones only, in Radiance's order.

        >>> parse_view("-vh 180 -vta -vv 180").format()
        '-vta -vh 180 -vv 180'
        """
        words = [f"-vt{self.type}"]
        for name in _VECTORS:
            if name in self.given:
                words.append(f"-{name} " + " ".join(f"{v:g}" for v in getattr(self, name)))
        for name in _SCALARS:
            if name in self.given:
                words.append(f"-{name} {getattr(self, name):g}")
        return " ".join(words)


def parse_view(text: str) -> RadianceView:
    """Parse Radiance view options, e.g. ``"-vta -vh 180 -vv 180"``.

    Parameters
    ----------
    text : str
        The options (a ``VIEW=`` header value or a command-line argument).

    Returns
    -------
    RadianceView

    Raises
    ------
    RadianceViewError
        For text Radiance would not accept; the message names the offending word.

    >>> parse_view("-vth -vh 180 -vv 180").projection
    'orthographic'
    """
    try:
        words = shlex.split(text)
    except ValueError as error:
        raise RadianceViewError(f"view {text!r}: {error}") from None
    while words and not words[0].startswith("-"):
        words = words[1:]  # a program name, e.g. "rpict -vta ..."
    if not words:
        raise RadianceViewError(f"view {text!r}: no view options (expected e.g. '-vta -vh 180')")
    values: dict[str, object] = {}
    i = 0
    while i < len(words):
        word = words[i]
        name = word[1:]
        if word.startswith("-vt") and len(word) == 4 and word[3] in _TYPES:
            values["type"], step = word[3], 1
        elif name in _VECTORS:
            values[name], step = _numbers(text, words, i, 3), 4
        elif name in _SCALARS:
            values[name], step = _numbers(text, words, i, 1)[0], 2
        else:
            raise RadianceViewError(f"view {text!r}: {word!r} is not a Radiance view option")
        i += step
    given = frozenset("vt" if key == "type" else key for key in values)
    view = RadianceView(**values, given=given)  # type: ignore[arg-type]
    _check(text, view)
    return view


def fisheye_view(projection: str = "equidistant", fov_deg: float = 180.0) -> str | None:
    """Radiance view options of a fisheye picture, e.g. ``"-vta -vh 180 -vv 180"``.

    Returns None for projections Radiance has no view type for (equisolid).

    >>> fisheye_view("orthographic", 180)
    '-vth -vh 180 -vv 180'
    """
    letter = next((k for k, v in FISHEYE_PROJECTIONS.items() if v == projection), None)
    if letter is None:
        return None
    view = RadianceView(type=letter, vh=fov_deg, vv=fov_deg, given=frozenset({"vt", "vh", "vv"}))
    _check(view.format(), view)
    return view.format()


def _numbers(text: str, words: list[str], i: int, count: int) -> tuple[float, ...]:
    args = words[i + 1 : i + 1 + count]
    if len(args) < count:
        raise RadianceViewError(f"view {text!r}: {words[i]} needs {count} number(s)")
    try:
        numbers = tuple(float(a) for a in args)
    except ValueError:
        raise RadianceViewError(
            f"view {text!r}: {words[i]} {' '.join(args)}: not {count} number(s)"
        ) from None
    if not all(math.isfinite(n) for n in numbers):
        raise RadianceViewError(f"view {text!r}: {words[i]} must be finite")
    return numbers


def _check(text: str, view: RadianceView) -> None:
    if math.hypot(*view.vd) == 0:
        raise RadianceViewError(f"view {text!r}: -vd is the zero vector")
    cross = (
        view.vd[1] * view.vu[2] - view.vd[2] * view.vu[1],
        view.vd[2] * view.vu[0] - view.vd[0] * view.vu[2],
        view.vd[0] * view.vu[1] - view.vd[1] * view.vu[0],
    )
    if math.hypot(*cross) <= 1e-9 * math.hypot(*view.vd) * max(math.hypot(*view.vu), 1e-300):
        raise RadianceViewError(f"view {text!r}: -vu is zero or parallel to -vd")
    limit, inclusive = _FOV_LIMITS[view.type]
    for name in ("vh", "vv"):
        fov = getattr(view, name)
        if not (fov > 0 and (fov <= limit if inclusive else fov < limit)):
            bound = f"{'<=' if inclusive else '<'} {limit:g}"
            raise RadianceViewError(
                f"view {text!r}: -{name} {fov:g} must be > 0 and {bound} for -vt{view.type}"
            )
