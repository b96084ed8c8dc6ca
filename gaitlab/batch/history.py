"""The patient-history index: an SQLite database in the batch output folder.

The database (``OUT/gaitlab-history.sqlite``) indexes patients, analysed sessions and each
session's headline measures (mean, SD and number of valid cycles, per side and over both
sides), so that a patient's sessions can be followed over dates without reading every
folder. It is only an index: every row comes from a session folder's ``run.json`` and
``cycles.csv``, and :func:`rebuild_index` recreates it from the folders at any time.

Concurrency: the database is in WAL mode and written only by the batch's parent process
(workers write session folders, never the database); a lock file keeps a second batch from
writing the same output folder at the same time (:func:`gaitlab.batch.run.run_batch`).
Readers (``gaitlab history``) may run while a batch writes.

It also remembers input checksums (see :mod:`gaitlab.batch.resume`), a cache that may be
dropped at any time.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import sqlite3
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

from gaitlab import layout
from gaitlab.batch.discover import protocol_text
from gaitlab.batch.resume import read_run_json
from gaitlab.errors import GaitlabError, OutputError, ReportError

log = logging.getLogger(__name__)

DB_NAME: Final[str] = "gaitlab-history.sqlite"
SESSIONS_FOLDER: Final[str] = "sessions"
FAILED_FOLDER: Final[str] = "failed"
"""Where a failed session's ``failure.json`` and partial outputs go: ``failed/<key>/``."""
FAILURE_FILE: Final[str] = "failure.json"
SCHEMA_VERSION: Final[int] = 1

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS patients (
    patient_id TEXT PRIMARY KEY
);
CREATE TABLE IF NOT EXISTS sessions (
    session_key TEXT PRIMARY KEY,
    patient_id TEXT REFERENCES patients(patient_id),
    session_date TEXT,
    protocol TEXT,
    notes TEXT,
    input_path TEXT,
    input_sha256 TEXT,
    config_fingerprint TEXT,
    indexed_at REAL NOT NULL,
    run_json TEXT NOT NULL,
    summary_json TEXT
);
CREATE INDEX IF NOT EXISTS sessions_by_patient ON sessions(patient_id, session_date);
CREATE TABLE IF NOT EXISTS measures (
    session_key TEXT NOT NULL REFERENCES sessions(session_key) ON DELETE CASCADE,
    measure TEXT NOT NULL,
    side TEXT NOT NULL,
    mean REAL,
    sd REAL,
    n INTEGER NOT NULL,
    PRIMARY KEY (session_key, measure, side)
);
CREATE TABLE IF NOT EXISTS input_checksums (
    path TEXT PRIMARY KEY,
    stat TEXT NOT NULL,
    sha256 TEXT NOT NULL
);
"""


@dataclass(frozen=True)
class MeasureValue:
    """One headline measure of one session.

    Attributes
    ----------
    measure : str
        Column of ``cycles.csv`` (SI units, e.g. ``step_length_m``).
    side : str
        ``left``, ``right`` or ``both``.
    mean, sd : float
        Over the valid cycles (SD with ddof 1; 0 for a single cycle; NaN when none).
    n : int
        Number of valid cycles with a finite value.
    """

    measure: str
    side: str
    mean: float
    sd: float
    n: int


@dataclass(frozen=True)
class SessionRecord:
    """A row of the ``sessions`` table with its measures."""

    session_key: str
    patient_id: str | None
    session_date: str | None
    protocol: str | None
    notes: str | None
    input_path: str | None
    input_sha256: str | None
    config_fingerprint: str | None
    run: dict[str, Any]
    summary: dict[str, Any]
    measures: tuple[MeasureValue, ...] = field(default_factory=tuple)

    def measure(self, name: str, side: str = "both") -> MeasureValue | None:
        """The value of one measure on one side, if recorded."""
        for m in self.measures:
            if m.measure == name and m.side == side:
                return m
        return None


def session_measures(session_dir: Path, /) -> tuple[MeasureValue, ...]:
    """The headline measures of an analysed session, from its ``cycles.csv``.

    The measures are the report's key-table parameters
    (:data:`gaitlab.report.keytable.KEY_PARAMETERS`), computed the same way as the report
    does (:func:`gaitlab.report.keytable.stat`), so the history and the session reports show
    the same numbers.
    """
    from gaitlab.report.keytable import KEY_PARAMETERS, stat
    from gaitlab.report.session import load_session

    session = load_session(session_dir)
    valid = session.valid_cycles
    values = []
    for param in KEY_PARAMETERS:
        sides: Sequence[str | None] = ("left", "right", None) if param.per_side else (None,)
        for side in sides:
            s = stat(valid, param.column, side)
            values.append(MeasureValue(param.column, side or "both", s.mean, s.sd, s.n))
    return tuple(values)


def _text(value: Any) -> str | None:
    return None if value is None or value == "" else str(value)


def _input_path(run: Mapping[str, Any], /) -> str | None:
    """The analysed bag's path as ``run.json`` records it (``session.path``).

    ``run.json["input"]`` is not a path but what was read from the bag (topics, cameras,
    calibration), so it is never taken for one.
    """
    info = run.get("session")
    candidates = [run.get("input_path")]
    if isinstance(info, dict):
        candidates = [info.get("input_path"), info.get("path"), *candidates]
    return next((c for c in candidates if isinstance(c, str) and c), None)


def record_from_folder(out: Path, session_dir: Path, /) -> SessionRecord:
    """Read a session folder into a :class:`SessionRecord`.

    Raises
    ------
    ReportError
        When the folder has no readable ``run.json`` or ``cycles.csv``.
    """
    run = read_run_json(session_dir)
    if run is None:
        raise ReportError(f"session folder {session_dir} has no readable run.json")
    info = run.section("session")
    summary_path = session_dir / layout.SUMMARY
    summary: dict[str, Any] = {}
    if summary_path.is_file():
        with contextlib.suppress(OSError, UnicodeDecodeError, json.JSONDecodeError):
            loaded = json.loads(summary_path.read_text(encoding="utf-8"))
            summary = loaded if isinstance(loaded, dict) else {}
    key = session_dir.resolve().relative_to(Path(out).resolve() / SESSIONS_FOLDER).as_posix()
    return SessionRecord(
        session_key=key,
        patient_id=_text(info.get("patient_id")),
        session_date=_text(info.get("session_date")),
        protocol=protocol_text(info.get("protocol")),
        notes=_text(info.get("notes")),
        input_path=_input_path(run),
        input_sha256=run.input_sha256,
        config_fingerprint=run.config_fingerprint,
        run=run.raw,
        summary=summary,
        measures=session_measures(session_dir),
    )


def _finite(x: float) -> float | None:
    return float(x) if isinstance(x, int | float) and math.isfinite(x) else None


class HistoryIndex:
    """The SQLite index of one batch output folder.

    Parameters
    ----------
    out : Path
        The batch output folder (the database is ``out / DB_NAME``), or the database file.
    create : bool
        Create the database when it does not exist; otherwise a missing one is an error.

    Raises
    ------
    OutputError
        When the database cannot be opened or created.
    ReportError
        When it does not exist and ``create`` is false.
    """

    def __init__(self, out: Path, /, *, create: bool = True) -> None:
        out = Path(out)
        self.path = out if out.suffix == ".sqlite" or out.is_file() else out / DB_NAME
        self.out = self.path.parent
        if not self.path.exists() and not create:
            raise ReportError(
                f"no history database {self.path} (run `gaitlab batch … --out {self.out}` first, "
                "or pass --rebuild to index existing session folders)"
            )
        try:
            self._db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
            self._db.execute("PRAGMA foreign_keys = ON")
            if create:
                self._db.execute("PRAGMA journal_mode = WAL")
                self._db.executescript(_SCHEMA)
                self._db.execute(
                    "INSERT OR REPLACE INTO meta VALUES ('schema_version', ?)",
                    (str(SCHEMA_VERSION),),
                )
            else:
                self._db.execute("SELECT count(*) FROM sessions").fetchone()
        except sqlite3.Error as err:
            raise OutputError(f"cannot open history database {self.path}: {err}") from err

    def close(self) -> None:
        """Close the connection."""
        self._db.close()

    def __enter__(self) -> HistoryIndex:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @contextlib.contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        try:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                yield self._db
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
            self._db.execute("COMMIT")
        except sqlite3.Error as err:
            raise OutputError(f"cannot write history database {self.path}: {err}") from err

    # --- sessions ---------------------------------------------------------------------

    @staticmethod
    def _insert(db: sqlite3.Connection, record: SessionRecord) -> None:
        if record.patient_id is not None:
            db.execute("INSERT OR IGNORE INTO patients VALUES (?)", (record.patient_id,))
        db.execute("DELETE FROM sessions WHERE session_key = ?", (record.session_key,))
        db.execute(
            "INSERT INTO sessions VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (
                record.session_key,
                record.patient_id,
                record.session_date,
                record.protocol,
                record.notes,
                record.input_path,
                record.input_sha256,
                record.config_fingerprint,
                time.time(),
                json.dumps(record.run, sort_keys=True, default=str),
                json.dumps(record.summary, sort_keys=True, default=str),
            ),
        )
        db.executemany(
            "INSERT INTO measures VALUES (?, ?, ?, ?, ?, ?)",
            [
                (record.session_key, m.measure, m.side, _finite(m.mean), _finite(m.sd), m.n)
                for m in record.measures
            ],
        )

    def upsert(self, record: SessionRecord, /) -> None:
        """Insert or replace one session (and its measures) in one transaction."""
        with self._transaction() as db:
            self._insert(db, record)

    def replace_all(self, records: Sequence[SessionRecord], /) -> None:
        """Replace every session, patient and measure by ``records``, in one transaction."""
        with self._transaction() as db:
            db.execute("DELETE FROM measures")
            db.execute("DELETE FROM sessions")
            db.execute("DELETE FROM patients")
            for record in records:
                self._insert(db, record)

    def remove(self, session_key: str, /) -> None:
        """Remove a session from the index."""
        with self._transaction() as db:
            db.execute("DELETE FROM sessions WHERE session_key = ?", (session_key,))

    def keys(self) -> set[str]:
        """Keys of every indexed session."""
        return {row[0] for row in self._db.execute("SELECT session_key FROM sessions")}

    def patients(self) -> list[str]:
        """Every patient id, sorted."""
        return [r[0] for r in self._db.execute("SELECT patient_id FROM patients ORDER BY 1")]

    def sessions(self, patient_id: str | None = None, /) -> list[SessionRecord]:
        """Indexed sessions (of one patient when given), by date then key; undated last."""
        query = (
            "SELECT session_key, patient_id, session_date, protocol, notes, input_path, "
            "input_sha256, config_fingerprint, run_json, summary_json FROM sessions"
        )
        args: tuple[Any, ...] = ()
        if patient_id is not None:
            query += " WHERE patient_id = ?"
            args = (patient_id,)
        query += " ORDER BY session_date IS NULL, session_date, session_key"
        try:
            rows = self._db.execute(query, args).fetchall()
            measures: dict[str, list[MeasureValue]] = {}
            for key, measure, side, mean, sd, n in self._db.execute(
                "SELECT session_key, measure, side, mean, sd, n FROM measures"
            ):
                measures.setdefault(key, []).append(
                    MeasureValue(
                        measure,
                        side,
                        math.nan if mean is None else mean,
                        math.nan if sd is None else sd,
                        n,
                    )
                )
        except sqlite3.Error as err:
            raise ReportError(f"cannot read history database {self.path}: {err}") from err
        return [
            SessionRecord(
                session_key=r[0],
                patient_id=r[1],
                session_date=r[2],
                protocol=r[3],
                notes=r[4],
                input_path=r[5],
                input_sha256=r[6],
                config_fingerprint=r[7],
                run=json.loads(r[8]),
                summary=json.loads(r[9]) if r[9] else {},
                measures=tuple(measures.get(r[0], ())),
            )
            for r in rows
        ]

    # --- checksum cache (gaitlab.batch.resume.ChecksumCache) ----------------------------

    def get_checksum(self, path: Path, stat: str, /) -> str | None:
        """The cached checksum of ``path`` if it was computed for the same ``stat``."""
        row = self._db.execute(
            "SELECT sha256 FROM input_checksums WHERE path = ? AND stat = ?",
            (os.fspath(path), stat),
        ).fetchone()
        return None if row is None else str(row[0])

    def put_checksum(self, path: Path, stat: str, sha256: str, /) -> None:
        """Remember a checksum."""
        with self._transaction() as db:
            db.execute(
                "INSERT OR REPLACE INTO input_checksums VALUES (?, ?, ?)",
                (os.fspath(path), stat, sha256),
            )


def session_folders(out: Path, /) -> list[Path]:
    """Every analysed session folder below ``out/sessions`` (those holding a ``run.json``).

    Hidden entries (unfinished atomic writes) are skipped.
    """
    root = Path(out) / SESSIONS_FOLDER
    if not root.is_dir():
        return []
    found = []
    for here, dirs, files in os.walk(root):
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        if layout.RUN in files:
            found.append(Path(here))
            dirs[:] = []
    return sorted(found)


def rebuild_index(out: Path, /) -> tuple[int, list[str]]:
    """Recreate the history database of ``out`` from its session folders.

    A database file that SQLite cannot read is moved aside (``*.corrupt-<time>``) and a new one
    made. The sessions are replaced in one transaction, so readers see the old index or the new
    one, never a mixture.

    Returns
    -------
    n_indexed : int
        Sessions indexed.
    problems : list of str
        One line per session folder that could not be read (it is left out).
    """
    out = Path(out)
    db_path = out / DB_NAME
    try:
        index = HistoryIndex(out)
    except OutputError:
        if not db_path.exists():
            raise
        aside = db_path.with_name(f"{DB_NAME}.corrupt-{int(time.time())}")
        os.replace(db_path, aside)
        for suffix in ("-wal", "-shm"):
            with contextlib.suppress(FileNotFoundError):
                os.unlink(f"{db_path}{suffix}")
        log.warning("history database %s was unreadable; moved to %s", db_path, aside.name)
        index = HistoryIndex(out)
    records, problems = [], []
    for folder in session_folders(out):
        try:
            records.append(record_from_folder(out, folder))
        except GaitlabError as err:
            problems.append(f"{folder}: {err}")
    with index:
        index.replace_all(records)
    return len(records), problems
