"""A lab file's own gait events: which are usable, which source to use, how the detector agrees.

A C3D often carries the lab's events (force plates, or marked by hand in Vicon Nexus, Mokka or
QTM): ``Left Foot Strike``, ``Right Foot Off`` … (read by :func:`gaitlab.mocap.c3d.read_c3d`, which
already drops events outside the trial's time span). Clinics form their cycles from them, so the
metrics do too by default (``events="auto"``); the detector still runs and its agreement with
the labels is recorded (``summary["events_check"]``), so a report says which events it rests on
and how far the detector would have moved them.

Modes
    ``"file"``: the file's labelled heel strikes and toe offs (refused when they form no
    complete cycle); ``"detect"``: the detector (:mod:`gaitlab.gait.events`); ``"auto"``: the
    file's when they give a complete cycle on both sides, else the detector's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np
import pandas as pd

from gaitlab import skeleton
from gaitlab.errors import InputError
from gaitlab.gait.cycles import cycle_timing

__all__ = [
    "EVENTS_MATCH_WINDOW_S",
    "EVENTS_MODES",
    "EventChoice",
    "choose_events",
    "events_check",
    "labelled_events_in_use",
    "match_events",
    "matched_events",
    "usable_labelled_events",
]

EVENTS_MODES: Final[tuple[str, ...]] = ("auto", "file", "detect")
"""Where a motion file's gait events come from (``--events``)."""

EVENTS_MATCH_WINDOW_S: Final[float] = 0.15
"""A detected event within this of a labelled one of the same side and kind matches it, s (as
:func:`gaitlab.gait.validation.compare_events`)."""

DUPLICATE_EVENT_S: Final[float] = 0.1
"""Two labels of the same side and kind closer than this are one event written twice, s: no foot
strikes the floor twice within 100 ms of walking (a stride is ~1 s, a step ~0.5 s)."""

_KIND_WORDS = {"heel_strike": "heel strikes", "toe_off": "toe offs"}


@dataclass
class EventChoice:
    """The events a trial's cycles are formed from, and why.

    Attributes
    ----------
    source : str
        ``"file"`` (the file's labelled events) or ``"detected"``.
    events : DataFrame or None
        ``time_s, side, kind`` of the usable labelled events when ``source == "file"``, else
        ``None``.
    notes : list of str
        Lines for the warnings: labels dropped as unusable, why ``auto`` chose the detector.
    """

    source: str
    events: pd.DataFrame | None
    notes: list[str] = field(default_factory=list)


def _counts(events: pd.DataFrame, /) -> str:
    """``"2 left heel strikes, 1 left toe off …"`` of an events table."""
    parts = []
    for side in skeleton.SIDES:
        for kind in skeleton.EVENT_KINDS:
            n = int(((events["side"] == side) & (events["kind"] == kind)).sum())
            parts.append(f"{n} {side} {_KIND_WORDS[kind] if n != 1 else _KIND_WORDS[kind][:-1]}")
    return ", ".join(parts)


def usable_labelled_events(
    labelled: pd.DataFrame, /, *, time_s: np.ndarray
) -> tuple[pd.DataFrame, list[str]]:
    """The labelled events a cycle may be formed from, and one line per event left out.

    Left out: events outside the frames the keypoints cover (the reader already dropped those
    outside the trial's span; this also holds for a cropped or re-sampled motion) and a second
    label of the same side and kind within :data:`DUPLICATE_EVENT_S` of the first (a
    placeholder or an event marked twice), which would otherwise make a cycle of a few frames.

    Parameters
    ----------
    labelled : DataFrame
        ``time_s, side, kind``.
    time_s : ndarray, shape (n_frames,)
        The motion's frame times, s, on the events' time base.
    """
    ev = labelled.sort_values("time_s", kind="stable").reset_index(drop=True)
    notes: list[str] = []
    keep = np.ones(len(ev), dtype=bool)
    t = ev["time_s"].to_numpy(np.float64)
    half_frame = 0.5 * float(np.median(np.diff(time_s))) if len(time_s) > 1 else 0.0
    for i in np.flatnonzero(~((t >= time_s[0] - half_frame) & (t <= time_s[-1] + half_frame))):
        keep[i] = False
        notes.append(
            f"labelled {ev.side[i]} {ev.kind[i].replace('_', ' ')} at {t[i]:.3f} s left out: "
            f"outside the frames {time_s[0]:.3f}–{time_s[-1]:.3f} s"
        )
    for side in skeleton.SIDES:
        for kind in skeleton.EVENT_KINDS:
            same = (ev["side"] == side).to_numpy() & (ev["kind"] == kind).to_numpy()
            idx = np.flatnonzero(keep & same)
            last = -np.inf
            for i in idx:
                if t[i] - last < DUPLICATE_EVENT_S:
                    keep[i] = False
                    notes.append(
                        f"labelled {side} {kind.replace('_', ' ')} at {t[i]:.3f} s left out: "
                        f"{1e3 * (t[i] - last):.0f} ms after another (a duplicate or placeholder)"
                    )
                    continue
                last = t[i]
    return ev.loc[keep, list(skeleton.EVENT_COLUMNS)].reset_index(drop=True), notes


