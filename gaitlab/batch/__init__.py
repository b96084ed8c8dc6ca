"""Batch processing: many sessions, resumable and parallel, with each patient's history.

Sessions run in local worker processes or on a Dask cluster.

Public names::

    run_batch(source, out, *, config=None, jobs=1, scheduler=None, ...) -> BatchResult
    discover(source) -> list[SessionSpec]          folder scan or manifest CSV, with sidecars
    input_checksum(path), resume_decision(session_dir, ...)
    HistoryIndex(out), rebuild_index(out)          the SQLite patient-history index
    write_history_report(out, patient_id, dest)    a patient's longitudinal report
    write_sessions_csv(path, records), write_index_html(path, records)

See :mod:`gaitlab.batch.run` for the output layout and the rules on missing metadata and
duplicates.
"""

from __future__ import annotations

from gaitlab.batch.discover import SessionMetadata, SessionSpec, discover, safe_name
from gaitlab.batch.export import write_sessions_csv
from gaitlab.batch.history import HistoryIndex, SessionRecord, rebuild_index
from gaitlab.batch.history_report import write_history_report
from gaitlab.batch.index_html import write_index_html
from gaitlab.batch.resume import ResumeDecision, input_checksum, resume_decision
from gaitlab.batch.run import BatchResult, SessionOutcome, run_batch

__all__ = [
    "BatchResult",
    "HistoryIndex",
    "ResumeDecision",
    "SessionMetadata",
    "SessionOutcome",
    "SessionRecord",
    "SessionSpec",
    "discover",
    "input_checksum",
    "rebuild_index",
    "resume_decision",
    "run_batch",
    "safe_name",
    "write_history_report",
    "write_index_html",
    "write_sessions_csv",
]
