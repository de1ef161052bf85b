"""The model on rooms it has never seen: Radiance truth, crude models written two ways.

    python -m benchmarks.model_rooms --budget-s 240 --year   # every packed room, all variants
    python -m benchmarks.model_rooms --room south36 --crude-model by_eye --variant path_gains
    python -m benchmarks.model_rooms --training 9-day --variant path_gains   # Liu's 9-day set
    python -m benchmarks.model_rooms --training june --variant path_gains    # a June month

For each room of :mod:`benchmarks.validation_rooms` whose renders are packed in
``benchmarks/data/rooms/ROOM/renders.npz``, each variant (:data:`VARIANTS`: the
crude render alone, the fitted path gains that ``ndfield train`` uses by
default, and three networks) learns from the rendered March month (the truth
panoramas, as calibrated captures would be) with a crude model — the **exact**
one (everything a site file can express, measured right), the one written
**by eye**, or (where ``ndfield train`` warned of furniture the by-eye model
lacks) the by-eye one **furnished** with what the warning pointed at, measured
by eye — and the rendered test hours of the other months are predicted and
scored:

* solid-angle-weighted log10 MSE over the panorama (:mod:`ndfield.model.learn.metrics`);
* DGP (:func:`ndfield.model.glare.panorama_dgp.dgp_panoramas`, evalglare's algorithm) of
  10 horizontal views at 36° steps: r² against the truth's DGP and the share of
  (hour, view) pairs in the same DGP class (imperceptible < 0.35 ≤ perceptible
  < 0.40 ≤ disturbing < 0.45 ≤ intolerable);
* the error of hours flagged as extrapolated against the others;
* with ``--year``, the time ``ndfield predict`` takes for the whole year (the default).

``--training 9-day`` trains on the hours of Liu's 9-day set (Mar 19-21, Jun
20-22, Dec 20-22) instead of March, ``--training june`` or ``december`` on
every hour of that month (rendered by ``validation_rooms render --month``); the
test hours among them are not scored.

The truth is Radiance's ``rtrace -ab 4``, not the project's renderer, and the
crude models differ from it as a hand-written model differs from a real room,
so these numbers are what a user of ``ndfield train`` can expect.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from benchmarks.report import machine_line, markdown_table, update_section
from benchmarks.validation_rooms import (
    DATA,
    MONTH_ROLES,
    ROOMS,
    crude_site_text,
    month_hours,
    nine_day_hours,
    room_hours,
)

ROOT = Path(__file__).resolve().parents[1]
N_VIEWS = 10
DGP_SIZE_PX = 128


def load_renders(room: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weather records, roles ("train"/"test") and luminance [cd/m²] (N, H, W) of a room."""
    with np.load(DATA / room / "renders.npz") as data:
        lum = np.power(10.0, data["log10_cdm2"].astype(np.float32))
        return data["record"], data["role"], lum


def _site(room: str, variant: str, folder: Path):
    from ndfield.model.inputs.site import read_site

    path = folder / f"{room}_{variant}.toml"
    path.write_text(crude_site_text(ROOMS[room], variant))
    return read_site(path)


def _dgp(lum: np.ndarray) -> np.ndarray:
    from ndfield.model.glare.panorama_dgp import dgp_panoramas

    yaw = np.arange(N_VIEWS) * 360.0 / N_VIEWS
    return dgp_panoramas(lum, yaw, size_px=DGP_SIZE_PX).dgp.reshape(len(lum), -1)


def _dgp_class(dgp: np.ndarray) -> np.ndarray:
    from ndfield.model.glare.dgp import DGP_CLASS_LIMITS

    return np.searchsorted(np.asarray(DGP_CLASS_LIMITS), dgp, "left")


