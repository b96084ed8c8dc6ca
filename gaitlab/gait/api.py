"""The metrics engine's entry points: trajectories (or a C3D) in, events, cycles, curves out."""

from __future__ import annotations

import dataclasses
import json
import logging
import warnings as pywarnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import numpy as np
import pandas as pd

from gaitlab import layout, skeleton
from gaitlab.errors import InputError, MetricsError, OutputError
from gaitlab.gait.cycles import (
    CYCLE_COLUMNS,
    MAX_CURVE_GAP_FRACTION,
    ValidityOptions,
    cycle_timing,
    flag_validity,
    unmeasured_reason,
)
from gaitlab.gait.events import EventOptions, detect_events, event_keypoints, zeni_signals
from gaitlab.gait.feet import rear_foot_index, rear_foot_parts
from gaitlab.gait.frames import LocalFrame, find_local_frame, smooth_nan, stance_foot_turn_deg
from gaitlab.gait.kinematics import (
    ANGLE_VARIABLES,
    N_PCT,
    angle_keypoints,
    joint_angles,
    resample_cycles,
)
from gaitlab.gait.signals import fill_gaps, gap_mask
from gaitlab.gait.spatiotemporal import Odometry, spatial_parameters
from gaitlab.gait.summary import counts, mean_curves, parameter_stats, symmetry
from gaitlab.io.atomic import (
    check_output_path,
    foreign_files,
    json_ready,
    note_outputs,
    write_text_atomic,
)

if TYPE_CHECKING:
    from gaitlab.gait.motion import RecordedMotion

__all__ = [
    "GaitResult",
    "compute_gait",
    "metrics_from_c3d",
    "metrics_from_motion",
    "read_trajectories",
]

logger = logging.getLogger(__name__)

KP = skeleton.KEYPOINT_INDEX
CORE = ("pelvis", "l_toe", "r_toe")
"""The keypoints a valid cycle needs, with each foot's rear point (:func:`_core_indices`): its
events, timing and steps rest on the feet and the pelvis alone. Each angle needs its own
keypoints (:data:`gaitlab.gait.kinematics.ANGLE_KEYPOINTS`), judged on its own
(:func:`_unmeasured_angles`)."""
_STILL_M = 0.05
_FINE = 401  # samples per cycle for ROM and peaks (≈ 8 per frame at 30 fps)

OUTPUT_FILES = layout.METRICS_FILES


@dataclass
class GaitResult:
    """Everything the metrics engine computed for one session.

    Attributes
    ----------
    events : DataFrame
        ``time_s, side, kind, near_gap, near_edge``, on the input's own time base.
    cycles : DataFrame
        One row per cycle, columns :data:`gaitlab.gait.cycles.CYCLE_COLUMNS`.
    curves : DataFrame
        ``variable, side, pct, mean, sd, n_cycles`` (valid cycles, 101 samples per curve).
    cycle_curves : dict
        ``variable → side → ndarray (n_cycles_of_side, 101)``, rows in the order of that
        side's rows in :attr:`cycles` (all cycles, valid or not).
    summary : dict
        See :func:`compute_gait`; JSON-ready.
    warnings : list of str
    frame : LocalFrame or None
        The frame the metrics were computed in.
    time_s : ndarray or None, shape (n_frames,)
        The input's frame times.
    angles : dict or None
        Per-frame angles, ``variable → side → ndarray (n_frames,)`` (degrees).
    detected_events : DataFrame or None
        The detector's events (as :attr:`events`); the same table as :attr:`events` unless the
        cycles were formed from given (a lab file's labelled) events.
    """

    events: pd.DataFrame
    cycles: pd.DataFrame
    curves: pd.DataFrame
    cycle_curves: dict[str, dict[str, np.ndarray]]
    summary: dict[str, Any]
    warnings: list[str] = field(default_factory=list)
    frame: LocalFrame | None = None
    time_s: np.ndarray | None = None
    angles: dict[str, dict[str, np.ndarray]] | None = None
    detected_events: pd.DataFrame | None = None

    def cycle_curves_table(self) -> pd.DataFrame:
        """Per-cycle curves in long format: ``variable, side, cycle, pct, value``."""
        parts = []
        pct = np.arange(N_PCT, dtype=np.float64)
        for variable, by_side in self.cycle_curves.items():
            for side, arr in by_side.items():
                numbers = self.cycles.loc[self.cycles["side"] == side, "cycle"].to_numpy()
                for k, curve in enumerate(arr):
                    parts.append(
                        pd.DataFrame(
                            {
                                "variable": variable,
                                "side": side,
                                "cycle": int(numbers[k]),
                                "pct": pct,
                                "value": curve,
                            }
                        )
                    )
        if not parts:
            return pd.DataFrame(columns=["variable", "side", "cycle", "pct", "value"])
        return pd.concat(parts, ignore_index=True)

    def write(self, folder: Path | str, /, *, overwrite: bool = False) -> list[Path]:
        """Write ``events.csv, cycles.csv, curves.csv, summary.json`` into a folder.

        Each file is written atomically (a temporary name, then a rename); the folder is
        created when missing and may hold other files (a session folder).

        Raises
        ------
        OutputError
            A file exists (without ``overwrite``) or the folder is not writable.
        """
        folder = Path(folder)
        paths = [folder / name for name in OUTPUT_FILES]
        for path in paths:
            check_output_path(path, overwrite=overwrite, what="metrics output", file=True)
        if any(p.exists() for p in paths):
            theirs = sorted({p.name for p in paths} & set(foreign_files(folder)))
            if theirs:
                raise OutputError(
                    f"metrics output {folder / theirs[0]} was not written by gaitlab: "
                    f"--overwrite replaces only gaitlab's own files"
                )
        texts = [
            self.events.to_csv(index=False, float_format="%.6f"),
            self.cycles.to_csv(index=False, float_format="%.6g"),
            self.curves.to_csv(index=False, float_format="%.6g"),
            json.dumps(json_ready(self.summary), indent=2, allow_nan=False) + "\n",
        ]
        for path, text in zip(paths, texts, strict=True):
            write_text_atomic(path, text)
        note_outputs(folder, OUTPUT_FILES)
        return paths



def read_trajectories(path: Path | str, /) -> pd.DataFrame:
    """Read a trajectory table (CSV, the trajectory layout of docs/design.md) and check its columns.

    Raises
    ------
    InputError
        Not a readable CSV, or lacking the trajectory columns.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"trajectory file {path} does not exist")
    try:
        table = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as err:
        raise InputError(f"{path} is not a readable CSV trajectory table: {err}") from err
    skeleton.table_to_keypoints(table, source=str(path))
    return table


def _angle_summaries(curves: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ROM, maximum and its sample index of resampled cycles, shape (n_cycles, n_samples).

    NaN for a cycle with more than 10 % of its samples missing.
    """
    n = len(curves)
    if n == 0 or curves.shape[1] == 0:
        return np.empty(0), np.empty(0), np.empty(0)
    enough = np.isnan(curves).mean(axis=1) <= MAX_CURVE_GAP_FRACTION
    filled = np.where(np.isnan(curves), -np.inf, curves)
    k = np.argmax(filled, axis=1)
    peak = filled[np.arange(n), k]
    low = np.min(np.where(np.isnan(curves), np.inf, curves), axis=1)
    rom = np.where(enough, peak - low, np.nan)
    return rom, np.where(enough, peak, np.nan), np.where(enough, k.astype(np.float64), np.nan)


