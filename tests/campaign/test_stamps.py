"""Tests for ndfield/campaign/stamps.py: when a step counts as done."""

from __future__ import annotations

from ndfield.campaign.stamps import file_digests, inputs_digest, step_done, write_stamp


def test_step_done_until_inputs_or_outputs_change(tmp_path):
    source = tmp_path / "in.txt"
    source.write_text("site")
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.bin").write_bytes(b"one")
    inputs = inputs_digest([source], {"epochs": 3})
    assert not step_done(tmp_path, "train", inputs)  # never run
    write_stamp(tmp_path, "train", inputs, [out])
    assert step_done(tmp_path, "train", inputs)
    assert not step_done(tmp_path, "train", inputs_digest([source], {"epochs": 4}))
    source.write_text("another site")
    assert not step_done(tmp_path, "train", inputs_digest([source], {"epochs": 3}))
    (out / "a.bin").write_bytes(b"two")  # a damaged output
    assert not step_done(tmp_path, "train", inputs)
    (out / "a.bin").write_bytes(b"one")
    assert step_done(tmp_path, "train", inputs)
    (out / "a.bin").unlink()
    assert not step_done(tmp_path, "train", inputs)


def test_digests_of_folders_and_missing_paths(tmp_path):
    (tmp_path / "d" / "e").mkdir(parents=True)
    (tmp_path / "d" / "e" / "x").write_bytes(b"x")
    (tmp_path / "d" / "y").write_bytes(b"y")
    digests = file_digests(tmp_path / "d", relative_to=tmp_path)
    assert sorted(digests) == ["d/e/x", "d/y"]
    assert file_digests(tmp_path / "missing") == {}
    a = inputs_digest([tmp_path / "d"], {})
    assert a != inputs_digest([tmp_path / "missing"], {})
    (tmp_path / "d" / "y").write_bytes(b"z")
    assert a != inputs_digest([tmp_path / "d"], {})


def test_unreadable_stamp_is_not_done(tmp_path):
    (tmp_path / ".campaign").mkdir()
    (tmp_path / ".campaign" / "glare.json").write_text("{ half a stamp")
    assert not step_done(tmp_path, "glare", "abc")