def score(
    pred: np.ndarray, truth: np.ndarray, flagged: np.ndarray, at_edge: np.ndarray | None = None
) -> dict[str, float]:
    """log10 MSE, DGP r² and same-class share, flagged and unflagged errors; with
    ``at_edge`` (hours whose sun passes a window edge within the crude model's
    tolerance), their count and the DGP r² of the other hours."""
    from ndfield.geometry import equirect_solid_angles
    from ndfield.model.learn.metrics import log10_errors

    width = truth.shape[2]
    omega = equirect_solid_angles(width)
    errors = log10_errors(pred, truth, omega)
    per_hour = np.array(
        [
            log10_errors(p[None], t[None], omega)["log10_mse"]
            for p, t in zip(pred, truth, strict=True)
        ]
    )
    dgp_true, dgp_pred = _dgp(truth), _dgp(pred)
    clear = {}
    if at_edge is not None:
        keep = ~np.asarray(at_edge, dtype=bool)
        clear = {
            "edge_hours": int((~keep).sum()),
            "dgp_r2_clear": _r2(dgp_pred[keep].ravel(), dgp_true[keep].ravel()),
        }
    dgp_true, dgp_pred = dgp_true.ravel(), dgp_pred.ravel()
    return {
        **errors,
        "dgp_r2": _r2(dgp_pred, dgp_true),
        **clear,
        "dgp_same_class": float(np.mean(_dgp_class(dgp_pred) == _dgp_class(dgp_true))),
        "flagged_share": float(flagged.mean()),
        "flagged_mse": float(per_hour[flagged].mean()) if flagged.any() else float("nan"),
        "unflagged_mse": float(per_hour[~flagged].mean()) if (~flagged).any() else float("nan"),
    }


def _r2(predicted: np.ndarray, true: np.ndarray) -> float:
    ss_res = float(((predicted - true) ** 2).sum())
    return 1.0 - ss_res / max(float(((true - true.mean()) ** 2).sum()), 1e-30)


VARIANTS = ("physics", "path_gains", "absolute", "log_ratio", "path_gains_net")
VARIANT_NAMES = {
    "physics": "physics alone (crude render)",
    "path_gains": "fitted path gains",
    "absolute": "network, absolute target",
    "log_ratio": "network on the crude render's log ratio",
    "path_gains_net": "network on the path-gains render's log ratio",
}


@dataclasses.dataclass
class RoomCase:
    """A room's renders and a crude model's inputs, shared by the variants."""

    room: str
    crude_model: str
    site: object
    conditions: object
    train: np.ndarray
    test: np.ndarray
    truth: np.ndarray
    train_rows: np.ndarray
    test_rows: np.ndarray
    inputs: object
    crude: object
    training: str = "march"

    @property
    def width(self) -> int:
        return self.truth.shape[2]

    def train_truth(self) -> np.ndarray:
        return self.truth[self.train_rows]

    def test_truth(self) -> np.ndarray:
        return self.truth[self.test_rows]


#: Training sets: March, Liu's 9-day set (Mar 19-21, Jun 20-22, Dec 20-22), June or
#: December; "march-1-21" trains on March 1-21 and scores March 22-31 instead of the year.
TRAININGS = ("march", "9-day", *MONTH_ROLES.values(), "march-1-21")
MONTHS = {role: month for month, role in MONTH_ROLES.items()}
HELD_OUT_FROM_DAY = 22


def prepare(room: str, crude_model: str, folder: Path, training: str = "march") -> RoomCase:
    """Load a room's renders and build its crude model's inputs and operator once.

    With ``training="9-day"`` the hours of the 9-day set train, with ``"june"`` or
    ``"december"`` every hour of that month (the test hours among them are left out
    of the scores); with ``"march-1-21"`` March's first 21 days, and its last days
    are the test hours.
    """
    from ndfield.model.inputs.crude_render import CrudeRender
    from ndfield.model.inputs.hour_inputs import ModelInputs

    records, roles, lum = load_renders(room)
    site = _site(room, crude_model, folder)
    hours, _, _ = room_hours(site)
    position = {int(r): i for i, r in enumerate(hours.record)}
    index = np.array([position[int(r)] for r in records])
    train_rows, test_rows = _training_rows(training, roles, index, hours)
    width = lum.shape[2]
    inputs = ModelInputs(site.room(), site.camera_position_m, width, site.ground_reflectance)
    crude = CrudeRender.for_room(site.room(), site.camera_position_m, width)
    return RoomCase(
        room, crude_model, site, inputs.annotate(hours.conditions), index[train_rows],
        index[test_rows], lum, train_rows, test_rows, inputs, crude, training,
    )  # fmt: skip


