"""The camera set-up file: every key, defaults, and clear errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from ndfield.calibrate.grey_card import BoxRegion, CircleRegion
from ndfield.calibrate.setup import (
    CameraSetup,
    SetupError,
    read_setup,
    setup_from_dict,
    setup_to_dict,
)

FULL = """
[lens]
projection = "equisolid"
fov_deg = 185.0
circle = { centre_px = [2000.0, 1500.0], radius_px = 1480.0 }

[head]
heading_deg = 370.0
pitch_deg = 0.0
yaw_deg = [0.0, 120.0, 240.0]
set_max_gap_s = 90.0

[grey_card]
circle = [120.0, 220.0, 15.0]

[vignetting]
profiles = "profiles/vignetting.json"
lens = "Sigma 8mm F3.5"
f_number = 11

[overflow]
threshold_cdm2 = 5.0e6

[filter]
nd_factor = 1000.0

[panorama]
width_px = 1024
feather_deg = 8.0
refine = false
refine_dof = "full"
max_refine_deg = 3.0
"""


def test_read_full_setup(tmp_path):
    path = tmp_path / "setup.toml"
    path.write_text(FULL)
    setup = read_setup(path)
    assert setup.projection == "equisolid" and setup.fov_deg == 185.0
    assert setup.circle == ((2000.0, 1500.0), 1480.0)
    assert setup.heading_deg == pytest.approx(10.0)  # wrapped to 0-360
    assert setup.yaw_deg == (0.0, 120.0, 240.0) and setup.shots_per_set == 3
    assert setup.set_max_gap_s == 90.0
    assert setup.grey_card == CircleRegion(120.0, 220.0, 15.0)
    assert setup.vignetting_profiles == (tmp_path / "profiles" / "vignetting.json").resolve()
    assert setup.vignetting_lens == "Sigma 8mm F3.5" and setup.vignetting_f_number == 11.0
    assert setup.overflow_threshold_cdm2 == 5.0e6
    assert setup.nd_factor == 1000.0
    assert (setup.width_px, setup.feather_deg, setup.refine, setup.max_refine_deg) == (
        1024,
        8.0,
        False,
        3.0,
    )
    assert setup.refine_dof == "full"
    assert setup.source == path
    summary = setup_to_dict(setup)
    assert summary["grey_card_kind"] == "CircleRegion" and summary["yaw_deg"] == [0, 120, 240]


def test_empty_setup_gives_defaults():
    setup = setup_from_dict({})
    assert setup == CameraSetup()
    assert setup.projection == "equidistant" and setup.fov_deg == 180.0
    assert setup.circle == "inscribed" and setup.yaw_deg == (0.0,)
    assert setup.grey_card is None and setup.vignetting_profiles is None
    assert setup.nd_factor == 1.0 and setup.width_px == 1024


def test_grey_card_box():
    setup = setup_from_dict({"grey_card": {"box": [10, 20, 30, 40]}})
    assert setup.grey_card == BoxRegion(x0=10, y0=20, x1=30, y1=40)


def test_docs_example_is_valid():
    docs = Path(__file__).resolve().parents[2] / "docs" / "setup.md"
    text = docs.read_text()
    example = text.split("```toml", 1)[1].split("```", 1)[0]
    import tomllib

    setup = setup_from_dict(tomllib.loads(example), docs)
    assert setup.shots_per_set == 2


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"lens": {"projection": "fisheye"}}, "projection"),
        ({"lens": {"projection": "orthographic", "fov_deg": 190.0}}, "exceeds"),
        ({"lens": {"fov_deg": -1}}, "positive"),
        ({"lens": {"circle": "round"}}, "circle"),
        ({"lens": {"circle": {"centre_px": [1.0], "radius_px": 3.0}}}, "centre_px"),
        ({"head": {"pitch_deg": 100.0}}, "pitch_deg"),
        ({"head": {"yaw_deg": []}}, "at least one"),
        ({"head": {"yaw_deg": "0, 180"}}, "yaw_deg"),
        ({"grey_card": {"box": [10, 20, 5, 40]}}, "x0 < x1"),
        ({"grey_card": {"box": [1, 2, 3]}}, "4 numbers"),
        ({"grey_card": {"box": [1, 2, 3, 4], "circle": [1, 2, 3]}}, "not both"),
        ({"grey_card": {"circle": [1.0, 2.0, 0.0]}}, "radius"),
        ({"vignetting": {"profiles": "v.json"}}, "lens"),
        ({"vignetting": {"lens": "x"}}, "profiles"),
        ({"filter": {"nd_factor": 0.5}}, ">= 1"),
        ({"overflow": {"threshold_cdm2": 0}}, "positive"),
        ({"panorama": {"width_px": 101}}, "even"),
        ({"panorama": {"refine": "yes"}}, "true or false"),
        ({"panorama": {"refine_dof": "pitch"}}, "refine_dof"),
        ({"camera": {}}, "unknown section"),
        ({"lens": {"focal_mm": 8}}, "unknown key"),
        ({"head": {"heading_deg": True}}, "number"),
    ],
)
def test_bad_setup_is_named(table, message):
    with pytest.raises(SetupError, match=message):
        setup_from_dict(table, "site/setup.toml")


def test_unreadable_and_bad_toml(tmp_path):
    with pytest.raises(SetupError, match="cannot read"):
        read_setup(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[lens\nprojection = 1")
    with pytest.raises(SetupError, match="not valid TOML"):
        read_setup(bad)
