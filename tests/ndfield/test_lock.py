"""Tests for ndfield/lock.py: one writer per project, with real processes."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ndfield.cli import main
from ndfield.exit_status import FAILED
from ndfield.lock import LOCK_NAME, ProjectLock, ProjectLockedError

_HOLDER = """
import sys, time
from pathlib import Path
from ndfield.lock import ProjectLock
project, hold_s = sys.argv[1], float(sys.argv[2])
with ProjectLock(project, "ndfield ingest card --out " + project):
    Path(project, "held").write_text("1")
    time.sleep(hold_s)
    Path(project, "releasing").write_text("1")
"""


def _start_holder(project: Path, hold_s: float) -> subprocess.Popen:
    process = subprocess.Popen([sys.executable, "-c", _HOLDER, str(project), str(hold_s)])
    deadline = time.monotonic() + 30
    while not (project / "held").exists():
        assert process.poll() is None, "the holder exited early"
        assert time.monotonic() < deadline, "the holder never took the lock"
        time.sleep(0.05)
    return process


def test_second_writer_exits_with_a_message_naming_the_first(tmp_path, capsys):
    holder = _start_holder(tmp_path, 60)
    try:
        assert main(["glare", str(tmp_path)]) == FAILED
        err = capsys.readouterr().err
        assert "is in use by 'ndfield ingest card" in err
        assert f"process {holder.pid}" in err and "--wait" in err
        assert "Traceback" not in err
    finally:
        holder.kill()
        holder.wait()


def test_wait_takes_the_lock_once_the_first_writer_is_done(tmp_path):
    holder = _start_holder(tmp_path, 1.0)
    began = time.monotonic()
    with ProjectLock(tmp_path, "second", wait_s=30, notify=lambda _: None):
        assert (tmp_path / "releasing").exists(), "the lock was shared while the first held it"
        assert json.loads((tmp_path / LOCK_NAME).read_text())["command"] == "second"
    assert time.monotonic() - began < 30
    holder.wait()


def test_stale_lock_of_a_killed_process_is_taken_over_with_a_message(tmp_path):
    holder = _start_holder(tmp_path, 60)
    os.kill(holder.pid, signal.SIGKILL)
    holder.wait()
    assert (tmp_path / LOCK_NAME).exists()  # kill -9 left the file behind
    messages: list[str] = []
    with ProjectLock(tmp_path, "after the crash", notify=messages.append):
        pass
    assert len(messages) == 1 and "stale lock" in messages[0]
    assert f"process {holder.pid}" in messages[0]
    assert not (tmp_path / LOCK_NAME).exists()


def test_lock_is_released_and_reusable_in_one_process(tmp_path):
    with ProjectLock(tmp_path, "first"):
        with pytest.raises(ProjectLockedError, match="'first'"):
            ProjectLock(tmp_path, "second").acquire()
    with ProjectLock(tmp_path, "third"):
        assert json.loads((tmp_path / LOCK_NAME).read_text())["pid"] == os.getpid()


def test_ingest_creates_and_locks_a_new_project(tmp_path, capsys):
    project = tmp_path / "new-project"
    code = main(["ingest", str(tmp_path / "no-card"), "--out", str(project), "--tz", "UTC"])
    assert code == FAILED and project.is_dir() and not (project / LOCK_NAME).exists()
    assert "Traceback" not in capsys.readouterr().err
