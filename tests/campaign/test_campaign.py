"""``ndfield campaign`` on a 2-worker LocalCluster: equal outputs, resume, isolation, lost workers.

One campaign of three tiny synthetic rooms (16x8 panoramas, two captured
days, one epoch, a week predicted) is run once and checked from every side,
since a cluster and three trainings are the expensive part.
"""

from __future__ import annotations

import dataclasses
import os
import re
import shutil
from datetime import date
from pathlib import Path

import numpy as np
import pytest
import torch
from distributed import LocalCluster
from threadpoolctl import threadpool_limits

from ndfield import exit_status
from ndfield.campaign.cluster import local_layout, open_client
from ndfield.campaign.config import read_campaign
from ndfield.campaign.runner import run_campaign
from ndfield.campaign.stamps import file_digests
from ndfield.campaign.steps import RoomStepError, run_step
from ndfield.campaign.summary import RoomSummary, write_campaign_summary
from ndfield.cli import main
from ndfield.model.glare.annual import glare_for_project
from ndfield.model.glare.report import write_report
from ndfield.model.glare.summary import parse_schedule
from ndfield.model.inputs.site import read_site
from ndfield.model.learn.model_file import TrainedModel
from ndfield.model.learn.predict import PredictionStore
from ndfield.model.learn.workflow import TrainOptions, predict_site, train_from_folder
from ndfield.synthetic.campaign import write_synthetic_campaign
from tests.chromium import image_states, requires_chromium

SMALL = """predict_from = 2026-06-01
predict_to = 2026-06-07
views = 2
glare_size_px = 16
fisheye_px = 16
worst = 1
"""
KILLED_STEP = ("room02", "predict")


def _kill_once(step: str, room, threads: int, *after, run: str):  # noqa: ANN001 - RoomSpec
    """The campaign's task, but the first try of room02's predict kills its worker."""
    marker = room.project.parents[1] / "killed-worker.txt"
    if (room.name, step) == KILLED_STEP and not marker.exists():
        marker.write_text(str(os.getpid()))
        os._exit(1)  # the worker process dies mid-task, as on a node failure
    return run_step(step, room, threads, *after, run=run)


def _write_campaign(root: Path) -> Path:
    path = write_synthetic_campaign(
        root, 3, width_px=16, start=date(2026, 3, 1), end=date(2026, 3, 2), epochs=1
    )
    path.write_text(path.read_text().replace("[defaults]\n", "[defaults]\n" + SMALL))
    return path


def _break_site(site: Path) -> str:
    good = site.read_text()
    site.write_text(re.sub(r"^latitude = .*$", "latitude = 123.0", good, flags=re.M))
    return good


def _steps_one_by_one(room, out: Path, threads: int) -> None:  # noqa: ANN001 - RoomSpec
    """The room's steps as ``ndfield train/predict/glare/report`` call the library."""
    torch.set_num_threads(threads)
    site = read_site(room.site)
    options = TrainOptions(
        width=room.width_px,
        preset=room.preset,
        selection=room.training_set,
        max_epochs=room.epochs,
        seed=room.seed,
    )
    with threadpool_limits(limits=threads):
        model, _ = train_from_folder(room.panorama_folder, site, options)
    model.save(out / "model.ndmodel")
    model = TrainedModel.load(out / "model.ndmodel")
    weather = site.weather(year=room.weather_year)
    start, end = room.predict_from, room.predict_to
    with threadpool_limits(limits=threads):  # BLAS sums in another order with more threads
        predict_site(model, site, out / "predictions", start=start, end=end, weather=weather)
    glare_for_project(out, n_views=room.views, size_px=room.glare_size_px)
    write_report(
        out,
        captures=room.panorama_folder,
        schedule=parse_schedule(room.schedule, site.time_zone),
        n_worst=room.worst,
        n_views=room.views,
        size_px=room.glare_size_px,
        fisheye_px=room.fisheye_px,
    )


