"""DGP speed and accuracy: ndfield's batched DGP against evalglare, and a resolution trade.

Run ``python -m benchmarks.glare`` (200 views at 512 px, evalglare on 40 of them,
resolution trade on 24 scenes, the annual path on 100 hours with evalglare on 10
views per size) or ``--quick`` (20 views, evalglare on 6, 8 scenes, 20 hours
with evalglare on 4 views per size).

Views are synthetic angular fisheyes (:func:`ndfield.synthetic.glare_scenes.random_glare_scene`:
graded backgrounds, windows, lamps, suns, speckled surfaces).  evalglare (the
binary shipped by pyradiance) runs per image on the same machine, reading the
same RGBE files; ndfield reads the same pixels from memory, as the annual
pipeline hands them over.  A year is extrapolated as 4400 daylight hours × 10
views from the measured time per view.

The annual path is what ``ndfield glare`` runs:
:func:`ndfield.model.glare.panorama_dgp.dgp_panoramas` on luminance panoramas
(here rendered hours of the embedded demo office by
:class:`ndfield.synthetic.site.RoomRenderer`, spread over its weather
year), 10 horizontal views per hour, 16 hours per call as
:func:`ndfield.model.glare.annual.glare_for_store` does.  It is timed against
the full-projection path it replaces (every fisheye formed by the sparse
projector of :mod:`ndfield.model.glare.view_projector`, then the batch DGP), with the
largest DGP difference between the two, and set beside evalglare run on the
same views written as RGBE files, per image, at the same fisheye size.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from benchmarks.report import machine_line, markdown_table, update_section
from ndfield.model.glare.dgp import (
    default_view_yaws_deg,
    dgp_batch_wienold2006,
    dgp_class,
    fisheye_geometry_vta,
)
from ndfield.model.glare.panorama_dgp import (
    _default_projector,
    _dgp_panoramas_projected,
    dgp_panoramas,
)
from ndfield.synthetic.glare_scenes import random_glare_scene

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

    from ndfield.model.inputs.hours import site_daylight_hours
    from ndfield.model.inputs.site import read_site
    from ndfield.synthetic.site import RoomRenderer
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


def _annual_run(lum: np.ndarray, size_px: int, projector, old: bool = False) -> np.ndarray:
    """DGP (T, 10) of every hour, ``ANNUAL_CHUNK_HOURS`` hours per call.

    ``old`` runs the full-projection path (every fisheye formed, then
    :func:`dgp_batch_wienold2006`), otherwise :func:`dgp_panoramas` as a year runs it.
    """
    yaws = default_view_yaws_deg()
    out = []
    for start in range(0, len(lum), ANNUAL_CHUNK_HOURS):
        block = lum[start : start + ANNUAL_CHUNK_HOURS]
        if old:
            names = [f"h{t} v{v}" for t in range(len(block)) for v in range(yaws.size)]
            batch = _dgp_panoramas_projected(block, yaws, 0.0, size_px, projector, None, names, {})
        else:
            batch = dgp_panoramas(block, yaws, size_px=size_px, projector=projector)
        out.append(batch.dgp.reshape(-1, yaws.size))
    return np.concatenate(out)


def _median_seconds_per_hour(run, n_hours: int, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return float(np.median(times)) / n_hours


def _profile_shares(run) -> dict[str, float]:
    """Shares of the new path's time: grouping and source terms, fisheye pixel values, rest."""
    import cProfile
    import pstats

    profile = cProfile.Profile()
    profile.enable()
    run()
    profile.disable()
    stats = pstats.Stats(profile).stats
    total = sum(tt for (_, _, _), (_, _, tt, _, _) in stats.items())
    cumulative = {name: ct for (_, _, name), (_, _, _, ct, _) in stats.items()}
    grouping = cumulative.get("_sources_of_view", 0.0)
    values = cumulative.get("values_near", 0.0) + cumulative.get("row_values", 0.0)
    near = cumulative.get("rows_near", 0.0)
    return {
        "grouping": grouping / total,
        "values": (values + near) / total,
        "rest": max(0.0, 1.0 - (grouping + values + near) / total),
    }


