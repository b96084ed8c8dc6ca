"""Heel strike and toe off from keypoint kinematics.

Two detectors, both working in the walker frame, on a treadmill and overground, because they
only use positions relative to the pelvis along the local heading, or velocities relative to
the stance foot:

``zeni`` (default)
    Zeni, Richards & Higginson 2008, "Two simple methods for determining gait events during
    treadmill and overground walking using kinematic data", Gait Posture 27:710–714, the
    coordinate method: heel strike at a maximum of the heel's distance ahead of the pelvis
    along the progression, toe off at a minimum of the toe's. In the walker frame the user
    stays behind the walker and the stance foot slides backwards, which is the treadmill case
    the method was made for.
``velocity``
    After Ghoussayni, Stevens, Durham & Ewins 2004, "Assessment and validation of a simple
    automated method for the detection of gait events and intervals", Gait Posture
    20:266–272: heel strike when the heel's sagittal-plane speed falls below a threshold, toe
    off when the toe's rises above it. Speeds are taken relative to the stance foot (in the
    walker frame and on a treadmill the ground moves backwards), the threshold is a fraction
    of the foot's peak swing speed (Ghoussayni's fixed 50 mm/s assumes a normal walking
    speed).

Refinements, each checked on the real C3D files and the simulator's truth
(``examples/metrics_c3d_validation.py``, ``tests/gait/test_gait_truth.py``; measured accuracy:
docs/metrics-validation.md):

* sub-frame timing: a parabola through the three samples around each Zeni extremum (a linear
  crossing for the velocity thresholds);
* heel-strike bias correction (``EventOptions.hs_refine``, default ``"median_offset"``): the
  Zeni heel maximum precedes contact (the heel is still descending); a second method finds
  each heel's landing (its descent slowed to ``hs_refine_fraction`` of its fastest) and every
  heel strike of a side is shifted by that side's median landing − Zeni offset, which removes
  most of the bias and keeps Zeni's low stride-to-stride jitter;
* ``zeni+velocity``: the Zeni events moved to the velocity detector's crossing found within
  ±``refine_window_s`` (no better than the default on the real files);
* extrema on the first or last sample of a recording count when the signal leaves them and
  they are as extreme as the interior ones (a labelled event two frames into a trial).

Toe off stays Zeni's toe minimum: on the real files it comes before the force-plate label, on
the simulator after the toe keypoint leaves the floor (the real toe marker sits on the forefoot
and rises before the toe tip lets go; the simulator's toe keypoint is the last contact), so no
single correction serves both.

Clean-up: extrema closer than the minimum step time are merged (the stronger kept), heel
strikes must alternate left/right (a same-side pair closer than 0.6 × the median same-side
interval loses its weaker member), one toe off per foot between two of its heel strikes.
Events within ``gap_margin_s`` of a long gap of the pelvis or a foot are flagged ``near_gap``,
those within it of the recording's start or end ``near_edge``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
import pandas as pd
from scipy.signal import find_peaks

from gaitlab import skeleton
from gaitlab.errors import InputError
from gaitlab.gait.feet import rear_foot, rear_foot_index
from gaitlab.gait.frames import LocalFrame
from gaitlab.gait.signals import lowpass_nan, parabolic_offset

__all__ = [
    "EVENT_METHODS",
    "HS_CORRECTIONS",
    "ZENI_HEEL_STRIKE_LEAD_S",
    "EventOptions",
    "detect_events",
    "event_options_for",
    "zeni_signals",
]

EVENT_METHODS: Final[tuple[str, ...]] = ("zeni", "velocity", "zeni+velocity")
HS_REFINEMENTS: Final[tuple[str, ...]] = ("median_offset", "heel_landing", "none")

ZENI_HEEL_STRIKE_LEAD_S: Final[float] = 0.037
"""How long Zeni's heel maximum typically comes before contact, s (docs/metrics-validation.md:
37 ms on the simulator's truth, 37–62 ms on the real C3D trials)."""

HS_CORRECTIONS: Final[tuple[str, ...]] = ("zeni_lead", "heel_landing")
"""How :func:`event_options_for` corrects Zeni's early heel strikes: by the constant
:data:`ZENI_HEEL_STRIKE_LEAD_S`, or by each session's own heel landing (``median_offset``)."""

KP = skeleton.KEYPOINT_INDEX


