"""The project catalog: a SQLite database at ``PROJECT/catalog.sqlite``.

It records every source file read from a card (path relative to the card,
size, SHA-256 content hash, EXIF as JSON, status), every bracket, every output
file (path relative to the project, kind, SHA-256, status), every run (with the
process that ran it: a run left ``running`` by a process that is gone is marked
``killed`` when the next one starts), every problem, and the calibrate stage's
panoramas (table ``calibrations``).  Stages read and write these tables through
the methods here, never with SQL of their own; :meth:`Catalog.ensure_table`
remains for a stage's private table.

A bracket recorded again from a card whose frames changed (one deleted or
replaced) is a new bracket (its id hashes its frames' content); it *supersedes*
the old one (:meth:`Catalog.superseding`, :meth:`Catalog.supersede`): it takes
over the old capture's output name, the old bracket is marked ``superseded``, and
only one capture stands for that time.

The database runs in WAL mode with foreign keys on.  The ingest commits one
transaction per bracket, *after* that bracket's outputs were renamed into
place, so a run killed at any moment leaves a bracket either recorded as done
with complete outputs, or not done (and redone by the next run).

Public objects
--------------
Catalog, SCHEMA_VERSION, CATALOG_NAME
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import sqlite3
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ndfield.provenance import now_utc_text

__all__ = ["Catalog", "SCHEMA_VERSION", "CATALOG_NAME"]

CATALOG_NAME = "catalog.sqlite"
#: Version of the tables defined here; stored in the ``meta`` table.
SCHEMA_VERSION = 2

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (
    key TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS runs (
    run_id INTEGER PRIMARY KEY AUTOINCREMENT,
    command TEXT NOT NULL,
    started_utc TEXT NOT NULL,
    finished_utc TEXT,
    card_dir TEXT,
    options_json TEXT NOT NULL DEFAULT '{}',
    status TEXT NOT NULL DEFAULT 'running',
    summary_json TEXT,
    pid INTEGER,
    host TEXT
);
CREATE TABLE IF NOT EXISTS brackets (
    bracket_id TEXT PRIMARY KEY,
    camera_body TEXT NOT NULL,
    lens_model TEXT,
    f_number REAL,
    iso REAL,
    camera_time TEXT NOT NULL,
    capture_time TEXT,
    n_frames INTEGER NOT NULL,
    exposures_json TEXT NOT NULL,
    status TEXT NOT NULL DEFAULT 'pending',
    reason TEXT,
    merge_json TEXT,
    output_stem TEXT,
    run_id INTEGER REFERENCES runs(run_id),
    consistency_median REAL,
    consistency_p95 REAL
);
CREATE TABLE IF NOT EXISTS sources (
    source_id INTEGER PRIMARY KEY AUTOINCREMENT,
    rel_path TEXT NOT NULL,
    size_bytes INTEGER NOT NULL,
    sha256 TEXT NOT NULL,
    kind TEXT,
    exif_json TEXT NOT NULL DEFAULT '{}',
    status TEXT NOT NULL,
    reason TEXT,
    bracket_id TEXT REFERENCES brackets(bracket_id),
    frame_index INTEGER,
    run_id INTEGER REFERENCES runs(run_id),
    UNIQUE (rel_path, sha256)
);
CREATE TABLE IF NOT EXISTS outputs (
    output_id INTEGER PRIMARY KEY AUTOINCREMENT,
    path TEXT NOT NULL UNIQUE,
    kind TEXT NOT NULL,
    sha256 TEXT NOT NULL,
    status TEXT NOT NULL,
    bracket_id TEXT REFERENCES brackets(bracket_id),
    run_id INTEGER REFERENCES runs(run_id)
);
CREATE TABLE IF NOT EXISTS problems (
    problem_id INTEGER PRIMARY KEY AUTOINCREMENT,
    run_id INTEGER NOT NULL REFERENCES runs(run_id),
    path TEXT,
    bracket_id TEXT,
    reason TEXT NOT NULL,
    fatal INTEGER NOT NULL DEFAULT 1
);
CREATE TABLE IF NOT EXISTS calibrations (
    panorama TEXT PRIMARY KEY,
    captures_json TEXT NOT NULL,
    time TEXT NOT NULL,
    signature TEXT NOT NULL,
    status TEXT NOT NULL,
    reason TEXT,
    provenance_json TEXT NOT NULL DEFAULT '{}',
    outputs_json TEXT NOT NULL DEFAULT '{}',
    index_json TEXT NOT NULL DEFAULT '{}',
    run_id INTEGER,
    updated_utc TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS sources_bracket ON sources(bracket_id);
CREATE INDEX IF NOT EXISTS sources_sha ON sources(sha256);
CREATE INDEX IF NOT EXISTS outputs_bracket ON outputs(bracket_id);
CREATE INDEX IF NOT EXISTS problems_run ON problems(run_id);
"""


