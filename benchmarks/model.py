"""Train on one month of the synthetic site, predict the rest of the year, score the result.

    python -m benchmarks.model            # the full table (a few hours of CPU)
    python -m benchmarks.model --quick    # one small configuration

The synthetic site is the embedded demo site (a south-facing office after
Liu 2019, Greensboro NC TMY3 weather, year 2026): every daylight hour of the
year is rendered with :class:`ndfield.synthetic.site.RoomRenderer`
(the truth), the network is trained on the hours a selection names (a March
month by default) with the crude-model inputs of :mod:`ndfield.model.inputs.hour_inputs`,
and every *other* daylight hour is predicted and scored:

* solid-angle-weighted log10 MSE and RER (:mod:`ndfield.model.learn.metrics`);
* DGP (:func:`ndfield.model.glare.panorama_dgp.dgp_panoramas`, evalglare's algorithm) of
  10 horizontal views at 36° steps, on every 8th test hour, as r² and MSE
  against the truth's DGP.

Each configuration runs in its own process so its peak memory (max RSS) is its
own.  The crude model here is the true room geometry, so the errors measure the
network and its inputs, not the crude model's fidelity.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing as mp
import resource
import tempfile
import time
from datetime import date
from pathlib import Path

import numpy as np

from benchmarks.report import machine_line, markdown_table, update_section

SITE_YEAR = 2026
#: Rendered truth years are kept here between configurations (not part of the results).
CACHE_DIR = str(Path(tempfile.gettempdir()) / "ndfield-bench-model")
#: Bumped when the synthetic site's physics changes (cached truths are then re-rendered).
TRUTH_VERSION = "street-light"


@dataclasses.dataclass
class Config:
    name: str
    preset: str = "fast"
    width: int = 128
    selection: str = "month:3"
    budget_s: float | None = 600.0
    window_features: bool = True
    sky_from_map: bool = True
    #: False: the ablation where the network also learns the sun disc seen through
    #: the window (fed to it in the sun-patch input), as Liu's network does
    sun_disc_physics: bool = True
    #: predict and score every k-th test hour only, the time scaled to the year
    #: (None: 8 for the paper preset, whose year takes ~30x the fast one's, else 1)
    score_every: int | None = None
    #: network arithmetic of the year's prediction (``ndfield predict --precision``)
    precision: str = "float32"
    #: also predict and score the year with these precisions (same trained network)
    also_precisions: tuple[str, ...] = ()
    #: what the captures teach (``TrainOptions.target``): "absolute" luminance, "log_ratio"
    #: (the network corrects the crude render), "path_gains" (no network) ...
    target: str = "absolute"


def _truth_and_inputs(width: int, cache_dir: str | None = None):
    from ndfield.model.inputs.hour_inputs import ModelInputs
    from ndfield.model.inputs.hours import site_daylight_hours
    from ndfield.model.inputs.site import read_site
    from ndfield.synthetic.site import RoomRenderer
    from tests.conftest import DEMO_SITE

    site = read_site(DEMO_SITE)
    weather = site.weather(year=SITE_YEAR)
    hours = site_daylight_hours(
        site, weather, start=date(SITE_YEAR, 1, 1), end=date(SITE_YEAR, 12, 31)
    )
    cached = (
        None
        if cache_dir is None
        else Path(cache_dir) / f"truth_{SITE_YEAR}_{width}_{TRUTH_VERSION}.npy"
    )
    if cached is not None and cached.exists():
        truth = np.load(cached)
    else:
        renderer = RoomRenderer(site.room(), site.camera_position_m, width=width, supersample=3)
        truth = np.empty((len(hours), width // 2, width), dtype=np.float32)
        for start in range(0, len(hours), 256):
            part = np.arange(start, min(start + 256, len(hours)))
            truth[part] = renderer.render(hours.sky.select(part)).lum_cdm2
        if cached is not None:
            cached.parent.mkdir(parents=True, exist_ok=True)
            np.save(cached, truth)
    inputs = ModelInputs(site.room(), site.camera_position_m, width, site.ground_reflectance)
    return site, hours, truth, inputs


def _dgp(lum: np.ndarray) -> np.ndarray:
    from ndfield.model.glare.panorama_dgp import dgp_panoramas

    return dgp_panoramas(lum, size_px=128).dgp.reshape(len(lum), -1)


def run_config(config: Config, queue: mp.Queue) -> None:
    from ndfield.geometry import equirect_solid_angles
    from ndfield.model.learn.metrics import log10_errors
    from ndfield.model.learn.selection import select_hours
    from ndfield.model.learn.workflow import TrainOptions, crude_base, train_model

    began = time.perf_counter()
    site, hours, truth, inputs = _truth_and_inputs(config.width, CACHE_DIR)
    render_s = time.perf_counter() - began
    conditions = inputs.annotate(hours.conditions) if config.window_features else hours.conditions
    train_idx = select_hours(conditions, config.selection, seed=0)
    test_idx = np.setdiff1d(np.arange(len(hours)), train_idx)
    omega = equirect_solid_angles(config.width)
    data = _training_set(config, conditions.subset(train_idx), truth[train_idx], inputs, omega)
    options = TrainOptions(
        width=config.width,
        preset=config.preset,
        budget_s=config.budget_s,
        window_features=config.window_features,
        sky_from_map=config.sky_from_map,
        target=config.target,
    )
    start = time.perf_counter()
    model, log = train_model(data, inputs, options, year_conditions=hours.conditions)
    train_s = time.perf_counter() - start
    # predict the whole year, inputs included, as `ndfield predict` does
    every = config.score_every or (8 if config.preset == "paper" else 1)
    test_idx = test_idx[::every]
    predicted = np.arange(len(hours)) if every == 1 else test_idx
    crude = _crude_prediction(crude_base(inputs), inputs, conditions, test_idx, truth.shape)
    crude_errors = log10_errors(crude[test_idx], truth[test_idx], omega)
    del crude
    gained_of = crude_base(inputs, model.path_gains)
    results = []
    for precision in (config.precision, *config.also_precisions):
        start = time.perf_counter()
        pred = _prediction(
            config, model, inputs, gained_of, conditions, predicted, precision, truth.shape
        )
        predict_s = (time.perf_counter() - start) * len(hours) / len(predicted)
        name = config.name if precision == config.precision else f"{config.name}, {precision}"
        results.append(
            {
                **dataclasses.asdict(config),
                "name": name,
                "precision": precision,
                "train_hours": len(train_idx),
                "test_hours": len(test_idx),
                "epochs": len(log.val_loss),
                "stopped": log.stopped_because,
                "truth_s": render_s,
                "train_s": train_s,
                "predict_year_s": predict_s,
                "score_every": every,
                "peak_rss_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20,
                **log10_errors(pred[test_idx], truth[test_idx], omega),
                "crude_log10_mse": crude_errors["log10_mse"],
                **_dgp_scores(pred, truth, test_idx[:: max(1, 8 // every)]),
                "gamma": model.info.get("gamma"),
            }
        )
        del pred
    queue.put(results)


def _training_set(config: Config, conditions, truth, inputs, omega):
    """The training hours' truth and inputs, as calibrated captures would give them."""
    from ndfield.model.learn.dataset import TrainingSet

    sky, sun = inputs(conditions)
    learn = None
    if not config.sun_disc_physics:  # the disc goes to the network, which learns it all
        sun = sun + inputs.sun_disc(conditions)
        learn = np.ones(sun.shape, dtype=bool)
    valid = np.ones(omega.shape, dtype=bool)
    return TrainingSet(conditions, truth, sky, sun, valid, omega, learn)


