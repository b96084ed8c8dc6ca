"""The metrics engine's entry points: trajectories (or a C3D) in, events, cycles, curves out."""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from gaitlab import skeleton
from gaitlab.errors import InputError, MetricsError
from gaitlab.gait.cycles import CYCLE_COLUMNS, ValidityOptions, cycle_timing, flag_validity
from gaitlab.gait.events import EventOptions, detect_events, zeni_signals
from gaitlab.gait.frames import LocalFrame, find_local_frame
from gaitlab.gait.kinematics import ANGLE_VARIABLES, N_PCT, joint_angles, normalise_cycle
from gaitlab.gait.signals import fill_gaps, gap_mask
from gaitlab.gait.spatiotemporal import Odometry, spatial_parameters
from gaitlab.gait.summary import mean_curves, parameter_stats, symmetry
from gaitlab.io.atomic import check_output_path, write_text_atomic

__all__ = ["GaitResult", "compute_gait", "metrics_from_c3d", "read_trajectories"]

logger = logging.getLogger(__name__)

KP = skeleton.KEYPOINT_INDEX
CORE = ("pelvis", "l_hip", "r_hip", "l_knee", "r_knee", "l_heel", "r_heel", "l_toe", "r_toe")
_CORE_IDX = [KP[k] for k in CORE]
_STILL_M = 0.05

OUTPUT_FILES = ("events.csv", "cycles.csv", "curves.csv", "summary.json")


@dataclass
class GaitResult:
    """Everything the metrics engine computed for one session.

    Attributes
    ----------
    events : DataFrame
        ``time_s, side, kind, near_gap``, on the input's own time base.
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
            check_output_path(path, overwrite=overwrite, what="metrics output")
        texts = [
            self.events.to_csv(index=False, float_format="%.6f"),
            self.cycles.to_csv(index=False, float_format="%.6g"),
            self.curves.to_csv(index=False, float_format="%.6g"),
            json.dumps(_json_ready(self.summary), indent=2, allow_nan=False) + "\n",
        ]
        for path, text in zip(paths, texts, strict=True):
            write_text_atomic(path, text)
        return paths


def _json_ready(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_ready(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def read_trajectories(path: Path | str, /) -> pd.DataFrame:
    """Read a trajectory table (CSV, DESIGN.md layout) and check its columns.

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


def _angle_summaries(curve: np.ndarray) -> tuple[float, float, float]:
    """ROM, maximum and its timing (% of cycle) of a normalised curve (NaN when incomplete)."""
    if np.isnan(curve).mean() > 0.1:
        return np.nan, np.nan, np.nan
    c = curve[np.isfinite(curve)]
    k = int(np.nanargmax(curve))
    return float(np.max(c) - np.min(c)), float(curve[k]), float(k)


