"""Gait cycles from events: timing, phases and the validity of each cycle.

A **cycle** runs from a heel strike to the next heel strike of the same foot (the stride of
that foot); its step values belong to the step that *ends* it. Definitions, as GAITRite and
the gait literature (Perry & Burnfield 2010, ch. 1; Whittle 2007) use them, for a cycle of side
*i* with contralateral side *c*:

* ``stride_time_s`` = end HS − start HS of side *i*;
* ``step_time_s`` = end HS − the last HS of side *c* before it;
* ``cadence_steps_per_min`` = 120 / stride time (two steps per stride);
* ``stance_pct`` = (TO of *i* − start) / stride time · 100, ``swing_pct`` = 100 − stance;
* ``double_support_pct`` = time both feet are down within the cycle / stride time · 100:
  (TO of *c* − start) + (TO of *i* − HS of *c*), the initial and terminal double support;
* ``single_support_pct`` = (HS of *c* − TO of *c*) / stride time · 100, the swing of *c*.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
import pandas as pd

from gaitlab import skeleton

__all__ = [
    "CYCLE_COLUMNS",
    "MAX_CURVE_GAP_FRACTION",
    "ValidityOptions",
    "cycle_timing",
    "flag_validity",
    "unmeasured_reason",
]

_GAP, _EDGE = 1, 2  # an event's flags: near a long gap, near the recording's edge

CYCLE_COLUMNS: Final[tuple[str, ...]] = skeleton.CYCLE_COLUMNS
"""Columns of the cycles table (:mod:`gaitlab.skeleton`; the truth uses the same names)."""


@dataclass(frozen=True)
class ValidityOptions:
    """Thresholds of the per-cycle validity flags.

    Attributes
    ----------
    stride_time_tolerance : float
        A cycle is too long / too short when its stride time is more than this fraction away
        from the session's median stride time.
    max_missing_fraction : float
        Largest fraction of a cycle's frames with a keypoint of a measure missing in the input
        (before short gaps are interpolated): of the pelvis and feet for the cycle's timing and
        steps, of an angle's own keypoints for that angle (:func:`unmeasured_reason`).
    min_mean_conf : float
        Lowest mean confidence over the cycle of the keypoints a measure rests on (the same
        two kinds).
    max_heading_change_deg : float
        Largest change of the local heading over the cycle (a turn).
    max_stride_time_s : float
        Heel strikes further apart than this do not make a cycle (a stop).
    """

    stride_time_tolerance: float = 0.3
    max_missing_fraction: float = 0.2
    min_mean_conf: float = 0.5
    max_heading_change_deg: float = 25.0
    max_stride_time_s: float = 4.0


MAX_CURVE_GAP_FRACTION: Final[float] = 0.1
"""Largest fraction of a cycle's angle curve that may stay missing after short gaps are filled
for the cycle to measure that angle (its range, peak and mean)."""


def _other(side: str) -> str:
    return "right" if side == "left" else "left"


def cycle_timing(events: pd.DataFrame, /, *, max_stride_time_s: float = 4.0) -> pd.DataFrame:
    """Build the event-derived columns of the cycles table.

    Parameters
    ----------
    events : DataFrame
        ``time_s, side, kind`` (and optionally ``near_gap``, ``near_edge``), sorted or not.
    max_stride_time_s : float
        Consecutive same-side heel strikes further apart do not form a cycle.

    Returns
    -------
    DataFrame
        One row per cycle, sorted by start time, with ``side, cycle, start_s, end_s,
        toe_off_s, contra_hs_s, contra_to_s`` and the timing columns of the module docstring;
        ``timing_problem`` holds a reason when an event of the cycle is missing, and
        ``near_gap`` / ``near_edge`` whether one of its events is flagged so (``near_edge``
        only when the events carry it). NaN where an event is missing.
    """
    ev = events.sort_values("time_s", kind="stable")
    flagged = np.zeros(len(ev), np.int8)  # per event: 1 near a gap, 2 near the edge
    for column, bit in (("near_gap", _GAP), ("near_edge", _EDGE)):
        if column in ev:
            flagged |= ev[column].to_numpy(bool).astype(np.int8) * np.int8(bit)
    times: dict[tuple[str, str], np.ndarray] = {}
    flags: dict[tuple[str, str], np.ndarray] = {}
    for side in skeleton.SIDES:
        for kind in skeleton.EVENT_KINDS:
            sel = ((ev["side"] == side) & (ev["kind"] == kind)).to_numpy()
            times[(side, kind)] = ev["time_s"].to_numpy(np.float64)[sel]
            flags[(side, kind)] = flagged[sel]

    def first_in(key: tuple[str, str], a: float, b: float) -> tuple[float, int]:
        t = times[key]
        k = np.flatnonzero((t > a) & (t < b))
        return (float(t[k[0]]), int(flags[key][k[0]])) if len(k) else (np.nan, 0)

    def last_in(key: tuple[str, str], a: float, b: float) -> tuple[float, int]:
        t = times[key]
        k = np.flatnonzero((t > a) & (t < b))
        return (float(t[k[-1]]), int(flags[key][k[-1]])) if len(k) else (np.nan, 0)

    rows = []
    for side in skeleton.SIDES:
        other = _other(side)
        hs = times[(side, "heel_strike")]
        hs_flag = flags[(side, "heel_strike")]
        n = -1
        for k in range(len(hs) - 1):
            a, b = float(hs[k]), float(hs[k + 1])
            if b - a > max_stride_time_s:
                continue
            n += 1
            to_i, f_to_i = first_in((side, "toe_off"), a, b)
            hs_c, f_hs_c = last_in((other, "heel_strike"), a, b)
            to_c, f_to_c = first_in((other, "toe_off"), a, hs_c if np.isfinite(hs_c) else b)
            problems = []
            if not np.isfinite(to_i):
                problems.append(f"no {side} toe off")
            if not np.isfinite(hs_c):
                problems.append(f"no {other} heel strike")
            elif not np.isfinite(to_c):
                problems.append(f"no {other} toe off")
            if (
                len(
                    np.flatnonzero(
                        (times[(other, "heel_strike")] > a) & (times[(other, "heel_strike")] < b)
                    )
                )
                > 1
            ):
                problems.append(f"two {other} heel strikes")
            if np.isfinite(to_i) and np.isfinite(hs_c) and to_i < hs_c:
                problems.append(f"{side} toe off before the {other} heel strike")
            stride = b - a
            rows.append(
                {
                    "side": side,
                    "cycle": n,
                    "start_s": a,
                    "end_s": b,
                    "toe_off_s": to_i,
                    "contra_hs_s": hs_c,
                    "contra_to_s": to_c,
                    "stride_time_s": stride,
                    "step_time_s": b - hs_c,
                    "cadence_steps_per_min": 120.0 / stride,
                    "stance_pct": 100.0 * (to_i - a) / stride,
                    "swing_pct": 100.0 * (b - to_i) / stride,
                    "double_support_pct": 100.0 * ((to_c - a) + (to_i - hs_c)) / stride,
                    "single_support_pct": 100.0 * (hs_c - to_c) / stride,
                    "timing_problem": "; ".join(problems),
                    "near_gap": bool(
                        (hs_flag[k] | hs_flag[k + 1] | f_to_i | f_hs_c | f_to_c) & _GAP
                    ),
                    "near_edge": bool(
                        (hs_flag[k] | hs_flag[k + 1] | f_to_i | f_hs_c | f_to_c) & _EDGE
                    ),
                }
            )
    table = pd.DataFrame(
        rows,
        columns=[
            "side",
            "cycle",
            "start_s",
            "end_s",
            "toe_off_s",
            "contra_hs_s",
            "contra_to_s",
            "stride_time_s",
            "step_time_s",
            "cadence_steps_per_min",
            "stance_pct",
            "swing_pct",
            "double_support_pct",
            "single_support_pct",
            "timing_problem",
            "near_gap",
            "near_edge",
        ],
    )
    if "near_edge" not in ev:  # events of before the split: their near_gap meant either
        table = table.drop(columns="near_edge")
    return table.sort_values(["start_s", "side"], kind="stable").reset_index(drop=True)


def flag_validity(
    cycles: pd.DataFrame,
    /,
    *,
    missing_fraction: np.ndarray,
    mean_conf: np.ndarray,
    heading_change_deg: np.ndarray,
    options: ValidityOptions | None = None,
    recording_s: tuple[float, float] | None = None,
    edge_margin_s: float = 0.0,
) -> tuple[np.ndarray, list[str]]:
    """Decide each cycle's ``valid`` flag and ``invalid_reason``.

    Parameters
    ----------
    cycles : DataFrame
        From :func:`cycle_timing`.
    missing_fraction, mean_conf, heading_change_deg : ndarray, shape (n_cycles,)
        Per cycle: fraction of frames with a core keypoint missing in the input, mean
        confidence of the core keypoints, change of the local heading.
    options : ValidityOptions, optional
    recording_s, edge_margin_s : optional
        For cycles of events that carry ``near_gap`` alone (events.csv written before
        ``near_edge``, where the flag meant either): the recording's first and last instants
        and how close to them an event was flagged (:class:`gaitlab.gait.events.EventOptions`'
        ``gap_margin_s``); a flagged cycle that starts or ends that close is said to be at the
        recording's start or end, any other flagged cycle near a gap.

    Returns
    -------
    valid : ndarray of bool, shape (n_cycles,)
    reasons : list of str
        ``""`` for a valid cycle, else the reasons joined by ``"; "``.
    """
    options = options or ValidityOptions()
    n = len(cycles)
    stride = cycles["stride_time_s"].to_numpy(np.float64)
    median = float(np.median(stride)) if n else np.nan
    tol = options.stride_time_tolerance
    reasons: list[str] = []
    problems = cycles["timing_problem"].to_numpy(str) if n else np.array([], dtype=str)
    near_gap = cycles["near_gap"].to_numpy(bool) if n else np.array([], dtype=bool)
    # events.csv written before the edge had its own flag: near_gap meant either
    split = "near_edge" in cycles
    near_edge = cycles["near_edge"].to_numpy(bool) if n and split else np.zeros(n, bool)
    for k in range(n):
        why = []
        problem = problems[k]
        if problem:
            why.append(problem)
        if stride[k] > (1 + tol) * median:
            why.append(f"too long ({stride[k]:.2f} s vs median {median:.2f} s)")
        elif stride[k] < (1 - tol) * median:
            why.append(f"too short ({stride[k]:.2f} s vs median {median:.2f} s)")
        if missing_fraction[k] > options.max_missing_fraction:
            why.append(f"missing data ({100 * missing_fraction[k]:.0f} % of frames)")
        if near_edge[k]:
            why.append("event at the recording's start or end")
        if near_gap[k]:
            why.append("event near a gap in the keypoints" if split
                       else _near_gap_reason(cycles.iloc[k], recording_s, edge_margin_s))
        if mean_conf[k] < options.min_mean_conf:
            why.append(f"low confidence ({mean_conf[k]:.2f})")
        if heading_change_deg[k] > options.max_heading_change_deg:
            why.append(f"turning ({heading_change_deg[k]:.0f}° over the cycle)")
        reasons.append("; ".join(why))
    valid = np.array([r == "" for r in reasons], dtype=bool)
    return valid, reasons


def _near_gap_reason(
    cycle: pd.Series, recording_s: tuple[float, float] | None, margin_s: float, /
) -> str:
    """Why a cycle's events are uncertain: the recording's start or end, else a gap.

    Every event of a cycle lies between its heel strikes, so an event that close to the
    recording's edge makes the cycle start or end that close.
    """
    if recording_s is None:
        return "event near a gap or the recording's edge"
    first, last = recording_s
    if cycle["start_s"] - first < margin_s or last - cycle["end_s"] < margin_s:
        return "event at the recording's start or end"
    return "event near a gap in the keypoints"


def unmeasured_reason(
    *,
    missing_fraction: float,
    mean_conf: float,
    gap_fraction: float,
    options: ValidityOptions | None = None,
    unseen_fraction: float = 0.0,
) -> str:
    """Why one cycle does not measure one angle; ``""`` when it does.

    A cycle keeps every measure its data allow: an angle whose keypoints are unobserved leaves
    the cycle's timing, steps and other angles as they are (``cycles.csv``'s ``unmeasured``).

    Parameters
    ----------
    missing_fraction : float
        Fraction of the cycle's frames with one of the angle's keypoints missing in the input.
    mean_conf : float
        Mean confidence of those keypoints over the cycle (NaN: not known, not judged).
    gap_fraction : float
        Fraction of the cycle's angle curve still missing after short gaps are filled.
    options : ValidityOptions, optional
        ``max_missing_fraction`` and ``min_mean_conf`` (the thresholds a cycle's timing meets).
    unseen_fraction : float
        Fraction of the cycle's frames where one of the keypoints is an unseen estimate
        (:data:`gaitlab.skeleton.UNSEEN_CONF`: beyond its image's edge), counted in
        ``missing_fraction`` too; said beside it.
    """
    options = options or ValidityOptions()
    why = []
    if missing_fraction > options.max_missing_fraction:
        beyond = (f", {100 * unseen_fraction:.0f} % beyond the image's edge"
                  if unseen_fraction >= 0.005 else "")
        why.append(f"missing data ({100 * missing_fraction:.0f} % of frames{beyond})")
    elif gap_fraction > MAX_CURVE_GAP_FRACTION:
        why.append(f"gaps over {100 * gap_fraction:.0f} % of the cycle")
    if mean_conf < options.min_mean_conf:
        why.append(f"low confidence ({mean_conf:.2f})")
    return ", ".join(why)