def _crude_prediction(base_of, inputs, conditions, index, shape) -> np.ndarray:
    """The crude render alone, sun disc included, of the hours ``index`` (others 0)."""
    crude = np.zeros(shape, dtype=np.float32)
    for first in range(0, len(index), 256):
        part = index[first : first + 256]
        sub = conditions.subset(part)
        crude[part] = base_of(sub) + inputs.sun_disc(sub)
    return crude


def _prediction(
    config: Config, model, inputs, gained_of, conditions, index, precision: str, shape
) -> np.ndarray:
    """The model's prediction of the hours ``index`` (others 0), as ``ndfield predict``."""
    from ndfield.model.learn.predict import predict_arrays

    pred = np.zeros(shape, dtype=np.float32)
    for first in range(0, len(index), 256):
        part = index[first : first + 256]
        sub = conditions.subset(part)
        # a model without a network (path gains) needs neither sky maps nor sun patches
        skymap, sunpatch = (None, None) if model.net is None else inputs(sub)
        disc = inputs.sun_disc(sub)
        if not config.sun_disc_physics:  # only the pixels copied from the sky map get it
            sunpatch = sunpatch + disc
            disc = disc * model.sky_pixels[None]
        base = gained_of(sub) if model.uses_crude_render else None
        pred[part] = predict_arrays(
            model,
            sub,
            skymap,
            sunpatch,
            precision=precision,
            sun_disc_cdm2=disc,
            crude_cdm2=base,
        )
    return pred


