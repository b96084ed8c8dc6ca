"""One CSV across all sessions of a batch, for the lab's own statistics.

A row per analysed session: its key, patient, date, protocol, notes and input checksum, then
for each headline measure (the report's key parameters, SI units as in ``cycles.csv``) the
mean, SD and number of valid cycles, per side (``_left``, ``_right``) and over both sides
(``_both``), e.g. ``step_length_m_left_mean``, ``cadence_steps_per_min_both_sd``.

Text cells that a spreadsheet would run as a formula (starting with ``=``, ``+``, ``-``, ``@``,
tab or carriage return) are prefixed with ``'`` (OWASP, "CSV injection"): clinicians open this
file in Excel, and notes are free text.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path

from gaitlab.batch.history import SessionRecord
from gaitlab.io.atomic import write_text_atomic

ID_COLUMNS: tuple[str, ...] = (
    "session_key",
    "patient_id",
    "session_date",
    "protocol",
    "notes",
    "input_path",
    "input_sha256",
)
_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


def spreadsheet_safe(text: str | None, /) -> str:
    """A text cell that spreadsheets show as text (see the module notes)."""
    if text is None:
        return ""
    return "'" + text if text.startswith(_FORMULA_START) else text


def measure_columns(records: Sequence[SessionRecord], /) -> list[str]:
    """The measure columns, in the key-table order, for the measures the records hold."""
    seen: list[tuple[str, str]] = []
    for record in records:
        for m in record.measures:
            if (m.measure, m.side) not in seen:
                seen.append((m.measure, m.side))
    columns: list[str] = []
    for measure, side in seen:
        columns.extend(f"{measure}_{side}_{stat}" for stat in ("mean", "sd", "n"))
    return columns


def sessions_table(records: Sequence[SessionRecord], /) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the export (numbers as ``repr`` floats, empty when missing)."""
    columns = measure_columns(records)
    header = [*ID_COLUMNS, *columns]
    rows = []
    for r in records:
        values = {f"{m.measure}_{m.side}_{k}": v for m in r.measures for k, v in
                  (("mean", m.mean), ("sd", m.sd), ("n", m.n))}
        row = [
            r.session_key,
            spreadsheet_safe(r.patient_id),
            r.session_date or "",
            spreadsheet_safe(r.protocol),
            spreadsheet_safe(r.notes),
            spreadsheet_safe(r.input_path),
            r.input_sha256 or "",
        ]
        for column in columns:
            value = values.get(column)
            if value is None or (isinstance(value, float) and not math.isfinite(value)):
                row.append("")
            else:
                row.append(repr(float(value)) if not column.endswith("_n") else str(int(value)))
        rows.append(row)
    return header, rows


def write_sessions_csv(path: Path, records: Sequence[SessionRecord], /) -> None:
    """Write the export CSV atomically (UTF-8, one header row)."""
    header, rows = sessions_table(records)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    write_text_atomic(Path(path), buf.getvalue())
