"""Tests of the crude room model (ndfield.model.inputs.room)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ndfield.model.inputs.room import (
    Box,
    RadianceScene,
    RoomModel,
    RoomModelError,
    Window,
    room_to_radiance,
)
from tests.conftest import radiance_env, radiance_tool, requires_radiance

DOC = Path(__file__).resolve().parents[3] / "docs" / "room-model.md"


def _doc_example() -> dict:
    tomllib = pytest.importorskip("tomllib")
    text = DOC.read_text()
    block = re.search(r"```toml\n(.*?)```", text, re.S).group(1)
    return tomllib.loads(block)["room"]


def _base() -> dict:
    return {
        "width": 6.0,
        "depth": 10.0,
        "height": 3.0,
        "windows": [{"wall": "front", "offset": 1.0, "sill": 1.0, "width": 2.0, "height": 1.0}],
    }


def test_doc_example_parses():
    room = RoomModel.from_dict(_doc_example(), source="site.toml")
    assert (room.width_m, room.depth_m, room.height_m) == (6.0, 14.0, 4.5)
    assert room.front_azimuth_deg == 180.0
    assert len(room.windows) == 1 and room.windows[0].transmittance == 0.6
    assert [b.name for b in room.boxes] == ["desk", "building across the street"]
    assert room.walls_reflectance == 0.5 and room.ceiling_reflectance == 0.8


def test_defaults_and_site_ground_reflectance():
    room = RoomModel.from_dict(_base(), ground_reflectance=0.35)
    assert room.ground_reflectance == 0.35
    assert room.windows[0].transmittance == 1.0
    assert room.floor_reflectance == 0.2 and room.floor_height_m == 0.0
    explicit = dict(_base(), reflectance={"ground": 0.1})
    assert RoomModel.from_dict(explicit, ground_reflectance=0.35).ground_reflectance == 0.1


def test_rotation_front_wall_normal_points_to_front_azimuth():
    south = RoomModel(6, 10, 3, front_azimuth_deg=180.0)
    np.testing.assert_allclose(south.to_world([0, 1, 0]), [0, -1, 0], atol=1e-12)
    # +x is to the right of someone facing the front wall: west when facing south.
    np.testing.assert_allclose(south.to_world([1, 0, 0]), [-1, 0, 0], atol=1e-12)
    east = RoomModel(6, 10, 3, front_azimuth_deg=90.0)
    np.testing.assert_allclose(east.to_world([0, 1, 0]), [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(east.to_world([1, 0, 0]), [0, -1, 0], atol=1e-12)
    assert np.linalg.det(east.rotation) == pytest.approx(1.0)
    p = np.array([[1.0, 2.0, 3.0], [-4.0, 0.5, 0.0]])
    np.testing.assert_allclose(east.to_room(east.to_world(p)), p, atol=1e-12)


@pytest.mark.parametrize(
    ("wall", "expected"),
    [
        ("front", (3, 10.0, 1.0, 3.0)),  # x from the left wall
        ("back", (2, 0.0, 3.0, 5.0)),  # seen from inside, the back wall's left edge is x = 6
        ("left", (0, 0.0, 1.0, 3.0)),  # the left wall's left edge is y = 0
        ("right", (1, 6.0, 7.0, 9.0)),  # the right wall's left edge is y = 10
    ],
)
def test_window_rectangle_each_wall(wall, expected):
    room = RoomModel(6, 10, 3, windows=(Window(wall, 1.0, 1.0, 2.0, 1.0),))
    sid, plane, u_lo, u_hi, z_lo, z_hi = room.window_rectangle(room.windows[0])
    assert (sid, plane, u_lo, u_hi) == pytest.approx(expected)
    assert (z_lo, z_hi) == (1.0, 2.0)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"offset": 4.5}, "outside its wall"),
        ({"sill": 2.5}, "outside its wall"),
        ({"width": -1.0}, "positive length"),
        ({"transmittance": 1.2}, r"\[0, 1\]"),
        ({"transmittance": -0.1}, r"\[0, 1\]"),
        ({"wall": "north"}, "wall must be one of"),
        ({"glazing": 0.6}, "unknown key"),
    ],
)
def test_bad_window_is_named(change, message):
    d = _base()
    d["windows"] = [dict(d["windows"][0], **change)]
    with pytest.raises(RoomModelError, match=message) as info:
        RoomModel.from_dict(d, source="site.toml")
    assert "site.toml" in str(info.value) and "windows[0]" in str(info.value)


def test_window_on_side_wall_checked_against_depth():
    d = _base()
    d["windows"] = [{"wall": "left", "offset": 8.5, "sill": 0, "width": 1.0, "height": 1}]
    RoomModel.from_dict(d)  # 9.5 m < depth 10 m
    d["windows"][0]["offset"] = 9.5
    with pytest.raises(RoomModelError, match="left wall's length 10"):
        RoomModel.from_dict(d)


def test_overlapping_windows_rejected():
    d = _base()
    d["windows"].append({"wall": "front", "offset": 2.5, "sill": 1.5, "width": 1, "height": 1})
    with pytest.raises(RoomModelError, match="overlaps windows"):
        RoomModel.from_dict(d)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"width": 0.0}, "width must be a positive length"),
        ({"height": -3.0}, "height must be a positive length"),
        ({"floor_height": -1.0}, "floor_height"),
        ({"reflectance": {"walls": 1.5}}, "reflectance.walls"),
        ({"reflectance": {"wall": 0.5}}, "unknown key"),
        ({"depth": "ten"}, "expected a number"),
        ({"colour": "red"}, "unknown key"),
    ],
)
def test_bad_room_is_named(change, message):
    with pytest.raises(RoomModelError, match=message):
        RoomModel.from_dict(dict(_base(), **change), source="site.toml")


def test_missing_required_key():
    d = _base()
    del d["depth"]
    with pytest.raises(RoomModelError, match="missing key 'depth'"):
        RoomModel.from_dict(d)


@pytest.mark.parametrize(
    ("box", "message"),
    [
        ({"origin": [0, 0, 0], "size": [1, -1, 1]}, "size must be 3 positive"),
        ({"origin": [0, 0], "size": [1, 1, 1]}, "expected 3 numbers"),
        ({"origin": [0, 0, 0], "size": [1, 1, 1], "reflectance": 2}, r"\[0, 1\]"),
        ({"size": [1, 1, 1]}, "missing key 'origin'"),
    ],
)
def test_bad_box_is_named(box, message):
    with pytest.raises(RoomModelError, match=message):
        RoomModel.from_dict(dict(_base(), boxes=[box]))


def test_radiance_export_has_holes_and_glazing():
    open_room = RoomModel(6, 10, 3, windows=(Window("front", 1, 1, 2, 1, 1.0),))
    glazed = RoomModel(6, 10, 3, windows=(Window("front", 1, 1, 2, 1, 0.6),))
    assert " trans " not in room_to_radiance(open_room)
    text = room_to_radiance(glazed)
    assert "void trans glaze_0p6\n0\n0\n7 0.6 0.6 0.6 0 0 1 1" in text
    # The front wall is cut into 3 x 3 cells around the window: 8 wall + 1 glazing.
    assert len(re.findall(r" polygon front_", text)) == 9
    assert len(re.findall(r" polygon front_", room_to_radiance(open_room))) == 8


def test_radiance_scene_missing_file(tmp_path):
    with pytest.raises(RoomModelError, match="no such file"):
        RadianceScene((tmp_path / "nope.rad",))


@requires_radiance
def test_radiance_export_bounding_box(tmp_path):
    """oconv accepts the export and getbbox finds the room where we put it."""
    room = RoomModel(
        6,
        10,
        3,
        front_azimuth_deg=90.0,
        windows=(Window("left", 1, 1, 2, 1, 0.5),),
        boxes=(Box((1, 1, 0), (1, 1, 1)),),
        floor_height_m=2.0,
    )
    scene = RadianceScene.from_room(room, tmp_path / "room.rad")
    env = radiance_env()
    done = subprocess.run(
        [radiance_tool("oconv"), str(scene.files[0])], capture_output=True, env=env
    )
    assert done.returncode == 0, done.stderr
    text = (tmp_path / "room.rad").read_text()
    without_ground = re.sub(r"refl_0p2 polygon ground\n0\n0\n12\n(  .*\n){4}", "", text)
    (tmp_path / "walls.rad").write_text(without_ground)
    done = subprocess.run(
        [radiance_tool("getbbox"), "-h", str(tmp_path / "walls.rad")],
        capture_output=True,
        text=True,
        env=env,
    )
    xmin, xmax, ymin, ymax, zmin, zmax = (float(v) for v in done.stdout.split())
    # Front azimuth 90: +y (depth 10) points east, +x (width 6) points south.
    assert (xmin, xmax) == pytest.approx((0.0, 10.0), abs=1e-6)
    assert (ymin, ymax) == pytest.approx((-6.0, 0.0), abs=1e-6)
    assert (zmin, zmax) == pytest.approx((0.0, 3.0), abs=1e-6)