def _dgp_scores(pred: np.ndarray, truth: np.ndarray, index: np.ndarray) -> dict[str, float]:
    """DGP r² and MSE of the hours ``index`` (every view)."""
    dgp_true = _dgp(truth[index]).ravel()
    dgp_pred = _dgp(pred[index]).ravel()
    ss_res = float(((dgp_pred - dgp_true) ** 2).sum())
    ss_tot = float(((dgp_true - dgp_true.mean()) ** 2).sum())
    return {"dgp_r2": 1.0 - ss_res / max(ss_tot, 1e-30), "dgp_mse": ss_res / dgp_true.size}


def _run(config: Config) -> list[dict]:
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    process = ctx.Process(target=run_config, args=(config, queue))
    process.start()
    result = queue.get()
    process.join()
    print(result, flush=True)
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="one small configuration")
    parser.add_argument("--budget", type=float, default=900.0, help="training budget [s]")
    parser.add_argument(
        "--only",
        nargs="*",
        help="run configurations whose name has these ('radiance': the rtrace timing)",
    )
    parser.add_argument(
        "--radiance-hours", type=int, default=2, help="hours rendered with rtrace -ab 4"
    )
    parser.add_argument(
        "--target",
        choices=("absolute", "log_ratio"),
        default="absolute",
        help="with --quick: what the network learns (log_ratio: the crude render's correction)",
    )
    parser.add_argument(
        "--path-gains",
        action="store_true",
        help="the default target (path gains, no network) on March, June, December, 9-day",
    )
    args = parser.parse_args()
    if args.path_gains:
        _path_gains_table()
        return
    if args.quick:
        name = "fast, 64x32, March" + ("" if args.target == "absolute" else f", {args.target}")
        configs = [Config(name, width=64, budget_s=120, target=args.target)]
    else:
        budget = args.budget
        configs = [
            Config("fast 128x64 March", budget_s=budget, also_precisions=("bfloat16",)),
            Config(
                "fast 128x64 March, sun disc learned by the network",
                sun_disc_physics=False,
                budget_s=budget,
            ),
            Config("fast 128x64 March, no window features", window_features=False, budget_s=budget),
            Config(
                "fast 128x64 March, sky pixels by the network", sky_from_map=False, budget_s=budget
            ),
            Config("fast 128x64 June", selection="month:6", budget_s=budget),
            Config("fast 128x64 December", selection="month:12", budget_s=budget),
            Config("fast 128x64 9-day set", selection="9day", budget_s=budget),
            Config("fast 128x64 k-means 200", selection="kmeans:200", budget_s=budget),
            Config("fast 64x32 March", width=64, budget_s=budget),
            Config("fast 256x128 March", width=256, budget_s=budget),
            Config("balanced 128x64 March", preset="balanced", budget_s=budget),
            Config("paper 128x64 March", preset="paper", budget_s=budget),
        ]
        if args.only:
            exact = [c for c in configs if c.name in args.only]
            configs = exact or [c for c in configs if any(key in c.name for key in args.only)]
    # results of earlier runs (other configurations) are kept, so --only adds rows
    store = Path(CACHE_DIR) / ("results-quick.json" if args.quick else "results.json")
    saved = json.loads(store.read_text()) if store.exists() else {}
    if not args.quick and (not args.only or "radiance" in args.only):
        saved["_radiance"] = _radiance_year(width=128, n_hours=args.radiance_hours)
        store.parent.mkdir(parents=True, exist_ok=True)
        store.write_text(json.dumps(saved, indent=1))
    for config in configs:
        for result in _run(config):
            saved[result["name"]] = result
        store.parent.mkdir(parents=True, exist_ok=True)
        store.write_text(json.dumps(saved, indent=1))
        _write_section(saved, args.quick)


