"""Tests for ndfield/synthetic/campaign.py and ``ndfield synth-campaign``."""

from __future__ import annotations

import pytest

from ndfield.campaign.config import read_campaign
from ndfield.cli import main
from ndfield.io.panorama_folder import read_index
from ndfield.model.inputs.site import read_site
from ndfield.synthetic.campaign import synthetic_rooms


def test_rooms_differ_in_every_varied_parameter():
    rooms = synthetic_rooms(6, seed=3)
    for field in ("front_azimuth_deg", "depth_m", "window_width_m", "latitude_deg"):
        assert len({getattr(room, field) for room in rooms}) == 6, field
    assert all(abs(room.latitude_deg - 36.10) <= 1.5 for room in rooms)
    assert all(0 < room.camera_m[1] < room.depth_m for room in rooms)
    assert synthetic_rooms(6, seed=3) == rooms
    assert [room.desks for room in rooms] == [0, 1, 2, 3, 0, 1]
    with pytest.raises(ValueError, match="--rooms"):
        synthetic_rooms(0)


def test_synth_campaign_writes_projects_ready_to_train(tmp_path, capsys):
    out = tmp_path / "c"
    argv = ["synth-campaign", str(out), "--rooms", "2", "--size", "16x8"]
    code = main([*argv, "--from", "2026-03-01", "--to", "2026-03-01", "--epochs", "2"])
    assert code == 0
    campaign = read_campaign(out / "campaign.toml")
    assert [room.name for room in campaign.rooms] == ["room01", "room02"]
    headings = set()
    for room in campaign.rooms:
        assert room.epochs == 2 and room.resolution == "16x8" and room.weather_year == 2026
        site = read_site(room.site)  # the weather file resolves, the room is valid
        headings.add(site.camera_heading_deg)
        records = read_index(room.panorama_folder)
        assert len(records) >= 8 and all(r.sunpatch and r.skymap for r in records)
        assert {r.time.date().isoformat() for r in records} == {"2026-03-01"}
    assert len(headings) == 2
    desks = [len(read_site(room.site).room().boxes) for room in campaign.rooms]
    assert desks == [0, 1]  # and room02's desk is inside its room (read_site checks)
    assert "campaign file" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--rooms", "1", "--size", "16x16"], "width = 2 x height"),
        (["--rooms", "1", "--from", "2026-03-05", "--to", "2026-03-01"], "before --from"),
        (["--rooms", "1", "--from", "March"], "--from/--to"),
    ],
)
def test_synth_campaign_bad_options(tmp_path, capsys, extra, message):
    assert main(["synth-campaign", str(tmp_path / "c"), *extra]) == 1
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("extra", [["--rooms", "0"], ["--rooms", "2", "--epochs", "0"]])
def test_synth_campaign_counts_are_checked_by_the_parser(tmp_path, capsys, extra):
    with pytest.raises(SystemExit) as stop:
        main(["synth-campaign", str(tmp_path / "c"), *extra])
    assert stop.value.code == 2
    assert "must be" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()