@dataclass(frozen=True)
class EventOptions:
    """Options of the event detectors.

    Attributes
    ----------
    method : str
        One of :data:`EVENT_METHODS`.
    lowpass_hz : float
        Cut-off of the zero-phase Butterworth (2nd order) applied to the event signals;
        0 disables it.
    min_step_time_s : float
        Shortest plausible step (time between contralateral heel strikes); closer extrema are
        merged.
    velocity_threshold : float
        Speed threshold of the velocity method as a fraction of the foot's peak speed.
    refine_window_s : float
        Search half-window of the ``zeni+velocity`` refinement.
    gap_margin_s : float
        Events this close to a long gap are flagged ``near_gap``, this close to the
        recording's start or end ``near_edge``.
    hs_bias_s, to_bias_s : float
        Constant corrections subtracted from detected heel-strike / toe-off times (0 unless
        the caller has a calibration for its own data).
    hs_refine : str
        The Zeni heel maximum comes before contact (the heel is still descending; by how
        much: docs/metrics-validation.md). A second method
        finds each heel's *landing*: the instant the heel's descent has slowed to
        ``hs_refine_fraction`` of its fastest descent within ``hs_refine_window_s`` after the
        detected heel strike (the heel height levels off), sub-frame by linear interpolation
        of forward differences. ``"heel_landing"`` moves every heel strike to its landing;
        ``"median_offset"`` (default) shifts every heel strike by the median landing −
        detector offset of its side over the session — a bias correction measured on the
        session itself, which keeps the detector's low stride-to-stride jitter (at 30 fps the
        per-event landing scatters enough to break a 1 % cadence); ``"none"``
        keeps the detector's times.
    hs_refine_window_s : float
        Search window of the heel-strike refinement.
    hs_refine_lowpass_hz : float
        Low-pass of the heel height before the refinement (0: none; use one for noisy,
        unfiltered trajectories).
    hs_refine_fraction : float
        Fraction of the fastest descent at which the heel counts as landed. 0.4 was chosen
        from a sweep of 0.2–0.6 on the three real C3D files and five simulated walks at 30 fps
        (the sweep's figures: docs/metrics-validation.md; ``examples/metrics_c3d_validation.py``
        prints the real files' figures).
    """

    method: str = "zeni"
    lowpass_hz: float = 6.0
    min_step_time_s: float = 0.2
    velocity_threshold: float = 0.2
    refine_window_s: float = 0.1
    gap_margin_s: float = 0.1
    hs_bias_s: float = 0.0
    to_bias_s: float = 0.0
    hs_refine: str = "median_offset"
    hs_refine_window_s: float = 0.2
    hs_refine_lowpass_hz: float = 0.0
    hs_refine_fraction: float = 0.4

    def __post_init__(self) -> None:
        if self.method not in EVENT_METHODS:
            raise InputError(
                f"event method must be one of {', '.join(EVENT_METHODS)}, got {self.method!r}"
            )
        if not self.min_step_time_s > 0:
            raise InputError(f"min_step_time_s must be > 0, got {self.min_step_time_s}")
        if self.hs_refine not in HS_REFINEMENTS:
            raise InputError(
                f"hs_refine must be one of {', '.join(HS_REFINEMENTS)}, got {self.hs_refine!r}"
            )
        if not 0 < self.velocity_threshold < 1:
            raise InputError(f"velocity_threshold must be in (0, 1), got {self.velocity_threshold}")


def event_options_for(method: str, /, *, hs_correction: str) -> EventOptions:
    """Event options with the heel-strike correction named.

    ``"heel_landing"`` is the engine's default (:attr:`EventOptions.hs_refine`
    ``"median_offset"``): the offset to each heel's landing, measured on the session. It needs
    a heel height as clean as a marker's; on pose-estimated heels the landing is found late (the
    height still falls, in noise, after contact), so ``analyze`` uses ``"zeni_lead"``: Zeni's
    times moved later by :data:`ZENI_HEEL_STRIKE_LEAD_S`. For the velocity methods
    (``"velocity"``, ``"zeni+velocity"``) ``"zeni_lead"`` changes nothing: they keep the
    engine's default, the landing refinement, which :func:`detect_events` applies whatever the
    method.

    Parameters
    ----------
    method : str
        One of :data:`EVENT_METHODS`.
    hs_correction : str
        One of :data:`HS_CORRECTIONS`.
    """
    if hs_correction not in HS_CORRECTIONS:
        raise InputError(
            f"hs_correction must be one of {', '.join(HS_CORRECTIONS)}, got {hs_correction!r}"
        )
    if hs_correction == "zeni_lead" and method == "zeni":
        return EventOptions(method=method, hs_refine="none", hs_bias_s=-ZENI_HEEL_STRIKE_LEAD_S)
    return EventOptions(method=method)