METRICS_MAX_GAP_S: Final[float] = 0.25
"""Default of :func:`compute_gait`'s ``max_gap_s``: the longest gap in a keypoint's track the
metrics bridge by linear interpolation (``analyze`` uses at least this, even with a shorter
filter gap)."""


def compute_gait(
    table: pd.DataFrame,
    /,
    *,
    odometry: pd.DataFrame | None = None,
    event_method: str = "zeni",
    event_options: EventOptions | None = None,
    validity: ValidityOptions | None = None,
    max_gap_s: float = METRICS_MAX_GAP_S,
    min_cycles: int = 2,
    source: str = "trajectories",
    labelled_events: pd.DataFrame | None = None,
    angles: Mapping[str, Mapping[str, np.ndarray]] | None = None,
    angle_model: str = "keypoints",
) -> GaitResult:
    """Gait events, cycles, parameters and curves from a trajectory table.

    Parameters
    ----------
    table : DataFrame
        ``time_s`` and ``{kp}_x/_y/_z/_conf`` (:func:`gaitlab.skeleton.trajectory_columns`), m,
        in any frame: the walker frame, a lab frame (overground or treadmill). NaN = missing.
    odometry : DataFrame, optional
        The walker's forward speed over time (see :class:`gaitlab.gait.spatiotemporal.Odometry`);
        when given (and the pelvis does not travel in the input frame) it gives the speed and the
        stride length.
    event_method : str
        ``"zeni"`` (default), ``"velocity"`` or ``"zeni+velocity"``
        (:mod:`gaitlab.gait.events`). Ignored when ``event_options`` is given.
    event_options : EventOptions, optional
        All options of the event detectors.
    validity : ValidityOptions, optional
        Thresholds of the cycle validity flags.
    max_gap_s : float
        Gaps up to this long are interpolated linearly; longer ones stay NaN and invalidate the
        cycles they fall in.
    min_cycles : int
        Fewest valid cycles (both sides together) for a result; fewer raise
        :class:`MetricsError` carrying the partial result in ``err.partial``.
    source : str
        Name of the input, for messages.
    angles : mapping, optional
        ``variable → side → ndarray (n_frames,)``, degrees, row by row with ``table``: angles
        computed elsewhere (Plug-in Gait's, from a file's markers,
        :mod:`gaitlab.gait.plugin_gait`), which replace the keypoint angles of those variables.
    angle_model : str
        What ``angles`` are, for ``summary.json``'s ``angle_model`` (:data:`ANGLE_MODELS`).
    labelled_events : DataFrame, optional
        ``time_s, side, kind``: events to form the cycles from instead of the detector's (a lab
        file's labels, :func:`gaitlab.gait.lab_events.choose_events`). The detector still runs;
        its agreement with them is ``summary["events_check"]`` and a line of the warnings.

    Returns
    -------
    GaitResult
        ``summary`` holds ``source, n_frames, duration_s, rate_hz, frame`` (vertical and
        progression found), ``event_method``, ``events_source`` (``"detected"``, or ``"file"``
        with ``labelled_events``; then also ``events_check``,
        :func:`gaitlab.gait.lab_events.events_check`), ``n_events``, ``n_cycles``,
        ``parameters`` (per side and both: mean, sd, cv_pct, n; sd and cv_pct ``None`` at
        n = 1), ``single_cycle_sides`` (sides with one valid cycle: no variability, also a
        warning), ``symmetry`` (ratio L/R, symmetry index %),
        ``speed`` (value and ``source``: ``"odometry"`` or ``"stride"``), ``stride_length_method``,
        ``toe_off_pct`` (mean per side), ``warnings``.

    Raises
    ------
    InputError
        The table lacks trajectory columns, or its times do not increase.
    MetricsError
        No walking in the data (standing still, too short, keypoints missing), or fewer than
        ``min_cycles`` valid cycles; ``err.partial`` is then a :class:`GaitResult` with what could
        be computed (its summary says why) or ``None``.

    Notes
    -----
    The steps: read and check the table; interpolate short gaps; find the vertical and the
    progression (:func:`gaitlab.gait.frames.find_local_frame`); check that the subject walks;
    detect the events; cut them into cycles; spatial parameters (steps, strides, speed); joint
    angles and their per-cycle curves and parameters; leave out each angle a cycle does not
    observe; flag each cycle's validity (its timing and steps); average the valid cycles'
    curves; summarise; require ``min_cycles`` valid cycles.
    """
    options = event_options or EventOptions(method=event_method)
    warnings: list[str] = []
    time_s, kp_table, conf, rate_hz = _read_table(table, source=source)
    # the events' keypoints: a pelvis seen too little is stood in by the legs; the angles keep
    # the keypoints as seen, without the unseen estimates (confidence 0)
    kp_raw, core_idx = _stand_in_for_an_unseen_pelvis(time_s, kp_table, warnings=warnings)
    unseen = (conf == skeleton.UNSEEN_CONF) & np.isfinite(kp_table).all(axis=2)
    kp_seen = _seen(kp_table, unseen)
    if kp_raw is not kp_table:  # a pelvis off its place over the knees is no pelvis for angles
        kp_seen = kp_seen.copy()
        kp_seen[_pelvis_unseen(kp_seen, kp_seen[:, [KP["l_knee"], KP["r_knee"]]]), KP["pelvis"]] \
            = np.nan
    kp, long_gaps = _fill_short_gaps(
        kp_raw, rate_hz=rate_hz, max_gap_s=max_gap_s, warnings=warnings, core_idx=core_idx
    )
    kp_angles = kp if kp_raw is kp_seen else fill_gaps(
        kp_seen, max_gap_frames=_max_gap_frames(max_gap_s, rate_hz)
    )
    frame = find_local_frame(time_s, kp, source=source)
    _require_walking(kp, frame, source=source)
    detected = detect_events(time_s, kp, frame, options=options, long_gaps=long_gaps)
    if labelled_events is not None:
        from gaitlab.gait.lab_events import labelled_events_in_use

        # The same feet and pelvis the detector's near_gap flag looks at.
        events = labelled_events_in_use(
            labelled_events, time_s=time_s, long_gaps=long_gaps,
            keypoint_index=event_keypoints(kp),
        )
    else:
        events = detected
    timing = cycle_timing(
        events, max_stride_time_s=(validity or ValidityOptions()).max_stride_time_s
    )
    odom = _odometry(odometry, frame, warnings=warnings)
    spatial, speed_source, stride_method = spatial_parameters(
        timing, time_s, kp, frame, odometry=odom
    )
    given = _given_angles(angles, n_frames=len(time_s))
    every_angle = {**joint_angles(kp_angles, frame), **given}
    cycle_curves, kin_cols = _cycle_kinematics(time_s, every_angle, timing)
    unmeasured = _unmeasured_angles(
        time_s, kp_seen, conf, timing, cycle_curves, kin_cols, given=given, validity=validity,
        unseen=unseen,
    )
    mean_conf, valid, reasons = _validate_cycles(
        timing, time_s, kp_raw, conf, kp, frame, spatial, odometry=odom, validity=validity,
        core_idx=core_idx, edge_margin_s=options.gap_margin_s,
    )
    cycles = _cycles_table(
        timing, {**spatial, **kin_cols, "mean_conf": mean_conf}, valid=valid, reasons=reasons,
        unmeasured=unmeasured,
    )
    sides = _cycle_sides(timing)
    curves = mean_curves(cycle_curves, {s: valid[sides == s] for s in skeleton.SIDES})
    summary = _summary(
        time_s,
        rate_hz=rate_hz,
        frame=frame,
        options=options,
        events=events,
        cycles=cycles,
        speed_source=speed_source,
        stride_method=stride_method,
        warnings=warnings,
        source=source,
    )
    summary["rear_foot"] = rear_foot_parts(kp)
    summary["angle_model"] = angle_model if given else "keypoints"
    summary["events_source"] = "detected" if labelled_events is None else "file"
    if labelled_events is not None:
        from gaitlab.gait.lab_events import events_check, events_check_line

        summary["events_check"] = events_check(detected, events)
        warnings.append(events_check_line(summary["events_check"], method=options.method))
    flag_single_cycles(summary, warnings=warnings)
    result = GaitResult(
        events=events,
        cycles=cycles,
        curves=curves,
        cycle_curves=cycle_curves,
        summary=summary,
        warnings=warnings,
        frame=frame,
        time_s=time_s,
        angles=every_angle,
        detected_events=detected,
    )
    _require_cycles(result, min_cycles=min_cycles, source=source)
    for w in warnings:
        logger.warning("%s", w)
    return result


