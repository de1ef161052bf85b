"""Meter readings storage, CSV import, logging loop and matching to brackets."""

from __future__ import annotations

import sqlite3
import subprocess
import sys
import textwrap
import time
from datetime import datetime, timedelta, timezone
from pathlib import Path

import pytest

from ndfield.capture.meter_log import (
    CATALOG_NAME,
    MeterCsvError,
    MeterRecord,
    add_reading,
    import_readings_csv,
    load_readings,
    log_readings,
    match_readings,
    open_readings_db,
    parse_readings_csv,
)
from ndfield.synthetic.meter_sim import SimulatedLS100, SimulatedT10A

T0 = datetime(2026, 6, 21, 12, 0, 0, tzinfo=timezone.utc)
OPTS = {
    "t10a": {"timeout_s": 1.0, "settle_s": 0.0, "min_interval_s": 0.0},
    "ls100": {"timeout_s": 1.0},
}


def at(seconds: float) -> datetime:
    return T0 + timedelta(seconds=seconds)


@pytest.fixture
def meters():
    t10a, ls100 = SimulatedT10A(2000.0).start(), SimulatedLS100(150.0).start()
    yield t10a, ls100
    t10a.stop()
    ls100.stop()


def count_rows(project: Path) -> int:
    """Count rows through an independent connection (what another process would see)."""
    conn = sqlite3.connect(project / CATALOG_NAME)
    try:
        return conn.execute("SELECT COUNT(*) FROM meter_readings").fetchone()[0]
    finally:
        conn.close()


def scripted(answers: list[str], check=None):
    """A prompt() that replays ``answers`` (then EOF), calling ``check`` before each."""
    queue = list(answers)

    def prompt(_text: str) -> str:
        if check is not None:
            check()
        if not queue:
            raise EOFError
        return queue.pop(0)

    return prompt


# -- storage ----------------------------------------------------------------------


def test_db_is_wal_and_round_trips(tmp_path):
    conn = open_readings_db(tmp_path)
    try:
        assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        add_reading(conn, MeterRecord(at(0), "ev_lux", 1000.0, "before", note="n1"))
        add_reading(conn, MeterRecord(at(1), "grey_cdm2", None, "after", status="over_range"))
    finally:
        conn.close()
    records = load_readings(tmp_path)
    assert [r.kind for r in records] == ["ev_lux", "grey_cdm2"]
    assert records[0].time == at(0) and records[0].time.tzinfo is not None
    assert records[0].value == 1000.0 and records[0].note == "n1" and records[0].ok
    assert records[1].value is None and records[1].status == "over_range" and not records[1].ok


def test_add_reading_refuses_bad_records(tmp_path):
    conn = open_readings_db(tmp_path)
    try:
        with pytest.raises(ValueError, match="kind"):
            add_reading(conn, MeterRecord(at(0), "lux", 1.0))
        with pytest.raises(ValueError, match="not finite"):
            add_reading(conn, MeterRecord(at(0), "ev_lux", float("nan")))
        with pytest.raises(ValueError, match="no time zone"):
            add_reading(conn, MeterRecord(datetime(2026, 6, 21, 12), "ev_lux", 1.0))
    finally:
        conn.close()
    assert count_rows(tmp_path) == 0


