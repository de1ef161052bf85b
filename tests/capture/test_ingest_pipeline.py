"""The pipelined ingest: bracket k+1 decodes while bracket k merges, with the serial guarantees."""

from __future__ import annotations

import hashlib
import time
from pathlib import Path

import pytest

import ndfield.capture.decode as decode_mod
import ndfield.capture.ingest as ingest_mod
from ndfield.capture.decode import DecodeError
from ndfield.capture.ingest import ingest
from ndfield.catalog import Catalog
from tests.capture.exif_fixtures import write_dng_card


def _captures(project: Path) -> dict[str, str]:
    root = project / "captures"
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(root.iterdir())}


@pytest.fixture(scope="module")
def card(tmp_path_factory) -> tuple[Path, list[list[Path]]]:
    """Three 7-frame DNG brackets, one hour apart."""
    root = tmp_path_factory.mktemp("pipeline") / "card"
    files = write_dng_card(root, brackets=3)
    return root, files


def test_pipelined_outputs_identical_to_serial(card, tmp_path, monkeypatch):
    root, _ = card
    piped = ingest(root, tmp_path / "piped", quiet=True, tz="UTC")
    monkeypatch.setattr(ingest_mod, "_DECODE_AHEAD", 0)  # decode, merge, write in turn
    serial = ingest(root, tmp_path / "serial", quiet=True, tz="UTC")
    assert piped.ok and serial.ok, piped.report() + serial.report()
    assert piped.brackets_merged == serial.brackets_merged == 3
    assert _captures(tmp_path / "piped") == _captures(tmp_path / "serial")
    assert len(_captures(tmp_path / "piped")) == 9  # .hdr, .exr, .overflow.png each


def test_pipeline_holds_at_most_two_brackets(card, tmp_path, monkeypatch):
    root, _ = card
    in_memory, peak = [0], [0]
    prepare, finish = ingest_mod._BracketRun._prepare, ingest_mod._BracketRun._finish

    def counted_prepare(self, bracket):
        job = prepare(self, bracket)
        if job is not None:
            in_memory[0] += 1
            peak[0] = max(peak[0], in_memory[0])
        return job

    def counted_finish(self, job):
        try:
            return finish(self, job)
        finally:
            in_memory[0] -= 1

    monkeypatch.setattr(ingest_mod._BracketRun, "_prepare", counted_prepare)
    monkeypatch.setattr(ingest_mod._BracketRun, "_finish", counted_finish)
    summary = ingest(root, tmp_path / "p", quiet=True, tz="UTC")
    assert summary.ok and summary.brackets_merged == 3
    assert peak[0] == 2 and in_memory[0] == 0  # one bracket decoding ahead, never more


@pytest.mark.parametrize("frames_ahead", [0, 2, 7])
def test_frames_decoded_ahead_within_the_memory_allowance(
    card, tmp_path, monkeypatch, frames_ahead
):
    """Only the next bracket's frames within the allowance decode before this one is written."""
    root, files = card
    bracket_of = {f.name: k for k, bracket in enumerate(files) for f in bracket}
    frame_bytes = 32 * 64 * 3 * 2  # the fixture's 16-bit frames
    monkeypatch.setattr(ingest_mod, "_estimated_frame_bytes", lambda bracket: frame_bytes)
    budget = int((frames_ahead + 0.5) * frame_bytes) if frames_ahead < 7 else 2**30
    monkeypatch.setattr(ingest_mod, "_DECODE_AHEAD_MAX_BYTES", budget)
    events: list[tuple[str, int]] = []
    decode, finish = ingest_mod._decode_shot, ingest_mod._BracketRun._finish

    def logged_decode(shot, color):
        events.append(("decode", bracket_of[Path(shot.path).name]))
        return decode(shot, color)

    def logged_finish(self, job):
        result = finish(self, job)
        events.append(("written", bracket_of[Path(job.bracket.shots[0].path).name]))
        return result

    monkeypatch.setattr(ingest_mod, "_decode_shot", logged_decode)
    monkeypatch.setattr(ingest_mod._BracketRun, "_finish", logged_finish)
    summary = ingest(root, tmp_path / "p", quiet=True, tz="UTC")
    assert summary.ok and summary.brackets_merged == 3
    for k in (0, 1):  # frames of bracket k+1 decoded before bracket k was written
        early = events[: events.index(("written", k))].count(("decode", k + 1))
        assert early <= frames_ahead
        if frames_ahead == 0:
            assert early == 0
    assert sum(e == "decode" for e, _ in events) == 21


def test_pipeline_undecodable_frame_named_and_left_out(card, tmp_path, monkeypatch):
    root, files = card
    bad = files[1][3]  # a middle frame of the middle bracket
    load = decode_mod.load_frame

    def failing(path, *args, **kwargs):
        if Path(path).name == bad.name:
            raise DecodeError(path, "cannot decode raw file: corrupt data (test)")
        return load(path, *args, **kwargs)

    monkeypatch.setattr(decode_mod, "load_frame", failing)
    summary = ingest(root, tmp_path / "p", quiet=True, tz="UTC")
    assert summary.exit_code == 3  # a frame was lost: the run says so
    fatal = [p for p in summary.problems if p.fatal]
    assert len(fatal) == 1 and fatal[0].path.endswith(bad.name)
    assert "corrupt data" in fatal[0].reason
    assert summary.brackets_merged == 3  # the other six frames still make the bracket
    with Catalog(tmp_path / "p") as cat:
        assert {r["status"] for r in cat.brackets()} == {"done"}