#: Columns added since schema version 1: (table, column, SQL type).
_ADDED_COLUMNS = (
    ("brackets", "consistency_median", "REAL"),
    ("brackets", "consistency_p95", "REAL"),
    ("runs", "pid", "INTEGER"),
    ("runs", "host", "TEXT"),
)


def _finite_or_none(value: float | None) -> float | None:
    """``value``, or None for a missing or NaN figure (SQLite has no NaN)."""
    if value is None or value != value:
        return None
    return float(value)


def _alive(pid: int | None) -> bool:
    """Whether process ``pid`` of this machine still runs (False for None and this one).

    This process's own earlier runs are over: a run is one call, so one left
    ``running`` by this process ended in an error before it was finished.
    """
    if pid is None or int(pid) == os.getpid():
        return False
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # another user's process: it exists
    return True


def _upgrade(conn: sqlite3.Connection) -> None:
    """Add the columns a catalog of an older schema lacks (its rows are kept)."""
    for table, column, kind in _ADDED_COLUMNS:
        have = {r["name"] for r in conn.execute(f"PRAGMA table_info({table})")}
        if column not in have:
            conn.execute(f"ALTER TABLE {table} ADD COLUMN {column} {kind}")


class Catalog:
    """The SQLite catalog of one project folder.

    Parameters
    ----------
    project_dir : path-like
        Project folder; the database is ``project_dir/catalog.sqlite``.

    Examples
    --------
    >>> import tempfile
    >>> with Catalog(tempfile.mkdtemp()) as cat:
    ...     cat.schema_version()
    2
    """

    def __init__(self, project_dir: str | os.PathLike[str]):
        self.project_dir = Path(project_dir)
        self.path = self.project_dir / CATALOG_NAME
        self._conn: sqlite3.Connection | None = None

    # -- connection -------------------------------------------------------
    def connect(self) -> sqlite3.Connection:
        """Open (and create or upgrade) the database; returns the connection."""
        if self._conn is not None:
            return self._conn
        self.project_dir.mkdir(parents=True, exist_ok=True)
        conn = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
        conn.row_factory = sqlite3.Row
        conn.execute("PRAGMA journal_mode=WAL")
        conn.execute("PRAGMA synchronous=FULL")
        conn.execute("PRAGMA foreign_keys=ON")
        conn.executescript(_SCHEMA)
        row = conn.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()
        if row is not None and int(row["value"]) > SCHEMA_VERSION:
            conn.close()
            raise RuntimeError(
                f"{self.path}: catalog schema {row['value']} is newer than this ndfield "
                f"({SCHEMA_VERSION}); upgrade ndfield"
            )
        _upgrade(conn)
        conn.execute(
            "INSERT INTO meta(key, value) VALUES ('schema_version', ?) "
            "ON CONFLICT(key) DO UPDATE SET value=excluded.value",
            (str(SCHEMA_VERSION),),
        )
        self._conn = conn
        return conn

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    def __enter__(self) -> Catalog:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @contextlib.contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """One atomic transaction (``BEGIN IMMEDIATE`` ... ``COMMIT``)."""
        conn = self.connect()
        conn.execute("BEGIN IMMEDIATE")
        try:
            yield conn
        except BaseException:
            conn.execute("ROLLBACK")
            raise
        conn.execute("COMMIT")

    def schema_version(self) -> int:
        row = self.connect().execute("SELECT value FROM meta WHERE key='schema_version'")
        return int(row.fetchone()["value"])

    def ensure_table(self, create_sql: str) -> None:
        """Run a ``CREATE TABLE IF NOT EXISTS ...`` statement of another stage."""
        if "IF NOT EXISTS" not in create_sql.upper():
            raise ValueError("ensure_table needs CREATE TABLE IF NOT EXISTS")
        self.connect().executescript(create_sql)

    # -- runs -------------------------------------------------------------
    def start_run(self, command: str, card_dir: str | None, options: dict[str, Any]) -> int:
        """Record a run of ``command`` by this process as ``running``; returns its id.

        Runs left ``running`` by a process that is gone are marked ``killed`` first
        (:meth:`mark_killed_runs`).
        """
        self.mark_killed_runs()
        cur = self.connect().execute(
            "INSERT INTO runs(command, started_utc, card_dir, options_json, pid, host) "
            "VALUES (?,?,?,?,?,?)",
            (
                command,
                now_utc_text(),
                card_dir,
                json.dumps(options, default=str, sort_keys=True),
                os.getpid(),
                socket.gethostname(),
            ),
        )
        return int(cur.lastrowid)

    def mark_killed_runs(self) -> list[sqlite3.Row]:
        """Mark ``killed`` every run still ``running`` whose process has ended.

        A run of another machine (a project on a shared drive) is left alone: its
        process cannot be seen from here.  Returns the runs marked.
        """
        conn = self.connect()
        rows = conn.execute("SELECT * FROM runs WHERE status='running' ORDER BY run_id").fetchall()
        here = socket.gethostname()
        killed = [r for r in rows if (r["host"] in (None, here)) and not _alive(r["pid"])]
        for row in killed:
            conn.execute(
                "UPDATE runs SET status='killed', finished_utc=? WHERE run_id=? "
                "AND status='running'",
                (now_utc_text(), row["run_id"]),
            )
        return killed

    def runs(self) -> list[sqlite3.Row]:
        """Every run, oldest first."""
        return self.connect().execute("SELECT * FROM runs ORDER BY run_id").fetchall()

    def finish_run(self, run_id: int, status: str, summary: dict[str, Any]) -> None:
        self.connect().execute(
            "UPDATE runs SET finished_utc=?, status=?, summary_json=? WHERE run_id=?",
            (now_utc_text(), status, json.dumps(summary, default=str, sort_keys=True), run_id),
        )

    # -- sources ----------------------------------------------------------
    def record_source(
        self,
        rel_path: str,
        *,
        size_bytes: int,
        sha256: str,
        kind: str | None,
        exif: dict[str, Any],
        status: str,
        reason: str | None = None,
        run_id: int | None = None,
        conn: sqlite3.Connection | None = None,
    ) -> None:
        """Insert or update one source file (keyed by relative path and hash).

        A file already ingested keeps its ``ingested`` status and bracket.
        """
        conn = conn or self.connect()
        conn.execute(
            """INSERT INTO sources(rel_path, size_bytes, sha256, kind, exif_json, status,
                                   reason, run_id)
               VALUES (?,?,?,?,?,?,?,?)
               ON CONFLICT(rel_path, sha256) DO UPDATE SET
                   exif_json=excluded.exif_json,
                   status=CASE WHEN sources.status='ingested' THEN sources.status
                               ELSE excluded.status END,
                   reason=CASE WHEN sources.status='ingested' THEN sources.reason
                               ELSE excluded.reason END,
                   run_id=excluded.run_id""",
            (
                rel_path,
                size_bytes,
                sha256,
                kind,
                json.dumps(exif, default=str, sort_keys=True),
                status,
                reason,
                run_id,
            ),
        )

    def source(self, rel_path: str) -> sqlite3.Row | None:
        return (
            self.connect()
            .execute("SELECT * FROM sources WHERE rel_path=? ORDER BY source_id DESC", (rel_path,))
            .fetchone()
        )

    def sources(self) -> list[sqlite3.Row]:
        return self.connect().execute("SELECT * FROM sources ORDER BY rel_path").fetchall()

    # -- brackets ---------------------------------------------------------
    def record_bracket(
        self,
        bracket_id: str,
        *,
        camera_body: str,
        lens_model: str | None,
        f_number: float,
        iso: float,
        camera_time: str,
        capture_time: str,
        exposures_s: list[float],
        output_stem: str,
        members: list[tuple[str, str]],
        run_id: int | None = None,
        conn: sqlite3.Connection | None = None,
    ) -> None:
        """Insert a bracket as ``pending`` (no-op if it exists) and link its frames.

        ``members`` lists ``(rel_path, sha256)`` in frame order.
        """
        conn = conn or self.connect()
        conn.execute(
            """INSERT INTO brackets(bracket_id, camera_body, lens_model, f_number, iso,
                   camera_time, capture_time, n_frames, exposures_json, output_stem, run_id)
               VALUES (?,?,?,?,?,?,?,?,?,?,?)
               ON CONFLICT(bracket_id) DO NOTHING""",
            (
                bracket_id,
                camera_body,
                lens_model,
                f_number,
                iso,
                camera_time,
                capture_time,
                len(members),
                json.dumps(exposures_s),
                output_stem,
                run_id,
            ),
        )
        for index, (rel_path, sha) in enumerate(members):
            conn.execute(
                "UPDATE sources SET bracket_id=?, frame_index=? WHERE rel_path=? AND sha256=?",
                (bracket_id, index, rel_path, sha),
            )

    def bracket(self, bracket_id: str) -> sqlite3.Row | None:
        return (
            self.connect()
            .execute("SELECT * FROM brackets WHERE bracket_id=?", (bracket_id,))
            .fetchone()
        )

    def stem_taken(self, output_stem: str, bracket_id: str) -> bool:
        """True if another bracket already uses ``output_stem``."""
        row = (
            self.connect()
            .execute(
                "SELECT 1 FROM brackets WHERE output_stem=? AND bracket_id<>? LIMIT 1",
                (output_stem, bracket_id),
            )
            .fetchone()
        )
        return row is not None

    def brackets(self) -> list[sqlite3.Row]:
        return self.connect().execute("SELECT * FROM brackets ORDER BY camera_time").fetchall()

    def done_brackets(self) -> list[sqlite3.Row]:
        """Brackets merged into a capture (status ``done``, with an output stem), by local time."""
        return (
            self.connect()
            .execute(
                "SELECT * FROM brackets WHERE status='done' AND output_stem IS NOT NULL "
                "ORDER BY capture_time"
            )
            .fetchall()
        )

    def frame_exif(self, bracket_id: str) -> list[dict[str, Any]]:
        """The EXIF records (as :meth:`record_source` stored them) of a bracket's frames."""
        rows = self.connect().execute(
            "SELECT exif_json FROM sources WHERE bracket_id=? ORDER BY frame_index", (bracket_id,)
        )
        records = []
        for (text,) in rows:
            try:
                records.append(json.loads(text or "{}"))
            except ValueError:
                records.append({})
        return records

    def superseding(
        self, bracket_id: str, camera_body: str, member_sha256: list[str]
    ) -> list[sqlite3.Row]:
        """The brackets of the same camera that ``bracket_id`` replaces, first the oldest.

        Those are the other brackets, not already superseded, holding a frame with the
        same content (SHA-256) as one of the new bracket's: the card's bracket changed
        (a frame deleted or replaced, or frames grouped anew) and the old capture stands
        for the same time.  Frames are matched by content, so another card whose files
        reuse the names is never taken for an edit.
        """
        if not member_sha256:
            return []
        marks = ",".join("?" * len(member_sha256))
        return (
            self.connect()
            .execute(
                f"""SELECT DISTINCT b.* FROM brackets b
                    JOIN sources s ON s.bracket_id = b.bracket_id
                    WHERE s.sha256 IN ({marks}) AND b.bracket_id <> ? AND b.camera_body = ?
                      AND b.status <> 'superseded'
                    ORDER BY b.output_stem IS NULL, b.capture_time""",
                (*member_sha256, bracket_id, camera_body),
            )
            .fetchall()
        )

    def supersede(
        self, old_id: str, new_id: str, run_id: int | None, conn: sqlite3.Connection
    ) -> None:
        """Mark bracket ``old_id`` as replaced by ``new_id`` (inside :meth:`transaction`).

        The old bracket gives up its output stem.  Outputs the new bracket writes to
        the same paths are re-recorded under it; any others of the old bracket stay on
        disk, recorded with status ``superseded`` (nothing is deleted).
        """
        conn.execute(
            "UPDATE brackets SET status='superseded', output_stem=NULL, reason=?, run_id=? "
            "WHERE bracket_id=?",
            (f"replaced by bracket {new_id}: its frames changed on the card", run_id, old_id),
        )
        conn.execute("UPDATE outputs SET status='superseded' WHERE bracket_id=?", (old_id,))

    def complete_bracket(
        self,
        bracket_id: str,
        *,
        outputs: list[tuple[str, str, str]],
        merge_info: dict[str, Any],
        run_id: int | None,
        conn: sqlite3.Connection,
        left_out: dict[str, str] | None = None,
        consistency: tuple[float, float] | None = None,
    ) -> None:
        """Record a bracket's outputs ``(rel_path, kind, sha256)`` and mark it done.

        ``consistency`` is the capture's (median, p95) relative disagreement between
        its frames [-] (see :func:`ndfield.capture.frame_checks.consistency`).

        Its frames become ``ingested``, except those in ``left_out``
        (``rel_path -> reason``, e.g. a frame that could not be decoded), which
        become ``problem``.  Call inside :meth:`transaction`, after every
        output is in place.
        """
        for rel_path, kind, sha in outputs:
            conn.execute(
                """INSERT INTO outputs(path, kind, sha256, status, bracket_id, run_id)
                   VALUES (?,?,?,'done',?,?)
                   ON CONFLICT(path) DO UPDATE SET kind=excluded.kind, sha256=excluded.sha256,
                       status='done', bracket_id=excluded.bracket_id, run_id=excluded.run_id""",
                (rel_path, kind, sha, bracket_id, run_id),
            )
        median, p95 = consistency if consistency is not None else (None, None)
        conn.execute(
            "UPDATE brackets SET status='done', reason=NULL, merge_json=?, run_id=?, "
            "consistency_median=?, consistency_p95=? WHERE bracket_id=?",
            (
                json.dumps(merge_info, default=str, sort_keys=True),
                run_id,
                _finite_or_none(median),
                _finite_or_none(p95),
                bracket_id,
            ),
        )
        conn.execute(
            "UPDATE sources SET status='ingested', reason=NULL WHERE bracket_id=?",
            (bracket_id,),
        )
        for rel_path, reason in (left_out or {}).items():
            conn.execute(
                "UPDATE sources SET status='problem', reason=? WHERE bracket_id=? AND rel_path=?",
                (reason, bracket_id, rel_path),
            )

    def fail_bracket(self, bracket_id: str, reason: str, run_id: int | None) -> None:
        self.connect().execute(
            "UPDATE brackets SET status='failed', reason=?, run_id=? WHERE bracket_id=?",
            (reason, run_id, bracket_id),
        )

    # -- outputs ----------------------------------------------------------
    def outputs(self, bracket_id: str | None = None) -> list[sqlite3.Row]:
        conn = self.connect()
        if bracket_id is None:
            return conn.execute("SELECT * FROM outputs ORDER BY path").fetchall()
        return conn.execute(
            "SELECT * FROM outputs WHERE bracket_id=? ORDER BY path", (bracket_id,)
        ).fetchall()

    def record_output(
        self,
        rel_path: str,
        kind: str,
        sha256: str,
        *,
        bracket_id: str | None = None,
        run_id: int | None = None,
    ) -> None:
        """Record one output file that is not part of a bracket (e.g. a response curve)."""
        self.connect().execute(
            """INSERT INTO outputs(path, kind, sha256, status, bracket_id, run_id)
               VALUES (?,?,?,'done',?,?)
               ON CONFLICT(path) DO UPDATE SET sha256=excluded.sha256, status='done',
                   run_id=excluded.run_id""",
            (rel_path, kind, sha256, bracket_id, run_id),
        )

    # -- calibrations (the calibrate stage's panoramas) --------------------
    def calibration(self, panorama: str) -> sqlite3.Row | None:
        """The calibration record of one panorama (``panoramas/<stem>.hdr``), if any."""
        return (
            self.connect()
            .execute("SELECT * FROM calibrations WHERE panorama=?", (panorama,))
            .fetchone()
        )

    def record_calibration(
        self,
        panorama: str,
        *,
        captures: list[str],
        time: str,
        signature: str,
        status: str,
        reason: str | None,
        provenance: dict[str, Any],
        outputs: dict[str, str],
        index: dict[str, str],
        run_id: int | None,
    ) -> None:
        """Insert or replace the calibration record of a panorama, in one transaction.

        Parameters
        ----------
        panorama : str
            Project-relative path, e.g. ``panoramas/2026-03-01T08-00-00.hdr``.
        captures : list of str
            File names of the captures it was made from.
        time : str
            ISO 8601 local time of the first capture.
        signature : str
            Hash of every input (outputs are redone when it changes).
        status : {"done", "failed"}
        reason : str or None
            Why it failed.
        provenance, outputs, index : dict
            How it was made; project-relative output paths to SHA-256; its row of the
            panorama folder's index.
        run_id : int or None
        """
        with self.transaction() as conn:
            conn.execute(
                """INSERT INTO calibrations(panorama, captures_json, time, signature, status,
                       reason, provenance_json, outputs_json, index_json, run_id, updated_utc)
                   VALUES (?,?,?,?,?,?,?,?,?,?,?)
                   ON CONFLICT(panorama) DO UPDATE SET captures_json=excluded.captures_json,
                       time=excluded.time, signature=excluded.signature,
                       status=excluded.status, reason=excluded.reason,
                       provenance_json=excluded.provenance_json,
                       outputs_json=excluded.outputs_json, index_json=excluded.index_json,
                       run_id=excluded.run_id, updated_utc=excluded.updated_utc""",
                (
                    panorama,
                    json.dumps(captures),
                    time,
                    signature,
                    status,
                    reason,
                    json.dumps(provenance, default=str, sort_keys=True),
                    json.dumps(outputs, sort_keys=True),
                    json.dumps(index, sort_keys=True),
                    run_id,
                    now_utc_text(),
                ),
            )

    def calibration_index_rows(self) -> list[dict[str, str]]:
        """The panorama-index rows of every calibrated panorama, oldest first."""
        rows = self.connect().execute(
            "SELECT index_json FROM calibrations WHERE status='done' ORDER BY time"
        )
        return [json.loads(r["index_json"]) for r in rows]

    # -- problems ---------------------------------------------------------
    def record_problem(
        self,
        run_id: int,
        path: str | None,
        reason: str,
        *,
        bracket_id: str | None = None,
        fatal: bool = True,
    ) -> None:
        self.connect().execute(
            "INSERT INTO problems(run_id, path, bracket_id, reason, fatal) VALUES (?,?,?,?,?)",
            (run_id, path, bracket_id, reason, int(fatal)),
        )

    def problems(self, run_id: int) -> list[sqlite3.Row]:
        return (
            self.connect()
            .execute("SELECT * FROM problems WHERE run_id=? ORDER BY problem_id", (run_id,))
            .fetchall()
        )