def _project(v: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Row-wise dot product of (n, 3) vectors with (n, 3) or (3,) axes."""
    return np.einsum("ij,ij->i", v, np.broadcast_to(axis, v.shape))


def zeni_signals(kp: np.ndarray, frame: LocalFrame, /) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Heel and toe positions ahead of the pelvis along the local heading, per side, m.

    The heel is the foot's rear point (:func:`gaitlab.gait.feet.rear_foot`: the calcaneus where
    the data have it, else the ankle).

    Returns
    -------
    dict
        ``side → (heel_ahead_m, toe_ahead_m)``, each shape (n_frames,).
    """
    pelvis = kp[:, KP["pelvis"]]
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for side in skeleton.SIDES:
        p = skeleton.SIDE_PREFIX[side]
        heel = _project(rear_foot(kp, side) - pelvis, frame.forward)
        toe = _project(kp[:, KP[p + "toe"]] - pelvis, frame.forward)
        out[side] = (heel, toe)
    return out


def event_keypoints(keypoints_m: np.ndarray, /) -> list[int]:
    """The keypoints events and a cycle's step values rest on, by index.

    The pelvis, both toes and each foot's rear point (:func:`gaitlab.gait.feet.rear_foot`); an
    event beside a long gap of any of them is flagged ``near_gap``.
    """
    cols = [KP["pelvis"], KP["l_toe"], KP["r_toe"]]
    return cols + [rear_foot_index(keypoints_m, s) for s in skeleton.SIDES]


def _extrema(
    signal: np.ndarray, *, maxima: bool, min_distance: int, rel_prominence: float = 0.3
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sub-frame positions, integer indices and prominences of a signal's extrema.

    A peak whose base on one side is cut by the start or end of the data (or a gap) is judged
    by its prominence on the other side only. An extremum lying on the first or last sample
    (the signal moves away from it and it is at least as extreme as the median interior peak)
    counts too, at that sample: a labelled event two frames into a trial is still an event.
    """
    y = signal if maxima else -signal
    finite = np.isfinite(y)
    n = len(y)
    if finite.sum() < 5:
        return np.empty(0), np.empty(0, dtype=np.intp), np.empty(0)
    spread = np.nanpercentile(y, 95) - np.nanpercentile(y, 5)
    lowest = np.nanmin(y)
    y_filled = np.where(finite, y, lowest - spread)
    idx, props = find_peaks(y_filled, distance=max(1, min_distance), prominence=0.05 * spread)
    left_b, right_b = props["left_bases"], props["right_bases"]
    cut_left = (left_b == 0) | ~finite[np.maximum(left_b - 1, 0)] | ~finite[left_b]
    cut_right = (right_b == n - 1) | ~finite[np.minimum(right_b + 1, n - 1)] | ~finite[right_b]
    one_sided = np.where(
        cut_left & ~cut_right,
        y_filled[idx] - y_filled[right_b],
        np.where(cut_right & ~cut_left, y_filled[idx] - y_filled[left_b], props["prominences"]),
    )
    prom = np.maximum(props["prominences"], one_sided)
    keep = (prom >= rel_prominence * spread) & (idx > 0) & (idx < n - 1)
    idx, prom = idx[keep], prom[keep]
    ok = finite[idx - 1] & finite[idx + 1]
    idx, prom = idx[ok], prom[ok]
    pos = idx + parabolic_offset(y[idx - 1], y[idx], y[idx + 1])
    if len(idx):
        level = float(np.median(y[idx]))
        edges_pos: list[float] = []
        edges_prom: list[float] = []
        for e, step in ((0, 1), (n - 1, -1)):
            nxt = e + step
            window = (
                y[e : e + step * max(2, min_distance) : step]
                if step > 0
                else y[max(0, e - max(2, min_distance)) : e + 1][::-1]
            )
            if (
                finite[e]
                and finite[nxt]
                and y[e] > y[nxt]
                and y[e] >= level - 0.1 * spread
                and np.all(np.abs(idx - e) > min_distance // 2)
                and y[e] - np.nanmin(window) >= rel_prominence * spread
            ):
                edges_pos.append(float(e))
                edges_prom.append(float(y[e] - np.nanmin(window)))
        if edges_pos:
            pos = np.concatenate([pos, edges_pos])
            idx = np.concatenate([idx, np.asarray(edges_pos, dtype=np.intp)])
            prom = np.concatenate([prom, edges_prom])
    return pos, idx, prom


def _sagittal_speed(
    point: np.ndarray, frame: LocalFrame, rate_hz: float, lowpass_hz: float
) -> np.ndarray:
    """Speed of a point in the local sagittal plane relative to the ground, m/s.

    In a stationary-pelvis frame (walker, treadmill) the ground moves backwards at the speed of
    the stance foot: the median forward velocity of the point while it is near its lowest is
    taken as the ground's velocity and removed.
    """
    fwd = _project(point, frame.forward)
    up = point @ frame.vertical
    fwd = lowpass_nan(fwd, cutoff_hz=lowpass_hz, rate_hz=rate_hz) if lowpass_hz else fwd
    up = lowpass_nan(up, cutoff_hz=lowpass_hz, rate_hz=rate_hz) if lowpass_hz else up
    v_fwd = np.gradient(fwd) * rate_hz
    v_up = np.gradient(up) * rate_hz
    if not frame.travelling and np.isfinite(up).any():
        low = up < np.nanpercentile(up, 30)
        ground = np.nanmedian(v_fwd[low]) if low.any() else 0.0
        v_fwd = v_fwd - ground
    return np.hypot(v_fwd, v_up)


def _crossings(speed: np.ndarray, threshold: float, *, falling: bool) -> np.ndarray:
    """Sub-frame positions where ``speed`` crosses ``threshold`` downwards (or upwards)."""
    s = speed - threshold
    a, b = s[:-1], s[1:]
    hit = (a > 0) & (b <= 0) if falling else (a < 0) & (b >= 0)
    hit &= np.isfinite(a) & np.isfinite(b)
    i = np.flatnonzero(hit)
    return i + a[i] / (a[i] - b[i])


def _velocity_events(
    kp: np.ndarray, frame: LocalFrame, rate_hz: float, options: EventOptions
) -> dict[tuple[str, str], np.ndarray]:
    out: dict[tuple[str, str], np.ndarray] = {}
    min_dist = options.min_step_time_s * rate_hz * 2
    for side in skeleton.SIDES:
        p = skeleton.SIDE_PREFIX[side]
        for kind, part, falling in (("heel_strike", "heel", True), ("toe_off", "toe", False)):
            speed = _sagittal_speed(kp[:, KP[p + part]], frame, rate_hz, options.lowpass_hz)
            if not np.isfinite(speed).any():
                out[(side, kind)] = np.empty(0)
                continue
            peak = np.nanpercentile(speed, 95)
            pos = _crossings(speed, options.velocity_threshold * peak, falling=falling)
            # Keep one crossing per stride: the first of each cluster.
            kept: list[float] = []
            for x in pos:
                if not kept or x - kept[-1] > min_dist:
                    kept.append(float(x))
            out[(side, kind)] = np.asarray(kept)
    return out


def _merge_close(
    pos: np.ndarray, prom: np.ndarray, min_dist: float
) -> tuple[np.ndarray, np.ndarray]:
    order = np.argsort(pos)
    pos, prom = pos[order], prom[order]
    keep_pos: list[float] = []
    keep_prom: list[float] = []
    for x, pr in zip(pos, prom, strict=True):
        if keep_pos and x - keep_pos[-1] < min_dist:
            if pr > keep_prom[-1]:
                keep_pos[-1], keep_prom[-1] = float(x), float(pr)
            continue
        keep_pos.append(float(x))
        keep_prom.append(float(pr))
    return np.asarray(keep_pos), np.asarray(keep_prom)


def _enforce_alternation(
    hs: dict[str, tuple[np.ndarray, np.ndarray]], min_step: float
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Drop spurious heel strikes: too close to the other foot's, or a same-side double."""
    rows = [
        (x, pr, side) for side, (pos, prom) in hs.items() for x, pr in zip(pos, prom, strict=True)
    ]
    rows.sort()
    changed = True
    while changed and len(rows) > 1:
        changed = False
        intervals = []
        for side in skeleton.SIDES:
            xs = [r[0] for r in rows if r[2] == side]
            intervals += list(np.diff(xs))
        median_stride = float(np.median(intervals)) if intervals else np.inf
        for k in range(len(rows) - 1):
            (x0, p0, s0), (x1, p1, s1) = rows[k], rows[k + 1]
            too_close = x1 - x0 < min_step
            double = s0 == s1 and x1 - x0 < 0.6 * median_stride
            if too_close or double:
                del rows[k if p0 < p1 else k + 1]
                changed = True
                break
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for side in skeleton.SIDES:
        sel = [(r[0], r[1]) for r in rows if r[2] == side]
        out[side] = (np.asarray([s[0] for s in sel]), np.asarray([s[1] for s in sel]))
    return out


def _one_toe_off_per_stride(
    to_pos: np.ndarray, to_prom: np.ndarray, hs_pos: np.ndarray
) -> np.ndarray:
    """Keep the strongest toe off between consecutive heel strikes of the same foot."""
    if len(to_pos) == 0:
        return to_pos
    bins = np.searchsorted(hs_pos, to_pos)
    keep = []
    for b in np.unique(bins):
        sel = np.flatnonzero(bins == b)
        keep.append(sel[np.argmax(to_prom[sel])])
    return np.sort(to_pos[np.asarray(keep, dtype=np.intp)])


def _refine_heel_minimum(
    hpos: np.ndarray, heel: np.ndarray, frame: LocalFrame, rate_hz: float, options: EventOptions
) -> np.ndarray:
    """The heel's landing after each detected heel strike (NaN where none is found)."""
    if len(hpos) == 0:
        return hpos
    z = heel @ frame.vertical
    if options.hs_refine_lowpass_hz:
        z = lowpass_nan(z, cutoff_hz=options.hs_refine_lowpass_hz, rate_hz=rate_hz)
    # Forward differences (they belong half a frame after the sample they start at): a central
    # difference smears the landing over two frames, measurably later on 30 fps data.
    vz = np.append(np.diff(z), np.nan)
    shift = 0.5
    window = max(2, round(options.hs_refine_window_s * rate_hz))
    out = np.full(len(hpos), np.nan)
    for k, x in enumerate(hpos):
        i0 = int(np.floor(x))
        seg = vz[i0 : i0 + window + 1]
        if len(seg) < 2 or not np.isfinite(seg).all():
            continue
        level = options.hs_refine_fraction * min(0.0, float(np.min(seg)))
        s = seg - level
        up = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))
        if len(up):
            j = int(up[0])
            a, b = s[j], s[j + 1]
            out[k] = max(x, i0 + j + shift + a / (a - b))
    return out


