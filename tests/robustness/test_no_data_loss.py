"""Nothing already made is lost: prediction stores and glare tables are only replaced whole."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np
import pytest

from ndfield.cli import main
from ndfield.exit_status import FAILED
from ndfield.model.glare.annual import GlareTableError, glare_for_project, write_glare_csv
from ndfield.model.learn.predict import PredictionError, PredictionStore, predict_hours
from tests.conftest import DEMO_SITE
from tests.model.learn.test_predict import _inputs, trained  # noqa: F401 (fixture)


def _tree(folder: Path) -> dict[str, str]:
    """Relative path -> SHA-256 of every file under ``folder``."""
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture()
def project(tmp_path, trained):  # noqa: F811
    data, model = trained
    root = tmp_path / "project"
    predict_hours(model, data.conditions, _inputs(data), root / "predictions", chunk_hours=7)
    model.save(root / "model.ndmodel")
    glare_for_project(root, n_views=2, size_px=16)
    return root


def test_no_hours_raises_and_keeps_the_store(project, trained):  # noqa: F811
    data, model = trained
    before = _tree(project / "predictions")
    empty = data.conditions.subset(np.arange(0))
    with pytest.raises(PredictionError, match="no hours"):
        predict_hours(model, empty, _inputs(data), project / "predictions")
    assert _tree(project / "predictions") == before
    assert sorted(p.name for p in project.iterdir()) == ["glare", "model.ndmodel", "predictions"]


@pytest.mark.parametrize(
    "period",
    [
        ["--from", "2027-01-01", "--to", "2027-01-02"],
        ["--from", "2026-06-02", "--to", "2026-06-01"],
    ],
)
def test_predict_command_with_no_hours_fails_and_keeps_everything(project, period, capsys):
    before = {name: _tree(project / name) for name in ("predictions", "glare")}
    argv = ["predict", str(project), "--site", str(DEMO_SITE), "--weather-year", "2026", "--quiet"]
    assert main([*argv, *period]) == FAILED
    err = capsys.readouterr().err
    assert "no hours" in err and "Traceback" not in err
    assert {name: _tree(project / name) for name in ("predictions", "glare")} == before


def test_killed_build_leaves_the_old_store_and_resumes(project, trained):  # noqa: F811
    data, model = trained
    before = _tree(project / "predictions")
    shifted = data.conditions.subset(np.arange(20))
    shifted.dni_wm2 = shifted.dni_wm2 * 0.9  # other hours: every chunk must be predicted
    calls: list[int] = []

    def killed_after_one_chunk(part):
        if calls:
            raise KeyboardInterrupt
        calls.append(len(part))
        return _inputs(data)(part)

    with pytest.raises(KeyboardInterrupt):
        predict_hours(
            model, shifted, killed_after_one_chunk, project / "predictions", chunk_hours=7
        )
    assert _tree(project / "predictions") == before
    assert len(PredictionStore(project / "predictions")) == 20
    building = project / ".predictions.building"
    assert [p.name for p in (building / "chunks").iterdir()] == ["lum_00000.npy"]

    def counting(part):
        calls.append(len(part))
        return _inputs(data)(part)

    calls.clear()
    store = predict_hours(model, shifted, counting, project / "predictions", chunk_hours=7)
    assert calls == [7, 6]  # the first chunk of the killed build was kept
    assert len(store) == 20 and not building.exists()
    assert not (project / ".predictions.old").exists()
    chunks = sorted(p.name for p in (project / "predictions" / "chunks").iterdir())
    assert chunks == ["lum_00000.npy", "lum_00001.npy", "lum_00002.npy"]  # no orphans


def test_a_build_for_other_hours_is_discarded_not_mixed_in(project, trained):  # noqa: F811
    data, model = trained
    building = project / ".predictions.building"
    (building / "chunks").mkdir(parents=True)
    (building / "meta.json").write_text('{"layout_version": 1, "hours": 3}')
    np.save(building / "chunks" / "lum_00000.npy", np.full((7, *data.valid.shape), 9e9, "f4"))
    store = predict_hours(
        model, data.conditions, _inputs(data), project / "predictions", chunk_hours=7
    )
    assert float(store.read(0).max()) < 9e9


def test_swap_cut_between_its_renames_is_repaired_on_open(project):
    before = _tree(project / "predictions")
    os.rename(project / "predictions", project / ".predictions.old")
    store = PredictionStore(project / "predictions")
    assert len(store) == 20 and _tree(project / "predictions") == before


def test_a_folder_that_is_not_a_store_is_never_replaced(tmp_path, trained):  # noqa: F811
    data, model = trained
    precious = tmp_path / "thesis"
    precious.mkdir()
    (precious / "chapter1.tex").write_text("months of work")
    with pytest.raises(PredictionError, match="not a prediction store"):
        predict_hours(model, data.conditions, _inputs(data), precious)
    assert (precious / "chapter1.tex").read_text() == "months of work"


def test_glare_of_an_empty_store_fails_and_keeps_the_table(project, capsys):
    table_before = (project / "glare" / "dgp.csv").read_bytes()
    index = project / "predictions" / "index.csv"
    index.write_text(index.read_text().splitlines()[0] + "\n")  # a store with no rows
    assert main(["glare", str(project), "--views", "2", "--size", "16", "--quiet"]) == FAILED
    assert "holds no hours" in capsys.readouterr().err
    assert (project / "glare" / "dgp.csv").read_bytes() == table_before


def test_an_empty_glare_table_is_never_written(project):
    from ndfield.model.glare.annual import read_glare_csv

    path = project / "glare" / "dgp.csv"
    table = read_glare_csv(path)
    empty = type(table)(
        hour=table.hour[:0],
        times=[],
        yaw_deg=table.yaw_deg,
        dgp=table.dgp[:0],
        ev_lux=table.ev_lux[:0],
        extrapolated=table.extrapolated[:0],
    )
    before = path.read_bytes()
    with pytest.raises(GlareTableError, match="empty"):
        write_glare_csv(empty, path)
    assert path.read_bytes() == before
