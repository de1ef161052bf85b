"""DGP speed and accuracy: ndfield's batched DGP against evalglare, and a resolution trade.

Run ``python -m benchmarks.glare`` (200 views at 512 px, evalglare on 40 of them,
resolution trade on 24 scenes, the annual path on 100 hours with evalglare on 10
views per size) or ``--quick`` (20 views, evalglare on 6, 8 scenes, 20 hours
with evalglare on 4 views per size).

Views are synthetic angular fisheyes (:func:`ndfield.model.glare_synth.random_glare_scene`:
graded backgrounds, windows, lamps, suns, speckled surfaces).  evalglare (the
binary shipped by pyradiance) runs per image on the same machine, reading the
same RGBE files; ndfield reads the same pixels from memory, as the annual
pipeline hands them over.  A year is extrapolated as 4400 daylight hours × 10
views from the measured time per view.

The annual path is what ``ndfield glare`` runs: :func:`ndfield.model.glare.dgp_panoramas`
on luminance panoramas (here rendered hours of the embedded demo office by
:class:`ndfield.model.synthetic_site.RoomRenderer`, spread over its weather
year), 10 horizontal views per hour cut by the cached sparse projector
(:mod:`ndfield.model.view_projector`), 16 hours per call as
:func:`ndfield.model.annual_glare.glare_for_store` does.  Its time per hour
(projection and DGP) is set beside evalglare run on the same views written as
RGBE files, per image, at the same fisheye size.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from benchmarks.report import machine_line, markdown_table, update_section
from ndfield.model.glare import (
    _default_projector,
    default_view_yaws_deg,
    dgp_batch_wienold2006,
    dgp_class,
    dgp_panoramas,
    fisheye_geometry_vta,
)
from ndfield.model.glare_synth import random_glare_scene

YEAR_HOURS = 4400
YEAR_VIEWS = YEAR_HOURS * 10
ANNUAL_CHUNK_HOURS = 16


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


def demo_office_panoramas(n_hours: int, width: int) -> tuple[np.ndarray, list[str]]:
    """``n_hours`` daylight hours of the demo office spread over its year, (T, W/2, W) [cd/m²]."""
    from datetime import date

    from ndfield.model.hours import site_daylight_hours
    from ndfield.model.site import read_site
    from ndfield.model.synthetic_site import RoomRenderer
    from tests.conftest import DEMO_SITE

    site = read_site(DEMO_SITE)
    hours = site_daylight_hours(
        site, site.weather(year=2026), start=date(2026, 1, 1), end=date(2026, 12, 31)
    )
    index = np.unique(np.linspace(0, len(hours) - 1, n_hours).round().astype(np.int64))
    renderer = RoomRenderer(site.room(), site.camera_position_m, width=width, supersample=2)
    lum = renderer.render(hours.sky.select(index)).lum_cdm2
    labels = [f"{hours.conditions.times[i]:%Y-%m-%d %H:%M}" for i in index]
    return lum, labels


def _annual_run(lum: np.ndarray, size_px: int) -> np.ndarray:
    """DGP (T, 10) of every hour, ``ANNUAL_CHUNK_HOURS`` hours per ``dgp_panoramas`` call."""
    out = []
    for start in range(0, len(lum), ANNUAL_CHUNK_HOURS):
        batch = dgp_panoramas(lum[start : start + ANNUAL_CHUNK_HOURS], size_px=size_px)
        out.append(batch.dgp.reshape(-1, 10))
    return np.concatenate(out)


def annual_section(
    n_hours: int, n_evalglare: int, widths: tuple[int, ...], sizes: tuple[int, ...]
) -> tuple[str, list[dict]]:
    """Seconds per hour of ``dgp_panoramas`` (10 views) against evalglare per image."""
    from ndfield.model.view_projector import FisheyeViewProjector
    from tests.model.evalglare_runner import read_luminance, run_evalglare, write_fisheye

    yaws = default_view_yaws_deg()
    default_threads = torch.get_num_threads()
    rows, stats = [], []
    for width in widths:
        lum, _ = demo_office_panoramas(n_hours, width)
        dgp_by_size = {}
        for size in sizes:
            # the projector dgp_panoramas picks by default; its operators are built
            # on first use (once per yaw) and cached for every later call
            probe = _default_projector(width, size)
            if not isinstance(probe, FisheyeViewProjector):
                raise RuntimeError(f"{width} px panoramas, {size} px views: not the sparse path")
            start = time.perf_counter()
            for yaw in yaws:
                probe.project(lum[:1], float(yaw))
            build_s = time.perf_counter() - start
            per_hour = {}
            for threads in (default_threads, 1):
                torch.set_num_threads(threads)
                times = []
                for _ in range(2):
                    start = time.perf_counter()
                    dgp = _annual_run(lum, size)
                    times.append(time.perf_counter() - start)
                per_hour[threads] = float(np.median(times)) / len(lum)
            torch.set_num_threads(default_threads)
            dgp_by_size[size] = dgp
            # evalglare on some of the same views, written as the pictures it reads
            rng = np.random.default_rng(size + width)
            picks = rng.choice(len(lum) * 10, size=min(n_evalglare, len(lum) * 10), replace=False)
            ev_times, ref, ours = [], [], []
            with tempfile.TemporaryDirectory() as tmp:
                for k in picks:
                    t, v = divmod(int(k), 10)
                    view = probe.project(lum[t], float(yaws[v]))[0]
                    path = write_fisheye(Path(tmp) / f"v{k}.hdr", view)
                    begin = time.perf_counter()
                    ref.append(run_evalglare(path)["dgp"])
                    ev_times.append(time.perf_counter() - begin)
                    ours.append(
                        [dgp[t, v], dgp_batch_wienold2006(read_luminance(path)[None]).dgp[0]]
                    )
            ev_s = float(np.median(ev_times))
            ours_a = np.asarray(ours)
            ref_a = np.asarray(ref)
            stat = {
                "width": width,
                "size": size,
                "build_s": build_s,
                "per_hour_s": per_hour[default_threads],
                "per_hour1_s": per_hour[1],
                "evalglare_s": ev_s,
                "ratio": 10 * ev_s / per_hour[default_threads],
                "ratio1": 10 * ev_s / per_hour[1],
                "year_s": build_s + YEAR_HOURS * per_hour[default_threads],
                "year1_s": build_s + YEAR_HOURS * per_hour[1],
                "max_delta_file": float(np.abs(ours_a[:, 1] - ref_a).max()),
                "max_delta_annual": float(np.abs(ours_a[:, 0] - ref_a).max()),
            }
            stats.append(stat)
        reference = dgp_by_size[max(sizes)]
        for stat in stats[-len(sizes) :]:
            delta = np.abs(dgp_by_size[stat["size"]] - reference)
            stat["median_vs_max"] = float(np.median(delta))
            stat["p95_vs_max"] = float(np.percentile(delta, 95))
            stat["same_class_vs_max"] = float(
                np.mean(dgp_class(dgp_by_size[stat["size"]]) == dgp_class(reference))
            )
    for stat in stats:
        rows.append(
            [
                f"{stat['width']}×{stat['width'] // 2}",
                stat["size"],
                f"{stat['build_s']:.1f}",
                f"{stat['per_hour_s'] * 1e3:.0f} / {stat['per_hour1_s'] * 1e3:.0f}",
                f"{stat['year_s'] / 60:.1f} / {stat['year1_s'] / 60:.1f} min",
                f"{stat['evalglare_s'] * 1e3:.0f}",
                f"{YEAR_VIEWS * stat['evalglare_s'] / 3600:.1f} h",
                f"{stat['ratio']:.0f}× / {stat['ratio1']:.0f}×",
                f"{stat['max_delta_annual']:.1e} / {stat['max_delta_file']:.1e}",
                f"{stat['median_vs_max']:.4f} / {stat['p95_vs_max']:.4f} / "
                f"{100 * stat['same_class_vs_max']:.0f} %",
            ]
        )
    header = [
        "panorama",
        "fisheye px",
        "operators (s, once)",
        f"ms per hour (10 views), torch {default_threads} / 1 thread",
        "a year (4400 h)",
        "evalglare ms per image",
        "evalglare, a year (1 core)",
        "speed-up (10 images / 1 hour)",
        "max |ΔDGP| vs evalglare: in memory / same file",
        f"|ΔDGP| vs {max(sizes)} px: median / 95th pct / same class",
    ]
    text = (
        f"{n_hours} hours of the demo office (spread over the year, rendered by the "
        "synthetic site) × 10 horizontal views, `dgp_panoramas` with its default cached "
        f"sparse projector, {ANNUAL_CHUNK_HOURS} hours per call; median of 2 runs, with "
        f"torch's default {default_threads} threads and with 1 (the sparse products are "
        "torch's; on a busy machine its second thread can cost more than it gains).  "
        f"evalglare timed on {n_evalglare} of the same views per row, written as RGBE "
        "pictures.  A year = the one-off operator build + 4400 × the time per hour; the "
        "speed-up is evalglare's time for 10 images over ndfield's time per hour.  "
        "ΔDGP against evalglare is given for ndfield on the unquantised panoramas (the "
        "annual path) and on the pixels read back from the same file evalglare read.\n\n"
        + markdown_table(header, rows)
    )
    return text, stats


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small sizes")
    args = parser.parse_args(argv)
    if args.quick:
        n_views, n_eval, n_scenes, sizes = 20, 6, 8, (128, 256, 512, 1000)
        n_hours, n_eval_annual = 20, 4
    else:
        n_views, n_eval, n_scenes, sizes = 200, 40, 24, (128, 256, 512, 1000)
        n_hours, n_eval_annual = 100, 10
    speed, stats = speed_section(n_views, n_eval, 512)
    trade = resolution_section(n_scenes, sizes)
    annual, _ = annual_section(n_hours, n_eval_annual, (128, 256), (128, 256, 512))
    command = "python -m benchmarks.glare" + (" --quick" if args.quick else "")
    markdown = "\n\n".join(
        [
            "## Glare (DGP)",
            machine_line() + f"  Reproduce: `{command}`.",
            "### Speed against evalglare (512 px)",
            speed,
            "### Resolution trade",
            trade,
            "### A year of panoramas (`dgp_panoramas`, the annual path)",
            annual,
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