ANGLE_MODELS: dict[str, str] = {
    "keypoints": "angles from the keypoints (gaitlab.gait.kinematics): the thigh against the "
    "vertical, no hip angle (no pelvis frame), the knee and ankle from the ankle joint",
    "plugin_gait": "Plug-in Gait lower body from the markers (gaitlab.gait.plugin_gait): the "
    "pelvis, hip, knee, ankle and foot progression; the thigh, trunk and arms from the keypoints",
    "cgm2_1_style": "CGM 2.1-style lower body from a CGM 2.x trial's markers (Plug-in Gait "
    "segments, Harrington 2007 hip centres; gaitlab.gait.plugin_gait.CGM21_STYLE): the same "
    "variables as plugin_gait; what it does not reproduce of CGM 2.1 is in angle_model_notes",
}
"""``summary.json``'s ``angle_model``: which model gave the lower-limb angles."""

PLUGIN_GAIT_CURVES: tuple[str, ...] = (
    "hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg", "pelvic_obliquity_deg",
    "pelvic_tilt_deg", "pelvic_rotation_deg", "hip_adduction_deg", "hip_rotation_deg",
    "foot_progression_deg",
)
"""The curves.csv variables Plug-in Gait (and the CGM 2.1-style model on its segments) gives
where a file's markers allow it (same names, same signs: :mod:`gaitlab.gait.plugin_gait`)."""


def _given_angles(
    angles: Mapping[str, Mapping[str, np.ndarray]] | None, /, *, n_frames: int
) -> dict[str, dict[str, np.ndarray]]:
    """Angles given by the caller, checked: known variables, both sides, one value a frame."""
    out: dict[str, dict[str, np.ndarray]] = {}
    for variable, by_side in (angles or {}).items():
        if variable not in ANGLE_VARIABLES:
            raise InputError(f"angles: {variable!r} is not a curve variable ({ANGLE_VARIABLES})")
        out[variable] = {}
        for side in skeleton.SIDES:
            values = np.asarray(by_side[side], dtype=np.float64)
            if values.shape != (n_frames,):
                raise InputError(
                    f"angles[{variable!r}][{side!r}] must have one value per frame "
                    f"({n_frames}), got shape {values.shape}"
                )
            out[variable][side] = values
    return out


