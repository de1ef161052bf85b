"""Tests for ndfield/campaign/config.py: the campaign file."""

from __future__ import annotations

import datetime as dt

import pytest

from ndfield.campaign.config import STEPS, CampaignError, read_campaign


def _write(tmp_path, text: str):
    path = tmp_path / "campaign.toml"
    path.write_text(text)
    return path


ROOMS = """
[[rooms]]
name = "a"
project = "rooms/a"
site = "rooms/a/site.toml"

[[rooms]]
project = "rooms/b"
site = "sites/b.toml"
epochs = 7
predict_from = 2026-06-01
predict_to = "2026-06-07"
"""


def test_defaults_overrides_and_paths(tmp_path):
    path = _write(tmp_path, '[defaults]\nepochs = 3\nresolution = "32x16"\n' + ROOMS)
    campaign = read_campaign(path)
    a, b = campaign.rooms
    assert campaign.steps == STEPS
    assert campaign.summary_dir == tmp_path / "summary"
    assert a.project == tmp_path / "rooms" / "a" and a.site == tmp_path / "rooms/a/site.toml"
    assert (a.epochs, b.epochs) == (3, 7)
    assert a.resolution == b.resolution == "32x16" and a.width_px == 32
    assert b.name == "b"  # the project folder's name
    assert b.predict_from == dt.date(2026, 6, 1) and b.predict_to == dt.date(2026, 6, 7)
    assert a.panorama_folder == a.project  # no PROJECT/panoramas/index.csv yet
    (a.project / "panoramas").mkdir(parents=True)
    (a.project / "panoramas" / "index.csv").write_text("file,time\n")
    assert a.panorama_folder == a.project / "panoramas"


def test_steps_run_in_pipeline_order(tmp_path):
    campaign = read_campaign(_write(tmp_path, 'steps = ["report", "train"]\n' + ROOMS))
    assert campaign.steps == ("train", "report")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('steps = ["train", "paint"]\n' + ROOMS, "unknown step 'paint'"),
        ("colour = 1\n" + ROOMS, "unknown key 'colour'"),
        ("[defaults]\nepoch = 3\n" + ROOMS, "unknown key 'epoch'"),
        ("[defaults]\nepochs = 0\n" + ROOMS, "'epochs': must be >= 1"),
        ('[defaults]\nepochs = "3"\n' + ROOMS, "key 'epochs': unexpected value '3'"),
        ("[defaults]\nepochs = true\n" + ROOMS, "key 'epochs': unexpected value True"),
        ("[defaults]\nkeep_room = 1\n" + ROOMS, "key 'keep_room': unexpected value 1"),
        ('[defaults]\nresolution = "30x30"\n' + ROOMS, "'resolution': expected WxH"),
        ('[defaults]\npreset = "huge"\n' + ROOMS, "'preset': choose from"),
        ('[defaults]\npredict_to = "June"\n' + ROOMS, "'predict_to': expected YYYY-MM-DD"),
        ('[[rooms]]\nname = "x"\nsite = "s.toml"\n', "key 'project' is required"),
        ("steps = []\n" + ROOMS, "key 'steps'"),
        ('steps = ["train"]\n', "at least one [[rooms]]"),
        (ROOMS + ROOMS, "room name 'a' is used twice"),
        ("rooms = [", "not a readable TOML file"),
    ],
)
def test_bad_campaign_files_are_named(tmp_path, text, message):
    with pytest.raises(CampaignError) as error:
        read_campaign(_write(tmp_path, text))
    assert message in str(error.value) and "campaign.toml" in str(error.value)


def test_missing_campaign_file(tmp_path):
    with pytest.raises(CampaignError, match="no such campaign file"):
        read_campaign(tmp_path / "nope.toml")


def test_the_training_choices_decide_when_training_reruns(tmp_path, monkeypatch):
    import dataclasses

    from ndfield.campaign import steps

    monkeypatch.setattr(steps, "_site_files", lambda room: [])
    monkeypatch.setattr(steps, "_panorama_files", lambda folder: [])
    campaign = read_campaign(_write(tmp_path, "[defaults]\nkeep_room = true\n" + ROOMS))
    room = campaign.rooms[0]
    assert room.keep_room
    given = steps.step_inputs(room, "train")
    for change in ({"keep_room": False}, {"target": "absolute"}, {"seed": 1}):
        assert steps.step_inputs(dataclasses.replace(room, **change), "train") != given, change
