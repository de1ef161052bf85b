"""ndfield: field HDR capture, calibration and annual daylight prediction.

Stages (one import namespace, one data direction)::

    card -> ndfield.capture -> ndfield.calibrate -> ndfield.model -> glare reports

Shared pieces live here: image I/O (:mod:`ndfield.io`), units and conventions
(:mod:`ndfield.units`), progress reporting (:mod:`ndfield.progress`) and the
command line (:mod:`ndfield.cli`).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("ndfield")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