def _training_rows(
    training: str, roles: np.ndarray, index: np.ndarray, hours
) -> tuple[np.ndarray, np.ndarray]:
    """Which renders train and which are scored, for a training set of :data:`TRAININGS`."""
    if training == "march":
        return roles == "train", roles == "test"
    if training == "march-1-21":
        late = np.array([hours.conditions.times[i].day >= HELD_OUT_FROM_DAY for i in index])
        return (roles == "train") & ~late, (roles == "train") & late
    chosen = nine_day_hours(hours) if training == "9-day" else month_hours(hours, MONTHS[training])
    train_rows = np.isin(index, chosen)
    return train_rows, (roles == "test") & ~train_rows


def _train(case: RoomCase, target: str, preset: str, budget_s: float):
    """Train (or fit) a model on the month; predict the test hours (and the coverage flags)."""
    from ndfield.geometry import equirect_solid_angles
    from ndfield.model.learn.dataset import TrainingSet
    from ndfield.model.learn.predict import predict_arrays
    from ndfield.model.learn.workflow import TrainOptions, crude_base, fitted_inputs, train_model

    inputs, width = case.inputs, case.width
    train_c = case.conditions.subset(case.train)
    sky, sun = inputs(train_c)
    omega = equirect_solid_angles(width)
    data = TrainingSet(
        train_c, case.train_truth(), sky, sun, np.ones(omega.shape, dtype=bool), omega, None
    )
    options = TrainOptions(width=width, preset=preset, budget_s=budget_s, target=target)
    model, log = train_model(data, inputs, options, year_conditions=case.conditions)
    inputs = fitted_inputs(model, inputs)
    sub = case.conditions.subset(case.test)
    skymap, sunpatch = inputs(sub)
    base = crude_base(inputs, model.path_gains)(sub) if model.uses_crude_render else None
    pred = predict_arrays(
        model, sub, skymap, sunpatch, sun_disc_cdm2=inputs.sun_disc(sub), crude_cdm2=base
    )
    _, flagged = model.coverage.assess(sub, model.ranges)
    epochs = len(log.val_loss) if model.net is not None else 0
    return pred, np.asarray(flagged), epochs, model


def run(
    case: RoomCase, variant: str, preset: str, budget_s: float, year_timing: bool = False
) -> dict:
    """Fit or train one variant on the month; score the test hours."""
    from ndfield.model.learn.coverage import TrainingCoverage
    from ndfield.model.learn.preprocess import FeatureRanges

    sub = case.conditions.subset(case.test)
    began = time.perf_counter()
    epochs = 0
    if variant == "physics":
        pred = case.crude.render(sub)
        ranges = FeatureRanges()
        coverage = TrainingCoverage.from_conditions(case.conditions.subset(case.train), ranges)
        flagged = np.asarray(coverage.assess(sub, ranges)[1])
    else:
        pred, flagged, epochs, model = _train(case, variant, preset, budget_s)
    fit_s = time.perf_counter() - began
    year = _predict_year(case, model) if year_timing and variant == "path_gains" else {}
    check = (
        {"crude_check": model.info["crude_check"], "room_fit": model.info.get("room_fit")}
        if variant == "path_gains"
        else {}
    )
    return {
        "room": case.room,
        "crude_model": case.crude_model,
        "variant": variant,
        "training": case.training,
        "preset": preset,
        "train_hours": int(len(case.train)),
        "test_hours": int(len(case.test)),
        "epochs": epochs,
        "fit_s": fit_s,
        **year,
        **check,
        **score(pred, case.test_truth(), flagged, case.inputs.sun_edges(sub).at_edge),
    }