def _complete_cycles(events: pd.DataFrame, /) -> dict[str, int]:
    """Per side, the cycles the events form with every event a cycle needs, in order."""
    timing = cycle_timing(events)
    ok = timing[timing["timing_problem"] == ""]
    return {s: int((ok["side"] == s).sum()) for s in skeleton.SIDES}


def choose_events(
    mode: str, labelled: pd.DataFrame, /, *, time_s: np.ndarray, source: str
) -> EventChoice:
    """Decide where a trial's events come from (see the module docstring for the modes).

    Parameters
    ----------
    mode : str
        ``"auto"``, ``"file"`` or ``"detect"``.
    labelled : DataFrame
        The file's labelled events, ``time_s, side, kind`` (empty for TRC / BVH).
    time_s : ndarray
        The motion's frame times, s.
    source : str
        The file, for messages.

    Raises
    ------
    InputError
        An unknown mode, or ``"file"`` with no labelled events or too few to form a cycle (the
        one-line message names the file and what it holds).
    """
    if mode not in EVENTS_MODES:
        raise InputError(f"events must be one of {', '.join(EVENTS_MODES)}, got {mode!r}")
    if mode == "detect":
        return EventChoice("detected", None)
    if len(labelled) == 0:
        if mode == "file":
            raise InputError(
                f"{source}: --events file needs the file's labelled heel strikes and toe offs; "
                "it has none (use --events detect)"
            )
        return EventChoice("detected", None, ["events detected: the file has no labelled events"])
    usable, notes = usable_labelled_events(labelled, time_s=time_s)
    cycles = _complete_cycles(usable)
    if mode == "file" and not any(cycles.values()):
        raise InputError(
            f"{source}: --events file needs labelled events forming a gait cycle (two heel "
            "strikes of one foot with its toe off and the other foot's strike and toe off "
            f"between); the file has {len(usable)} usable ({_counts(usable)}), "
            f"{len(labelled) - len(usable)} left out (use --events detect)"
        )
    if mode == "auto" and not all(cycles.values()):
        short = [s for s in skeleton.SIDES if not cycles[s]]
        return EventChoice(
            "detected",
            None,
            [
                *notes,
                f"events detected: the file's {len(usable)} usable labelled events form no "
                f"complete {' or '.join(short)} cycle ({_counts(usable)})",
            ],
        )
    short = [s for s in skeleton.SIDES if not cycles[s]]
    if short:
        notes.append(
            f"the file's labelled events form no complete {' or '.join(short)} cycle: "
            f"{' and '.join(short)} side not measured"
        )
    return EventChoice("file", usable, notes)


def labelled_events_in_use(
    labelled: pd.DataFrame,
    /,
    *,
    time_s: np.ndarray,
    long_gaps: np.ndarray,
    keypoint_index: list[int],
) -> pd.DataFrame:
    """Labelled events as the cycles use them: ``time_s, side, kind, near_gap, near_edge``.

    ``near_gap`` marks an event whose nearest frame lies in a long gap of ``keypoint_index``
    (the pelvis, the toes and the feet's rear points, :func:`gaitlab.gait.events.event_keypoints`:
    its step values cannot be measured there). Unlike detected events, labelled events
    at the recording's edges are not flagged: the lab placed them on the force plate or by eye,
    so their time does not depend on the signal around them.
    """
    ev = labelled.sort_values("time_s", kind="stable").reset_index(drop=True)
    ev = ev[list(skeleton.EVENT_COLUMNS)].copy()
    ev["time_s"] = ev["time_s"].astype(np.float64)
    t = ev["time_s"].to_numpy()
    after = np.clip(np.searchsorted(time_s, t), 0, len(time_s) - 1)
    before = np.clip(after - 1, 0, len(time_s) - 1)
    closer = np.where(np.abs(time_s[before] - t) < np.abs(time_s[after] - t), before, after)
    gap_any = np.any(np.asarray(long_gaps, dtype=bool)[:, keypoint_index], axis=1).astype(bool)
    ev["near_gap"] = gap_any[closer] if len(ev) else pd.Series(dtype=bool)
    ev["near_edge"] = False  # the lab placed it: the recording's edge does not make it uncertain
    return ev