PATH_GAINS_SETS = (("March", "month:3"), ("June", "month:6"), ("December", "month:12"),
                   ("9-day set", "9day"))  # fmt: skip


def _path_gains_table() -> None:
    """``--path-gains``: the default target on four training sets, its own section."""
    rows = []
    for label, selection in PATH_GAINS_SETS:
        config = Config(f"path gains 128x64 {label}", selection=selection, target="path_gains")
        rows.append(_run(config)[0])
    header = [
        "training set", "training hours", "fit [s]", "predict year [s]", "log10 MSE",
        "log10 RER", "DGP r²", "crude render alone",
    ]  # fmt: skip
    body = [
        [
            label, r["train_hours"], f"{r['train_s']:.0f}", f"{r['predict_year_s']:.1f}",
            f"{r['log10_mse']:.2e}", f"{r['log10_rer']:.2e}", f"{r['dgp_r2']:.4f}",
            f"{r['crude_log10_mse']:.2e}",
        ]
        for (label, _), r in zip(PATH_GAINS_SETS, rows, strict=True)
    ]  # fmt: skip
    update_section(
        "path-gains-synthetic",
        "## Path gains on the synthetic site (benchmarks/model.py --path-gains)\n\n"
        f"Reproduce: `python -m benchmarks.model --path-gains`.  {machine_line()}  "
        "The default target (`ndfield train --target path_gains`, no network) fitted to "
        "the training set named and scored on every other daylight hour of 2026, as the "
        "model table above.  The crude model is the true room here, so the gains stay near "
        "1 and every training set gives the crude render's accuracy: where the network of "
        "the table above extrapolates from its month (June: 5x March's error), the physics "
        "carries every month.\n\n" + markdown_table(header, body),
    )


def _radiance_year(width: int, n_hours: int) -> dict:
    """Seconds of gendaylit + oconv + rtrace -ab 4 per hour of the demo room at ``width``.

    One ray per panorama pixel (its centre) with the ambient settings of
    benchmarks/synth_vs_radiance.py's full run, on hours from an overcast to a
    clear sky; the median is scaled to the year's daylight hours.
    """
    from benchmarks.synth_vs_radiance import (
        FULL_CHOICES,
        HOUR_CHOICES,
        RTRACE_FULL,
        RadianceRun,
        _pick,
        _separate_ground,
    )
    from ndfield.model.inputs.hours import site_daylight_hours
    from ndfield.model.inputs.site import read_site
    from tests.conftest import DEMO_SITE

    site = read_site(DEMO_SITE)
    weather = site.weather(year=SITE_YEAR)
    year_hours = len(
        site_daylight_hours(site, weather, start=date(SITE_YEAR, 1, 1), end=date(SITE_YEAR, 12, 31))
    )
    room = _separate_ground(site.room())
    picks = [FULL_CHOICES[i] for i in (0, 1, 2, 3, 4, 5)[:n_hours]]
    seconds = []
    with tempfile.TemporaryDirectory() as folder:
        run = RadianceRun(room, np.asarray(site.camera_position_m), Path(folder), width, 1)
        for i in picks:
            hour = _pick(site, *HOUR_CHOICES[i][1:], HOUR_CHOICES[i][0])
            start = time.perf_counter()
            sky_text, _, k = run.sky(hour)
            run.trace(sky_text, RTRACE_FULL, k)
            seconds.append(time.perf_counter() - start)
            print(f"rtrace {HOUR_CHOICES[i][0]}: {seconds[-1]:.1f} s", flush=True)
    return {
        "width": width,
        "hours_timed": len(seconds),
        "seconds_per_hour": float(np.median(seconds)),
        "year_hours": year_hours,
        "options": " ".join(RTRACE_FULL),
    }


