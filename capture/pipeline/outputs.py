"""Write a merged capture: its Radiance header, the RGBE, OpenEXR and overflow files.

* :func:`capture_meta` - the header of a capture (``VIEW=``, ``CAPDATE=`` and the
  ``NDFIELD_*`` lines: camera, lens, frames, exposures, response, scale, consistency).
* :func:`write_capture` - ``<stem>.hdr`` (RGBE), ``<stem>.exr`` (float32 RGB and an
  ``overflow`` plane, :data:`EXR_COMPRESSION`) and ``<stem>.overflow.png``, each
  written atomically, with the SHA-256 of each (the .hdr and .png hashed from the
  bytes as they are written, the .exr read back in the thread that wrote it).
* :func:`nominal_scale` - the nominal factor from merged relative radiance to
  W sr⁻¹ m⁻² (see :mod:`ndfield.capture.ingest`, "Absolute scale").

Public objects
--------------
capture_meta, write_capture, nominal_scale, camera_name, card_relative, ascii_text, DEFAULT_VIEW,
METER_K_CDM2, MID_GREY_CODE, RAW_MID_GREY, EXR_COMPRESSION
"""

from __future__ import annotations

import hashlib
import math
import os
from concurrent.futures import ThreadPoolExecutor
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ndfield.capture.brackets import Bracket
from ndfield.capture.exif import ShotInfo
from ndfield.capture.frame_checks import Consistency
from ndfield.provenance import sha256_file
from ndfield.units import LUMINOUS_EFFICACY_LM_PER_W

__all__ = [
    "capture_meta",
    "write_capture",
    "nominal_scale",
    "camera_name",
    "card_relative",
    "ascii_text",
    "DEFAULT_VIEW",
    "METER_K_CDM2",
    "MID_GREY_CODE",
    "RAW_MID_GREY",
    "EXR_COMPRESSION",
]

#: Radiance view of an equidistant 180° fisheye capture.
DEFAULT_VIEW = "-vta -vh 180 -vv 180"
#: Reflected-light meter calibration constant K [cd/m²].
METER_K_CDM2 = 12.5
#: 8-bit code value of a surface metered as mid-grey.
MID_GREY_CODE = 118
#: Raw value (fraction of saturation) of a surface metered as mid-grey:
#: 0.65·K/78 (ISO 12232 saturation-based speed, q = 0.65).
RAW_MID_GREY = 0.65 * METER_K_CDM2 / 78.0
#: OpenEXR compression of the captures: lossless RLE.  On a merged capture ZIP is
#: 14 % smaller but costs about 4x the CPU time (0.19 s against 0.05 s per
#: megapixel, a quarter of LibRaw's decode of a 7-frame bracket); PIZ is slower
#: still at ZIP's size (see ``ndfield.io.exr``).  Set "zip" for smaller archives.
EXR_COMPRESSION = "rle"


def nominal_scale(response: Any | None, linear: bool) -> float:
    """Factor from merged relative radiance to nominal radiance [W sr⁻¹ m⁻² per unit].

    Parameters
    ----------
    response : CameraResponse or None
        The response used for 8-bit frames (``None`` for raw).
    linear : bool
        True for raw (linear) frames.

    Returns
    -------
    float
        ``K / (100 · v_mid · 179)`` where ``v_mid`` is the relative value of a
        mid-grey pixel: ``exp(g_G(118))`` for 8-bit data, 0.104 for raw.
    """
    if linear or response is None:
        v_mid = RAW_MID_GREY
    else:
        v_mid = float(np.exp(np.asarray(response.log_inverse)[1, MID_GREY_CODE]))
    if not (v_mid > 0 and math.isfinite(v_mid)):
        raise ValueError(f"bad mid-grey value {v_mid}")
    return METER_K_CDM2 / (100.0 * v_mid * LUMINOUS_EFFICACY_LM_PER_W)


def ascii_text(text: str) -> str:
    return text.encode("ascii", "replace").decode("ascii").replace("\n", " ").replace("\t", " ")


