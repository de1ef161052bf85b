"""The steps of one room, as the single commands run them, skipped when already done.

Each step calls the library functions behind its command:

=========  ================================================  ==========================
step       library call                                      output in PROJECT
=========  ================================================  ==========================
train      :func:`ndfield.model.learn.workflow.train_from_folder`  ``model.ndmodel``
predict    :func:`ndfield.model.learn.workflow.predict_site`       ``predictions/``
glare      :func:`ndfield.model.glare.annual.glare_for_project`    ``glare/dgp.csv``
report     :func:`ndfield.model.glare.report.write_report`         ``report/``
=========  ================================================  ==========================

A step whose stamp (:mod:`ndfield.campaign.stamps`) matches its inputs is
skipped.  Outputs replace the old ones only when complete: files are written
atomically, folders are written to ``PROJECT/.campaign/staging-<step>`` and
renamed into place, so a killed worker leaves the previous outputs (or none),
never half of new ones.

Public objects
--------------
* :class:`StepResult` - what a step did
* :class:`RoomStepError` - a step that failed (names the room and the step)
* :func:`run_step` - run one step of one room (the task the scheduler runs)
* :func:`step_inputs` - the digest that decides whether a step is done
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import resource
import shutil
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from ndfield.campaign.config import RoomSpec
from ndfield.campaign.stamps import STAMP_FOLDER, current_stamp, inputs_digest, write_stamp

__all__ = ["StepResult", "RoomStepError", "run_step", "step_inputs", "STEP_OUTPUTS"]

#: Output of each step, relative to the project folder.
STEP_OUTPUTS = {
    "train": "model.ndmodel",
    "predict": "predictions",
    "glare": "glare/dgp.csv",
    "report": "report",
}


class RoomStepError(RuntimeError):
    """A step of a room failed; the message names the room, the step and the cause."""


@dataclasses.dataclass(frozen=True)
class StepResult:
    """What one step of one room did.

    Attributes
    ----------
    room, step : str
    skipped : bool
        True when the outputs were already complete and current.
    seconds : float
        Wall-clock time of the step [s].
    peak_rss_mb : float
        Peak resident memory of the worker process so far [MiB].
    pid : int
        Process that ran the step.
    """

    room: str
    step: str
    skipped: bool
    seconds: float
    peak_rss_mb: float
    pid: int


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: kB


@contextlib.contextmanager
def _threads(count: int) -> Iterator[None]:
    """At most ``count`` threads in torch, BLAS/OpenMP pools and OpenCV."""
    import cv2
    import torch
    from threadpoolctl import threadpool_limits

    before = torch.get_num_threads(), cv2.getNumThreads()
    torch.set_num_threads(count)
    cv2.setNumThreads(count)
    try:
        with threadpool_limits(limits=count):
            yield
    finally:
        torch.set_num_threads(before[0])
        cv2.setNumThreads(before[1])


def _panorama_files(folder: Path) -> list[Path]:
    """The index of a panorama folder and every file it names."""
    from ndfield.io.panorama_folder import read_index

    files = [folder / "index.csv"]
    for record in read_index(folder):
        files += [p for p in (record.file, record.sunpatch, record.skymap, record.valid) if p]
    return files


def _site_files(room: RoomSpec) -> list[Path]:
    from ndfield.model.inputs.site import read_site

    site = read_site(room.site)
    return [room.site] + ([site.weather_path] if site.weather_path else [])


def step_inputs(room: RoomSpec, step: str) -> str:
    """Digest of everything ``step`` of ``room`` reads: files and options."""
    project = room.project
    if step == "train":
        files = _site_files(room) + _panorama_files(room.panorama_folder)
        keys = (
            "resolution", "preset", "target", "keep_room", "training_set", "epochs", "budget_s",
            "seed",
        )  # fmt: skip
    elif step == "predict":
        files = [project / STEP_OUTPUTS["train"], *_site_files(room)]
        keys = ("weather_year", "predict_from", "predict_to")
    elif step == "glare":
        files = [project / STEP_OUTPUTS["predict"]]
        keys = ("views", "glare_size_px")
    else:
        captures = room.panorama_folder
        files = [project / STEP_OUTPUTS["glare"], project / STEP_OUTPUTS["predict"], room.site]
        files += _panorama_files(captures) if (captures / "index.csv").exists() else []
        keys = ("schedule", "views", "glare_size_px", "fisheye_px", "worst")
    options = {"step": step, **{key: getattr(room, key) for key in keys}}
    return inputs_digest(files, options)


def _staging(project: Path, step: str) -> Path:
    staging = project / STAMP_FOLDER / f"staging-{step}"
    shutil.rmtree(staging, ignore_errors=True)
    staging.parent.mkdir(parents=True, exist_ok=True)
    return staging


def _swap_in(staging: Path, final: Path) -> None:
    """Put a complete folder in place of ``final`` (the old one is removed after)."""
    old = final.parent / STAMP_FOLDER / f"old-{final.name}"
    shutil.rmtree(old, ignore_errors=True)
    if final.exists():
        os.replace(final, old)
    os.replace(staging, final)
    shutil.rmtree(old, ignore_errors=True)


def _train(room: RoomSpec) -> None:
    from ndfield.model.inputs.site import read_site
    from ndfield.model.learn.workflow import TrainOptions, train_from_folder

    options = TrainOptions(
        width=room.width_px,
        preset=room.preset,
        target=room.target,
        fit_room=not room.keep_room,
        selection=room.training_set,
        budget_s=room.budget_s,
        max_epochs=room.epochs,
        seed=room.seed,
    )
    model, _ = train_from_folder(room.panorama_folder, read_site(room.site), options)
    model.save(room.project / STEP_OUTPUTS["train"])


def _predict(room: RoomSpec) -> None:
    from ndfield.model.inputs.site import read_site
    from ndfield.model.learn.model_file import TrainedModel
    from ndfield.model.learn.workflow import predict_site

    model = TrainedModel.load(room.project / STEP_OUTPUTS["train"])
    site = read_site(room.site)
    staging = _staging(room.project, "predict")
    store = predict_site(
        model,
        site,
        staging,
        start=room.predict_from,
        end=room.predict_to,
        weather=site.weather(year=room.weather_year),
    )
    if len(store) == 0:
        raise ValueError(
            f"{room.site}: no daylight hour of the weather file between "
            f"{room.predict_from or 'its start'} and {room.predict_to or 'its end'} "
            "(set weather_year to the calendar year of predict_from/predict_to)"
        )
    _swap_in(staging, room.project / STEP_OUTPUTS["predict"])


def _glare(room: RoomSpec) -> None:
    from ndfield.model.glare.annual import glare_for_project

    glare_for_project(room.project, n_views=room.views, size_px=room.glare_size_px)


def _report(room: RoomSpec) -> None:
    from ndfield.model.glare.report import write_report
    from ndfield.model.glare.summary import parse_schedule
    from ndfield.model.inputs.site import read_site

    schedule = parse_schedule(room.schedule, read_site(room.site).time_zone)
    staging = _staging(room.project, "report")
    captures = room.panorama_folder
    write_report(
        room.project,
        staging,
        captures=captures if (captures / "index.csv").exists() else None,
        schedule=schedule,
        n_worst=room.worst,
        n_views=room.views,
        size_px=room.glare_size_px,
        fisheye_px=room.fisheye_px,
    )
    _swap_in(staging, room.project / STEP_OUTPUTS["report"])


_RUNNERS: dict[str, Callable[[RoomSpec], None]] = {
    "train": _train,
    "predict": _predict,
    "glare": _glare,
    "report": _report,
}


def _describe(error: BaseException) -> str:
    """The message of an expected error; the type too for anything else."""
    from ndfield.io.panorama_folder import PanoramaFolderError
    from ndfield.model.glare.annual import GlareTableError
    from ndfield.model.inputs.room import RoomModelError
    from ndfield.model.inputs.site import SiteError
    from ndfield.model.inputs.weather import WeatherFormatError
    from ndfield.model.learn.model_file import ModelFileError

    expected = (
        SiteError,
        RoomModelError,
        WeatherFormatError,
        PanoramaFolderError,
        ModelFileError,
        GlareTableError,
        FileNotFoundError,
    )
    return str(error) if isinstance(error, expected) else f"{type(error).__name__}: {error}"


def run_step(
    step: str, room: RoomSpec, threads: int = 1, *after: object, run: str = ""
) -> StepResult:
    """Run ``step`` of ``room`` unless its outputs are complete and current.

    Parameters
    ----------
    step : str
        One of :data:`ndfield.campaign.config.STEPS`.
    room : RoomSpec
        The room.
    threads : int
        Threads the step may use (torch, BLAS, OpenCV) [-].
    *after
        Results of the steps this one waits for (only ordering; ignored).
    run : str
        Identifier of this campaign run.  A step found done *by this run*
        (Dask recomputes a task whose result was held by a worker that died)
        reports the original run, not a skip.

    Returns
    -------
    StepResult

    Raises
    ------
    RoomStepError
        When the step fails; the message names the room, the step and the cause.
    """
    began = time.perf_counter()
    try:
        inputs = step_inputs(room, step)
        stamp = current_stamp(room.project, step, inputs)
        if stamp is None:
            room.project.mkdir(parents=True, exist_ok=True)
            with _threads(max(1, threads)):
                _RUNNERS[step](room)
            seconds = time.perf_counter() - began
            info = {"run": run, "seconds": seconds, "pid": os.getpid()}
            write_stamp(room.project, step, inputs, [room.project / STEP_OUTPUTS[step]], info)
            return StepResult(room.name, step, False, seconds, _peak_rss_mb(), os.getpid())
    except Exception as error:  # noqa: BLE001 - every failure is the room's, named
        raise RoomStepError(f"{room.name}: {step}: {_describe(error)}") from None
    info = stamp.get("info", {})
    if run and info.get("run") == run:
        return StepResult(room.name, step, False, info["seconds"], _peak_rss_mb(), info["pid"])
    return StepResult(
        room.name, step, True, time.perf_counter() - began, _peak_rss_mb(), os.getpid()
    )