def _radiance_text(saved: dict) -> str:
    radiance = saved.get("_radiance")
    ours = saved.get("fast 128x64 March")
    if radiance is None or ours is None:
        return ""
    year_s = radiance["seconds_per_hour"] * radiance["year_hours"]
    ours_s = ours["train_s"] + ours["predict_year_s"]
    predict_only = ours["predict_year_s"]
    table = markdown_table(
        ["method", "a year of 128x64 panoramas", "ratio"],
        [
            [
                f"Radiance `rtrace {radiance['options']}`, 1 core, median of "
                f"{radiance['hours_timed']} hours x {radiance['year_hours']} hours",
                f"{year_s / 3600:.1f} h",
                "1x",
            ],
            [
                "ndfield, fast preset: train on March + predict the year",
                f"{ours_s:.0f} s",
                f"{year_s / ours_s:.0f}x",
            ],
            [
                "ndfield, predicting the year with a trained model",
                f"{predict_only:.0f} s",
                f"{year_s / predict_only:.0f}x",
            ],
        ],
    )
    return (
        "Against conventional simulation (same machine, same room, one ray per pixel; "
        "Liu 2019 reports ~40x):\n\n" + table + "\n"
    )


def _write_section(saved: dict, quick: bool) -> None:
    results = [r for key, r in saved.items() if not key.startswith("_")]
    rows = [
        [
            r["name"]
            + (
                f" (errors on every {r['score_every']}th test hour, time scaled)"
                if r.get("score_every", 1) > 1
                else ""
            ),
            r["train_hours"],
            r["epochs"],
            f"{r['train_s']:.0f}",
            f"{r['predict_year_s']:.1f}",
            f"{r['peak_rss_gb']:.2f}",
            f"{r['log10_mse']:.2e}",
            f"{r['log10_rer']:.2e}",
            f"{r['dgp_r2']:.4f}",
            f"{r['dgp_mse']:.2e}",
        ]
        for r in results
    ]
    table = markdown_table(
        [
            "configuration",
            "training hours",
            "epochs",
            "train [s]",
            "predict year [s]",
            "peak RSS [GB]",
            "log10 MSE",
            "log10 RER",
            "DGP r²",
            "DGP MSE",
        ],
        rows,
    )
    reference = markdown_table(
        ["Liu 2019, one month (March)", "log10 MSE", "log10 RER", "DGP r²", "DGP MSE"],
        [["dissertation, GeForce 1080Ti, ~30 min", "1.14e-2", "5.29e-2", "0.99", "2.81e-4"]],
    )
    text = f"""## Model: one month of captures -> the rest of the year (`benchmarks/model.py`)

Reproduce: `python -m benchmarks.model` ({"`--quick`" if quick else "full table"}).
{machine_line()}

Synthetic site: the embedded demo office (`ndfield/data/demo_site.toml`), every
daylight hour of {SITE_YEAR} rendered by the synthetic-site physics; trained on the
selection named, scored on **every other daylight hour**. Errors are
solid-angle-weighted on log10 luminance (values below 1 cd/m² taken as 1); DGP is
evalglare's algorithm on 10 horizontal 128 px views per hour, every 8th test hour.
"predict year" includes computing the sky maps and sun patches of all daylight hours.
"peak RSS" is the benchmark process's, which holds the true year and every prediction
in memory at once (`ndfield predict` streams one chunk of hours at a time).
Training stops at the preset's epochs, early stopping, or the time budget.
What the network is not asked to learn: the pixels that see the sky straight through
the window (the sky map times the transmittance) and the sun disc where the crude
model sees it through the glazing (its transmitted direct-normal illuminance, added to
the prediction; the samples within a pixel of it are not trained on).  The ablation
rows put one of them back on the network.  The crude model is the true geometry here,
so the disc is exact by construction; with a real room its accuracy is the crude
model's (window edges, obstructions).

{table}

{reference}

{_radiance_text(saved)}
Precision: the `, bfloat16` row predicts with the same trained network as the row
above it, with `ndfield predict --precision bfloat16` (bfloat16 matrix products).

Timings: the two March rows, the sun-disc ablation, June, December, the 9-day set,
k-means, 256x128 and the paper preset ran on an otherwise idle machine; the
window-feature and sky-pixel ablations and the balanced preset ran while other jobs
shared the two cores, which inflates their seconds (torch's two threads wait for each other
at every layer when the cores are oversubscribed) but not their errors, except where
the time budget stopped training (balanced: 36 epochs, paper: 6).  The paper preset
is Liu's architecture, about 29x the fast preset's arithmetic per pixel: on 2 CPU
cores it does not train in a practical time; it is meant for a GPU.
"""
    update_section("model", text)


if __name__ == "__main__":
    main()
