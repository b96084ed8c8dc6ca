"""What each system measured of a walk, read into one shape: events, cycles, curves, keypoints.

Both sides of an agreement study are read here — the gaitlab session and its reference — so
that the statistics never see where a number came from:

=======================  ======================================================================
``session``              a gaitlab output folder (``analyze`` or ``metrics``): events.csv,
                         cycles.csv (its valid cycles), curves, trajectories.csv when present
``simulator_truth``      the ``.truth`` folder ``gaitlab simulate`` writes beside a bag: the
                         true events and cycles, curves by the metrics engine on the true
                         keypoints with the true events
``motion_capture``       a C3D, TRC or BVH file, through the metrics engine
                         (:func:`gaitlab.gait.api.metrics_from_motion`: the file's labelled
                         events when they form cycles, Plug-in Gait's angles where its markers
                         allow)
``walkway``              an instrumented walkway's per-footfall CSV export
                         (:mod:`gaitlab.agreement.walkway`)
``smart_walker_database`` a Smart Walker Database trial folder: its Xsens skeleton aligned to
                         the cameras (:class:`gaitlab.io.swdb.SwdbTrial`), through the metrics
                         engine
=======================  ======================================================================
"""

from __future__ import annotations

import contextlib
import json
import logging
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np
import pandas as pd

from gaitlab import skeleton
from gaitlab.errors import GaitlabError, InputError, MetricsError

__all__ = ["MEASUREMENT_KINDS", "Measurement", "read_measurement"]

log = logging.getLogger(__name__)

MEASUREMENT_KINDS: Final[tuple[str, ...]] = (
    "session", "simulator_truth", "motion_capture", "walkway", "smart_walker_database"
)
"""What a side of a pair can be (the module's table)."""

_TRUTH_MARKER = "scenario.json"
_TRUTH_TRAJECTORIES = "trajectories_walker.csv"
_SESSION_TABLES = ("events.csv", "cycles.csv")


@dataclass
class Measurement:
    """One system's measurement of a walk, on its own clock and in its own frame.

    Attributes
    ----------
    kind : str
        One of :data:`MEASUREMENT_KINDS`.
    path : Path
        What was read.
    events : DataFrame
        ``time_s, side, kind`` (``heel_strike`` / ``toe_off``), s on the system's clock.
    cycles : DataFrame
        The valid cycles: ``side, cycle, start_s, end_s`` and the parameters of
        :data:`gaitlab.skeleton.CYCLE_PARAMETERS` the system gives (SI units, NaN unmeasured).
    cycle_curves : dict
        ``variable → side → ndarray (n, 101)``, row by row with that side's rows of
        :attr:`cycles`; empty when the system gives no curves (a walkway).
    keypoints : tuple or None
        ``(time_s (n,), keypoints_m (n, 19, 3))`` in :attr:`frame`, or None (no 3D keypoints).
    frame : str
        The frame of the keypoints, in words (``walker``, ``lab (Z up)``).
    clock_origin_ns : int or None
        The absolute stamp of time 0 where the system knows it (a session's
        ``run.json["time_origin_ns"]``, a truth's ``start_stamp_ns``): two of these give the
        clock offset directly.
    notes : list of str
        What was assumed in reading it (the metrics engine's warnings of a reference).
    """

    kind: str
    path: Path
    events: pd.DataFrame
    cycles: pd.DataFrame
    cycle_curves: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    keypoints: tuple[np.ndarray, np.ndarray] | None = None
    frame: str = "unknown"
    clock_origin_ns: int | None = None
    notes: list[str] = field(default_factory=list)

    def describe(self) -> dict[str, Any]:
        """JSON-ready: kind, path, counts, frame, clock, notes."""
        return {
            "kind": self.kind,
            "path": str(self.path),
            "n_events": len(self.events),
            "n_cycles": {s: int((self.cycles["side"] == s).sum()) for s in skeleton.SIDES},
            "curves": sorted(self.cycle_curves),
            "keypoints_3d": self.keypoints is not None,
            "frame": self.frame,
            "clock_origin_ns": self.clock_origin_ns,
            "notes": list(self.notes),
        }