def _predict_year(case: RoomCase, model) -> dict[str, float]:
    """Wall-clock and CPU seconds of ``ndfield predict``'s library call for the whole year."""
    import shutil
    import tempfile

    from ndfield.model.learn.workflow import predict_site

    folder = Path(tempfile.mkdtemp(prefix="ndfield-year-"))
    try:
        wall, cpu = time.perf_counter(), time.process_time()
        store = predict_site(model, case.site, folder / "predictions")
        return {
            "year_hours": len(store),
            "year_s": time.perf_counter() - wall,
            "year_cpu_s": time.process_time() - cpu,
        }
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _missing_renders(room: str, folder: Path, training: str = "march") -> str:
    """What the room's packed renders lack ("" when complete, every test hour at the reference)."""
    path = DATA / room / "renders.npz"
    if not path.exists():
        return "no renders packed"
    site = _site(room, "exact", folder)
    hours, train, test = room_hours(site)
    with np.load(path) as data:
        roles = data["role"].tolist()
        refined = int(data["reference"].sum()) if "reference" in data else 0
    lacking = []
    if roles.count("train") < len(train):
        lacking.append(f"{len(train) - roles.count('train')} March hours")
    if roles.count("test") < len(test):
        lacking.append(f"{len(test) - roles.count('test')} test hours")
    if refined < len(test):
        lacking.append(f"{len(test) - refined} test hours at the reference settings")
    if training == "9-day" and "nine_day" not in roles:
        lacking.append("the 9-day set's June and December hours")
    if training in MONTHS and training not in roles:
        lacking.append(f"the rest of {training.capitalize()}")
    return "missing " + ", ".join(lacking) if lacking else ""


def _table(rows: list[dict]) -> str:
    header = [
        "room", "crude model", "variant", "log10 MSE", "DGP r²", "same DGP class",
        "flagged / unflagged MSE", "fit or train [s]", "predict year [s]",
    ]  # fmt: skip
    body = [
        [
            r["room"], _crude_cell(r), VARIANT_NAMES[r["variant"]],
            f"{r['log10_mse']:.2e}", _dgp_cell(r), f"{100 * r['dgp_same_class']:.1f} %",
            f"{r['flagged_mse'] / r['unflagged_mse']:.2f}" if r["unflagged_mse"] > 0 else "-",
            f"{r['fit_s']:.0f}",
            f"{r['year_s']:.0f} ({r['year_cpu_s']:.0f} CPU)" if "year_s" in r else "",
        ]
        for r in rows
    ]  # fmt: skip
    return markdown_table(header, body)


def _crude_cell(row: dict) -> str:
    """The crude model, and the training set when it is not March."""
    cell = row["crude_model"].replace("_", " ")
    training = row.get("training", "march")
    if training == "march-1-21":
        return cell + ", March 1-21 → March 22-31"
    return cell + (f", {training} set" if training != "march" else "")


def _dgp_cell(row: dict) -> str:
    """DGP r², and without the hours whose sun passes a window edge when there are any."""
    cell = f"{row['dgp_r2']:.3f}"
    if row.get("edge_hours"):
        cell += f" ({row['dgp_r2_clear']:.3f} without {row['edge_hours']} h of sun at an edge)"
    return cell


def _check_table(rows: list[dict]) -> str:
    """What the crude-model check of ``ndfield train`` found, per room and crude model."""
    from ndfield.model.learn.crude.check import CrudeCheck

    body = []
    for r in rows:
        if "crude_check" not in r or r.get("training", "march") != "march":
            continue  # what the March month says
        found = CrudeCheck.from_dict(r["crude_check"])
        fit = r.get("room_fit")
        fitted = "<br>".join(fit["changes"]) or "nothing" if fit else "not measured"
        body.append(
            [
                r["room"], _crude_cell(r), fitted,
                "<br>".join(found.lines()), "<br>".join(found.warnings) or "none",
            ]
        )  # fmt: skip
    header = ["room", "crude model", "fitted to the captures", "the captures say", "warnings"]
    return markdown_table(header, body)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--room", choices=sorted(ROOMS), action="append")
    parser.add_argument(
        "--crude-model", choices=("exact", "by_eye", "by_eye_furnished"), action="append"
    )
    parser.add_argument("--variant", choices=VARIANTS, action="append")
    parser.add_argument("--preset", default="fast")
    parser.add_argument("--budget-s", type=float, default=600.0)
    parser.add_argument("--no-write", action="store_true", help="print only, do not update docs")
    parser.add_argument("--json", type=Path, help="append each result to this JSON-lines file")
    parser.add_argument(
        "--year", action="store_true", help="also time predicting the year (the default target)"
    )
    parser.add_argument(
        "--partial", action="store_true", help="also score rooms whose renders are incomplete"
    )
    parser.add_argument(
        "--from-json", type=Path, help="write the tables from the results of a --json run"
    )
    parser.add_argument(
        "--training", choices=TRAININGS, default="march", help="the hours that train"
    )
    args = parser.parse_args(argv)
    if args.from_json:
        rows = [json.loads(line) for line in args.from_json.read_text().splitlines() if line]
        _write(rows, args)
        return 0
    folder = ROOT / "bench-out" / "model_rooms"
    folder.mkdir(parents=True, exist_ok=True)
    rooms = []
    for room in args.room or ROOMS:
        missing = _missing_renders(room, folder, args.training)
        if missing and not args.partial:
            print(f"{room}: skipped, {missing} (--partial scores what is packed)", flush=True)
        else:
            rooms.append(room)
    rows = []
    for room in rooms:
        furnished = ("by_eye_furnished",) if ROOMS[room].furnished else ()
        for crude_model in args.crude_model or ("exact", "by_eye", *furnished):
            case = prepare(room, crude_model, folder, args.training)
            for variant in args.variant or VARIANTS:
                rows.append(run(case, variant, args.preset, args.budget_s, args.year))
                print(json.dumps(rows[-1]), flush=True)
                if args.json:
                    with open(args.json, "a") as handle:
                        handle.write(json.dumps(rows[-1]) + "\n")
    _write(rows, args)
    return 0