def _read_table(
    table: pd.DataFrame, /, *, source: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Frame times, keypoints (n, 19, 3), confidences (n, 19) and the frame rate (Hz).

    Raises
    ------
    MetricsError
        Fewer than 10 frames.
    InputError
        Times that do not increase strictly.
    """
    time_s, kp_raw, conf = skeleton.table_to_keypoints(table, source=source)
    n = len(time_s)
    if n < 10:
        raise MetricsError(f"{source}: {n} frames; gait metrics need at least a few strides")
    dt = np.diff(time_s)
    if not np.all(np.isfinite(time_s)) or np.any(dt <= 0):
        raise InputError(f"{source}: time_s must increase strictly from row to row")
    return time_s, kp_raw, conf, 1.0 / float(np.median(dt))


def _seen(kp: np.ndarray, unseen: np.ndarray, /) -> np.ndarray:
    """The keypoints as the angles take them: NaN where a position is an ``unseen`` estimate.

    A position with confidence :data:`gaitlab.skeleton.UNSEEN_CONF` is where the pose stages
    put a keypoint the cameras did not see (an ankle beyond the gait image's top edge): the
    events and steps use it, the angles do not. Returns ``kp`` itself where there is none.
    """
    if not unseen.any():
        return kp
    out = kp.copy()
    out[unseen] = np.nan
    return out


LEGS_ONLY_PELVIS_WINDOW_S: float = 1.5
"""Moving-average window of the knees' midpoint that stands in for an unseen pelvis, s (longer
than a stride at the walker's slowest cadences, so the legs' swing averages out)."""

UNSEEN_PELVIS_FRACTION: Final[float] = ValidityOptions.max_missing_fraction
"""A pelvis missing from more than this fraction of the frames is stood in by the legs for the
events (:func:`_stand_in_for_an_unseen_pelvis`): more would leave most cycles "missing data"."""
PELVIS_OFF_ITS_KNEES_M: Final[float] = 0.2
"""A pelvis further than this from where it sits over the knees in the rest of the session is
not where a pelvis can be: it counts as unseen for the stand-in rule (with the missing frames,
above :data:`UNSEEN_PELVIS_FRACTION` of the frames the legs stand in for the events, and the
off frames' pelvis is then left out of the angles too; below it the pelvis is used as seen).
Measured as the pelvis − knees' midpoint
vector's height along its session-median direction and its distance across it, each against
its session median (a turn rotates the vector about that direction and changes neither).
Walking moves it by 1–3 cm (99th percentile ≤ 4 cm in nine real lab trials of
tests/data), a recorded start and stop by up to 37 cm in a few frames; a pose estimate of a
pelvis the cameras barely see (a short subject's, between the two views) jumps by 20–50 cm in
a third of them. A recording that sits (a sit-to-stand) has its sitting frames about 40 cm off:
above that share of the frames, its events come from the legs."""


def _stand_in_for_an_unseen_pelvis(
    time_s: np.ndarray, kp_raw: np.ndarray, /, *, warnings: list[str]
) -> tuple[np.ndarray, list[int]]:
    """The keypoints the events, heading and steps rest on, and those a valid cycle needs.

    A walker's two cameras leave a band unseen between them: a short subject's pelvis and hips
    fall in it (below the posture camera's image, above the gait camera's), and the gait camera
    alone sees the legs only. When the pelvis is missing from more than
    :data:`UNSEEN_PELVIS_FRACTION` of the frames that show both knees, the pelvis is replaced,
    for the whole session (one reference, no jump where it reappears), by the knees' midpoint
    averaged over :data:`LEGS_ONLY_PELVIS_WINDOW_S` (in a frame that moves with the subject,
    such as the walker's, it stays where the body is, as the pelvis does): the vertical, the
    heading and the events then come from the legs. The angles keep the pelvis as it was seen
    (:func:`compute_gait` computes them from the input's own keypoints, less a pelvis off its
    place over the knees): the trunk's are measured where the pelvis is, and never from the
    stand-in. A pelvis off its place over the knees (:data:`PELVIS_OFF_ITS_KNEES_M`) counts as
    unseen. Returns a copy, or ``kp_raw`` itself when the pelvis is seen enough.
    """
    core = _core_indices(kp_raw)
    knees = kp_raw[:, [KP["l_knee"], KP["r_knee"]]]
    legs_seen = np.isfinite(knees).all(axis=(1, 2))
    # the frames the legs are seen in: a lab trial's subject out of the volume is no gap
    unseen = _pelvis_unseen(kp_raw, knees)
    pelvis_missing = float(unseen[legs_seen].mean() if legs_seen.any() else 0.0)
    if pelvis_missing <= UNSEEN_PELVIS_FRACTION:
        return kp_raw, core
    out = kp_raw.copy()
    dt = float(np.median(np.diff(time_s)))
    window = max(3, round(LEGS_ONLY_PELVIS_WINDOW_S / dt) | 1)
    with np.errstate(invalid="ignore"), pywarnings.catch_warnings():
        pywarnings.simplefilter("ignore", RuntimeWarning)  # frames without a knee
        midpoint = np.nanmean(knees, axis=1)
    out[:, KP["pelvis"]] = smooth_nan(midpoint, window)
    never = [k for k in ("pelvis", "l_hip", "r_hip") if np.isnan(kp_raw[:, KP[k]]).all()]
    seen_where = (
        "the pelvis and hips are never seen" if len(never) == 3
        else f"the pelvis is missing, or more than {100 * PELVIS_OFF_ITS_KNEES_M:.0f} cm off "
        f"its place over the knees, in {100 * pelvis_missing:.0f} % of the frames that show "
        "the knees"
    )
    warnings.append(
        f"legs only: {seen_where}; the events, heading and speed rest on the knees' midpoint "
        f"averaged over {LEGS_ONLY_PELVIS_WINDOW_S:g} s instead (the trunk's angles only where "
        "the pelvis is seen)"
    )
    return out, core


def _pelvis_unseen(kp: np.ndarray, knees: np.ndarray, /) -> np.ndarray:
    """Per frame: the pelvis missing, or off its place over the knees.

    Off: further than :data:`PELVIS_OFF_ITS_KNEES_M` from the session's median offset over the
    knees' midpoint.
    """
    pelvis = kp[:, KP["pelvis"]]
    missing = np.isnan(pelvis).any(axis=1)
    with np.errstate(invalid="ignore"), pywarnings.catch_warnings():
        pywarnings.simplefilter("ignore", RuntimeWarning)  # frames without a knee
        offset = pelvis - np.nanmean(knees, axis=1)
        axis = np.nanmedian(offset, axis=0)
        length = float(np.linalg.norm(axis))
        if not np.isfinite(length) or length == 0:
            return missing
        axis = axis / length
        along = offset @ axis
        across = np.linalg.norm(offset - along[:, None] * axis, axis=1)
        moved = np.hypot(along - np.nanmedian(along), across - np.nanmedian(across))
    return missing | (moved > PELVIS_OFF_ITS_KNEES_M)


def _core_indices(kp: np.ndarray, /) -> list[int]:
    """:data:`CORE` and the rear point of each foot (the heels where they are the rear point)."""
    core = [KP[k] for k in CORE]
    return core + [i for i in (rear_foot_index(kp, s) for s in skeleton.SIDES) if i not in core]


def _max_gap_frames(max_gap_s: float, rate_hz: float, /) -> int:
    """The longest gap bridged by interpolation, in frames (at least one)."""
    return max(1, round(max_gap_s * rate_hz))


def _fill_short_gaps(
    kp_raw: np.ndarray, /, *, rate_hz: float, max_gap_s: float, warnings: list[str],
    core_idx: list[int],
) -> tuple[np.ndarray, np.ndarray]:
    """Interpolate gaps up to ``max_gap_s``; the longer ones stay NaN.

    Returns the filled keypoints (n, 19, 3) and the mask of frames in long gaps (n, 19); adds a
    warning when long gaps hit the pelvis or legs.
    """
    max_gap = _max_gap_frames(max_gap_s, rate_hz)
    long_gaps = np.stack(
        [gap_mask(kp_raw[:, j], max_gap_frames=max_gap) for j in range(skeleton.N_KEYPOINTS)],
        axis=1,
    )
    kp = fill_gaps(kp_raw, max_gap_frames=max_gap)
    core_long = long_gaps[:, core_idx].any(axis=1)
    if core_long.any():
        frac = core_long.mean()
        warnings.append(
            f"{100 * frac:.0f} % of frames lie in gaps longer than {max_gap_s:g} s of the "
            "pelvis or the feet; cycles there are not measured"
        )
    return kp, long_gaps


def _require_walking(kp: np.ndarray, frame: LocalFrame, /, *, source: str) -> None:
    """Raise :class:`MetricsError` unless a foot moves at least 5 cm fore-aft of the pelvis."""
    signals = zeni_signals(kp, frame)
    excursion = []
    for side in skeleton.SIDES:
        heel = signals[side][0]
        if np.isfinite(heel).sum() > 10:
            excursion.append(np.nanpercentile(heel, 95) - np.nanpercentile(heel, 5))
    if not excursion or max(excursion) < _STILL_M:
        moved = max(excursion) if excursion else float("nan")
        raise MetricsError(
            f"{source}: no walking found: the feet move at most {100 * moved:.1f} cm "
            f"fore-aft relative to the pelvis (a subject standing still?); at least "
            f"{100 * _STILL_M:.0f} cm is needed"
        )


def _odometry(
    odometry: pd.DataFrame | None, frame: LocalFrame, /, *, warnings: list[str]
) -> Odometry | None:
    """The walker's odometry, unless absent or the input frame travels (lab data: warned)."""
    if odometry is None:
        return None
    if frame.travelling:
        warnings.append("odometry ignored: the pelvis travels in the input frame (lab data)")
    return Odometry(odometry)


def _cycle_sides(timing: pd.DataFrame, /) -> np.ndarray:
    """Side of each cycle, shape (n_cycles,)."""
    return timing["side"].to_numpy(str) if len(timing) else np.array([], dtype=str)


def _cycle_kinematics(
    time_s: np.ndarray, angles: dict[str, dict[str, np.ndarray]], timing: pd.DataFrame, /
) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, np.ndarray]]:
    """Each cycle's angle curves and its angle parameters.

    Returns
    -------
    cycle_curves : dict
        ``variable → side → ndarray (n_cycles_of_side, 101)``, deg.
    kin_cols : dict
        :data:`gaitlab.skeleton.CYCLE_ANGLE_PARAMETERS` → ndarray (n_cycles,): ROMs and the knee
        peak from a 401-sample resampling, trunk inclinations as cycle means.
    """
    n_cyc = len(timing)
    sides = _cycle_sides(timing)
    cycle_curves: dict[str, dict[str, np.ndarray]] = {
        v: {s: np.full((int(np.sum(sides == s)), N_PCT), np.nan) for s in skeleton.SIDES}
        for v in ANGLE_VARIABLES
    }
    kin_cols = {c: np.full(n_cyc, np.nan) for c in skeleton.CYCLE_ANGLE_PARAMETERS}
    starts = timing["start_s"].to_numpy(np.float64)
    ends = timing["end_s"].to_numpy(np.float64)
    for side in skeleton.SIDES:
        sel = sides == side
        if not sel.any():
            continue
        a, b = starts[sel], ends[sel]
        for variable in ANGLE_VARIABLES:
            cycle_curves[variable][side] = resample_cycles(time_s, angles[variable][side], a, b)
        # ROM and peak from a finer resampling than the 101-point curve (a sharp peak).
        fine_knee = resample_cycles(time_s, angles["knee_flexion_deg"][side], a, b, n_samples=_FINE)
        rom, peak, when = _angle_summaries(fine_knee)
        kin_cols["knee_rom_deg"][sel] = rom
        kin_cols["knee_flexion_max_deg"][sel] = peak
        kin_cols["knee_flexion_max_timing_pct"][sel] = 100.0 * when / (_FINE - 1)
        for variable, col in (
            ("hip_flexion_deg", "hip_rom_deg"),
            ("thigh_inclination_deg", "thigh_rom_deg"),
            ("ankle_dorsiflexion_deg", "ankle_rom_deg"),
            ("pelvic_obliquity_deg", "pelvic_obliquity_rom_deg"),
            ("shoulder_flexion_deg", "shoulder_flexion_rom_deg"),
            ("elbow_flexion_deg", "elbow_flexion_rom_deg"),
        ):
            fine = resample_cycles(time_s, angles[variable][side], a, b, n_samples=_FINE)
            kin_cols[col][sel] = _angle_summaries(fine)[0]
        for variable in ("trunk_inclination_sagittal_deg", "trunk_inclination_frontal_deg"):
            curves_v = cycle_curves[variable][side][:, :-1]
            enough = np.isnan(curves_v).mean(axis=1) <= MAX_CURVE_GAP_FRACTION
            with pywarnings.catch_warnings():
                pywarnings.simplefilter("ignore", RuntimeWarning)  # all-NaN rows
                kin_cols[variable][sel] = np.where(enough, np.nanmean(curves_v, axis=1), np.nan)
    return cycle_curves, kin_cols


def _unmeasured_angles(
    time_s: np.ndarray,
    kp_raw: np.ndarray,
    conf: np.ndarray,
    timing: pd.DataFrame,
    cycle_curves: dict[str, dict[str, np.ndarray]],
    kin_cols: dict[str, np.ndarray],
    /,
    *,
    given: Mapping[str, Any],
    validity: ValidityOptions | None,
    unseen: np.ndarray,
) -> list[str]:
    """Per cycle, the angles it does not measure and why; those angles are blanked in place.

    ``unseen`` (n, 19) marks the positions left out of ``kp_raw`` as unseen estimates
    (:data:`gaitlab.skeleton.UNSEEN_CONF`), which the reason names.

    Each angle of each cycle is judged on its own keypoints
    (:func:`gaitlab.gait.kinematics.angle_keypoints`; a variable in ``given`` on its own
    curve) by :func:`gaitlab.gait.cycles.unmeasured_reason`. Where it is not measured, its row
    of ``cycle_curves`` and the parameters taken from it
    (:data:`gaitlab.skeleton.ANGLE_PARAMETER_CURVES`) become NaN, so that the mean curves and
    the summary rest on the cycles that measured it and a cycle keeps every other measure. A
    curve with no keypoints that is missing throughout (a marker-model angle of a keypoint
    session) gets no reason: the session has none of it.

    Returns
    -------
    list of str, one per cycle
        ``"variable: reason"`` for each angle left out, joined by ``"; "`` (``""``: all
        measured).
    """
    sides = _cycle_sides(timing)
    reasons: list[list[str]] = [[] for _ in range(len(timing))]
    for side in skeleton.SIDES:
        rows = np.flatnonzero(sides == side)
        if not len(rows):
            continue
        for variable in ANGLE_VARIABLES:
            curves = cycle_curves[variable][side]
            names = () if variable in given else angle_keypoints(variable, side)
            if not names and np.isnan(curves).all():
                continue
            missing, mean_conf = _cycle_data_quality(
                time_s, kp_raw, conf, timing.iloc[rows], core_idx=[KP[n] for n in names]
            ) if names else (np.zeros(len(rows)), np.full(len(rows), np.nan))
            beyond = _cycle_fraction(
                time_s, np.asarray(unseen[:, [KP[n] for n in names]].any(axis=1)),
                timing.iloc[rows],
            ) if names else np.zeros(len(rows))
            gaps = np.isnan(curves).mean(axis=1)
            left_out = np.zeros(len(rows), dtype=bool)
            for j, row in enumerate(rows.tolist()):
                why = unmeasured_reason(
                    missing_fraction=float(missing[j]), mean_conf=float(mean_conf[j]),
                    gap_fraction=float(gaps[j]), options=validity,
                    unseen_fraction=float(beyond[j]),
                )
                if why:
                    reasons[row].append(f"{variable}: {why}")
                    left_out[j] = True
            curves[left_out] = np.nan
            for parameter, curve in skeleton.ANGLE_PARAMETER_CURVES.items():
                if curve == variable:
                    kin_cols[parameter][rows[left_out]] = np.nan
    return ["; ".join(r) for r in reasons]


def _cycle_frames(time_s: np.ndarray, timing: pd.DataFrame, /) -> tuple[np.ndarray, np.ndarray]:
    """First frame index and one past the last frame index inside each cycle."""
    i0 = np.searchsorted(time_s, timing["start_s"].to_numpy(np.float64), side="left")
    i1 = np.searchsorted(time_s, timing["end_s"].to_numpy(np.float64), side="right")
    return i0, i1


def _cycle_fraction(time_s: np.ndarray, flagged: np.ndarray, timing: pd.DataFrame, /
                    ) -> np.ndarray:
    """Per cycle, the fraction of its frames that are ``flagged`` (n_frames,) bool."""
    i0, i1 = _cycle_frames(time_s, timing)
    cum = np.concatenate([[0.0], np.cumsum(flagged)])
    return np.asarray((cum[i1] - cum[i0]) / np.maximum(i1 - i0, 1))


def _cycle_data_quality(
    time_s: np.ndarray, kp_raw: np.ndarray, conf: np.ndarray, timing: pd.DataFrame, /,
    *, core_idx: list[int],
) -> tuple[np.ndarray, np.ndarray]:
    """Per cycle, the fraction of frames missing a core keypoint and its mean confidence.

    Both from cumulative sums over the frames inside each cycle, shape (n_cycles,); the
    confidence is NaN for a cycle without any.
    """
    i0, i1 = _cycle_frames(time_s, timing)
    missing_fraction = _cycle_fraction(
        time_s, np.isnan(kp_raw).any(axis=2)[:, core_idx].any(axis=1), timing
    )
    core_conf = conf[:, core_idx]
    conf_ok = np.isfinite(core_conf)
    cum_conf = np.concatenate([[0.0], np.cumsum(np.where(conf_ok, core_conf, 0.0).sum(axis=1))])
    cum_n = np.concatenate([[0.0], np.cumsum(conf_ok.sum(axis=1))])
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_conf = (cum_conf[i1] - cum_conf[i0]) / (cum_n[i1] - cum_n[i0])
    return missing_fraction, mean_conf


def _cycle_heading_change_deg(
    time_s: np.ndarray,
    kp: np.ndarray,
    frame: LocalFrame,
    timing: pd.DataFrame,
    /,
    *,
    odometry: Odometry | None,
) -> np.ndarray:
    """How far the walking direction turns within each cycle, deg, shape (n_cycles,).

    The larger of the progression direction's turn and the walker frame's own turn (it turns
    with the walker): the odometry's yaw change over the cycle where the odometry covers it,
    else the planted foot's turn. The odometry measures the frame's turn; the foot only
    estimates it, from a quarter of the cycle scaled to the whole, which multiplies the noise of
    pose-estimated heels and toes by four.
    """
    n = len(time_s)
    n_cyc = len(timing)
    sides = _cycle_sides(timing)
    starts = timing["start_s"].to_numpy(np.float64)
    ends = timing["end_s"].to_numpy(np.float64)
    i0, i1 = _cycle_frames(time_s, timing)
    last = np.clip(i1 - 1, 0, n - 1)
    first = np.clip(i0, 0, n - 1)
    fa, fb = frame.forward[first], frame.forward[last]
    cross = np.einsum("ij,j->i", np.cross(fa, fb), frame.vertical)
    heading = np.abs(np.degrees(np.arctan2(cross, np.einsum("ij,ij->i", fa, fb))))
    if frame.travelling or not n_cyc:
        return heading
    # The walker frame turns with the walker: a corner shows in the odometry, or the planted foot.
    frame_turn = np.full(n_cyc, np.nan)
    if odometry is not None:
        for k in range(n_cyc):
            if odometry.covers(starts[k], ends[k]):
                frame_turn[k] = odometry.yaw_change_deg(starts[k], ends[k])
    for side in skeleton.SIDES:
        sel = (sides == side) & ~np.isfinite(frame_turn)
        if sel.any():
            frame_turn[sel] = stance_foot_turn_deg(time_s, kp, frame, side, starts[sel], ends[sel])
    return np.fmax(heading, frame_turn)


def _validate_cycles(
    timing: pd.DataFrame,
    time_s: np.ndarray,
    kp_raw: np.ndarray,
    conf: np.ndarray,
    kp: np.ndarray,
    frame: LocalFrame,
    spatial: dict[str, np.ndarray],
    /,
    *,
    odometry: Odometry | None,
    validity: ValidityOptions | None,
    core_idx: list[int],
    edge_margin_s: float,
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Each cycle's mean confidence, validity flag and reason (:func:`flag_validity`).

    A cycle is also invalid when it lacks a step length or width (keypoints missing at an
    event).
    """
    missing_fraction, mean_conf = _cycle_data_quality(
        time_s, kp_raw, conf, timing, core_idx=core_idx
    )
    heading = _cycle_heading_change_deg(time_s, kp, frame, timing, odometry=odometry)
    valid, reasons = flag_validity(
        timing,
        missing_fraction=missing_fraction,
        mean_conf=mean_conf,
        heading_change_deg=heading,
        options=validity,
        recording_s=(float(time_s[0]), float(time_s[-1])),
        edge_margin_s=edge_margin_s,
    )
    incomplete = ~np.isfinite(spatial["step_length_m"]) | ~np.isfinite(spatial["step_width_m"])
    for j in np.flatnonzero(incomplete & valid).tolist():
        valid[j] = False
        reasons[j] = "keypoints missing at an event (no step length)"
    return mean_conf, valid, reasons


def _cycles_table(
    timing: pd.DataFrame,
    columns: dict[str, np.ndarray],
    /,
    *,
    valid: np.ndarray,
    reasons: list[str],
    unmeasured: list[str],
) -> pd.DataFrame:
    """The cycles table (:data:`CYCLE_COLUMNS`): timing, values, validity, angles left out."""
    cycles = timing.copy()
    for name, values in columns.items():
        cycles[name] = values
    cycles["valid"] = valid
    cycles["invalid_reason"] = reasons
    cycles["unmeasured"] = unmeasured
    return cycles[list(CYCLE_COLUMNS)]


def _summary(
    time_s: np.ndarray,
    /,
    *,
    rate_hz: float,
    frame: LocalFrame,
    options: EventOptions,
    events: pd.DataFrame,
    cycles: pd.DataFrame,
    speed_source: str,
    stride_method: str,
    warnings: list[str],
    source: str,
) -> dict[str, Any]:
    """The JSON-ready summary (see :func:`compute_gait`), without its ``status``.

    Adds to ``warnings`` (the summary's own list) how many cycles are invalid and why.
    """
    valid = cycles["valid"].to_numpy(bool)
    stats = parameter_stats(cycles)
    speed_stats = stats["speed_m_s"]["both"]
    summary: dict[str, Any] = {
        "source": source,
        "n_frames": len(time_s),
        "duration_s": float(time_s[-1] - time_s[0]),
        "rate_hz": rate_hz,
        "frame": frame.describe(),
        "event_method": options.method,
        "hs_refinement": options.hs_refine,
        **counts(events, cycles),
        "parameters": stats,
        "symmetry": symmetry(stats),
        "speed": {
            "mean_m_s": speed_stats["mean"],
            "sd_m_s": speed_stats["sd"],
            "source": speed_source,
        },
        "stride_length_method": stride_method,
        "toe_off_pct": {s: stats["stance_pct"][s]["mean"] for s in skeleton.SIDES},
        "warnings": warnings,
    }
    invalid = ~valid
    if invalid.any():
        reasons_seen = sorted(set(cycles["invalid_reason"].to_numpy(object)[invalid].tolist()))
        warnings.append(
            f"{int(invalid.sum())} of {len(cycles)} cycles invalid: " + " | ".join(reasons_seen[:5])
        )
    left_out = _unmeasured_counts(cycles[valid])
    if left_out:
        warnings.append(
            f"angles not measured in some of the {int(valid.sum())} valid cycles: "
            + ", ".join(f"{variable} {n}" for variable, n in left_out.items())
        )
    return summary


def _unmeasured_counts(cycles: pd.DataFrame, /) -> dict[str, int]:
    """How many of ``cycles`` leave out each angle (``unmeasured``), in curve order."""
    seen: dict[str, int] = {}
    for text in cycles["unmeasured"].to_numpy(object).tolist():
        for part in str(text).split("; "):
            variable = part.split(":", 1)[0]
            if part:
                seen[variable] = seen.get(variable, 0) + 1
    return {v: seen[v] for v in ANGLE_VARIABLES if v in seen}


def flag_single_cycles(summary: dict[str, Any], /, *, warnings: list[str]) -> None:
    """Record the sides measured on one valid cycle: ``summary["single_cycle_sides"]``.

    A walkway trial often holds one cycle per side; its means are still the measurement, but
    there is no spread (SD and CV are ``None``), which the warning says so a reader does not
    take a missing SD for a zero one.
    """
    n = summary["n_cycles"]
    single = [s for s in skeleton.SIDES if n.get(f"valid_{s}") == 1]
    summary["single_cycle_sides"] = single
    if len(single) == len(skeleton.SIDES):
        warnings.append("n = 1 per side: no variability (SD and CV not available)")
    elif single:
        warnings.append(
            f"n = 1 on the {single[0]} side: no variability there (SD and CV not available)"
        )


def _require_cycles(result: GaitResult, /, *, min_cycles: int, source: str) -> None:
    """Set the summary's ``status``; raise :class:`MetricsError` below ``min_cycles`` valid cycles.

    The error carries ``result`` as ``err.partial``, its status ``"insufficient cycles"``.
    """
    n_valid = int(result.cycles["valid"].sum())
    n_cyc = len(result.cycles)
    if n_valid < min_cycles:
        n_hs = int((result.events.kind == "heel_strike").sum())
        msg = (
            f"{source}: {n_valid} valid gait cycle{'s' if n_valid != 1 else ''} "
            f"({n_cyc} found from {n_hs} heel strikes); "
            f"at least {min_cycles} are needed for a summary"
        )
        result.warnings.append(msg)
        result.summary["status"] = "insufficient cycles"
        err = MetricsError(msg)
        err.partial = result  # type: ignore[attr-defined]
        raise err
    result.summary["status"] = "ok"


def _virtual_heel_options(
    options: EventOptions | None, info: dict[str, Any], /, *, event_method: str
) -> EventOptions | None:
    """The landing fraction for virtual heels, unless the caller chose one.

    A virtual heel (:func:`gaitlab.gait.joint_centres.virtual_heel`) levels off later than a heel
    marker does; :data:`gaitlab.gait.joint_centres.VIRTUAL_HEEL_LANDING_FRACTION` was chosen for it
    from a sweep on the real files (docs/metrics-validation.md). Said in the warnings.
    """
    from gaitlab.gait.joint_centres import VIRTUAL_HEEL_LANDING_FRACTION

    fallbacks = info.get("heel_fallback") or {}
    if not any(str(v).startswith("virtual heel") for v in fallbacks.values()):
        return options
    base = options if options is not None else EventOptions(method=event_method)
    if base.hs_refine_fraction != EventOptions.hs_refine_fraction:
        return options
    info["warnings"].append(
        f"heel strikes of the virtual heels refined at {VIRTUAL_HEEL_LANDING_FRACTION:g} of the "
        "heel's fastest descent (a heel marker: "
        f"{EventOptions.hs_refine_fraction:g}; docs/metrics-validation.md)"
    )
    return dataclasses.replace(base, hs_refine_fraction=VIRTUAL_HEEL_LANDING_FRACTION)


def metrics_from_c3d(
    path: Path | str,
    /,
    *,
    mapping: Mapping[str, Any] | None = None,
    event_method: str = "zeni",
    event_options: EventOptions | None = None,
    validity: ValidityOptions | None = None,
    min_cycles: int = 2,
    events: str = "auto",
) -> tuple[GaitResult, Any]:
    """Run the metrics engine on a motion-capture file (C3D, OpenSim TRC or BVH).

    Parameters
    ----------
    path : Path or str
        A C3D, TRC or BVH file of a recognised marker set or joint naming
        (:func:`gaitlab.gait.motion.read_motion`), or any with ``mapping``.
    mapping : mapping, optional
        A user's mapping, keypoint → marker name or expression
        (:func:`gaitlab.mocap.mapping.parse_mapping`); overrides the recognised set.
    event_method, event_options, validity, min_cycles
        As :func:`compute_gait`.
    events : str
        Where the cycles' events come from: ``"auto"`` (default: the file's labelled heel
        strikes and toe offs when they form a complete cycle on both sides, else the
        detector's), ``"file"`` (the labels; :class:`InputError` when there are none or too
        few) or ``"detect"`` (:mod:`gaitlab.gait.lab_events`).

    Returns
    -------
    result : GaitResult
        Events on the C3D's own time base; the summary adds ``labelled_events`` (how many the
        file carries), ``events_mode`` (``events`` as asked), ``events_source`` and, with the
        file's events, ``events_check`` (:func:`compute_gait`), ``hip_centre_method``,
        ``marker_set``, ``heel_source`` and
        ``heel_fallback`` (side → the distal point that stood in for a missing heel marker;
        also a warning) and, when the file has labels,
        ``labelled_comparison`` (:func:`gaitlab.gait.validation.compare_events` of the
        detector's events per kind and the cadence against the labelled events'); the
        mapping's warnings, labels left out and why the detector was used are prepended.
    trial : MocapTrial
        The trial as read (labelled events, Plug-in Gait angles) for comparisons.
    """
    from gaitlab.gait.motion import read_motion

    motion = read_motion(path, mapping=mapping)
    result = metrics_from_motion(
        motion,
        event_method=event_method,
        event_options=event_options,
        validity=validity,
        min_cycles=min_cycles,
        events=events,
    )
    return result, motion.trial


def _plugin_gait_model(motion: RecordedMotion, /) -> tuple[Any, str]:
    """The angles of a Plug-in Gait or CGM 2.x trial with its markers, else ``None`` and why.

    The model is the marker set's (:data:`gaitlab.gait.plugin_gait.MODEL_FOR_MARKER_SET`):
    Plug-in Gait for a Plug-in Gait trial, the CGM 2.1-style model (Harrington's hip centres)
    for a CGM 2.x one.
    """
    from gaitlab.gait.plugin_gait import MODEL_FOR_MARKER_SET, plugin_gait_angles

    model = MODEL_FOR_MARKER_SET.get(str(motion.info.get("marker_set_key")))
    if model is None:
        what = motion.info.get("marker_set") or "a user mapping"
        return None, (
            f"angles from the keypoints: {what} is not a Plug-in Gait or CGM 2.x marker set"
        )
    try:
        pig = plugin_gait_angles(motion.trial, model=model)
    except InputError as err:
        return None, f"angles from the keypoints: {err}"
    if len(pig.time_s) != len(motion.time_s):
        return None, f"angles from the keypoints: {model.name}'s frames differ from the file's"
    return pig, ""


def _with_plugin_gait_centres(
    kp: np.ndarray, pig: Any, info: Mapping[str, Any], /
) -> tuple[np.ndarray, dict[str, dict[str, str]]]:
    """The keypoints with the model's knee and ankle joint centres (Plug-in Gait's chord function).

    Per side and joint, Plug-in Gait's centre replaces the keypoint where it is complete enough
    (:func:`gaitlab.gait.plugin_gait.fallback_reason`: finite in most frames where the keypoint
    is), and only in the frames where it is finite; elsewhere the marker set's keypoint stays,
    and a side whose centre Plug-in Gait lacks (a marker present but untracked) keeps the
    marker set's keypoint throughout, said in ``pig.assumptions``. A model that keeps medial
    midpoints (:attr:`gaitlab.gait.plugin_gait.LowerLimbModel.keep_medial_midpoints`, CGM 2.x)
    leaves a keypoint built between a lateral and a medial marker (``info["medial_midpoints"]``)
    as it is, said in ``pig.assumptions`` too.

    The centres are in the file's lab axes; the keypoints were turned Z up where the file's
    vertical is another axis (``info["z_up_turn"]``), and so are they. The hips stay those of
    :mod:`gaitlab.gait.joint_centres` (the pelvis, and so the events, do not move).

    Returns
    -------
    keypoints : ndarray, shape (n_frames, 19, 3)
    chosen : dict of str to dict of str to str
        ``chosen[joint][side]``: ``"model"`` (the model's centre), ``"medial_midpoint"`` or
        ``"keypoint"`` (the marker set's keypoint kept: the model's centre incomplete).
    """
    from gaitlab.gait.plugin_gait import fallback_reason
    from gaitlab.mocap.axes import turn_z_up

    out = np.array(kp, copy=True)
    turn = info.get("z_up_turn")
    chosen: dict[str, dict[str, str]] = {"knee": {}, "ankle": {}}
    kept: list[str] = []
    for joint in ("knee", "ankle"):
        for side in skeleton.SIDES:
            index = KP[skeleton.side_keypoint(side, joint)]
            midpoint = (info.get("medial_midpoints") or {}).get(skeleton.side_keypoint(side, joint))
            if pig.model.keep_medial_midpoints and midpoint is not None:
                chosen[joint][side] = "medial_midpoint"
                kept.append(midpoint)
                continue
            why = fallback_reason(pig, joint, side, np.isfinite(kp[:, index]).all(axis=1))
            if why is not None:
                chosen[joint][side] = "keypoint"
                pig.assumptions.append(
                    f"{why}; the marker set's {side} {joint} keypoint kept for this side"
                )
                continue
            chosen[joint][side] = "model"
            centre = np.asarray(pig.joint_centres[joint][side], dtype=np.float64)
            if turn is not None:
                centre = turn_z_up(centre, axis=int(turn[0]), sign=float(turn[1]))
            finite = np.isfinite(centre).all(axis=1)
            out[finite, index] = centre[finite]
    if kept:
        pig.assumptions.append(
            f"knee and ankle keypoints (events, steps) at the midpoints of {', '.join(kept)}, "
            "where CGM 2.x places those centres from its medial markers, not at the chord "
            "function's centres the angles use"
        )
    return out, chosen


def _angle_model_sources(pig: Any, keypoints: Mapping[str, Mapping[str, str]], /) -> dict[str, Any]:
    """``summary.json``'s ``angle_model_sources`` of a CGM 2.x trial (docs/contracts.md).

    Per structure and side where the model's centres and frames came from
    (:attr:`gaitlab.gait.plugin_gait.PluginGaitAngles.origins`: ``harrington``, ``chord``,
    ``markers``, ``file``, ``file+…``), the file's points each used, the medial markers found,
    and what the knee and ankle keypoints are (:func:`_with_plugin_gait_centres`).
    """
    return {
        **pig.origins,
        "file_points": {
            what: {side: list(labels) for side, labels in by_side.items()}
            for what, by_side in pig.file_points.items()
        },
        "medial_markers": {side: list(labels) for side, labels in pig.medial_markers.items()},
        "knee_keypoint": dict(keypoints["knee"]),
        "ankle_keypoint": dict(keypoints["ankle"]),
    }


def metrics_from_motion(
    motion: RecordedMotion,
    /,
    *,
    event_method: str = "zeni",
    event_options: EventOptions | None = None,
    validity: ValidityOptions | None = None,
    min_cycles: int = 2,
    events: str = "auto",
) -> GaitResult:
    """:func:`metrics_from_c3d` of a motion already read (:func:`gaitlab.gait.motion.read_motion`).

    Returns
    -------
    GaitResult
        As :func:`metrics_from_c3d`'s.
    """
    trial, time_s, kp, info = motion.trial, motion.time_s, motion.keypoints_m, motion.info
    path = trial.path
    from gaitlab.gait.lab_events import choose_events
    from gaitlab.gait.plugin_gait import PLUGIN_GAIT

    choice = choose_events(events, trial.events, time_s=time_s, source=str(path))
    for line in choice.notes:
        logger.warning("%s: %s", path, line)
    pig, pig_note = _plugin_gait_model(motion)
    angles = None
    if pig is not None:
        kp, keypoint_centres = _with_plugin_gait_centres(kp, pig, info)
        if pig.model != PLUGIN_GAIT and any(
            o.startswith("file") for o in pig.origins["hip"].values()
        ):
            pig.assumptions.append(
                "the hip keypoints (the pelvis, events and steps) are "
                f"{info['hip_centre_method']}, not the file's hip centres the angles rest on"
            )
        # Per side and variable, Plug-in Gait's curve where it is complete, else the keypoints'
        # (as compute_gait computes them: short gaps filled), never the two within one curve.
        from gaitlab.gait.plugin_gait import angles_in_use

        keypoint_angles: dict[str, dict[str, np.ndarray]] = {
            v: {s: np.full(len(time_s), np.nan) for s in skeleton.SIDES}
            for v in PLUGIN_GAIT_CURVES
        }
        if len(time_s) >= 10:  # else compute_gait says why
            rate_hz = 1.0 / float(np.median(np.diff(time_s)))
            filled = fill_gaps(kp, max_gap_frames=max(1, round(METRICS_MAX_GAP_S * rate_hz)))
            try:
                keypoint_angles = joint_angles(filled, find_local_frame(time_s, filled))
            except MetricsError:  # compute_gait says why
                pass
        angles, fallbacks = angles_in_use(pig, keypoint_angles, PLUGIN_GAIT_CURVES)
        pig.assumptions.extend(fallbacks)
    table = skeleton.keypoints_to_table(time_s, kp)
    event_options = _virtual_heel_options(event_options, info, event_method=event_method)
    try:
        result = compute_gait(
            table,
            event_method=event_method,
            event_options=event_options,
            validity=validity,
            min_cycles=min_cycles,
            source=str(path),
            labelled_events=choice.events,
            angles=angles,
            angle_model="keypoints" if pig is None else pig.model.key,
        )
    except MetricsError as err:
        partial = getattr(err, "partial", None)
        if partial is not None:
            partial.warnings[:0] = info["warnings"] + choice.notes
            partial.summary["events_mode"] = events
        raise
    result.warnings[:0] = (
        info["warnings"]
        + [f"dropped labelled {d}" for d in trial.dropped_events]
        + choice.notes
    )
    result.summary["events_mode"] = events
    result.summary["angle_model_notes"] = pig.assumptions if pig is not None else [pig_note]
    if pig is not None and pig.model != PLUGIN_GAIT:  # Plug-in Gait's summary as before
        result.summary["angle_model_sources"] = _angle_model_sources(pig, keypoint_centres)
    result.summary["labelled_events"] = len(trial.events)
    result.summary["hip_centre_method"] = info["hip_centre_method"]
    result.summary["marker_set"] = info.get("marker_set")
    result.summary["heel_source"] = info.get("heel_source", {})
    result.summary["heel_fallback"] = info.get("heel_fallback", {})
    if len(trial.events):
        from gaitlab.gait.validation import compare_events, labelled_cadence

        lo = float(trial.events.time_s.min()) - 0.05
        hi = float(trial.events.time_s.max()) + 0.05
        # The detector's events, also where the cycles use the labels (its agreement with them).
        detected = result.detected_events if result.detected_events is not None else result.events
        inside = detected[detected.time_s.between(lo, hi)]
        lab_cad = labelled_cadence(trial.events)
        det_cad = labelled_cadence(inside)
        result.summary["labelled_comparison"] = {
            **compare_events(detected, trial.events),
            "cadence_labelled_steps_per_min": lab_cad,
            "cadence_detected_steps_per_min": det_cad,
            "cadence_error_pct": 100.0 * (det_cad - lab_cad) / lab_cad,
        }
    return result
