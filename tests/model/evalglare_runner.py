"""Run the evalglare binary shipped by pyradiance on fisheye images (tests, benchmarks)."""

from __future__ import annotations

import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from ndfield.io import ImageMeta, read_hdr, write_hdr
from ndfield.units import radiance_from_luminance
from tests.conftest import radiance_env, radiance_tool

#: evalglare's grey weights (Radiance's CIE_rf, CIE_gf, CIE_bf).
EVALGLARE_WEIGHTS = (0.265074126, 0.670114631, 0.064811243)

_DETAIL_KEYS = (
    "dgp,av_lum,E_v,lum_backg,E_v_dir,dgi,ugr,vcp,cgi,lum_sources,omega_sources,Lveil,"
    "Lveil_cie,dgr,ugp,ugr_exp,dgi_mod,av_lum_pos,av_lum_pos2,med_lum,med_lum_pos,"
    "med_lum_pos2,ugp2"
)


def write_fisheye(path: Path, lum_cdm2: np.ndarray, view: str = "-vta -vh 180 -vv 180") -> Path:
    """Write a grey luminance image [cd/m²] as a Radiance picture with a VIEW line."""
    meta = ImageMeta(primaries="radiance", view=view)
    return write_hdr(path, radiance_from_luminance(lum_cdm2), meta)


def read_luminance(path: Path) -> np.ndarray:
    """Luminance [cd/m²] of a picture as evalglare reads it (its own weights)."""
    rgb, _ = read_hdr(path)
    return 179.0 * (rgb.astype(np.float64) @ np.asarray(EVALGLARE_WEIGHTS))


def parse_evalglare(text: str) -> dict:
    """Parse ``evalglare -d`` output: the summary values and the source table."""
    lines = text.strip().splitlines()
    out: dict = {"sources": []}
    for k, line in enumerate(lines):
        if "No pixels x-pos" in line:
            count = int(line.split()[0])
            for row in lines[k + 1 : k + 1 + count]:
                v = row.split()
                out["sources"].append(
                    {
                        "npix": float(v[1]),
                        "x": float(v[2]),
                        "y": float(v[3]),
                        "lum": float(v[4]),
                        "omega": float(v[5]),
                        "posindex": float(v[6]),
                    }
                )
        if line.startswith(_DETAIL_KEYS.split(",")[0] + ",av_lum"):
            keys = line.split(":")[0].split(",")
            values = [float(x) for x in line.split(":")[1].split()]
            out.update(dict(zip(keys, values, strict=True)))
    if "dgp" not in out:
        raise RuntimeError(f"no dgp line in evalglare output:\n{text}")
    return out


def run_evalglare(path: Path, *args: str) -> dict:
    """``evalglare -d [args] path`` parsed."""
    done = subprocess.run(
        [radiance_tool("evalglare"), "-d", *args, str(path)],
        capture_output=True,
        text=True,
        env=radiance_env(),
        check=True,
    )
    return parse_evalglare(done.stdout)


def run_many(paths: list[Path], *args: str, workers: int = 2) -> list[dict]:
    """evalglare on several images, ``workers`` processes at a time."""
    with ThreadPoolExecutor(workers) as pool:
        return list(pool.map(lambda p: run_evalglare(p, *args), paths))