def compute_gait(
    table: pd.DataFrame,
    /,
    *,
    odometry: pd.DataFrame | None = None,
    event_method: str = "zeni",
    event_options: EventOptions | None = None,
    validity: ValidityOptions | None = None,
    max_gap_s: float = 0.25,
    min_cycles: int = 2,
    source: str = "trajectories",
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

    Returns
    -------
    GaitResult
        ``summary`` holds ``source, n_frames, duration_s, rate_hz, frame`` (vertical and
        progression found), ``event_method``, ``n_events``, ``n_cycles``, ``parameters``
        (per side and both: mean, sd, cv_pct, n), ``symmetry`` (ratio L/R, symmetry index %),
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
    """
    options = event_options or EventOptions(method=event_method)
    time_s, kp_raw, conf = skeleton.table_to_keypoints(table, source=source)
    n = len(time_s)
    if n < 10:
        raise MetricsError(f"{source}: {n} frames; gait metrics need at least a few strides")
    dt = np.diff(time_s)
    if not np.all(np.isfinite(time_s)) or np.any(dt <= 0):
        raise InputError(f"{source}: time_s must increase strictly from row to row")
    rate_hz = 1.0 / float(np.median(dt))
    warnings: list[str] = []

    max_gap = max(1, round(max_gap_s * rate_hz))
    missing_raw = np.isnan(kp_raw).any(axis=2)  # (n, 17)
    long_gaps = np.stack(
        [gap_mask(kp_raw[:, j], max_gap_frames=max_gap) for j in range(skeleton.N_KEYPOINTS)],
        axis=1,
    )
    kp = fill_gaps(kp_raw, max_gap_frames=max_gap)
    core_long = long_gaps[:, _CORE_IDX].any(axis=1)
    if core_long.any():
        frac = core_long.mean()
        warnings.append(
            f"{100 * frac:.0f} % of frames lie in gaps longer than {max_gap_s:g} s of the "
            "pelvis, hips, knees, heels or toes; cycles there are not measured"
        )
    frame = find_local_frame(time_s, kp, source=source)
    signals = zeni_signals(kp, frame)
    excursion = []
    for side in skeleton.SIDES:
        heel = signals[side][0]
        if np.isfinite(heel).sum() > 10:
            excursion.append(np.nanpercentile(heel, 95) - np.nanpercentile(heel, 5))
    if not excursion or max(excursion) < _STILL_M:
        moved = max(excursion) if excursion else float("nan")
        raise MetricsError(
            f"{source}: no walking found: the heels move at most {100 * moved:.1f} cm "
            f"fore-aft relative to the pelvis (a subject standing still?); at least "
            f"{100 * _STILL_M:.0f} cm is needed"
        )
    events = detect_events(time_s, kp, frame, options=options, long_gaps=long_gaps)
    timing = cycle_timing(
        events, max_stride_time_s=(validity or ValidityOptions()).max_stride_time_s
    )
    odom = Odometry(odometry) if odometry is not None else None
    if odom is not None and frame.travelling:
        warnings.append("odometry ignored: the pelvis travels in the input frame (lab data)")
    spatial, speed_source, stride_method = spatial_parameters(
        timing, time_s, kp, frame, odometry=odom
    )
    angles = joint_angles(kp, frame)
    n_cyc = len(timing)
    sides = timing["side"].to_numpy(str) if n_cyc else np.array([], dtype=str)
    cycle_curves: dict[str, dict[str, np.ndarray]] = {
        v: {s: np.full((int(np.sum(sides == s)), N_PCT), np.nan) for s in skeleton.SIDES}
        for v in ANGLE_VARIABLES
    }
    side_row = np.zeros(n_cyc, dtype=np.intp)
    counters = dict.fromkeys(skeleton.SIDES, 0)
    for k in range(n_cyc):
        side_row[k] = counters[sides[k]]
        counters[sides[k]] += 1
    kin_cols = {
        c: np.full(n_cyc, np.nan)
        for c in (
            "knee_rom_deg",
            "knee_flexion_max_deg",
            "knee_flexion_max_timing_pct",
            "hip_rom_deg",
            "ankle_rom_deg",
            "pelvic_obliquity_rom_deg",
            "trunk_inclination_sagittal_deg",
            "trunk_inclination_frontal_deg",
            "shoulder_flexion_rom_deg",
            "elbow_flexion_rom_deg",
        )
    }
    missing_fraction = np.zeros(n_cyc)
    mean_conf = np.full(n_cyc, np.nan)
    heading = np.zeros(n_cyc)
    core_missing_raw = missing_raw[:, _CORE_IDX].any(axis=1)
    for k in range(n_cyc):
        a, b, side = timing["start_s"].iloc[k], timing["end_s"].iloc[k], sides[k]
        for variable in ANGLE_VARIABLES:
            cycle_curves[variable][side][side_row[k]] = normalise_cycle(
                time_s, angles[variable][side], a, b
            )
        # ROM and peak from a finer resampling than the 101-point curve (a sharp peak).
        knee = normalise_cycle(time_s, angles["knee_flexion_deg"][side], a, b, n_samples=1001)
        rom, peak, when = _angle_summaries(knee)
        when /= 10.0
        kin_cols["knee_rom_deg"][k] = rom
        kin_cols["knee_flexion_max_deg"][k] = peak
        kin_cols["knee_flexion_max_timing_pct"][k] = when
        for variable, col in (
            ("hip_flexion_deg", "hip_rom_deg"),
            ("ankle_dorsiflexion_deg", "ankle_rom_deg"),
            ("pelvic_obliquity_deg", "pelvic_obliquity_rom_deg"),
            ("shoulder_flexion_deg", "shoulder_flexion_rom_deg"),
            ("elbow_flexion_deg", "elbow_flexion_rom_deg"),
        ):
            fine = normalise_cycle(time_s, angles[variable][side], a, b, n_samples=1001)
            kin_cols[col][k] = _angle_summaries(fine)[0]
        for variable in ("trunk_inclination_sagittal_deg", "trunk_inclination_frontal_deg"):
            curve = cycle_curves[variable][side][side_row[k]]
            if np.isnan(curve).mean() <= 0.1:
                kin_cols[variable][k] = float(np.nanmean(curve[:-1]))
        in_cycle = (time_s >= a) & (time_s <= b)
        if in_cycle.any():
            missing_fraction[k] = float(core_missing_raw[in_cycle].mean())
            mean_conf[k] = float(np.nanmean(conf[np.ix_(in_cycle, _CORE_IDX)]))
            i0, i1 = np.flatnonzero(in_cycle)[[0, -1]]
            heading[k] = frame.heading_change_deg(int(i0), int(i1))
            if odom is not None and not frame.travelling and odom.covers(a, b):
                yaw = odom.yaw_change_deg(a, b)
                if math.isfinite(yaw):
                    heading[k] = max(heading[k], yaw)
    valid, reasons = flag_validity(
        timing,
        missing_fraction=missing_fraction,
        mean_conf=mean_conf,
        heading_change_deg=heading,
        options=validity,
    )
    incomplete = ~np.isfinite(spatial["step_length_m"]) | ~np.isfinite(spatial["step_width_m"])
    for j in np.flatnonzero(incomplete & valid).tolist():
        valid[j] = False
        reasons[j] = "keypoints missing at an event (no step length)"
    cycles = timing.copy()
    for name, values in {**spatial, **kin_cols}.items():
        cycles[name] = values
    cycles["mean_conf"] = mean_conf
    cycles["valid"] = valid
    cycles["invalid_reason"] = reasons
    cycles = cycles[list(CYCLE_COLUMNS)]
    valid_by_side: dict[str, np.ndarray] = {s: valid[sides == s] for s in skeleton.SIDES}
    curves = mean_curves(cycle_curves, valid_by_side)
    stats = parameter_stats(cycles)
    speed_stats = stats["speed_m_s"]["both"]
    toe_off = {s: stats["stance_pct"][s]["mean"] for s in skeleton.SIDES}
    n_valid = int(valid.sum())
    summary: dict[str, Any] = {
        "source": source,
        "n_frames": int(n),
        "duration_s": float(time_s[-1] - time_s[0]),
        "rate_hz": rate_hz,
        "frame": frame.describe(),
        "event_method": options.method,
        "hs_refinement": options.hs_refine,
        "n_events": {
            s: {
                k: int(((events.side == s) & (events.kind == k)).sum())
                for k in skeleton.EVENT_KINDS
            }
            for s in skeleton.SIDES
        },
        "n_cycles": {
            **{s: int(np.sum(sides == s)) for s in skeleton.SIDES},
            **{f"valid_{s}": int(np.sum(valid & (sides == s))) for s in skeleton.SIDES},
        },
        "parameters": stats,
        "symmetry": symmetry(stats),
        "speed": {
            "mean_m_s": speed_stats["mean"],
            "sd_m_s": speed_stats["sd"],
            "source": speed_source,
        },
        "stride_length_method": stride_method,
        "toe_off_pct": toe_off,
        "warnings": warnings,
    }
    invalid_count = n_cyc - n_valid
    if invalid_count:
        reasons_seen = sorted({r for r, ok in zip(reasons, valid, strict=True) if not ok})
        warnings.append(
            f"{invalid_count} of {n_cyc} cycles invalid: " + " | ".join(reasons_seen[:5])
        )
    result = GaitResult(
        events=events,
        cycles=cycles,
        curves=curves,
        cycle_curves=cycle_curves,
        summary=summary,
        warnings=warnings,
        frame=frame,
        time_s=time_s,
        angles=angles,
    )
    if n_valid < min_cycles:
        msg = (
            f"{source}: {n_valid} valid gait cycle{'s' if n_valid != 1 else ''} "
            f"({n_cyc} found from {int((events.kind == 'heel_strike').sum())} heel strikes); "
            f"at least {min_cycles} are needed for a summary"
        )
        warnings.append(msg)
        summary["status"] = "insufficient cycles"
        err = MetricsError(msg)
        err.partial = result  # type: ignore[attr-defined]
        raise err
    summary["status"] = "ok"
    for w in warnings:
        logger.warning("%s", w)
    return result


def metrics_from_c3d(
    path: Path | str,
    /,
    *,
    mapping: dict[str, list[list[str]]] | None = None,
    event_method: str = "zeni",
    event_options: EventOptions | None = None,
    validity: ValidityOptions | None = None,
    min_cycles: int = 2,
) -> tuple[GaitResult, Any]:
    """Run the metrics engine on a C3D trial's markers.

    Parameters
    ----------
    path : Path or str
        A C3D file with Plug-in Gait-like markers (see :func:`gaitlab.io.c3d.mocap_to_keypoints`).
    mapping : dict, optional
        Marker-mapping overrides.
    event_method, event_options, validity, min_cycles
        As :func:`compute_gait`.

    Returns
    -------
    result : GaitResult
        Events on the C3D's own time base; the summary adds ``labelled_events`` (how many the
        file carries) and the mapping's warnings.
    trial : MocapTrial
        The trial as read (labelled events, Plug-in Gait angles) for comparisons.
    """
    from gaitlab.io.c3d import mocap_to_keypoints, read_c3d

    trial = read_c3d(path)
    time_s, kp, info = mocap_to_keypoints(trial, mapping=mapping)
    table = skeleton.keypoints_to_table(time_s, kp)
    try:
        result = compute_gait(
            table,
            event_method=event_method,
            event_options=event_options,
            validity=validity,
            min_cycles=min_cycles,
            source=str(path),
        )
    except MetricsError as err:
        partial = getattr(err, "partial", None)
        if partial is not None:
            partial.warnings[:0] = info["warnings"]
        raise
    result.warnings[:0] = info["warnings"] + [f"dropped labelled {d}" for d in trial.dropped_events]
    result.summary["labelled_events"] = len(trial.events)
    result.summary["hip_centre_method"] = info["hip_centre_method"]
    return result, trial
