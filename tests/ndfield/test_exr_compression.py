"""The lossless compressions of ``write_exr``: float32 survives each exactly."""

from __future__ import annotations

import numpy as np
import OpenEXR
import pytest

from ndfield.io import read_exr, write_exr


@pytest.mark.parametrize(
    ("name", "code"),
    [
        ("zip", OpenEXR.ZIP_COMPRESSION),
        ("zips", OpenEXR.ZIPS_COMPRESSION),
        ("piz", OpenEXR.PIZ_COMPRESSION),
        ("rle", OpenEXR.RLE_COMPRESSION),
        ("none", OpenEXR.NO_COMPRESSION),
    ],
)
def test_compression_is_lossless_float32(tmp_path, name, code):
    rng = np.random.default_rng(3)
    rgb = rng.lognormal(0.0, 4.0, (24, 40, 3)).astype(np.float32)  # 1e-5 .. 1e5, noisy
    rgb[3, 7] = 1.6e9 / 179.0  # the sun
    mask = np.zeros((24, 40), dtype=np.float32)
    mask[3, 7] = 1.0
    path = write_exr(tmp_path / f"{name}.exr", rgb, planes={"overflow": mask}, compression=name)
    back, _, planes = read_exr(path)
    np.testing.assert_array_equal(back, rgb)
    np.testing.assert_array_equal(planes["overflow"], mask)
    with OpenEXR.File(str(path)) as exr:
        assert exr.header()["compression"] == code
        assert all(c.type() == OpenEXR.FLOAT for c in exr.channels().values())


def test_unknown_compression_refused(tmp_path):
    with pytest.raises(ValueError, match="compression"):
        write_exr(tmp_path / "x.exr", np.ones((4, 4, 3)), compression="pxr24")
    assert not (tmp_path / "x.exr").exists()
