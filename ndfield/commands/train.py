"""``ndfield train``: learn what the crude room model gets wrong from a month of captures."""

from __future__ import annotations

import argparse
import re
from pathlib import Path
from typing import TYPE_CHECKING

from ndfield import exit_status
from ndfield.commands.common import Number, output_file, seed

if TYPE_CHECKING:
    from ndfield.model.learn.workflow import TrainOptions

#: ``--target`` choices (as :data:`ndfield.model.learn.crude.base.TARGETS`, not imported here
#: so that ``--help`` stays fast).
TARGETS = ("path_gains", "path_gains_net", "log_ratio", "absolute")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "train",
        help="learn what the crude room model gets wrong from calibrated panoramas",
        description=(
            "Fit a model of the room to a project's calibrated panoramas "
            "(PROJECT/panoramas/index.csv, or any panorama folder with --panoramas). By "
            "default (--target path_gains) the crude model's render of each hour, split by "
            "the light's path, gets gains fitted to the captures, and no network is trained; "
            "the other targets train the two-branch dense network (Liu 2019) as well or "
            "instead. The sky, sun and crude room come from the site file. An interrupted "
            "network training resumes from its checkpoint."
        ),
    )
    parser.add_argument("project", help="project folder")
    parser.add_argument("--site", required=True, help="site file (TOML)")
    parser.add_argument("--panoramas", help="panorama folder with index.csv")
    choose = parser.add_mutually_exclusive_group()
    choose.add_argument(
        "--set", dest="selection", help="training hours: month:M, 9day, 12day, 4day or kmeans:N"
    )
    choose.add_argument(
        "--kmeans",
        type=Number(int, 1, 100_000),
        metavar="N",
        help="k-means over sun and sky, N hours",
    )
    parser.add_argument("--from", dest="start", help="first day YYYY-MM-DD")
    parser.add_argument("--to", dest="end", help="last day YYYY-MM-DD")
    parser.add_argument(
        "--preset",
        default="fast",
        choices=("fast", "balanced", "paper"),
        help="network size and schedule (speed vs accuracy)",
    )
    parser.add_argument(
        "--target",
        default="path_gains",
        choices=TARGETS,
        help=(
            "what the captures teach: path_gains (default) fits gains on the crude model's light "
            "paths, no network; path_gains_net adds a network on their log ratio; log_ratio: a "
            "network on the log ratio to the crude render; absolute: a network of the luminance"
        ),
    )
    parser.add_argument("--resolution", default="128x64", help="panorama size WxH (W = 2H)")
    parser.add_argument("--budget", help="wall-clock budget, e.g. 600s, 10m, 1h")
    parser.add_argument(
        "--epochs",
        type=Number(int, 1, 1_000_000),
        help="at most this many epochs (default: preset)",
    )
    parser.add_argument(
        "--out", type=output_file, help="model file (default PROJECT/model.ndmodel)"
    )
    parser.add_argument("--seed", type=seed, default=0)
    parser.add_argument("--device", help="torch device (default: cuda if present, else cpu)")
    parser.add_argument(
        "--keep-room",
        action="store_true",
        help="keep the site file's glazing fall-off and outside boxes as written (default: "
        "fitted to the captures where they predict held-out days better)",
    )
    parser.add_argument("--restart", action="store_true", help="ignore an existing checkpoint")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run, lock="project")


def parse_budget(text: str | None) -> float | None:
    """``"90s"``, ``"10m"``, ``"1.5h"`` or plain seconds -> seconds."""
    from ndfield.cli import CliError

    if text is None:
        return None
    match = re.fullmatch(r"\s*([0-9]*\.?[0-9]+)\s*([smh]?)\s*", text)
    if not match:
        raise CliError(f"--budget {text!r}: expected e.g. 600s, 10m or 1h")
    return float(match.group(1)) * {"": 1, "s": 1, "m": 60, "h": 3600}[match.group(2)]


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ndfield.cli import CliError
    from ndfield.io.panorama_folder import PanoramaFolderError
    from ndfield.model.inputs.room import RoomModelError
    from ndfield.model.inputs.site import SiteError, read_site
    from ndfield.model.inputs.weather import WeatherFormatError
    from ndfield.model.learn.selection import SelectionError
    from ndfield.model.learn.train import PRESETS
    from ndfield.model.learn.workflow import train_from_folder
    from ndfield.progress import should_show_progress

    project = Path(args.project)
    folder = Path(args.panoramas) if args.panoramas else _default_panoramas(project)
    options = _train_options(args, project)
    if args.restart:
        options.checkpoint.unlink(missing_ok=True)
    bar = tqdm(
        total=args.epochs or PRESETS[args.preset].max_epochs,
        unit="epoch",
        desc="train",
        disable=not should_show_progress(args.quiet) or args.target == "path_gains",
    )

    def on_epoch(epoch: int, train_loss: float, val_loss: float, eta_s: float) -> None:
        bar.update(1)
        bar.set_postfix(loss=f"{train_loss:.4f}", val=f"{val_loss:.4f}", eta=f"{eta_s:.0f}s")

    try:
        site = read_site(args.site)
        project.mkdir(parents=True, exist_ok=True)
        model, log = train_from_folder(folder, site, options, on_epoch=on_epoch)
    except (
        SiteError,
        RoomModelError,
        WeatherFormatError,
        PanoramaFolderError,
        SelectionError,
        OSError,
        ValueError,
    ) as error:
        raise CliError(str(error)) from None
    finally:
        bar.close()
    out = Path(args.out) if args.out else project / "model.ndmodel"
    model.save(out)
    options.checkpoint.unlink(missing_ok=True)
    print(_summary(model.info, log.stopped_because))
    print("\n".join(_room_fit_lines(model.info.get("room_fit"))))
    print("\n".join(_crude_check_lines(model.info.get("crude_check"))))
    print("\n".join(_sun_at_edge_lines(model.info)))
    print(f"model: {out}")
    return exit_status.OK