def read_measurement(
    path: Path | str, /, *, walkway_columns: Path | str | None = None, role: str = "reference"
) -> Measurement:
    """Read one side of a pair, whatever it is (the module's table).

    Parameters
    ----------
    path : Path or str
        A gaitlab output folder, a simulator truth folder, a Smart Walker Database trial folder,
        a C3D / TRC / BVH file or a walkway CSV.
    walkway_columns : Path, optional
        A walkway export's column mapping (:func:`gaitlab.agreement.walkway.read_walkway`).
    role : str
        ``"session"`` or ``"reference"``, for messages.

    Raises
    ------
    InputError
        When ``path`` is none of those, naming what was expected.
    """
    p = Path(path)
    if not p.exists():
        raise InputError(f"{role} {p} does not exist")
    if p.is_dir():
        return _read_folder(p, role=role)
    suffix = p.suffix.lower()
    from gaitlab.io.mocap import MOTION_SUFFIXES

    if suffix in MOTION_SUFFIXES:
        return _read_motion_file(p)
    if suffix in (".csv", ".tsv", ".txt"):
        from gaitlab.agreement.walkway import read_walkway

        return read_walkway(p, columns=walkway_columns)
    raise InputError(
        f"{role} {p}: expected a gaitlab output folder, a simulator truth folder, a Smart Walker "
        f"Database trial folder, a C3D / TRC / BVH file or a walkway CSV"
    )


def _read_folder(folder: Path, /, *, role: str) -> Measurement:
    from gaitlab.io.swdb import is_swdb_trial

    if (folder / _TRUTH_MARKER).is_file() and (folder / _TRUTH_TRAJECTORIES).is_file():
        return _read_truth(folder)
    if all((folder / name).is_file() for name in _SESSION_TABLES):
        return _read_session(folder)
    if is_swdb_trial(folder):
        return _read_swdb(folder)
    raise InputError(
        f"{role} folder {folder} holds no events.csv and cycles.csv (a gaitlab output folder), "
        f"no {_TRUTH_MARKER} and {_TRUTH_TRAJECTORIES} (a simulator truth) and is no Smart "
        "Walker Database trial"
    )


def _csv(path: Path, /) -> pd.DataFrame:
    try:
        return pd.read_csv(path)
    except (OSError, ValueError, pd.errors.ParserError) as err:
        raise InputError(f"cannot read {path}: {err}") from err


def _valid_cycles(cycles: pd.DataFrame, path: Path, /) -> pd.DataFrame:
    """The valid cycles of a cycles table, with its identity columns checked."""
    missing = [c for c in ("side", "cycle", "start_s", "end_s") if c not in cycles]
    if missing:
        raise InputError(f"{path} lacks the cycle columns {', '.join(missing)}")
    if "valid" in cycles:
        valid = cycles["valid"].astype(str).str.strip().str.lower().isin(["true", "1"])
        cycles = cycles[valid]
    return cycles.reset_index(drop=True)


def _events(events: pd.DataFrame, path: Path, /) -> pd.DataFrame:
    missing = [c for c in ("time_s", "side", "kind") if c not in events]
    if missing:
        raise InputError(f"{path} lacks the event columns {', '.join(missing)}")
    return events[["time_s", "side", "kind"]].reset_index(drop=True)


def _table_keypoints(table: pd.DataFrame, source: str) -> tuple[np.ndarray, np.ndarray]:
    t, kp, _ = skeleton.table_to_keypoints(table, source=source)
    return t, kp


def _read_json(path: Path, /) -> dict[str, Any]:
    try:
        value = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise InputError(f"cannot read {path}: {err}") from err
    if not isinstance(value, dict):
        raise InputError(f"{path} is not a JSON object")
    return value


def _read_session(folder: Path, /) -> Measurement:
    """A gaitlab output folder: its own tables, and curves per cycle from its trajectories."""
    events = _events(_csv(folder / "events.csv"), folder / "events.csv")
    cycles = _valid_cycles(_csv(folder / "cycles.csv"), folder / "cycles.csv")
    run = folder / "run.json"
    origin = _read_json(run).get("time_origin_ns") if run.is_file() else None
    keypoints = None
    curves: dict[str, dict[str, np.ndarray]] = {}
    notes: list[str] = []
    trajectories = folder / "trajectories.csv"
    if trajectories.is_file():
        table = _csv(trajectories)
        keypoints = _table_keypoints(table, str(trajectories))
        curves, notes = _curves_on_cycles(table, events, cycles, source=str(trajectories))
    return Measurement(
        "session", folder, events, cycles, curves, keypoints,
        frame="walker" if run.is_file() else "as in trajectories.csv",
        clock_origin_ns=int(origin) if isinstance(origin, int | float) else None, notes=notes,
    )


def _read_truth(folder: Path, /) -> Measurement:
    """A simulator truth: the true events and cycles; curves from the true keypoints."""
    events = _events(_csv(folder / "events.csv"), folder / "events.csv")
    cycles = _valid_cycles(_csv(folder / "cycles.csv"), folder / "cycles.csv")
    scenario = _read_json(folder / _TRUTH_MARKER)
    table = _csv(folder / _TRUTH_TRAJECTORIES)
    curves, notes = _curves_on_cycles(table, events, cycles, source=str(folder))
    origin = scenario.get("start_stamp_ns")
    return Measurement(
        "simulator_truth", folder, events, cycles, curves,
        _table_keypoints(table, str(folder / _TRUTH_TRAJECTORIES)), frame="walker",
        clock_origin_ns=int(origin) if isinstance(origin, int | float) else None, notes=notes,
    )


