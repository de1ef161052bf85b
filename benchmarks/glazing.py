"""Glazing transmittance at every angle: ndfield's Fresnel panes against Radiance's ``glass``.

    python -m benchmarks.glazing

A pane (or two, 12 mm apart) of Radiance ``glass`` of normal transmittance 0.7 in
front of a uniform glow hemisphere; ``rtrace -ab 0`` looks through it at each
angle of incidence, and :func:`ndfield.model.inputs.glazing.glazing_transmittance`
gives ours.  The constant transmittance of a crude model without ``panes`` is the
first column.
"""

from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.report import machine_line, markdown_table, update_section
from ndfield.model.inputs.glazing import (
    glazing_transmittance,
    pane_transmittance,
    radiance_glass_transmissivity,
)

TAU_NORMAL = 0.7
ANGLES_DEG = (0.0, 30.0, 50.0, 60.0, 70.0, 75.0, 80.0, 85.0)
PANE_GAP_M = 0.012


def radiance_transmittance(panes: int, angles_deg=ANGLES_DEG) -> np.ndarray:
    """What rtrace -ab 0 sees through ``panes`` panes of glass at each angle [-]."""
    from tests.conftest import radiance_env, radiance_tool

    t0 = radiance_glass_transmissivity(pane_transmittance(TAU_NORMAL, panes))
    scene = [
        "void glow bright 0 0 4 1 1 1 0",
        "bright source behind 0 0 4 1 0 0 180",
        f"void glass pane 0 0 3 {t0:.6f} {t0:.6f} {t0:.6f}",
    ] + [
        f"pane polygon pane{k} 0 0 12 {x} -50 -50 {x} 50 -50 {x} 50 50 {x} -50 50"
        for k, x in enumerate(PANE_GAP_M * np.arange(panes))
    ]
    env = radiance_env()
    with tempfile.TemporaryDirectory() as folder:
        Path(folder, "scene.rad").write_text("\n".join(scene) + "\n")
        octree = subprocess.run(
            [radiance_tool("oconv"), "scene.rad"], cwd=folder, env=env, capture_output=True,
            check=True,
        ).stdout  # fmt: skip
        Path(folder, "scene.oct").write_bytes(octree)
        rays = "".join(
            f"-1 0 0 {np.cos(a):.9f} {np.sin(a):.9f} 0\n" for a in np.radians(angles_deg)
        )
        out = subprocess.run(
            [radiance_tool("rtrace"), "-h", "-ab", "0", "-ov", "scene.oct"], cwd=folder,
            env=env, input=rays.encode(), capture_output=True, check=True,
        ).stdout.decode()  # fmt: skip
    return np.array([float(line.split()[0]) for line in out.strip().splitlines()])


def main() -> int:
    cos = np.cos(np.radians(ANGLES_DEG))
    rows = []
    for panes in (1, 2):
        ours = glazing_transmittance(TAU_NORMAL, cos, panes)
        theirs = radiance_transmittance(panes)
        rows.append([f"{panes} pane{'s' if panes > 1 else ''}, ndfield", *ours])
        rows.append([f"{panes} pane{'s' if panes > 1 else ''}, Radiance glass", *theirs])
    header = ["transmittance at", *(f"{a:g}°" for a in ANGLES_DEG)]
    body = [["constant (panes = 0)", *([f"{TAU_NORMAL:.3f}"] * len(ANGLES_DEG))]]
    body += [[r[0], *(f"{v:.3f}" for v in r[1:])] for r in rows]
    table = markdown_table(header, body)
    print(table)
    update_section(
        "glazing",
        "## Glazing at every angle (benchmarks/glazing.py)\n\n"
        f"Reproduce: `python -m benchmarks.glazing`.  {machine_line()}  Normal transmittance "
        f"{TAU_NORMAL}; Radiance: `glass` panes ({PANE_GAP_M * 1000:g} mm apart) before a "
        "uniform glow hemisphere, `rtrace -ab 0`.  A crude model says `panes = 1` (or 2, 3) "
        "for its windows to get the angular fall-off; without it the transmittance is the "
        "same at every angle, which overestimates the light of a low or grazing sun.  One "
        "pane agrees with Radiance within 0.5 %; for two, ndfield follows each polarisation "
        "through the stack, Radiance's `glass` returns unpolarised light from each pane "
        "(up to 7 % apart at 65-85°).\n\n" + table,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
