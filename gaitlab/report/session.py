"""Reading a session folder (what ``gaitlab analyze`` writes) for the report.

Only ``cycles.csv`` is required. Everything else (``curves.csv``, ``events.csv``,
``summary.json``, ``run.json``, ``trajectories.csv``) is optional: the report shows "not
available" where a file or a field is missing rather than inventing it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from gaitlab import layout
from gaitlab.errors import ReportError
from gaitlab.io.atomic import read_json_object
from gaitlab.run_record import RunRecord
from gaitlab.skeleton import MARKER_MODEL_CURVES

CYCLE_ID_COLUMNS: tuple[str, ...] = ("side", "cycle")
REQUIRED_CYCLE_COLUMNS: tuple[str, ...] = ("side", "cycle", "start_s", "end_s", "valid")
CURVE_COLUMNS: tuple[str, ...] = ("variable", "side", "pct", "mean", "sd", "n_cycles")


@dataclass
class Session:
    """The tables and metadata of one analysed session.

    Attributes
    ----------
    folder : Path
        The session folder.
    cycles : DataFrame
        ``cycles.csv``: one row per gait cycle, ``valid`` as bool.
    curves : DataFrame or None
        ``curves.csv`` (variable, side, pct, mean, sd, n_cycles).
    events : DataFrame or None
        ``events.csv`` (time_s, side, kind).
    summary : dict
        ``summary.json`` ({} when missing).
    run : RunRecord
        ``run.json`` (empty when missing; a mapping given is taken as the record).
    trajectories : DataFrame or None
        ``trajectories.csv`` (trajectory layout), read only when asked for.
    """

    folder: Path
    cycles: pd.DataFrame
    curves: pd.DataFrame | None = None
    events: pd.DataFrame | None = None
    summary: dict[str, Any] = field(default_factory=dict)
    run: RunRecord = field(default_factory=RunRecord)
    trajectories: pd.DataFrame | None = None

    def __post_init__(self) -> None:
        self.run = RunRecord.of(self.run)

    @property
    def valid_cycles(self) -> pd.DataFrame:
        """The rows of ``cycles`` flagged valid."""
        return self.cycles[self.cycles["valid"]]

    @property
    def session_info(self) -> dict[str, Any]:
        """``run.json["session"]`` ({} when missing)."""
        return self.run.section("session")

    @property
    def patient_id(self) -> str | None:
        """The patient identifier from ``run.json``, if any."""
        return self.run.session.patient_id

    @property
    def session_date(self) -> str | None:
        """The session date from ``run.json`` (ISO text), if any."""
        return self.run.session.session_date

    @property
    def duration_s(self) -> float | None:
        """Recording duration, s: ``run.json``, else the span of the cycles and events."""
        value = self.run.session.duration_s
        if value is not None:
            return value
        spans = []
        if not self.cycles.empty:
            spans.append(float(self.cycles["end_s"].max()))
        if self.events is not None and not self.events.empty:
            spans.append(float(self.events["time_s"].max()))
        return max(spans) if spans else None


def _read_csv(path: Path, required: tuple[str, ...]) -> pd.DataFrame:
    try:
        table = pd.read_csv(path)
    except FileNotFoundError:
        raise
    except (OSError, ValueError, pd.errors.ParserError) as err:
        raise ReportError(f"cannot read {path}: {err}") from err
    missing = [c for c in required if c not in table]
    if missing:
        raise ReportError(
            f"{path} lacks the columns {', '.join(missing)} (expected {', '.join(required)}, …)"
        )
    return table


def _read_json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        return {}
    return read_json_object(path, error=ReportError)


def _numbers(table: pd.DataFrame, columns: tuple[str, ...], path: Path, /) -> None:
    """Raise :class:`ReportError` naming the first column that holds text, not numbers."""
    for column in columns:
        if column not in table:
            continue
        values = pd.to_numeric(table[column], errors="coerce")
        bad = values.isna() & table[column].notna()
        if bad.any():
            raise ReportError(
                f"{path}: column {column!r} must hold numbers, got {table[column][bad].iloc[0]!r}"
            )
        table[column] = values.astype(np.float64)


def _as_bool(series: pd.Series, path: Path) -> pd.Series:
    if series.dtype == bool:
        return series
    text = series.astype(str).str.strip().str.lower()
    truth = {"true": True, "1": True, "1.0": True, "false": False, "0": False, "0.0": False}
    unknown = sorted(set(text) - set(truth))
    if unknown:
        raise ReportError(f"{path}: column 'valid' must be true/false, got {unknown[0]!r}")
    return text.map(truth).astype(bool)


def load_session(folder: Path | str, /, *, trajectories: bool = False) -> Session:
    """Read a session folder.

    Parameters
    ----------
    folder : Path
        Folder written by ``gaitlab analyze`` (or by the metrics engine's ``GaitResult.write``).
    trajectories : bool
        Also read ``trajectories.csv`` (for the trunk-over-time plot) when it exists.

    Raises
    ------
    ReportError
        The folder or its ``cycles.csv`` is missing, or a table lacks its key columns.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ReportError(f"session folder {folder} not found")
    cycles_path = folder / layout.CYCLES
    if not cycles_path.is_file():
        raise ReportError(
            f"session folder {folder} has no cycles.csv (run `gaitlab analyze` first)"
        )
    cycles = _read_csv(cycles_path, REQUIRED_CYCLE_COLUMNS)
    cycles["valid"] = _as_bool(cycles["valid"], cycles_path)
    cycles["side"] = cycles["side"].astype(str)
    for text_column in ("invalid_reason", "unmeasured"):
        if text_column in cycles:
            cycles[text_column] = [
                "" if pd.isna(v) else str(v) for v in cycles[text_column].to_numpy(dtype=object)
            ]
    bad_side = sorted(set(cycles["side"]) - {"left", "right"})
    if bad_side:
        raise ReportError(f"{cycles_path}: side must be left or right, got {bad_side[0]!r}")
    curves = None
    if (folder / layout.CURVES).is_file():
        curves = _read_csv(folder / layout.CURVES, CURVE_COLUMNS)
        curves["side"] = curves["side"].astype(str)
        _numbers(curves, ("pct", "mean", "sd", "n_cycles"), folder / layout.CURVES)
    events = None
    if (folder / layout.EVENTS).is_file():
        events = _read_csv(folder / layout.EVENTS, ("time_s", "side", "kind"))
    traj = None
    if trajectories and (folder / layout.TRAJECTORIES).is_file():
        traj = _read_csv(folder / layout.TRAJECTORIES, ("time_s",))
    summary = _read_json(folder / layout.SUMMARY)
    cycles, curves = _keypoint_angles_only(*_thigh_named(cycles, curves, summary), summary)
    return Session(
        folder=folder,
        cycles=cycles,
        curves=curves,
        events=events,
        summary=summary,
        run=RunRecord.read(folder, error=ReportError),
        trajectories=traj,
    )


def _thigh_named(
    cycles: pd.DataFrame, curves: pd.DataFrame | None, summary: dict[str, Any], /
) -> tuple[pd.DataFrame, pd.DataFrame | None]:
    """A session written before the thigh angle had its own name, with today's names.

    Such a session (no ``angle_model`` in its summary) called the thigh's angle from the
    vertical ``hip_flexion_deg`` / ``hip_rom_deg``: it is shown as the thigh inclination it is,
    never as a hip angle (:mod:`gaitlab.gait.kinematics`).
    """
    if "angle_model" in summary or "thigh_rom_deg" in cycles:
        return cycles, curves
    cycles = cycles.rename(columns={"hip_rom_deg": "thigh_rom_deg"})
    if curves is not None:
        curves = curves.replace({"variable": {"hip_flexion_deg": "thigh_inclination_deg"}})
    return cycles, curves


def _keypoint_angles_only(
    cycles: pd.DataFrame, curves: pd.DataFrame | None, summary: dict[str, Any], /
) -> tuple[pd.DataFrame, pd.DataFrame | None]:
    """A keypoint session without the angles only a marker model gives, whatever its tables say.

    Keypoints give no pelvis or foot frame (:data:`gaitlab.skeleton.MARKER_MODEL_CURVES`): such
    a curve or the hip's range of motion in a keypoint session's tables (``angle_model``
    ``keypoints``, or none recorded) is not a measurement, and the report neither draws nor
    scores it (the hip's absence is said, :func:`gaitlab.report.render._no_pelvis_frame`).
    """
    if (summary.get("angle_model") or "keypoints") != "keypoints":
        return cycles, curves
    if "hip_rom_deg" in cycles:
        cycles = cycles.assign(hip_rom_deg=np.nan)
    if curves is not None and "variable" in curves:
        curves = curves[~curves["variable"].isin(MARKER_MODEL_CURVES)].reset_index(drop=True)
    return cycles, curves
