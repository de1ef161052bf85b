"""Tests of :class:`ndfield.catalog.Catalog`."""

from __future__ import annotations

import sqlite3

import pytest

from ndfield.catalog import SCHEMA_VERSION, Catalog


def _bracket(cat, run_id, conn=None):
    cat.record_source(
        "DCIM/IMG_0001.JPG", size_bytes=10, sha256="aa", kind="jpeg", exif={"t": 0.5},
        status="pending", run_id=run_id, conn=conn,
    )  # fmt: skip
    cat.record_source(
        "DCIM/IMG_0002.JPG", size_bytes=10, sha256="bb", kind="jpeg", exif={"t": 0.25},
        status="pending", run_id=run_id, conn=conn,
    )  # fmt: skip
    cat.record_bracket(
        "b1", camera_body="NDcam", lens_model="8mm", f_number=11.0, iso=100.0,
        camera_time="2026-03-01T08:00:00", capture_time="2026-03-01T08:00:00+01:00",
        exposures_s=[0.25, 0.5], output_stem="2026-03-01T08-00-00",
        members=[("DCIM/IMG_0002.JPG", "bb"), ("DCIM/IMG_0001.JPG", "aa")], run_id=run_id,
        conn=conn,
    )  # fmt: skip


def test_catalog_schema_wal_and_foreign_keys(tmp_path):
    with Catalog(tmp_path) as cat:
        assert cat.schema_version() == SCHEMA_VERSION
        conn = cat.connect()
        assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert conn.execute("PRAGMA foreign_keys").fetchone()[0] == 1
        with pytest.raises(sqlite3.IntegrityError):
            conn.execute(
                "INSERT INTO outputs(path, kind, sha256, status, bracket_id) "
                "VALUES ('x', 'hdr', 'h', 'done', 'no-such-bracket')"
            )
    assert (tmp_path / "catalog.sqlite").exists()


def test_bracket_lifecycle_and_reopen(tmp_path):
    with Catalog(tmp_path) as cat:
        run_id = cat.start_run("ingest", "/card", {"tz": "UTC"})
        with cat.transaction() as conn:
            _bracket(cat, run_id, conn)
        assert cat.bracket("b1")["status"] == "pending"
        assert cat.source("DCIM/IMG_0002.JPG")["frame_index"] == 0
        with cat.transaction() as conn:
            cat.complete_bracket(
                "b1", outputs=[("captures/x.hdr", "hdr", "h1")], merge_info={"k": 1},
                run_id=run_id, conn=conn,
            )  # fmt: skip
        cat.record_problem(run_id, "DCIM/IMG_0009.JPG", "lone shot")
        cat.finish_run(run_id, "ok", {"brackets": 1})
    with Catalog(tmp_path) as cat:
        assert cat.bracket("b1")["status"] == "done"
        assert [r["path"] for r in cat.outputs("b1")] == ["captures/x.hdr"]
        assert {r["status"] for r in cat.sources()} == {"ingested"}
        assert cat.problems(run_id)[0]["reason"] == "lone shot"
        # a later run that sees the file again keeps its ingested status
        cat.record_source(
            "DCIM/IMG_0001.JPG", size_bytes=10, sha256="aa", kind="jpeg", exif={},
            status="pending", run_id=None,
        )  # fmt: skip
        assert cat.source("DCIM/IMG_0001.JPG")["status"] == "ingested"


def test_transaction_rolls_back(tmp_path):
    with Catalog(tmp_path) as cat:
        run_id = cat.start_run("ingest", None, {})
        with pytest.raises(RuntimeError), cat.transaction() as conn:
            _bracket(cat, run_id, conn)
            raise RuntimeError("killed")
        assert cat.bracket("b1") is None and cat.sources() == []


def test_other_stages_add_tables(tmp_path):
    with Catalog(tmp_path) as cat:
        cat.ensure_table("CREATE TABLE IF NOT EXISTS meter_readings (t TEXT, ev_lux REAL)")
        cat.ensure_table("CREATE TABLE IF NOT EXISTS meter_readings (t TEXT, ev_lux REAL)")
        with pytest.raises(ValueError):
            cat.ensure_table("CREATE TABLE bad (x)")


def test_newer_schema_refused(tmp_path):
    with Catalog(tmp_path) as cat:
        cat.connect().execute("UPDATE meta SET value='99' WHERE key='schema_version'")
    with pytest.raises(RuntimeError, match="newer"):
        Catalog(tmp_path).connect()