def _read_motion_file(path: Path, /) -> Measurement:
    """A motion-capture file through the metrics engine (its labelled events where usable)."""
    from gaitlab.gait.api import metrics_from_motion
    from gaitlab.io.mocap import read_motion

    motion = read_motion(path)
    result = _engine(lambda: metrics_from_motion(motion, min_cycles=1), path)
    kp = motion.keypoints_m
    if kp.shape[1] == skeleton.N_POSE_KEYPOINTS:
        kp = skeleton.pad_pose_keypoints(kp)
    return _from_result("motion_capture", path, result, (motion.time_s, kp), frame="lab (Z up)")


def _read_swdb(folder: Path, /) -> Measurement:
    """A Smart Walker Database trial: the Xsens skeleton in the walker frame, through the engine."""
    from gaitlab.gait.api import compute_gait
    from gaitlab.io.swdb import open_swdb_trial

    trial = open_swdb_trial(folder)
    table = trial.skeleton_table(frame="walker")
    if table is None:
        raise InputError(
            f"Smart Walker Database trial {folder} has no aligned_skeleton_3d.csv (its Xsens "
            "reference) under processed_data"
        )
    result = _engine(lambda: compute_gait(table, min_cycles=1, source=str(folder)), folder)
    measurement = _from_result(
        "smart_walker_database", folder, result, _table_keypoints(table, str(folder)),
        frame="walker",
    )
    measurement.notes.append(
        "Xsens segment origins as keypoints (knee = lower_leg, ankle = foot, toe = toe segment)"
    )
    return measurement


@contextlib.contextmanager
def _quiet_engine() -> Iterator[None]:
    """The metrics engine's warnings kept for the notes, not logged line by line."""
    engine = logging.getLogger("gaitlab.gait.api")
    level = engine.level
    engine.setLevel(logging.ERROR)
    try:
        yield
    finally:
        engine.setLevel(level)


def _engine(run: Any, path: Path, /) -> Any:
    """The metrics engine's result, or a one-line error naming the reference."""
    try:
        with _quiet_engine():
            return run()
    except MetricsError as err:
        raise InputError(f"reference {path}: the metrics engine found no gait cycle ({err})") \
            from err


def _from_result(
    kind: str, path: Path, result: Any, keypoints: tuple[np.ndarray, np.ndarray] | None, /, *,
    frame: str,
) -> Measurement:
    """A :class:`Measurement` of a :class:`gaitlab.gait.api.GaitResult`'s valid cycles."""
    valid = result.cycles["valid"].astype(bool).to_numpy()
    cycles = result.cycles[valid].reset_index(drop=True)
    curves = {
        variable: {
            side: arr[valid[(result.cycles["side"] == side).to_numpy()]]
            for side, arr in by_side.items()
        }
        for variable, by_side in result.cycle_curves.items()
    }
    return Measurement(
        kind, path, _events(result.events, path), cycles, curves, keypoints, frame=frame,
        notes=list(result.warnings),
    )


def _curves_on_cycles(
    table: pd.DataFrame, events: pd.DataFrame, cycles: pd.DataFrame, /, *, source: str
) -> tuple[dict[str, dict[str, np.ndarray]], list[str]]:
    """Per-cycle curves of ``cycles``, from the keypoints of ``table`` on the given events.

    The metrics engine is run on the table with ``events`` as the cycles' events, so its cycles
    are those of the table's own cycles.csv; each of ``cycles``' rows takes the curve of the
    engine's cycle that starts at the same heel strike (within 1 ms), NaN where none does.
    """
    from gaitlab.gait.api import compute_gait

    try:
        with _quiet_engine():
            result = compute_gait(table, labelled_events=events, min_cycles=0, source=source)
    except (GaitlabError, ValueError) as err:
        return {}, [f"no per-cycle curves from {source}: {err}"]
    out: dict[str, dict[str, np.ndarray]] = {}
    for variable, by_side in result.cycle_curves.items():
        out[variable] = {}
        for side in skeleton.SIDES:
            starts = result.cycles.loc[result.cycles["side"] == side, "start_s"].to_numpy()
            theirs = by_side.get(side, np.empty((0, 101)))
            wanted = cycles.loc[cycles["side"] == side, "start_s"].to_numpy(dtype=np.float64)
            rows = np.full((len(wanted), theirs.shape[1] if theirs.ndim == 2 else 101), np.nan)
            for k, t0 in enumerate(wanted):
                if starts.size:
                    j = int(np.argmin(np.abs(starts - t0)))
                    if abs(starts[j] - t0) <= 1e-3 and j < len(theirs):
                        rows[k] = theirs[j]
            out[variable][side] = rows
    return out, []