def test_pipeline_library_error_fails_one_bracket_and_resumes(card, tmp_path, monkeypatch):
    root, files = card
    first_bracket = {p.name for p in files[0]}
    load = decode_mod.load_frame

    def out_of_memory(path, *args, **kwargs):
        if Path(path).name == files[0][0].name:
            raise MemoryError("cannot allocate frame (test)")
        if Path(path).name in first_bracket:
            time.sleep(0.2)  # the bracket's later frames are still queued when it fails
        return load(path, *args, **kwargs)

    monkeypatch.setattr(decode_mod, "load_frame", out_of_memory)
    left_to_start: list[int] = []  # frames counted as queued when the run ends
    close = ingest_mod._BracketRun.__exit__

    def counted_close(self, *exc):
        left_to_start.append(self.not_started)
        return close(self, *exc)

    monkeypatch.setattr(ingest_mod._BracketRun, "__exit__", counted_close)
    project = tmp_path / "p"
    summary = ingest(root, project, quiet=True, tz="UTC")
    assert left_to_start == [0]  # cancelled frames of the failed bracket are not counted
    assert summary.exit_code == 3
    assert (summary.brackets_merged, summary.brackets_failed) == (2, 1)
    fatal = [p for p in summary.problems if p.fatal]
    assert len(fatal) == 1 and fatal[0].path.endswith(files[0][0].name)
    assert "not ingested: MemoryError" in fatal[0].reason
    with Catalog(project) as cat:
        assert sorted(r["status"] for r in cat.brackets()) == ["done", "done", "failed"]
    monkeypatch.setattr(decode_mod, "load_frame", load)
    again = ingest(root, project, quiet=True, tz="UTC")
    assert again.ok and (again.brackets_merged, again.brackets_skipped) == (1, 2)
    clean = ingest(root, tmp_path / "clean", quiet=True, tz="UTC")
    assert clean.ok and _captures(project) == _captures(tmp_path / "clean")


@pytest.mark.parametrize(
    ("cores", "workers", "openmp_threads"),
    [(1, 1, 1), (2, 2, 1), (3, 3, 1), (8, 4, 2), (16, 4, 4)],
)
def test_decode_workers_share_the_cores(monkeypatch, cores, workers, openmp_threads):
    """One frame per core (at most 4); LibRaw's OpenMP threads shared out between them."""
    monkeypatch.setattr(ingest_mod.os, "cpu_count", lambda: cores)
    assert ingest_mod.decode_workers() == workers
    assert ingest_mod.openmp_threads_per_frame(workers) == openmp_threads
    # with queued frames to start beside it, a frame keeps its share; the last takes the cores
    assert ingest_mod.openmp_threads_per_frame(workers, waiting=workers) == openmp_threads
    assert ingest_mod.openmp_threads_per_frame(workers, waiting=0) == cores
    if workers > 2:
        assert ingest_mod.openmp_threads_per_frame(workers, waiting=1) == cores // 2


def test_decode_worker_limits_openmp_in_its_own_thread():
    """The limit is per thread: a decode worker's, not the caller's (nor torch's)."""
    from concurrent.futures import ThreadPoolExecutor

    import rawpy  # noqa: F401  (LibRaw's OpenMP runtime)
    from threadpoolctl import threadpool_info

    def openmp_threads() -> list[int]:
        return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "openmp"]

    before = openmp_threads()
    if not before:
        pytest.skip("this LibRaw is built without OpenMP")
    with ThreadPoolExecutor(1, initializer=ingest_mod.limit_openmp_threads, initargs=(1,)) as pool:
        assert set(pool.submit(openmp_threads).result()) == {1}
    assert openmp_threads() == before


def test_catalog_hashes_are_the_files_hashes(card, tmp_path):
    """The .hdr and .png are hashed from the bytes written, the .exr from its file."""
    root, _ = card
    project = tmp_path / "project"
    summary = ingest(root, project, quiet=True, tz="UTC")
    assert summary.ok and summary.brackets_merged == 3
    with Catalog(project) as cat:
        rows = cat.connect().execute("SELECT path, kind, sha256 FROM outputs").fetchall()
    kinds = {row["kind"] for row in rows}
    assert {"hdr", "exr", "overflow_png"} <= kinds
    for row in rows:
        data = (project / row["path"]).read_bytes()
        assert row["sha256"] == hashlib.sha256(data).hexdigest(), row["path"]
    again = ingest(root, project, quiet=True, tz="UTC")  # the recorded hashes make a re-run a no-op
    assert again.brackets_skipped == 3 and again.brackets_merged == 0


def test_held_back_frames_do_not_hang_an_interrupted_run(card, tmp_path, monkeypatch):
    """An unexpected error while frames wait for their turn ends the run, without a hang."""
    import threading

    root, _ = card
    monkeypatch.setattr(ingest_mod, "_DECODE_AHEAD_MAX_BYTES", 1)  # every next frame waits

    def interrupted(self, job):
        for frame in job.decoding:
            frame.result()
        time.sleep(0.2)  # the workers now hold the next bracket's frames, waiting
        raise KeyboardInterrupt

    monkeypatch.setattr(ingest_mod._BracketRun, "_finish", interrupted)
    raised: list[BaseException] = []

    def run() -> None:
        try:
            ingest(root, tmp_path / "p", quiet=True, tz="UTC")
        except BaseException as error:  # noqa: BLE001 - the test inspects it
            raised.append(error)

    worker = threading.Thread(target=run, daemon=True)
    worker.start()
    worker.join(timeout=60)
    assert not worker.is_alive(), "the run hung on frames waiting for their turn"
    assert len(raised) == 1 and isinstance(raised[0], KeyboardInterrupt)