def _snap_to(reference: np.ndarray, candidates: np.ndarray, window: float) -> np.ndarray:
    """Move each reference event to its nearest candidate within ``window`` (frames).

    One-to-one: a candidate already taken by a nearer reference is not used twice.
    """
    out = reference.copy()
    if len(candidates) == 0 or len(reference) == 0:
        return out
    dist = np.abs(reference[:, None] - candidates[None, :])
    taken: set[int] = set()
    for k in np.argsort(dist.min(axis=1)):
        order = np.argsort(dist[k])
        for j in order:
            if dist[k, j] > window:
                break
            if int(j) not in taken:
                taken.add(int(j))
                out[k] = candidates[j]
                break
    return out


def detect_events(
    time_s: np.ndarray,
    keypoints_m: np.ndarray,
    frame: LocalFrame,
    /,
    *,
    options: EventOptions | None = None,
    long_gaps: np.ndarray | None = None,
) -> pd.DataFrame:
    """Detect heel strikes and toe offs of both feet.

    Parameters
    ----------
    time_s : ndarray, shape (n_frames,)
        Evenly sampled frame times, s.
    keypoints_m : ndarray, shape (n_frames, 19, 3)
        Gap-filled keypoints (long gaps NaN), m.
    frame : LocalFrame
        From :func:`gaitlab.gait.frames.find_local_frame`.
    options : EventOptions, optional
    long_gaps : ndarray of bool, shape (n_frames, 17), optional
        Frames inside long gaps per keypoint, for the ``near_gap`` flag.

    Returns
    -------
    DataFrame
        ``time_s, side, kind, near_gap, near_edge``, sorted by time; times interpolated
        between frames.
    """
    options = options or EventOptions()
    n = len(time_s)
    if n < 5:
        return _empty_events()
    rate_hz = 1.0 / float(np.median(np.diff(time_s)))
    min_step = options.min_step_time_s * rate_hz
    signals = zeni_signals(keypoints_m, frame)
    hs: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    to: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    velocity = None
    if options.method != "zeni":
        velocity = _velocity_events(keypoints_m, frame, rate_hz, options)
    for side in skeleton.SIDES:
        heel, toe = signals[side]
        if options.lowpass_hz:
            heel = lowpass_nan(heel, cutoff_hz=options.lowpass_hz, rate_hz=rate_hz)
            toe = lowpass_nan(toe, cutoff_hz=options.lowpass_hz, rate_hz=rate_hz)
        hpos, _, hprom = _extrema(heel, maxima=True, min_distance=int(2 * min_step))
        tpos, _, tprom = _extrema(toe, maxima=False, min_distance=int(2 * min_step))
        hs[side] = _merge_close(hpos, hprom, 2 * min_step)
        to[side] = _merge_close(tpos, tprom, 2 * min_step)
    hs = _enforce_alternation(hs, min_step)
    rows: list[tuple[float, str, str]] = []
    hs_final: dict[str, np.ndarray] = {}
    landing: dict[str, np.ndarray] = {}
    for side in skeleton.SIDES:
        hpos = hs[side][0]
        tpos = _one_toe_off_per_stride(to[side][0], to[side][1], hpos)
        if velocity is not None:
            vh, vt = velocity[(side, "heel_strike")], velocity[(side, "toe_off")]
            if options.method == "velocity":
                # The velocity crossings, one per Zeni stride (Zeni finds the strides).
                window = 0.5 * np.median(np.diff(hpos)) if len(hpos) > 1 else 2 * min_step
                hpos = _snap_to(hpos, vh, window)
                tpos = _snap_to(tpos, vt, window)
            else:
                window = options.refine_window_s * rate_hz
                hpos = _snap_to(hpos, vh, window)
                tpos = _snap_to(tpos, vt, window)
        hs_final[side] = hpos
        if options.hs_refine != "none":
            heel_point = rear_foot(keypoints_m, side)
            landing[side] = _refine_heel_minimum(hpos, heel_point, frame, rate_hz, options)
        to_times = np.interp(tpos, np.arange(n), time_s) - options.to_bias_s
        rows.extend((float(t), side, "toe_off") for t in to_times)
    if options.hs_refine == "heel_landing":
        hs_final = {s: np.where(np.isfinite(landing[s]), landing[s], hs_final[s]) for s in landing}
    elif options.hs_refine == "median_offset":
        # Per side (an impaired side lands differently), pooled when a side has few landings.
        offsets = {s: landing[s] - hs_final[s] for s in skeleton.SIDES}
        offsets = {s: o[np.isfinite(o)] for s, o in offsets.items()}
        pooled = np.concatenate(list(offsets.values()))
        for s in skeleton.SIDES:
            use = offsets[s] if len(offsets[s]) >= 3 else pooled
            if len(use):
                shift = float(np.median(use))
                hs_final[s] = np.minimum(hs_final[s] + shift, n - 1)
    frames = np.arange(n)
    for side in skeleton.SIDES:
        hs_times = np.interp(hs_final[side], frames, time_s) - options.hs_bias_s
        rows.extend((float(t), side, "heel_strike") for t in hs_times)
    events = skeleton.events_table(rows)
    # Events at the edges of the recording are as uncertain as events beside a gap.
    margin = options.gap_margin_s
    events["near_gap"] = False
    events["near_edge"] = (events["time_s"] - time_s[0] < margin) | (
        time_s[-1] - events["time_s"] < margin
    )
    if long_gaps is not None and long_gaps.any() and len(events):
        gap_any = long_gaps[:, event_keypoints(keypoints_m)].any(axis=1)
        gap_t = time_s[gap_any]
        if len(gap_t):
            t_ev = events["time_s"].to_numpy()
            j = np.clip(np.searchsorted(gap_t, t_ev), 1, len(gap_t) - 1) if len(gap_t) > 1 else 0
            nearest = np.minimum(
                np.abs(gap_t[j] - t_ev), np.abs(gap_t[np.maximum(j - 1, 0)] - t_ev)
            )
            events.loc[nearest <= margin, "near_gap"] = True
    return events


def _empty_events() -> pd.DataFrame:
    events = skeleton.events_table()
    events["near_gap"] = pd.Series(dtype=bool)
    events["near_edge"] = pd.Series(dtype=bool)
    return events
