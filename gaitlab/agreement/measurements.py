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
                         the cameras (:class:`gaitlab.bags.swdb.SwdbTrial`), through the metrics
                         engine
=======================  ======================================================================
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np
import pandas as pd

from gaitlab import layout, skeleton
from gaitlab.errors import GaitlabError, InputError, MetricsError
from gaitlab.io.atomic import read_json_object

__all__ = ["MEASUREMENT_KINDS", "Measurement", "read_measurement"]

log = logging.getLogger(__name__)

MEASUREMENT_KINDS: Final[tuple[str, ...]] = (
    "session", "simulator_truth", "motion_capture", "walkway", "smart_walker_database"
)
"""What a side of a pair can be (the module's table)."""

_SESSION_TABLES = (layout.EVENTS, layout.CYCLES)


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
    events_source : str
        Where the events come from: ``measured`` (the system's own: a gaitlab session's, a
        walkway's footfalls, a truth's), ``file`` (a motion file's labelled events) or
        ``detected`` (gaitlab's detector on the reference's keypoints: then a timing
        comparison is gaitlab's detector against itself).
    angles_source : str
        ``gaitlab`` (the metrics engine's angles) or ``stored outputs`` (a C3D's own Plug-in
        Gait angle outputs, :func:`_use_stored_angles`).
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
    events_source: str = "measured"
    angles_source: str = "gaitlab"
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
            "events_source": self.events_source,
            "angles_source": self.angles_source,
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
    from gaitlab.gait.motion import MOTION_SUFFIXES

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
    from gaitlab.bags.swdb import is_swdb_trial
    from gaitlab.simulate.truth import is_truth_folder

    if is_truth_folder(folder):
        return _read_truth(folder)
    if all((folder / name).is_file() for name in _SESSION_TABLES):
        return _read_session(folder)
    if is_swdb_trial(folder):
        return _read_swdb(folder)
    raise InputError(
        f"{role} folder {folder} holds no events.csv and cycles.csv (a gaitlab output folder), "
        "no scenario.json and trajectories_walker.csv (a simulator truth) and is no Smart "
        "Walker Database trial"
    )


def _csv(path: Path, /) -> pd.DataFrame:
    try:
        return pd.read_csv(path)
    except (OSError, ValueError, pd.errors.ParserError) as err:
        raise InputError(f"cannot read {path}: {err}") from err


_KINDS = ("heel_strike", "toe_off")


def _checked_words(table: pd.DataFrame, column: str, allowed: tuple[str, ...], path: Path,
                   /) -> None:
    """Refuse a value of ``column`` outside ``allowed``, naming the file, column and row."""
    bad = ~table[column].astype(str).isin(allowed)
    if bad.any():
        row = int(np.flatnonzero(bad.to_numpy())[0])
        raise InputError(
            f"{path}: {column} {table[column].iloc[row]!r} in row {row + 1} is not one of "
            f"{', '.join(allowed)}"
        )


def _checked_numbers(table: pd.DataFrame, columns: tuple[str, ...], path: Path, /,
                     *, integer: tuple[str, ...] = ()) -> pd.DataFrame:
    """``columns`` as numbers, else one line naming the file, column and row.

    Every value must be finite; the ``integer`` ones whole.
    """
    table = table.copy()
    for column in columns:
        values = pd.to_numeric(table[column], errors="coerce")
        bad = ~np.isfinite(values.to_numpy(dtype=float))
        if column in integer:
            bad |= ~bad & (values.fillna(0) % 1 != 0).to_numpy()
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            what = "a whole number" if column in integer else "a number"
            raise InputError(
                f"{path}: {column} {table[column].iloc[row]!r} in row {row + 1} is not {what}"
            )
        table[column] = values.astype(int) if column in integer else values.astype(float)
    return table


def _valid_cycles(cycles: pd.DataFrame, path: Path, /) -> pd.DataFrame:
    """The valid cycles of a cycles table, with its identity columns checked."""
    missing = [c for c in ("side", "cycle", "start_s", "end_s") if c not in cycles]
    if missing:
        raise InputError(f"{path} lacks the cycle columns {', '.join(missing)}")
    if "valid" in cycles:
        valid = cycles["valid"].astype(str).str.strip().str.lower().isin(["true", "1"])
        cycles = cycles[valid]
    cycles = cycles.reset_index(drop=True)
    _checked_words(cycles, "side", skeleton.SIDES, path)
    cycles = _checked_numbers(cycles, ("cycle", "start_s", "end_s"), path, integer=("cycle",))
    for name in skeleton.CYCLE_PARAMETERS:
        if name in cycles:  # a parameter may be empty (unmeasured), never text
            values = pd.to_numeric(cycles[name], errors="coerce")
            text = values.isna() & cycles[name].notna()
            if text.any():
                row = int(np.flatnonzero(text.to_numpy())[0])
                raise InputError(f"{path}: {name} {cycles[name].iloc[row]!r} in row {row + 1} "
                                 "is not a number")
            cycles[name] = values.astype(float)
    return cycles


def _events(events: pd.DataFrame, path: Path, /) -> pd.DataFrame:
    missing = [c for c in ("time_s", "side", "kind") if c not in events]
    if missing:
        raise InputError(f"{path} lacks the event columns {', '.join(missing)}")
    events = events[["time_s", "side", "kind"]].reset_index(drop=True)
    _checked_words(events, "side", skeleton.SIDES, path)
    _checked_words(events, "kind", _KINDS, path)
    return _checked_numbers(events, ("time_s",), path)


def _table_keypoints(table: pd.DataFrame, source: str) -> tuple[np.ndarray, np.ndarray]:
    t, kp, _ = skeleton.table_to_keypoints(table, source=source)
    return t, kp


def _read_session(folder: Path, /) -> Measurement:
    """A gaitlab output folder: its own tables, and curves per cycle from its trajectories."""
    events = _events(_csv(folder / layout.EVENTS), folder / layout.EVENTS)
    cycles = _valid_cycles(_csv(folder / layout.CYCLES), folder / layout.CYCLES)
    run_path = folder / layout.RUN
    run = read_json_object(run_path) if run_path.is_file() else {}
    origin = _clock_origin(run, "time_origin_ns", run_path)
    keypoints = None
    curves: dict[str, dict[str, np.ndarray]] = {}
    notes: list[str] = []
    trajectories = folder / layout.TRAJECTORIES
    if trajectories.is_file():
        table = _csv(trajectories)
        keypoints = _table_keypoints(table, str(trajectories))
        curves, notes = _curves_on_cycles(table, events, cycles, source=str(trajectories),
                                          options=_engine_options(run))
    return Measurement(
        "session", folder, events, cycles, curves, keypoints,
        frame="walker" if run_path.is_file() else "as in trajectories.csv",
        clock_origin_ns=origin, notes=notes,
    )


def _clock_origin(record: dict[str, Any], key: str, path: Path, /) -> int | None:
    """A record's clock origin, ns (an integer stamp), or None when it has none."""
    value = record.get(key)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
        raise InputError(f"{path}: {key} {value!r} is not a time stamp in ns")
    return int(value)


def _read_truth(folder: Path, /) -> Measurement:
    """A simulator truth: the true events and cycles; curves from the true keypoints."""
    from gaitlab.simulate.truth import CYCLES_FILE, EVENTS_FILE, TRAJECTORIES_FILE, start_stamp_ns

    events = _events(_csv(folder / EVENTS_FILE), folder / EVENTS_FILE)
    cycles = _valid_cycles(_csv(folder / CYCLES_FILE), folder / CYCLES_FILE)
    table = _csv(folder / TRAJECTORIES_FILE)
    curves, notes = _curves_on_cycles(table, events, cycles, source=str(folder))
    return Measurement(
        "simulator_truth", folder, events, cycles, curves,
        _table_keypoints(table, str(folder / TRAJECTORIES_FILE)), frame="walker",
        clock_origin_ns=start_stamp_ns(folder), notes=notes,
    )


def _read_motion_file(path: Path, /) -> Measurement:
    """A motion-capture file through the metrics engine (its labelled events where usable)."""
    from gaitlab.gait.api import metrics_from_motion
    from gaitlab.gait.motion import read_motion

    motion = read_motion(path)
    result = _engine(lambda: metrics_from_motion(motion, min_cycles=1), path)
    kp = motion.keypoints_m
    if kp.shape[1] == skeleton.N_POSE_KEYPOINTS:
        kp = skeleton.pad_pose_keypoints(kp)
    measurement = _from_result("motion_capture", path, result, (motion.time_s, kp),
                               frame="lab (Z up)")
    _use_stored_angles(measurement, motion)
    return measurement


STORED_RANGES: Final[dict[str, tuple[str, str]]] = {
    "hip_rom_deg": ("hip_flexion_deg", "range"),
    "knee_rom_deg": ("knee_flexion_deg", "range"),
    "knee_flexion_max_deg": ("knee_flexion_deg", "max"),
    "ankle_rom_deg": ("ankle_dorsiflexion_deg", "range"),
    "pelvic_obliquity_rom_deg": ("pelvic_obliquity_deg", "range"),
}
"""The cycle parameters taken from a file's stored angle curves, and how."""
_FINE_SAMPLES = 401  # per cycle, for ranges and peaks (as the metrics engine)


def _use_stored_angles(measurement: Measurement, motion: Any, /) -> None:
    """A C3D's own Plug-in Gait outputs (``LKneeAngles`` …) as the reference's angles.

    Where the file stores the lab software's angle outputs, those — not gaitlab's Plug-in Gait
    model of the same markers — are the reference: each valid cycle's curve (101 samples) and
    its ranges of motion and peak (:data:`STORED_RANGES`, over 401 samples) are the stored
    curve's, time-normalised between the cycle's heel strikes; a cycle where the stored curve
    has a gap keeps none. The conventions are gaitlab's (:data:`gaitlab.gait.plugin_gait.
    PIG_OUTPUT`; the engine reproduces these outputs within 0.15° RMSE, docs/metrics-validation.md).
    """
    from gaitlab.gait.plugin_gait import PIG_OUTPUT

    stored = getattr(motion.trial, "angles", None) or {}
    time_s = np.asarray(motion.time_s, dtype=np.float64)
    used: list[str] = []
    for variable, (point, component) in PIG_OUTPUT.items():
        if variable not in skeleton.CURVE_VARIABLES:
            continue
        for side, letter in (("left", "L"), ("right", "R")):
            values = stored.get(f"{letter}{point}")
            if values is None or len(values) != len(time_s):
                continue
            rows = measurement.cycles.index[measurement.cycles["side"] == side]
            fine = np.array([_cycle_samples(time_s, values[:, component],
                                            measurement.cycles.at[i, "start_s"],
                                            measurement.cycles.at[i, "end_s"], _FINE_SAMPLES)
                             for i in rows]).reshape(len(rows), _FINE_SAMPLES)
            measurement.cycle_curves.setdefault(variable, {})[side] = fine[:, ::4]
            for column, (source, how) in STORED_RANGES.items():
                if source == variable:
                    figure = np.ptp(fine, axis=1) if how == "range" else fine.max(axis=1)
                    measurement.cycles.loc[rows, column] = figure
            used.append(f"{letter}{point}[{component}]")
    if used:
        measurement.notes.append(
            "angles: the file's own Plug-in Gait outputs (" + ", ".join(sorted(used)) + ")"
        )
        measurement.angles_source = "stored outputs"


def _cycle_samples(
    time_s: np.ndarray, values: np.ndarray, start_s: float, end_s: float, n: int, /
) -> np.ndarray:
    """``values`` resampled at ``n`` even times from ``start_s`` to ``end_s``.

    NaN if any of the cycle's own frames is missing.
    """
    first = max(int(np.searchsorted(time_s, start_s, side="right")) - 1, 0)
    last = min(int(np.searchsorted(time_s, end_s, side="left")), len(time_s) - 1)
    t, v = time_s[first : last + 1], values[first : last + 1]  # the frames bracketing the cycle
    if t.size < 2 or t[0] > start_s + 1e-9 or t[-1] < end_s - 1e-9 or not np.isfinite(v).all():
        return np.full(n, np.nan)
    return np.interp(np.linspace(start_s, end_s, n), t, v)


def _read_swdb(folder: Path, /) -> Measurement:
    """A Smart Walker Database trial: the Xsens skeleton in the walker frame, through the engine."""
    from gaitlab.bags.swdb import open_swdb_trial
    from gaitlab.gait.api import compute_gait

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
    source = "file" if result.summary.get("events_source") == "file" else "detected"
    return Measurement(
        kind, path, _events(result.events, path), cycles, curves, keypoints, frame=frame,
        events_source=source, notes=list(result.warnings),
    )


def _engine_options(run: dict[str, Any], /) -> dict[str, Any]:
    """The metrics engine's options an analyze run used (``run.json``).

    The cycle confidence its angles were judged by and its largest interpolated gap; the
    engine's defaults where the record does not say.
    """
    from gaitlab.gait.api import METRICS_MAX_GAP_S
    from gaitlab.gait.cycles import ValidityOptions

    options: dict[str, Any] = {}
    conf = run.get("min_cycle_conf")
    if isinstance(conf, int | float) and np.isfinite(conf):
        options["validity"] = ValidityOptions(min_mean_conf=float(conf))
    gap = (run.get("config") or {}).get("max_gap_s")
    if isinstance(gap, int | float) and np.isfinite(gap):
        options["max_gap_s"] = max(float(gap), METRICS_MAX_GAP_S)
    return options


def _unmeasured_variables(cycles: pd.DataFrame, /) -> list[set[str]]:
    """Per row of a cycles table, the curves its ``unmeasured`` column names."""
    if "unmeasured" not in cycles:
        return [set() for _ in range(len(cycles))]
    return [
        {part.split(":")[0].strip() for part in str(text).split(";") if ":" in part}
        if isinstance(text, str) else set()
        for text in cycles["unmeasured"]
    ]


def _curves_on_cycles(
    table: pd.DataFrame, events: pd.DataFrame, cycles: pd.DataFrame, /, *, source: str,
    options: dict[str, Any] | None = None,
) -> tuple[dict[str, dict[str, np.ndarray]], list[str]]:
    """Per-cycle curves of ``cycles``, from the keypoints of ``table`` on the given events.

    The metrics engine is run on the table with ``events`` as the cycles' events (and
    ``options``, the run's own), so its cycles are those of the table's own cycles.csv; each of
    ``cycles``' rows takes the curve of the engine's cycle that starts at the same heel strike
    (within 1 ms), NaN where none does and where the row's ``unmeasured`` names the curve: a
    curve is compared exactly where the session measured it.
    """
    from gaitlab.gait.api import compute_gait

    try:
        with _quiet_engine():
            result = compute_gait(table, labelled_events=events, min_cycles=0, source=source,
                                  **(options or {}))
    except (GaitlabError, ValueError) as err:
        return {}, [f"no per-cycle curves from {source}: {err}"]
    unmeasured = _unmeasured_variables(cycles)
    out: dict[str, dict[str, np.ndarray]] = {}
    for variable, by_side in result.cycle_curves.items():
        out[variable] = {}
        for side in skeleton.SIDES:
            starts = result.cycles.loc[result.cycles["side"] == side, "start_s"].to_numpy()
            theirs = by_side.get(side, np.empty((0, 101)))
            mine = np.flatnonzero((cycles["side"] == side).to_numpy())
            wanted = cycles["start_s"].to_numpy(dtype=np.float64)[mine]
            rows = np.full((len(wanted), theirs.shape[1] if theirs.ndim == 2 else 101), np.nan)
            for k, t0 in enumerate(wanted):
                if variable in unmeasured[mine[k]]:
                    continue
                if starts.size:
                    j = int(np.argmin(np.abs(starts - t0)))
                    if abs(starts[j] - t0) <= 1e-3 and j < len(theirs):
                        rows[k] = theirs[j]
            out[variable][side] = rows
    return out, []