def _write(rows: list[dict], args: argparse.Namespace) -> None:
    """Print the tables and (unless ``--no-write``) put them in docs/benchmarks.md."""
    print(_table(rows))
    checks = _check_table(rows)
    print(checks)
    if not args.no_write and rows:
        update_section(
            "model-rooms",
            "## The model on Radiance-rendered rooms (benchmarks/model_rooms.py)\n\n"
            f"Reproduce: `python -m benchmarks.model_rooms --budget-s {args.budget_s:g} --year`.  "
            + machine_line()
            + "  The March renders of each room (every hour with the sun above 5°, as "
            "calibrated captures would hold them; the fast settings) teach each variant with "
            "the crude model named: exact, by eye, or by eye furnished (the by-eye model with "
            "the furniture that `ndfield train`'s warning pointed at added, measured by eye).  "
            "The test hours of the other months are scored against the Radiance truth of "
            "`benchmarks/validation_rooms.py`, every one at its reference settings "
            "(solid-angle-weighted log10 "
            "MSE; DGP of 10 horizontal views by evalglare's algorithm, r² and the share of "
            "(hour, view) pairs in the same class; the MSE of hours flagged as outside the "
            "training conditions over the others).  Where some test hours have the sun "
            "passing a window's edge within 10 cm as the crude model has it (`sun_at_edge`, "
            "whether the sun is seen rests on the edges written by hand), the DGP r² of the "
            "other hours follows in brackets.  Rows marked *9-day set* train on the hours "
            "of Liu's 9-day set instead of March (Mar 19-21, Jun 20-22, Dec 20-22; "
            "`--training 9-day`; the 1-4 test hours in those days are not scored), rows "
            "marked *june set* or *december set* on every hour of that month "
            "(`--training june`; its 8-15 test hours are not scored), rows marked *March "
            "1-21 → March 22-31* on March's first three weeks, scored on its last days "
            "(`--training march-1-21`).  "
            "Variants: the crude render alone "
            "(physics, nothing learned); its light paths' gains fitted to the month (the "
            "default, no network); the network of Liu (2019) on the absolute luminance; a "
            "network on the log ratio to the crude render; a network on the log ratio to the "
            f"path-gains render (networks: `{args.preset}` preset, {args.budget_s:g} s "
            "training budget, early stopping on held-out captures).\n\n"
            + _table(rows)
            + "\n\nWhat `ndfield train` reports about each crude model from the same March "
            "renders: what the room fit changed (the glazing's fall-off, the buildings "
            "outside), then, on the fitted model, the glazing fitted from the pixels that "
            "see the sky through the window, apparent reflectances and sun patches the "
            "captures never show:\n\n" + checks,
        )


if __name__ == "__main__":
    raise SystemExit(main())