def _evalglare_views(lum, yaws, projector, dgp_new, n_views: int, seed: int):
    """evalglare on ``n_views`` of the views, written as the pictures it reads.

    Returns evalglare's median seconds per image, its DGP per view, and ndfield's DGP of
    the same views (annual path, and from the same file) as an (n, 2) array.
    """
    from tests.model.evalglare_runner import read_luminance, run_evalglare, write_fisheye

    rng = np.random.default_rng(seed)
    picks = rng.choice(len(lum) * 10, size=min(n_views, len(lum) * 10), replace=False)
    ev_times, ref, ours = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k in picks:
            t, v = divmod(int(k), 10)
            view = projector.project(lum[t], float(yaws[v]))[0]
            path = write_fisheye(Path(tmp) / f"v{k}.hdr", view)
            begin = time.perf_counter()
            ref.append(run_evalglare(path)["dgp"])
            ev_times.append(time.perf_counter() - begin)
            ours.append([dgp_new[t, v], dgp_batch_wienold2006(read_luminance(path)[None]).dgp[0]])
    return float(np.median(ev_times)), np.asarray(ref), np.asarray(ours)


def _annual_stat(lum, yaws, width: int, size: int, n_evalglare: int) -> tuple[dict, NDArray]:
    """Timings and agreement of the annual path at one panorama width and view size."""
    from ndfield.model.glare.view_projector import FisheyeViewProjector

    if not isinstance(_default_projector(width, size), FisheyeViewProjector):
        raise RuntimeError(f"{width} px panoramas, {size} px views: not the sparse path")
    # a fresh projector: the one-off cost is building its operators and the per-view
    # tables the new path uses (the first call)
    projector = FisheyeViewProjector(width, size)
    start = time.perf_counter()
    dgp_panoramas(lum[:1], yaws, size_px=size, projector=projector)
    build_s = time.perf_counter() - start

    def run_new():
        return _annual_run(lum, size, projector)

    def run_old():
        return _annual_run(lum, size, projector, old=True)

    new_s = _median_seconds_per_hour(run_new, len(lum), 3)
    old_s = _median_seconds_per_hour(run_old, len(lum), 2)
    dgp_new, dgp_old = run_new(), run_old()
    shares = _profile_shares(run_new)
    ev_s, ref, ours = _evalglare_views(lum, yaws, projector, dgp_new, n_evalglare, size + width)
    stat = {
        "width": width,
        "size": size,
        "build_s": build_s,
        "new_s": new_s,
        "old_s": old_s,
        "evalglare_s": ev_s,
        "year_new_s": build_s + YEAR_HOURS * new_s,
        "year_old_s": build_s + YEAR_HOURS * old_s,
        "max_delta_old": float(np.abs(dgp_new - dgp_old).max()),
        "max_delta_annual": float(np.abs(ours[:, 0] - ref).max()),
        "max_delta_file": float(np.abs(ours[:, 1] - ref).max()),
        "shares": shares,
    }
    return stat, dgp_new


def _against_largest_view(stats: list[dict], dgp_by_size: dict[int, NDArray]) -> None:
    """Add each view size's DGP agreement with the largest size's to its stat."""
    reference = dgp_by_size[max(dgp_by_size)]
    for stat in stats:
        delta = np.abs(dgp_by_size[stat["size"]] - reference)
        stat["median_vs_max"] = float(np.median(delta))
        stat["p95_vs_max"] = float(np.percentile(delta, 95))
        stat["same_class_vs_max"] = float(
            np.mean(dgp_class(dgp_by_size[stat["size"]]) == dgp_class(reference))
        )