def match_events(
    labelled_s: np.ndarray, detected_s: np.ndarray, /, *, window_s: float
) -> np.ndarray:
    """Detected − labelled time of each labelled event that a detected one matches, s.

    The labelled events, in time order, each take the nearest detected event not taken yet,
    when it lies within ``window_s``: the one matching of gaitlab's event checks
    (:func:`events_check`, :func:`gaitlab.gait.validation.compare_events`). Returns the
    errors of the matched ones in the labelled events' order (missed = labelled − matched,
    extra = detected − matched).
    """
    det = np.asarray(detected_s, dtype=np.float64)
    used = np.zeros(len(det), dtype=bool)
    errors: list[float] = []
    for t in np.sort(np.asarray(labelled_s, dtype=np.float64)):
        if used.all():
            break
        gap = np.where(used, np.inf, np.abs(det - t))
        j = int(np.argmin(gap))
        if gap[j] <= window_s:
            used[j] = True
            errors.append(float(det[j] - t))
    return np.asarray(errors, dtype=np.float64)


def matched_events(
    detected: pd.DataFrame, labelled: pd.DataFrame, /, *, match_window_s: float,
    span_margin_s: float,
) -> dict[tuple[str, str], tuple[int, int, np.ndarray]]:
    """Per side and kind: labelled events, detected events counted, their matched errors (s).

    Each labelled event is matched to the nearest free detected event of its side and kind
    within ``match_window_s`` (:func:`match_events`). Only detected events inside the labelled
    span (first − ``span_margin_s``, last + ``span_margin_s``) count, so a detector is not
    blamed for events the lab did not label at a trial's ends.
    """
    lo = float(labelled["time_s"].min()) - span_margin_s if len(labelled) else np.inf
    hi = float(labelled["time_s"].max()) + span_margin_s if len(labelled) else -np.inf
    out: dict[tuple[str, str], tuple[int, int, np.ndarray]] = {}
    for side in skeleton.SIDES:
        for kind in skeleton.EVENT_KINDS:
            lab = labelled.loc[
                (labelled["side"] == side) & (labelled["kind"] == kind), "time_s"
            ].to_numpy(np.float64)
            det = detected.loc[
                (detected["side"] == side) & (detected["kind"] == kind), "time_s"
            ].to_numpy(np.float64)
            det = det[(det >= lo) & (det <= hi)]
            errors = match_events(lab, det, window_s=match_window_s)
            out[(side, kind)] = (len(lab), len(det), errors)
    return out


def events_check(
    detected: pd.DataFrame,
    labelled: pd.DataFrame,
    /,
    *,
    match_window_s: float = EVENTS_MATCH_WINDOW_S,
) -> dict[str, Any]:
    """The detector's agreement with the labelled events, per side and kind.

    Each labelled event is matched to the nearest free detected event of its side and kind
    within ``match_window_s``. Only detected events inside the labelled span (± the window)
    count, so events the lab did not label at a trial's ends are not extras.

    Returns
    -------
    dict
        ``match_window_ms`` and, per side → kind, ``n_labelled, n_detected, n_matched``,
        ``median_abs_ms`` and ``max_abs_ms`` (of the matched; ``None`` without a match) and
        ``bias_ms`` (median detected − labelled).
    """
    out: dict[str, Any] = {"match_window_ms": 1e3 * match_window_s}
    found = matched_events(detected, labelled, match_window_s=match_window_s,
                           span_margin_s=match_window_s)
    for side in skeleton.SIDES:
        out[side] = {}
        for kind in skeleton.EVENT_KINDS:
            n_lab, n_det, errors = found[(side, kind)]
            e = 1e3 * errors
            out[side][kind] = {
                "n_labelled": n_lab,
                "n_detected": n_det,
                "n_matched": len(errors),
                "median_abs_ms": float(np.median(np.abs(e))) if len(e) else None,
                "max_abs_ms": float(np.max(np.abs(e))) if len(e) else None,
                "bias_ms": float(np.median(e)) if len(e) else None,
            }
    return out


def events_check_line(check: dict[str, Any], /, *, method: str) -> str:
    """One line of :func:`events_check` for the warnings and the console."""
    parts = []
    for side in skeleton.SIDES:
        for kind in skeleton.EVENT_KINDS:
            c = check[side][kind]
            median = c["median_abs_ms"]
            parts.append(
                f"{side} {_KIND_WORDS[kind]} {c['n_matched']}/{c['n_labelled']}"
                + (f" (median {median:.0f} ms)" if median is not None else "")
            )
    return (
        f"events: the file's labelled heel strikes and toe offs; the detector ({method}) "
        f"matches within ±{check['match_window_ms']:.0f} ms: " + ", ".join(parts)
    )
