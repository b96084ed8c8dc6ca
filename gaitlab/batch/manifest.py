"""Read a batch manifest: a CSV listing sessions and their metadata.

The manifest is a UTF-8 CSV with a header row. Columns:

==============  ==========================================================================
``session``     path of the bag file or folder, relative to the manifest's folder or
                absolute (``path`` is accepted as a synonym); required
``patient_id``  the patient's identifier
``session_date``  ISO date ``YYYY-MM-DD``
``protocol``    protocol or condition
``notes``       free text
``walker_speed_m_s``  the walker's set speed in m/s (``0.5`` or ``0.5 m/s``); the report's
                protocol line shows it, and it wins over a speed named in ``protocol``
                (``straight_0.5``)
==============  ==========================================================================

Other columns are kept as extra metadata. A row's values must agree with the session's
sidecar where both give one. A row whose session does not exist, or whose values are
malformed, becomes a failed session of the batch (the others still run); a manifest that is
not a CSV with a ``session`` column is an error for the whole batch.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
import re
from pathlib import Path

from gaitlab.batch.discover import (
    METADATA_FIELDS,
    SessionSpec,
    describe_session,
    metadata_from_mapping,
)
from gaitlab.errors import InputError

PATH_COLUMNS: tuple[str, ...] = ("session", "path")
WALKER_SPEED_COLUMN = "walker_speed_m_s"
MAX_WALKER_SPEED_M_S = 3.0
"""Fastest plausible walker speed: a larger number is a slip (km/h, cm/s), not a speed."""
_SPEED = re.compile(r"^([0-9]*\.?[0-9]+)\s*(?:m/s)?$")


def read_manifest(manifest: Path, /) -> list[SessionSpec]:
    """Read the sessions listed in a manifest CSV, in row order.

    Parameters
    ----------
    manifest : Path
        The CSV file (see the module notes for its columns).

    Returns
    -------
    list of SessionSpec
        One per data row (blank rows are skipped); rows that cannot be used carry a
        ``problem`` naming the file and the row number (the header is row 1).

    Raises
    ------
    InputError
        When the file cannot be read or has no ``session`` column.
    """
    manifest = Path(os.path.abspath(manifest))
    try:
        text = manifest.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"manifest {manifest} is not readable UTF-8 text: {err}") from err
    try:
        rows = list(csv.reader(text.splitlines()))
    except csv.Error as err:
        raise InputError(f"manifest {manifest} is not a CSV file: {err}") from err
    if not rows:
        raise InputError(f"manifest {manifest} is empty (expected a header row with 'session')")
    header = [h.strip() for h in rows[0]]
    path_column = next((c for c in PATH_COLUMNS if c in header), None)
    if path_column is None:
        raise InputError(
            f"manifest {manifest} has no 'session' column (found: {', '.join(header) or 'none'}; "
            f"expected session, {', '.join(METADATA_FIELDS)})"
        )
    duplicated = sorted({h for h in header if header.count(h) > 1})
    if duplicated:
        raise InputError(f"manifest {manifest} repeats the column {duplicated[0]!r}")
    specs: list[SessionSpec] = []
    for number, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        origin = f"{manifest.name} row {number}"
        if len(row) != len(header):
            specs.append(
                SessionSpec(
                    manifest,
                    "missing",
                    f"row{number}",
                    origin,
                    problem=f"{origin}: {len(row)} fields, the header has {len(header)}",
                )
            )
            continue
        values = dict(zip(header, row, strict=True))
        raw_path = values.pop(path_column).strip()
        for other in PATH_COLUMNS:
            values.pop(other, None)
        if not raw_path:
            specs.append(
                SessionSpec(
                    manifest,
                    "missing",
                    f"row{number}",
                    origin,
                    problem=f"{origin}: empty '{path_column}' (expected a bag path)",
                )
            )
            continue
        path = Path(raw_path).expanduser()
        if not path.is_absolute():
            path = manifest.parent / path
        name = _name_for(Path(os.path.abspath(path)), manifest.parent)
        try:
            listed = metadata_from_mapping(values, source=origin)
            speed = walker_speed(values.get(WALKER_SPEED_COLUMN), where=origin)
            if speed is not None:
                extra = {**listed.extra, WALKER_SPEED_COLUMN: speed}
                listed = dataclasses.replace(listed, extra=extra)
        except InputError as err:
            specs.append(
                SessionSpec(
                    Path(os.path.abspath(path)), "missing", name, origin, problem=str(err)
                )
            )
            continue
        specs.append(describe_session(path, name=name, origin=origin, listed=listed))
    return specs


def walker_speed(text: str | None, /, *, where: str) -> float | None:
    """The walker speed of a manifest cell, m/s (None when empty).

    Raises
    ------
    InputError
        When the cell is not a speed in m/s above 0 and at most :data:`MAX_WALKER_SPEED_M_S`.
    """
    if text is None or not text.strip():
        return None
    match = _SPEED.match(text.strip())
    speed = float(match.group(1)) if match else math.nan
    if not 0.0 < speed <= MAX_WALKER_SPEED_M_S:
        raise InputError(
            f"{where}: {WALKER_SPEED_COLUMN} must be the walker's speed in m/s "
            f"(above 0, at most {MAX_WALKER_SPEED_M_S:g}), got {text.strip()!r}"
        )
    return speed


def _name_for(path: Path, base: Path) -> str:
    try:
        rel = path.relative_to(base)
        parts = list(rel.parts)
    except ValueError:
        parts = [path.name]
    if parts and parts[-1].endswith(".bag"):
        parts[-1] = parts[-1][: -len(".bag")]
    return "/".join(parts) or path.name