def test_missing_project_folder(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        open_readings_db(tmp_path / "nope")


# -- CSV ----------------------------------------------------------------------------


def test_csv_import_converts_offsets_to_utc_and_skips_duplicates(tmp_path):
    path = tmp_path / "typed.csv"
    path.write_text(
        "time,kind,value,phase,note\n"
        "2026-06-21T14:00:00+02:00,ev_lux,1500,before,cloud edge\n"
        "\n"
        "# a comment line\n"
        "2026-06-21T12:01:30Z,grey_cdm2,120.5,after\n"
        "2026-06-21T12:02:00.250+00:00,ev_lux,0,after,\n"
    )
    assert import_readings_csv(tmp_path, path) == (3, 0)
    assert import_readings_csv(tmp_path, path) == (0, 3)
    records = load_readings(tmp_path)
    assert [r.time for r in records] == [at(0), at(90), at(120.25)]
    assert records[0].note == "cloud edge" and records[0].source == "csv:typed.csv"
    assert records[1].kind == "grey_cdm2" and records[1].value == 120.5 and records[1].note == ""
    assert records[2].value == 0.0


def test_csv_renamed_file_not_counted_twice(tmp_path):
    path = tmp_path / "typed.csv"
    path.write_text(
        "time,kind,value,phase\n"
        "2026-06-21T12:00:00Z,ev_lux,1500,before\n"
        "2026-06-21T12:01:30Z,grey_cdm2,120.5,after\n"
    )
    assert import_readings_csv(tmp_path, path) == (2, 0)
    renamed = path.rename(tmp_path / "typed-copy (1).csv")
    assert import_readings_csv(tmp_path, renamed) == (0, 2)
    extended = tmp_path / "more.csv"
    extended.write_text(renamed.read_text() + "2026-06-21T12:02:00Z,ev_lux,1480,after\n")
    assert import_readings_csv(tmp_path, extended) == (1, 2)
    assert len(load_readings(tmp_path)) == 3


def test_csv_malformed_lines_are_named_and_nothing_imported(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text(
        "time,kind,value,phase,note\n"
        "2026-06-21T12:00:00+00:00,ev_lux,1500,before\n"
        "2026-06-21T12:00:00,ev_lux,1500,before\n"
        "2026-06-21T12:00:00+00:00,lux,1500,before\n"
        "2026-06-21T12:00:00+00:00,ev_lux,abc,before\n"
        "2026-06-21T12:00:00+00:00,ev_lux,-3,before\n"
        "2026-06-21T12:00:00+00:00,ev_lux,inf,after\n"
        "2026-06-21T12:00:00+00:00,ev_lux,12,during\n"
        "2026-06-21T12:00:00+00:00,ev_lux\n"
        "yesterday,grey_cdm2,12,after\n"
    )
    with pytest.raises(MeterCsvError) as info:
        import_readings_csv(tmp_path, path)
    message = str(info.value)
    assert "8 bad line(s), nothing imported" in message
    assert "line 3: bad time" in message and "no UTC offset" in message
    assert "line 4: kind 'lux'" in message
    assert "line 5: value 'abc' is not a number" in message
    assert "line 6: value '-3'" in message and "line 7: value 'inf'" in message
    assert "line 8: phase 'during'" in message
    assert "line 9: expected 4 or 5 columns" in message
    assert "line 10: bad time 'yesterday'" in message
    assert "line 2" not in message
    assert load_readings(tmp_path) == []


def test_csv_unreadable_file(tmp_path):
    with pytest.raises(MeterCsvError, match="cannot read"):
        parse_readings_csv(tmp_path / "missing.csv")


# -- matching -----------------------------------------------------------------------


def brackets_and_readings():
    """Three brackets 120 s apart, each 20 s long, with before/after readings."""
    spans = [(at(120 * k), at(120 * k + 20)) for k in range(3)]
    rs = []
    for k, (start, end) in enumerate(spans):
        ev_before = 1000.0 * (k + 1)
        ev_after = ev_before * (1.05 if k != 1 else 1.30)  # bracket 1: light jumped 30 %
        rs += [
            MeterRecord(start - timedelta(seconds=10), "ev_lux", ev_before, "before"),
            MeterRecord(start - timedelta(seconds=8), "ev_lux", ev_before + 10, "before"),
            MeterRecord(start - timedelta(seconds=9), "grey_cdm2", 100.0, "before"),
            MeterRecord(end + timedelta(seconds=5), "ev_lux", ev_after, "after"),
            MeterRecord(end + timedelta(seconds=6), "grey_cdm2", 104.0, "after"),
        ]
    return spans, rs


def test_match_means_and_changes():
    spans, rs = brackets_and_readings()
    matched = match_readings(rs, spans, max_gap_s=60)
    assert len(matched) == 3
    first = matched[0]
    assert first.ev_before_lux == pytest.approx(1005.0)
    assert first.ev_after_lux == pytest.approx(1050.0)
    assert first.ev_lux == pytest.approx((1005.0 + 1050.0) / 2)
    assert first.ev_change == pytest.approx(1050.0 / 1005.0 - 1)
    assert first.grey_cdm2 == pytest.approx(102.0) and first.grey_change == pytest.approx(0.04)
    assert first.counts == {
        "ev_lux_after": 1,
        "ev_lux_before": 2,
        "grey_cdm2_after": 1,
        "grey_cdm2_before": 1,
    }
    assert not first.unstable
    assert matched[1].unstable and matched[1].ev_change == pytest.approx(2600 / 2005 - 1)
    assert not matched[2].unstable


def test_match_keeps_capture_order_and_ignores_bad_status():
    spans, rs = brackets_and_readings()
    rs.append(MeterRecord(spans[0][1] + timedelta(seconds=1), "ev_lux", None, "after", "error"))
    rs.append(
        MeterRecord(spans[0][1] + timedelta(seconds=2), "ev_lux", 9e5, "after", "low_battery")
    )
    matched = match_readings(rs, list(reversed(spans)))
    assert matched[2].start == spans[0][0]
    assert matched[2].ev_after_lux == pytest.approx(1050.0)


def test_match_labels_and_neighbours_are_respected():
    # brackets 30 s apart: the next bracket's 'before' reading lies within the gap
    spans = [(at(0), at(10)), (at(40), at(50))]
    rs = [
        MeterRecord(at(-5), "ev_lux", 1000.0, "before"),
        MeterRecord(at(15), "ev_lux", 1010.0, "after"),
        MeterRecord(at(35), "ev_lux", 2000.0, "before"),
        MeterRecord(at(55), "ev_lux", 2020.0, "after"),
        MeterRecord(at(25), "ev_lux", 1500.0, None),  # interval reading: both neighbours
    ]
    first, second = match_readings(rs, spans, max_gap_s=60)
    assert first.ev_before_lux == pytest.approx(1000.0)
    assert first.ev_after_lux == pytest.approx((1010.0 + 1500.0) / 2)
    assert second.ev_before_lux == pytest.approx((1500.0 + 2000.0) / 2)  # not 1000 (previous)
    assert second.ev_after_lux == pytest.approx(2020.0)


def test_match_missing_readings_and_gap():
    rs = [MeterRecord(at(-100), "ev_lux", 1000.0, "before")]
    (only,) = match_readings(rs, [at(0)], max_gap_s=60)
    assert only.ev_before_lux is None and only.ev_lux is None and only.ev_change is None
    assert only.grey_cdm2 is None and not only.unstable and only.counts == {}
    (wide,) = match_readings(rs, [at(0)], max_gap_s=120)
    assert wide.ev_lux == pytest.approx(1000.0) and wide.ev_change is None


def test_match_from_darkness_is_unstable_without_infinite_change():
    rs = [
        MeterRecord(at(-5), "grey_cdm2", 0.0, "before"),
        MeterRecord(at(15), "grey_cdm2", 3.0, "after"),
    ]
    (m,) = match_readings(rs, [(at(0), at(10))])
    assert m.grey_change is None and m.unstable


def test_match_clock_offset_and_naive_times():
    rs = [
        MeterRecord(at(-5), "ev_lux", 1000.0, "before"),
        MeterRecord(at(15), "ev_lux", 1000.0, "after"),
    ]
    camera = (at(0) - timedelta(seconds=3600), at(10) - timedelta(seconds=3600))  # 1 h slow
    (m,) = match_readings(rs, [camera], clock_offset_s=3600)
    assert m.ev_lux == pytest.approx(1000.0) and m.ev_change == pytest.approx(0.0)
    with pytest.raises(ValueError, match="tz-aware"):
        match_readings(rs, [datetime(2026, 6, 21, 12)])
    with pytest.raises(ValueError, match="before it starts"):
        match_readings(rs, [(at(10), at(0))])


def test_match_local_offsets_equal_utc():
    rs = [MeterRecord(at(-5), "ev_lux", 800.0, "before")]
    local = T0.astimezone(timezone(timedelta(hours=-7)))
    (m,) = match_readings(rs, [local])
    assert m.ev_before_lux == pytest.approx(800.0)


# -- logging loop ---------------------------------------------------------------


def test_log_interactive_commits_each_reading_immediately(tmp_path, meters):
    t10a, ls100 = meters
    seen: list[int] = []
    prompt = scripted(["", "", "windy", "", "q"], check=lambda: seen.append(count_rows(tmp_path)))
    records = log_readings(
        tmp_path, t10a.port, ls100.port, meter_opts=OPTS, prompt=prompt, echo=lambda _m: None
    )
    # before each prompt another connection already sees every earlier reading
    assert seen == [0, 2, 4, 6, 8]
    assert len(records) == 8 and all(r.ok for r in records)
    stored = load_readings(tmp_path)
    assert [(r.bracket_no, r.phase, r.kind) for r in stored[:4]] == [
        (1, "before", "ev_lux"),
        (1, "before", "grey_cdm2"),
        (1, "after", "ev_lux"),
        (1, "after", "grey_cdm2"),
    ]
    assert stored[4].note == "windy" and stored[4].bracket_no == 2
    assert {r.value for r in stored if r.kind == "ev_lux"} == {2000.0}
    assert {r.value for r in stored if r.kind == "grey_cdm2"} == {150.0}
    assert stored[0].raw.startswith("\\x02") and stored[0].meter == "t10a"
    matched = match_readings(stored, [(stored[0].time, stored[2].time)], max_gap_s=30)
    assert matched[0].ev_lux == pytest.approx(2000.0)


def test_log_records_faults_and_keeps_going(tmp_path, meters):
    t10a, ls100 = meters
    opts = {"t10a": {**OPTS["t10a"], "timeout_s": 0.4, "retries": 2}, "ls100": OPTS["ls100"]}

    def faults():
        n = count_rows(tmp_path)
        if n == 0:
            t10a.inject("silence", count=2)  # fails both tries
        elif n == 2:
            ls100.inject("over_range")

    records = log_readings(
        tmp_path,
        t10a.port,
        ls100.port,
        meter_opts=opts,
        prompt=scripted(["", ""], check=faults),
        echo=lambda _m: None,
        count=1,
    )
    assert [(r.kind, r.status) for r in records] == [
        ("ev_lux", "error"),
        ("grey_cdm2", "ok"),
        ("ev_lux", "ok"),
        ("grey_cdm2", "over_range"),
    ]
    assert records[0].value is None and "no answer" in records[0].note
    assert records[3].value is None
    assert count_rows(tmp_path) == 4


def test_log_survives_a_disconnect(tmp_path, meters):
    t10a, ls100 = meters
    messages: list[str] = []

    def pull_cable():
        if count_rows(tmp_path) == 2:
            t10a.inject("disconnect")

    records = log_readings(
        tmp_path,
        t10a.port,
        ls100.port,
        meter_opts=OPTS,
        prompt=scripted(["", "", ""], check=pull_cable),
        echo=messages.append,
    )
    statuses = [(r.kind, r.status) for r in records]
    assert statuses[2] == ("ev_lux", "error") and "connection was lost" in records[2].note
    assert statuses[4] == ("ev_lux", "error") and "cannot open" in records[4].note
    assert all(status == "ok" for kind, status in statuses if kind == "grey_cdm2")
    assert any("ERROR" in m for m in messages)


def test_log_interval_mode(tmp_path, meters):
    t10a, ls100 = meters
    sleeps: list[float] = []

    def sleep(seconds: float) -> None:
        sleeps.append(seconds)
        time.sleep(seconds)

    records = log_readings(
        tmp_path,
        t10a.port,
        None,
        interval_s=0.05,
        count=3,
        meter_opts=OPTS,
        echo=lambda _m: None,
        sleep=sleep,
    )
    assert len(records) == 3 and all(r.phase is None and r.kind == "ev_lux" for r in records)
    assert len(sleeps) == 2 and all(0 <= s <= 0.05 for s in sleeps)
    assert records[0].time < records[1].time < records[2].time


def test_log_needs_a_port(tmp_path):
    with pytest.raises(ValueError, match="needs an illuminance port"):
        log_readings(tmp_path)


def test_readings_survive_a_killed_process(tmp_path):
    """SIGKILL after two brackets: every reading taken so far is in the catalog."""
    script = textwrap.dedent(
        f"""
        import os, signal
        from ndfield.capture.meter_log import log_readings
        from ndfield.synthetic.meter_sim import SimulatedLS100, SimulatedT10A
        t10a, ls100 = SimulatedT10A(321.0).start(), SimulatedLS100(45.6).start()
        calls = []
        def prompt(_text):
            calls.append(1)
            if len(calls) == 5:
                os.kill(os.getpid(), signal.SIGKILL)
            return ""
        log_readings({str(tmp_path)!r}, t10a.port, ls100.port, meter_opts={OPTS!r},
                     prompt=prompt, echo=lambda m: None)
        """
    )
    result = subprocess.run([sys.executable, "-c", script], timeout=120, capture_output=True)
    assert result.returncode == -9, result.stderr.decode()
    records = load_readings(tmp_path)
    assert len(records) == 8
    assert {r.value for r in records} == {321.0, 45.6}


# -- CLI ----------------------------------------------------------------------------


def test_cli_log_import_and_simulate(tmp_path, capsys):
    from ndfield.cli import main

    good = tmp_path / "typed.csv"
    good.write_text("2026-06-21T12:00:00+00:00,ev_lux,1500,before,\n")
    assert main(["log", str(tmp_path), "--import-csv", str(good)]) == 0
    assert "1 readings imported" in capsys.readouterr().out
    bad = tmp_path / "bad.csv"
    bad.write_text("2026-06-21T12:00:00,ev_lux,1500,before\n")
    assert main(["log", str(tmp_path), "--import-csv", str(bad)]) == 1
    assert "line 1: bad time" in capsys.readouterr().err
    assert main(["log", str(tmp_path), "--simulate", "--interval", "0.01", "--count", "2"]) == 0
    assert count_rows(tmp_path) == 5
    assert main(["log", str(tmp_path / "missing"), "--simulate"]) == 1
