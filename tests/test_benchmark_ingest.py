"""The ingest benchmark's stage table runs on a tiny card (its figures live in docs)."""

from __future__ import annotations

import re

from benchmarks.ingest import _peak_rss_gb, _stage_shares


def test_stage_shares_cover_every_stage_and_add_up(tmp_path):
    table, out = _stage_shares(tmp_path, 128, 1)
    rows = [line for line in table.splitlines()[2:] if line.startswith("|")]
    assert len(rows) == 12  # 10 parts, their sum and the whole ingest
    shares = [int(m) for m in re.findall(r"\| (\d+) % \|", table)]
    assert shares[-1] == 100 and 95 <= sum(shares[:-1]) <= 105
    assert (out / "c.exr").stat().st_size > 0


def test_peak_memory_of_an_ingest_in_its_own_process(tmp_path):
    _stage_shares(tmp_path, 128, 1)
    assert 0.05 < _peak_rss_gb(tmp_path / "stages", tmp_path / "rss", None) < 8.0