def _assert_same_outputs(campaign_project: Path, direct: Path) -> None:
    ran, alone = (TrainedModel.load(p / "model.ndmodel") for p in (campaign_project, direct))
    assert (ran.net is None) == (alone.net is None) and ran.target == alone.target
    if alone.net is not None:
        state = alone.net.state_dict()
        for name, tensor in ran.net.state_dict().items():
            assert torch.equal(tensor, state[name]), name
    if alone.path_gains is not None:
        for name, gains in alone.path_gains.gains.items():
            np.testing.assert_array_equal(ran.path_gains.gains[name], gains, err_msg=name)
    strip = {"seconds"}  # wall-clock time of the training
    assert {k: v for k, v in ran.info.items() if k not in strip} == {
        k: v for k, v in alone.info.items() if k not in strip
    }
    stores = [PredictionStore(p / "predictions") for p in (campaign_project, direct)]
    assert stores[0].index == stores[1].index
    for i in range(len(stores[0])):
        np.testing.assert_array_equal(stores[0].read(i), stores[1].read(i))
    for name in ("glare/dgp.csv", "report/glare_summary.csv", "report/dgp.csv"):
        assert (campaign_project / name).read_bytes() == (direct / name).read_bytes(), name
    files = [{p.name for p in (root / "report").iterdir()} for root in (campaign_project, direct)]
    assert files[0] == files[1]


