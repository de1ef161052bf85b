"""DGP speed and accuracy: ndfield's batched DGP against evalglare, and a resolution trade.

Run ``python -m benchmarks.glare`` (200 views at 512 px, evalglare on 40 of them,
resolution trade on 24 scenes) or ``--quick`` (20 views, evalglare on 6, 8 scenes).

Views are synthetic angular fisheyes (:func:`ndfield.model.glare_synth.random_glare_scene`:
graded backgrounds, windows, lamps, suns, speckled surfaces).  evalglare (the
binary shipped by pyradiance) runs per image on the same machine, reading the
same RGBE files; ndfield reads the same pixels from memory, as the annual
pipeline hands them over.  A year is extrapolated as 4400 daylight hours × 10
views from the measured time per view.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.report import machine_line, markdown_table, update_section
from ndfield.model.glare import dgp_batch_wienold2006, dgp_class, fisheye_geometry_vta
from ndfield.model.glare_synth import random_glare_scene

YEAR_VIEWS = 4400 * 10


def _ours_seconds_per_view(stack: np.ndarray, repeats: int = 3, workers: int = 1) -> float:
    geo = fisheye_geometry_vta(stack.shape[1])
    _ = geo.position_index  # build the cached geometry outside the timing
    dgp_batch_wienold2006(stack[:2], geo)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        dgp_batch_wienold2006(stack, geo, chunk=8, workers=workers)
        times.append(time.perf_counter() - start)
    return float(np.median(times)) / stack.shape[0]


def speed_section(n_views: int, n_evalglare: int, size_px: int) -> tuple[str, dict]:
    from tests.model.evalglare_runner import read_luminance, run_evalglare, write_fisheye

    rng = np.random.default_rng(2026)
    scenes = [random_glare_scene(rng, size_px) for _ in range(n_views)]
    with tempfile.TemporaryDirectory() as tmp:
        paths = [write_fisheye(Path(tmp) / f"v{i}.hdr", s) for i, s in enumerate(scenes)]
        stack = np.stack([read_luminance(p).astype(np.float32) for p in paths])
        ev_times, ref = [], []
        for path in paths[:n_evalglare]:
            start = time.perf_counter()
            ref.append(run_evalglare(path))
            ev_times.append(time.perf_counter() - start)
    ours1 = _ours_seconds_per_view(stack)
    ours = _ours_seconds_per_view(stack, workers=2)
    batch = dgp_batch_wienold2006(stack[:n_evalglare])
    ref_dgp = np.array([r["dgp"] for r in ref])
    delta = np.abs(batch.dgp - ref_dgp)
    same_class = np.mean(dgp_class(batch.dgp) == dgp_class(ref_dgp))
    ev_s = float(np.median(ev_times))
    stats = {
        "ours_s": ours,
        "evalglare_s": ev_s,
        "ratio": ev_s / ours,
        "ours1_s": ours1,
        "max_delta": float(delta.max()),
        "within": float(np.mean(delta <= 0.01)),
        "same_class": float(same_class),
    }
    rows = [
        [
            "evalglare 3.06, one process per image",
            f"{ev_s * 1e3:.0f}",
            "1×",
            f"{YEAR_VIEWS * ev_s / 60:.0f} min (1 core), "
            f"{YEAR_VIEWS * ev_s / 120:.0f} min (2 jobs)",
        ],
        [
            "ndfield `dgp_batch_wienold2006`, 1 thread",
            f"{ours1 * 1e3:.1f}",
            f"{ev_s / ours1:.0f}×",
            f"{YEAR_VIEWS * ours1:.0f} s",
        ],
        [
            "ndfield `dgp_batch_wienold2006`, `workers=2`",
            f"{ours * 1e3:.1f}",
            f"{ev_s / ours:.0f}×",
            f"{YEAR_VIEWS * ours:.0f} s",
        ],
    ]
    table = markdown_table(["method", "ms per view", "speed-up", "a year (44,000 views)"], rows)
    text = (
        f"{n_views} views of {size_px}×{size_px} px (evalglare timed on {n_evalglare}); "
        "medians of 3 batched runs.  A year is extrapolated from the time per view.\n\n"
        + table
        + f"\n\nAgreement on those {n_evalglare} views: max |ΔDGP| = {delta.max():.2e}, "
        f"{100 * stats['within']:.0f} % within 0.01, {100 * same_class:.0f} % in the same class."
    )
    return text, stats


def resolution_section(n_scenes: int, sizes: tuple[int, ...]) -> str:
    reference_size = max(sizes)
    results, times = {}, {}
    for size in sizes:
        rng = np.random.default_rng(7)
        stack = np.stack([random_glare_scene(rng, size, speckle=False) for _ in range(n_scenes)])
        times[size] = _ours_seconds_per_view(stack, repeats=1)
        results[size] = dgp_batch_wienold2006(stack).dgp
    rows = []
    for size in sizes:
        delta = np.abs(results[size] - results[reference_size])
        same = np.mean(dgp_class(results[size]) == dgp_class(results[reference_size]))
        rows.append(
            [
                size,
                f"{np.median(delta):.4f}",
                f"{delta.max():.4f}",
                f"{100 * same:.0f} %",
                f"{times[size] * 1e3:.1f}",
                f"{YEAR_VIEWS * times[size]:.0f} s",
            ]
        )
    header = ["px", "median |ΔDGP|", "max |ΔDGP|", "same class", "ms per view", "a year"]
    return (
        f"The same {n_scenes} scenes (windows, lamps, suns of 0.27°-1°) rendered at each "
        f"size, compared with {reference_size} px:\n\n" + markdown_table(header, rows)
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small sizes")
    args = parser.parse_args(argv)
    if args.quick:
        n_views, n_eval, n_scenes, sizes = 20, 6, 8, (128, 256, 512, 1000)
    else:
        n_views, n_eval, n_scenes, sizes = 200, 40, 24, (128, 256, 512, 1000)
    speed, stats = speed_section(n_views, n_eval, 512)
    trade = resolution_section(n_scenes, sizes)
    command = "python -m benchmarks.glare" + (" --quick" if args.quick else "")
    markdown = "\n\n".join(
        [
            "## Glare (DGP)",
            machine_line() + f"  Reproduce: `{command}`.",
            "### Speed against evalglare (512 px)",
            speed,
            "### Resolution trade",
            trade,
            "ndfield runs in one process (numpy, OpenCV); the per-pixel work is batched, only "
            "the grouping of glare-source pixels runs per view, so views with many sources "
            "(speckled surfaces) cost most.",
        ]
    )
    update_section("glare", markdown)
    print(markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