def _annual_row(stat: dict) -> list:
    """One table row of the annual path's timings and agreement."""
    sh = stat["shares"]
    return [
        f"{stat['width']}×{stat['width'] // 2}",
        stat["size"],
        f"{stat['build_s']:.1f}",
        f"{stat['old_s'] * 1e3:.0f} / {stat['new_s'] * 1e3:.1f}",
        f"{stat['year_old_s'] / 60:.1f} / {stat['year_new_s'] / 60:.2f} min",
        f"{stat['evalglare_s'] * 1e3:.0f}",
        f"{YEAR_VIEWS * stat['evalglare_s'] / 3600:.1f} h",
        f"{10 * stat['evalglare_s'] / stat['old_s']:.0f}× / "
        f"{10 * stat['evalglare_s'] / stat['new_s']:.0f}×",
        f"{stat['old_s'] / stat['new_s']:.1f}×",
        f"{stat['max_delta_old']:.1e}",
        f"{stat['max_delta_annual']:.1e} / {stat['max_delta_file']:.1e}",
        f"{stat['median_vs_max']:.4f} / {stat['p95_vs_max']:.4f} / "
        f"{100 * stat['same_class_vs_max']:.0f} %",
        f"{100 * sh['grouping']:.0f} / {100 * sh['values']:.0f} / {100 * sh['rest']:.0f} %",
    ]


def annual_section(
    n_hours: int, n_evalglare: int, widths: tuple[int, ...], sizes: tuple[int, ...]
) -> tuple[str, list[dict]]:
    """Seconds per hour of the annual path, old and new, against evalglare per image."""
    yaws = default_view_yaws_deg()
    stats = []
    for width in widths:
        lum, _ = demo_office_panoramas(n_hours, width)
        dgp_by_size, width_stats = {}, []
        for size in sizes:
            stat, dgp_by_size[size] = _annual_stat(lum, yaws, width, size, n_evalglare)
            width_stats.append(stat)
        _against_largest_view(width_stats, dgp_by_size)
        stats += width_stats
    rows = [_annual_row(stat) for stat in stats]
    header = [
        "panorama",
        "fisheye px",
        "one-off build (s)",
        "ms per hour (10 views): old / new",
        "a year (4400 h): old / new",
        "evalglare ms per image",
        "evalglare, a year (1 core)",
        "speed-up over evalglare (10 images / 1 hour): old / new",
        "new over old",
        "max |ΔDGP| new vs old",
        "max |ΔDGP| vs evalglare: in memory / same file",
        f"|ΔDGP| vs {max(sizes)} px: median / 95th pct / same class",
        "new path's time: sources / pixel search and values / rest",
    ]
    text = (
        f"{n_hours} hours of the demo office (spread over the year, rendered by the "
        "synthetic site) × 10 horizontal views, "
        f"{ANNUAL_CHUNK_HOURS} hours per call as `ndfield glare` runs them.  *Old*: every "
        "fisheye projected by the sparse operator, then `dgp_batch_wienold2006` (median of "
        "2 runs).  *New*: `dgp_panoramas`, which never forms the fisheyes - Ev and the "
        "mean luminance are dot products with per-view panorama weights, and only the "
        "fisheye pixels fed by panorama pixels above the threshold are evaluated and "
        "grouped (median of 3 runs, one thread).  The one-off build is the operators of the "
        "10 views and the new path's per-view tables (a fresh projector's first call).  "
        f"evalglare timed on {n_evalglare} of the same views per row, written as RGBE "
        "pictures.  A year = the one-off build + 4400 × the time per hour; the "
        "speed-up is evalglare's time for 10 images over ndfield's time per hour.  "
        "ΔDGP against evalglare is given for ndfield on the unquantised panoramas (the "
        "annual path) and on the pixels read back from the same file evalglare read.  "
        "The time shares come from one profiled run of the new path (cumulative times "
        "of `_sources_of_view` and `ViewOperator.values_near`).\n\n" + markdown_table(header, rows)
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
            "ndfield runs in one process (numpy, OpenCV, torch for the full projection).  "
            "The new path's cost follows the area of the glare sources (the grouping and "
            "source terms run per view with sources), so sunny hours with a bright window "
            "in most views cost most and dark or overcast hours cost only the dot products.  "
            "The machine is shared: compare ratios within one run rather than absolute times.",
        ]
    )
    update_section("glare", markdown)
    print(markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