def test_campaign_on_two_workers(tmp_path, capsys):
    path = _write_campaign(tmp_path)
    good_site = _break_site(tmp_path / "rooms" / "room03" / "site.toml")
    campaign = read_campaign(path)
    lines: list[str] = []
    with open_client(rooms=3, workers=2) as (client, threads):
        assert len(client.scheduler_info(n_workers=-1)["workers"]) == 2
        assert threads == local_layout(3, 2)[1]
        outcomes = run_campaign(campaign, client, threads, say=lines.append, runner=_kill_once)
    by_name = {o.room.name: o for o in outcomes}

    # A broken room is named with its step and cause; the other rooms finish.
    assert by_name["room03"].error.startswith("room03: train: ")
    assert "site.toml" in by_name["room03"].error and "latitude" in by_name["room03"].error
    assert any("room03 train: FAILED" in line for line in lines)
    for name in ("room01", "room02"):
        assert by_name[name].error is None
        assert [r.step for r in by_name[name].results] == list(campaign.steps)
        assert not any(r.skipped for r in by_name[name].results)
    assert len(lines) == 9  # 8 steps of the good rooms, and room03's failing one

    # The worker killed mid-task was replaced and the task ran again elsewhere.
    killed_pid = int((tmp_path / "killed-worker.txt").read_text())
    predict = next(r for r in by_name["room02"].results if r.step == "predict")
    assert predict.pid != killed_pid
    assert not (tmp_path / "rooms" / "room02" / ".campaign" / "staging-predict").exists()

    # Every room's outputs equal those of its steps run one by one.
    for room in campaign.rooms[:2]:
        direct = tmp_path / "direct" / room.name
        direct.mkdir(parents=True)
        _steps_one_by_one(room, direct, threads)
        _assert_same_outputs(room.project, direct)

    # A rerun (here on an existing scheduler) does nothing for the rooms that are done,
    # and still names the broken one.
    projects = [room.project for room in campaign.rooms[:2]]
    before = {p: {f: os.stat(p / f).st_mtime_ns for f in file_digests(p, p)} for p in projects}
    capsys.readouterr()
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False) as running:
        code = main(["campaign", str(path), "--scheduler", running.scheduler_address])
    assert code == exit_status.PROBLEMS
    out, err = capsys.readouterr()
    assert out.count(": up to date") == 8 and "2 already up to date" in out
    assert "room03: train:" in err and "latitude" in err
    after = {p: {f: os.stat(p / f).st_mtime_ns for f in file_digests(p, p)} for p in projects}
    assert after == before

    # The summary: one row per room and view, the broken room with its error.
    rows = (tmp_path / "summary" / "summary.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 2 + 1
    assert rows[-1].startswith("room03,") and "latitude" in rows[-1]
    page = (tmp_path / "summary" / "index.html").read_text()
    assert 'href="../rooms/room01/report/index.html"' in page and "rooms.png" in page

    # Repaired, only the broken room runs.
    (tmp_path / "rooms" / "room03" / "site.toml").write_text(good_site)
    assert main(["campaign", str(path), "--workers", "2"]) == exit_status.OK
    out = capsys.readouterr().out
    assert out.count(": up to date") == 8 and out.count("done in") == 4
    rows = (tmp_path / "summary" / "summary.csv").read_text().splitlines()
    assert len(rows) == 1 + 3 * 2 and all(row.endswith(",ok") for row in rows[1:])

    # A step that fails half-way leaves the previous outputs in place.
    room = dataclasses.replace(campaign.rooms[0], predict_to=date(2026, 6, 3))
    previous = file_digests(room.project / "predictions", room.project)
    _predict_that_dies = _failing_predict(room.project)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr("ndfield.model.learn.workflow.predict_site", _predict_that_dies)
        with pytest.raises(RoomStepError, match="room01: predict: OSError: disk full"):
            run_step("predict", room, 1)
    assert file_digests(room.project / "predictions", room.project) == previous


def _failing_predict(project: Path):
    def predict_that_dies(model, site, out_dir, **options):  # noqa: ANN001, ANN202
        shutil.copytree(project / "predictions", out_dir)
        (Path(out_dir) / "chunks" / "half-written.npy").write_bytes(b"\x93NUMPY")
        raise OSError("disk full")

    return predict_that_dies


def _fake_room(tmp_path: Path, name: str, autonomy: float) -> RoomSummary:
    report = tmp_path / "rooms" / name / "report" / "index.html"
    report.parent.mkdir(parents=True)
    report.write_text("<html></html>")
    views = [
        {
            "view": str(v),
            "yaw_deg": str(180 * v),
            "occupied_hours": "100",
            "glare_autonomy": f"{autonomy - 0.1 * v:.4f}",
            "occupied_imperceptible": "0.7000",
            "occupied_perceptible": "0.1000",
            "occupied_disturbing": "0.1000",
            "occupied_intolerable": "0.1000",
            "dgp_5pct": "0.4200",
            "en17037_rating": "minimum",
        }
        for v in range(2)
    ]
    return RoomSummary(name, views, 120, 7, 0.05, report, "ok", sun_at_edge_hours=3)


def test_summary_lists_rooms_and_failures(tmp_path):
    rooms = [_fake_room(tmp_path, "north", 0.9), _fake_room(tmp_path, "south", 0.6)]
    rooms.append(RoomSummary("east", [], None, None, None, None, "east: train: bad site"))
    index = write_campaign_summary(rooms, tmp_path / "summary")
    rows = (tmp_path / "summary" / "summary.csv").read_text().splitlines()
    assert rows[0].split(",")[:5] == ["room", "view", "yaw_deg", "occupied_hours", "glare_autonomy"]
    assert len(rows) == 1 + 2 + 2 + 1
    assert rows[1].split(",")[-6:] == [
        "120", "7", "3", "0.05", "../rooms/north/report/index.html", "ok"
    ]  # fmt: skip
    assert rows[-1].startswith("east,,") and rows[-1].endswith("east: train: bad site")
    page = index.read_text()
    assert page.count("<tr>") == 1 + 4 and "80.0" in page and "east: train: bad site" in page
    assert (tmp_path / "summary" / "rooms.png").read_bytes()[:4] == b"\x89PNG"


@requires_chromium
def test_summary_loads_in_headless_chromium(tmp_path):
    rooms = [_fake_room(tmp_path, "north", 0.9), _fake_room(tmp_path, "south", 0.6)]
    index = write_campaign_summary(rooms, tmp_path / "summary")
    checks = image_states(index, tmp_path / "chromium")
    assert checks == {"rooms.png": "ok"}


def test_campaign_command_errors(tmp_path, capsys):
    assert main(["campaign", str(tmp_path / "missing.toml")]) == exit_status.FAILED
    assert "no such campaign file" in capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:  # counts are checked by the parser
        main(["campaign", str(tmp_path / "c.toml"), "--workers", "0"])
    assert stop.value.code == exit_status.USAGE
    assert "--workers" in capsys.readouterr().err