def _train_options(args: argparse.Namespace, project: Path) -> TrainOptions:
    """The training options the arguments ask for (checkpoint in the project)."""
    from ndfield.commands.common import parse_date_range, parse_panorama_size
    from ndfield.model.learn.workflow import TrainOptions

    width, _ = parse_panorama_size(args.resolution)
    start, end = parse_date_range(args)
    return TrainOptions(
        width=width,
        preset=args.preset,
        selection=f"kmeans:{args.kmeans}" if args.kmeans else args.selection,
        start=start,
        end=end,
        budget_s=parse_budget(args.budget),
        max_epochs=args.epochs,
        seed=args.seed,
        device=args.device,
        checkpoint=project / "model.ckpt.pt",
        target=args.target,
        fit_room=not args.keep_room,
    )


def _summary(info: dict, stopped_because: str) -> str:
    """One line on what was trained."""
    if info["target"] == "path_gains":
        pooled = ", ".join(f"{k} {v:.3f}" for k, v in info["pooled_gains"].items())
        held_out = info["best_validation_loss"]
        error = "no day held out" if held_out is None else f"held-out log10 MSE {held_out:.4g}"
        return (
            f"fitted path gains on {info['training_hours']} hours (pooled: {pooled}; "
            f"ridge {info['ridge_h']:g} h), {error}"
        )
    return (
        f"trained on {info['training_hours']} hours (validation {info['validation_hours']}), "
        f"{info['epochs']} epochs, best validation loss {info['best_validation_loss']:.4g} "
        f"({stopped_because}); gamma {info['gamma']:.3f}, sun branch "
        f"{'on' if info['sun_branch'] else 'off (no direct sun enters)'}, "
        f"{info['sky_pixels']} sky pixels from the sky map"
    )


def _room_fit_lines(fit: dict | None) -> list[str]:
    """What the captures changed in the crude model (glazing fall-off, buildings outside)."""
    if not fit:
        return []
    if not fit["held_out_mse"]:
        return ["crude model as written: one day of captures, no day to hold out for a fit"]
    if not fit["changes"]:
        return ["crude model fitted: the site file's glazing and outside boxes predict best"]
    mse = fit["held_out_mse"]
    return [f"crude model fitted: {change}" for change in fit["changes"]] + [
        f"crude model fitted: held-out log10 MSE {mse['given']:.2e} as given, "
        f"{mse['fitted']:.2e} fitted"
    ]


def _sun_at_edge_lines(info: dict) -> list[str]:
    """How many hours of the year the window edges as written decide whether the sun is seen."""
    hours = info.get("sun_at_edge_hours")
    if not hours:
        return []
    return [
        f"{hours} of the year's {info['year_hours']} daylight hours have the sun within 10 cm "
        "of a window's edge as the site file draws it: whether it is seen then, and most of "
        "those hours' glare, rests on the edges (flagged sun_at_edge in the predictions); "
        "measure them to the centimetre"
    ]


def _crude_check_lines(check: dict | None) -> list[str]:
    """What the captures said about the crude model, and its warnings."""
    from ndfield.model.learn.crude.check import CrudeCheck

    if not check:
        return []
    found = CrudeCheck.from_dict(check)
    return [f"crude model: {line}" for line in found.lines()] + [
        f"warning: {w}" for w in found.warnings
    ]


def _default_panoramas(project):  # noqa: ANN001, ANN202 - Path in, Path out
    """PROJECT/panoramas when it has an index, else PROJECT itself."""
    candidate = project / "panoramas"
    return candidate if (candidate / "index.csv").exists() else project