def card_relative(path: str | os.PathLike[str], card: Path) -> str:
    """``path`` relative to the card folder (POSIX), or as given if outside it."""
    p = Path(path)
    try:
        return p.resolve().relative_to(card).as_posix()
    except ValueError:
        return str(p)


def capture_meta(
    bracket: Bracket,
    shots: list[ShotInfo],
    card: Path,
    local: datetime,
    view: str,
    scale: float,
    response_source: str,
    linear: bool,
    color: str,
    quality: Consistency,
) -> Any:
    from ndfield.io import ImageMeta

    first = shots[0]
    camera = camera_name(first)
    extra = {
        "NDFIELD_BRACKET": bracket.bracket_id,
        "NDFIELD_CAMERA": ascii_text(camera),
        "NDFIELD_LENS": ascii_text(first.lens_model or "unknown"),
        "NDFIELD_SOURCES": ascii_text(",".join(card_relative(s.path, card) for s in shots)),
        "NDFIELD_EXPOSURES": ",".join(f"{s.exposure_s:.10g}" for s in shots),
        "NDFIELD_FNUMBER": f"{bracket.f_number:g}",
        "NDFIELD_ISO": f"{bracket.iso:g}",
        "NDFIELD_CAMERA_TIME": bracket.start_time.isoformat(),
        "NDFIELD_RESPONSE": ascii_text(response_source.split(" ", 1)[-1].split(" (")[0]),
        "NDFIELD_SCALE": f"nominal K=12.5 factor {scale:.6g}",
        "NDFIELD_INPUT": "raw-linear" if linear else "8bit",
        "NDFIELD_CONSISTENCY": (
            f"median={quality.median:.4f} p95={quality.p95:.4f} pixels={quality.pixels}"
        ),
    }
    # 8-bit frames: the camera's output space, taken as sRGB; raw: decoded to linear sRGB
    return ImageMeta(primaries="srgb", view=view, capdate=local, extra=extra)


def write_capture(
    project: Path,
    stem: str,
    radiance: NDArray[np.float32],
    overflow: NDArray[np.bool_],
    meta: Any,
) -> list[tuple[Path, str, str]]:
    import cv2

    from ndfield.io import write_bytes_atomic, write_exr, write_hdr

    captures = project / "captures"
    captures.mkdir(parents=True, exist_ok=True)

    def exr_hashed() -> tuple[Path, str]:
        path = write_exr(
            captures / f"{stem}.exr",
            radiance,
            meta,
            planes={"overflow": overflow.astype(np.float32)},
            compression=EXR_COMPRESSION,
        )
        return path, sha256_file(path)  # OpenEXR writes to a path: hashed from the file

    # OpenEXR compresses in C++ without the GIL: write it while the RGBE encoder runs
    with ThreadPoolExecutor(max_workers=1) as pool:
        exr_job = pool.submit(exr_hashed)
        hdr_digest = hashlib.sha256()
        hdr = write_hdr(captures / f"{stem}.hdr", radiance, meta, digest=hdr_digest)
        exr, exr_sha = exr_job.result()
    ok, png = cv2.imencode(".png", overflow.view(np.uint8) * np.uint8(255))
    if not ok:
        raise RuntimeError("cannot encode the overflow mask as PNG")
    mask_path = captures / f"{stem}.overflow.png"
    png_bytes = png.tobytes()
    write_bytes_atomic(mask_path, png_bytes)
    # the .hdr and .png are hashed from the bytes written, not read back
    return [
        (hdr, "hdr", hdr_digest.hexdigest()),
        (exr, "exr", exr_sha),
        (mask_path, "overflow_png", hashlib.sha256(png_bytes).hexdigest()),
    ]


def camera_name(shot: ShotInfo) -> str:
    """Make, model and serial of a frame's camera, for messages."""
    camera = " ".join(p for p in (shot.make, shot.model) if p) or "unknown"
    if shot.body_serial:
        camera += f" #{shot.body_serial}"
    return camera
