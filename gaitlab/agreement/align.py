"""Putting two systems' measurements of one walk on one clock and, for keypoints, in one frame.

The clock offset (``reference time = session time + offset_s``) is, in order of preference:

1. **given** (``--offset``, or the pairs file's ``offset_s``): used as it is;
2. **the clocks**, where both systems stamp on one clock and say where their time 0 is (a
   simulated session and its truth: ``run.json["time_origin_ns"]`` and
   ``scenario.json["start_stamp_ns"]``): exact;
   (for 1 and 2 the search below still runs, as a check: a given offset a whole stride off
   matches the events too, and only the search tells);
3. **found from the events**: every pairing of a session heel strike with a reference heel
   strike of the same side proposes an offset; at each, the session's events (heel strikes and
   toe offs, each side) take their nearest reference event of the same side and kind within
   :data:`EVENT_WINDOW_S`, the residuals are centred on their median, and the offset scores
   Σ exp(−½ (r / :data:`EVENT_SCORE_SD_S`)²): many events matched, tightly. The best wins,
   moved by its residuals' median. The side labels rule out a shift by one step; a shift by a
   whole stride matches nearly as many events in a regular walk and is told apart only by the
   stride-to-stride variation, so the runner-up is reported and a close one is a warning;
4. **refined by the keypoints** when both systems have 3D ankles: the inter-ankle distance
   |l_ankle − r_ankle| does not depend on either system's frame (not even on a frame that
   travels with the walker), so it is cross-correlated within ±:data:`REFINE_WINDOW_S` of the
   event offset at 1 ms steps.

The uncertainty of a found offset is the 95 % half-width of the mean of the independent
estimates it rests on: the matched events' residuals (events), or the offsets found in each
quarter of the overlap (keypoints). Where both systems know their clock's absolute origin (a
session's ``time_origin_ns``, a simulator truth's ``start_stamp_ns``) the offset those give is
reported beside it, as a check.

The frame: a rigid fit (rotation and translation, Kabsch 1976) of the reference's keypoints into
the session's walker frame over every frame and keypoint both have. A reference whose pelvis
travels (a lab's motion capture, while the walker's frame moves with the patient) is first made
to travel with its pelvis: each system's keypoints less its own pelvis averaged over one second
(:data:`TRAVEL_WINDOW_S`); the fit is then of posture, not of where the walker was.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Final

import numpy as np
import pandas as pd
from scipy import stats as sps

from gaitlab import skeleton
from gaitlab.errors import InputError

__all__ = [
    "EVENT_WINDOW_S",
    "ClockOffset",
    "RigidFit",
    "find_offset",
    "fit_frame",
    "resample_keypoints",
    "sides_look_swapped",
]

EVENT_WINDOW_S: Final[float] = 0.15
"""Two systems' events of the same side and kind this close, once aligned, are the same event
(as :data:`gaitlab.gait.lab_events.EVENTS_MATCH_WINDOW_S`)."""
EVENT_SCORE_SD_S: Final[float] = 0.03
"""The spread of a matched event's residual the offset search expects, s (a detector's
heel-strike error is 10–30 ms; a stride's variation in a patient's walk 30–60 ms)."""
REFINE_WINDOW_S: Final[float] = 0.1
"""How far the keypoints may move the events' offset, s (less than half a step)."""
AMBIGUOUS_SCORE_RATIO: Final[float] = 0.9
"""A runner-up offset scoring at least this share of the best makes the offset ambiguous."""
SWAPPED_SCORE_RATIO: Final[float] = 1.2
"""The reference's left and right look exchanged when its events score this many times better
so."""
TRAVEL_WINDOW_S: Final[float] = 1.0
"""The moving average of the pelvis a travelling reference is made relative to, s."""
TRAVELLING_M: Final[float] = 1.0
"""A reference whose pelvis spans more than this (horizontally, over the overlap) travels."""

_KIND_ORDER = ("heel_strike", "toe_off")


@dataclass(frozen=True)
class ClockOffset:
    """How the reference's clock lines up with the session's.

    Attributes
    ----------
    offset_s : float
        Reference time = session time + ``offset_s``.
    uncertainty_s : float
        95 % half-width (NaN for a given offset, or too few estimates).
    method : str
        ``given``, ``clocks``, ``events`` or ``events+keypoints``.
    n_events_matched : int
        Session events with a reference event within :data:`EVENT_WINDOW_S` at this offset.
    event_residual_ms : dict
        Per kind (``heel_strike``, ``toe_off``): median and largest |reference − session| of
        the matched events after alignment, and their mean (session late: negative), ms.
    runner_up_s, runner_up_score_ratio : float
        The second-best offset of the event search more than half a step away, and its score
        as a share of the best's (NaN when none).
    clock_offset_s : float or None
        The offset the two systems' clock origins give, where both know theirs.
    found_offset_s : float or None
        The search's offset where the offset used is given or the clocks' (the check of it).
    ambiguous : bool
        The search's offset was used and its runner-up scores at least
        :data:`AMBIGUOUS_SCORE_RATIO` of the best.
    disagrees : bool
        The search's offset is further from the given or the clocks' one than 20 ms and three
        times its uncertainty.
    sides_swapped : bool
        The reference's events fit much better with its left and right exchanged
        (:func:`sides_look_swapped`): its side labels are probably mirrored.
    warnings : list of str
        The two above, and an offset at which no event matches, in words.
    """

    offset_s: float
    uncertainty_s: float
    method: str
    n_events_matched: int
    event_residual_ms: dict[str, dict[str, float]]
    runner_up_s: float = math.nan
    runner_up_score_ratio: float = math.nan
    clock_offset_s: float | None = None
    found_offset_s: float | None = None
    ambiguous: bool = False
    disagrees: bool = False
    sides_swapped: bool = False
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """The fields by name."""
        return asdict(self)


def _by_side_kind(events: pd.DataFrame, /) -> dict[tuple[str, str], np.ndarray]:
    return {
        (side, kind): np.sort(
            events.loc[(events["side"] == side) & (events["kind"] == kind), "time_s"]
            .to_numpy(dtype=np.float64)
        )
        for side in skeleton.SIDES for kind in _KIND_ORDER
    }


def _residuals(
    session: dict[tuple[str, str], np.ndarray], reference: dict[tuple[str, str], np.ndarray],
    offset_s: float, /,
) -> dict[tuple[str, str], np.ndarray]:
    """Reference − (session + offset) of each session event with a reference event in reach."""
    from gaitlab.gait.lab_events import match_events

    return {
        key: match_events(session[key] + offset_s, reference[key], window_s=EVENT_WINDOW_S)
        for key in session
    }


_CHUNK = 256  # candidate offsets scored at once (memory: chunk × events floats)
CANDIDATE_STRIKES: Final[int] = 30
"""Session heel strikes per side that propose offsets (:func:`_candidates`)."""


def _scores(
    ses: dict[tuple[str, str], np.ndarray], ref: dict[tuple[str, str], np.ndarray],
    candidates: np.ndarray, /,
) -> np.ndarray:
    """Each candidate offset's score.

    Σ exp(−½ ((r − median r) / :data:`EVENT_SCORE_SD_S`)²) over the session's events whose
    nearest reference event of the same side and kind lies within :data:`EVENT_WINDOW_S` (r:
    reference − shifted session time).
    """
    out = np.zeros(candidates.size)
    keys = [k for k in ses if ses[k].size and ref[k].size]
    for lo in range(0, candidates.size, _CHUNK):
        c = candidates[lo : lo + _CHUNK, None]
        parts = []
        for key in keys:
            r = ref[key]
            t = ses[key][None, :] + c
            idx = np.clip(np.searchsorted(r, t), 1, max(r.size - 1, 1))
            before, after = r[idx - 1], r[np.minimum(idx, r.size - 1)]
            res = np.where(np.abs(before - t) <= np.abs(after - t), before, after) - t
            parts.append(np.where(np.abs(res) <= EVENT_WINDOW_S, res, np.nan))
        if not parts:
            break
        res = np.concatenate(parts, axis=1)
        matched = np.isfinite(res).any(axis=1)
        centre = np.zeros(len(c))
        if matched.any():
            centre[matched] = np.nanmedian(res[matched], axis=1)
        weights = np.exp(-0.5 * ((res - centre[:, None]) / EVENT_SCORE_SD_S) ** 2)
        out[lo : lo + len(c)] = np.nansum(weights, axis=1)
    return out


def _candidates(
    ses: dict[tuple[str, str], np.ndarray], ref: dict[tuple[str, str], np.ndarray], /
) -> np.ndarray:
    """The offsets that put a session heel strike on a reference one of the same side (1 ms).

    When both recordings are long (more than :data:`CANDIDATE_STRIKES` heel strikes a side),
    only that many of the session's, spread evenly over the walk, propose offsets: one of them
    lies where the two overlap unless the overlap is shorter than 1/30 of the session, and a
    long walk costs seconds, not minutes. A short recording (a lab's few strides) is tried
    against every heel strike of the other.
    """
    parts = []
    for side in skeleton.SIDES:
        strikes, theirs = ses[(side, "heel_strike")], ref[(side, "heel_strike")]
        if min(strikes.size, theirs.size) > CANDIDATE_STRIKES:
            strikes = strikes[np.linspace(0, strikes.size - 1, CANDIDATE_STRIKES).astype(int)]
        parts.append((ref[(side, "heel_strike")][None, :] - strikes[:, None]).ravel())
    return np.unique(np.round(np.concatenate(parts), 3))


def _swapped(events: dict[tuple[str, str], np.ndarray], /) -> dict[tuple[str, str], np.ndarray]:
    """The same events with left and right exchanged."""
    other = {"left": "right", "right": "left"}
    return {(other[side], kind): times for (side, kind), times in events.items()}


def sides_look_swapped(session: pd.DataFrame, reference: pd.DataFrame, /) -> bool:
    """Whether the reference's events fit much better with left and right exchanged.

    Its best score so at least :data:`SWAPPED_SCORE_RATIO` times the labels' own.
    """
    ses, ref = _by_side_kind(session), _by_side_kind(reference)
    as_labelled, swapped = _candidates(ses, ref), _candidates(ses, _swapped(ref))
    if not as_labelled.size or not swapped.size:
        return False
    best = float(_scores(ses, ref, as_labelled).max())
    best_swapped = float(_scores(ses, _swapped(ref), swapped).max())
    return best_swapped > SWAPPED_SCORE_RATIO * best


def _event_offset(
    session: pd.DataFrame, reference: pd.DataFrame, /
) -> tuple[float, float, float, float, dict[tuple[str, str], np.ndarray]]:
    """Best event offset, its uncertainty, runner-up and its score ratio, and the residuals."""
    ses, ref = _by_side_kind(session), _by_side_kind(reference)
    candidates = _candidates(ses, ref)
    if candidates.size == 0:
        raise InputError(
            "cannot line the two clocks up: a side has heel strikes in one system and not in "
            "the other (give the offset: --offset SECONDS)"
        )
    scores = _scores(ses, ref, candidates)
    best = int(np.argmax(scores))
    coarse = float(candidates[best])
    residuals = _residuals(ses, ref, coarse)
    shift = float(np.median(np.concatenate([r for r in residuals.values() if r.size])))
    offset = coarse + shift
    residuals = _residuals(ses, ref, offset)
    pooled = np.concatenate([r for r in residuals.values() if r.size])
    far = np.abs(candidates - coarse) > 0.5 * _half_stride_s(session)
    runner, ratio = math.nan, math.nan
    if far.any() and scores[best] > 0:
        j = int(np.flatnonzero(far)[np.argmax(scores[far])])
        runner, ratio = float(candidates[j]), float(scores[j] / scores[best])
    return offset, _half_width(pooled), runner, ratio, residuals


def _half_stride_s(events: pd.DataFrame, /) -> float:
    """Half the median stride time of a system's heel strikes (a step), s; 0.5 s when unknown."""
    strides = [
        np.diff(np.sort(events.loc[(events["side"] == s) & (events["kind"] == "heel_strike"),
                                   "time_s"].to_numpy(dtype=np.float64)))
        for s in skeleton.SIDES
    ]
    pooled = np.concatenate(strides)
    return 0.5 * float(np.median(pooled)) if pooled.size else 0.5


def _half_width(estimates: np.ndarray, /) -> float:
    """95 % half-width of the mean of independent estimates (Student's t); NaN below 2."""
    n = estimates.size
    if n < 2:
        return math.nan
    return float(sps.t.ppf(0.975, n - 1) * estimates.std(ddof=1) / math.sqrt(n))


def _event_summary(residuals: dict[tuple[str, str], np.ndarray], /) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for kind in _KIND_ORDER:
        r = np.concatenate([residuals[(s, kind)] for s in skeleton.SIDES]) * 1e3
        out[kind] = {
            "n": int(r.size),
            "median_abs_ms": float(np.median(np.abs(r))) if r.size else math.nan,
            "max_abs_ms": float(np.max(np.abs(r))) if r.size else math.nan,
            "mean_ms": float(np.mean(r)) if r.size else math.nan,
        }
    return out


def _ankle_distance(time_s: np.ndarray, kp: np.ndarray, /) -> tuple[np.ndarray, np.ndarray]:
    """|l_ankle − r_ankle| over time (frame-free), finite samples only."""
    i, j = skeleton.KEYPOINT_INDEX["l_ankle"], skeleton.KEYPOINT_INDEX["r_ankle"]
    d = np.linalg.norm(kp[:, i] - kp[:, j], axis=1)
    ok = np.isfinite(d) & np.isfinite(time_s)
    return time_s[ok], d[ok]


def _xcorr_offset(
    ses: tuple[np.ndarray, np.ndarray], ref: tuple[np.ndarray, np.ndarray], around_s: float, /
) -> float:
    """The offset near ``around_s`` that best correlates the two signals.

    Within ±:data:`REFINE_WINDOW_S`, 1 ms steps; Pearson r on the session's samples, the
    reference interpolated.
    """
    ts, ys = ses
    tr, yr = ref
    best, best_r = math.nan, -math.inf
    for lag in np.arange(-REFINE_WINDOW_S, REFINE_WINDOW_S + 1e-9, 1e-3):
        t = ts + around_s + lag
        inside = (t >= tr[0]) & (t <= tr[-1])
        if inside.sum() < 10:
            continue
        a, b = ys[inside], np.interp(t[inside], tr, yr)
        if a.std() == 0 or b.std() == 0:
            continue
        r = float(np.corrcoef(a, b)[0, 1])
        if r > best_r:
            best, best_r = around_s + float(lag), r
    return best


def _keypoint_offset(
    session: tuple[np.ndarray, np.ndarray], reference: tuple[np.ndarray, np.ndarray],
    around_s: float, /,
) -> tuple[float, float] | None:
    """The keypoints' offset near ``around_s`` and its 95 % half-width (over four quarters)."""
    ses, ref = _ankle_distance(*session), _ankle_distance(*reference)
    if ses[0].size < 20 or ref[0].size < 20:
        return None
    whole = _xcorr_offset(ses, ref, around_s)
    if not math.isfinite(whole):
        return None
    quarters = []
    for part in np.array_split(np.arange(ses[0].size), 4):
        found = _xcorr_offset((ses[0][part], ses[1][part]), ref, whole)
        if math.isfinite(found) and abs(found - whole) < REFINE_WINDOW_S:
            quarters.append(found)
    return whole, _half_width(np.asarray(quarters))


def find_offset(
    session: Any, reference: Any, /, *, given_s: float | None = None
) -> ClockOffset:
    """Line the reference's clock up with the session's (the module's rule).

    Parameters
    ----------
    session, reference : Measurement
        :class:`gaitlab.agreement.measurements.Measurement` of each system.
    given_s : float, optional
        The offset, when the user knows it.
    """
    clock = None
    if session.clock_origin_ns is not None and reference.clock_origin_ns is not None:
        clock = (session.clock_origin_ns - reference.clock_origin_ns) * 1e-9
    warnings: list[str] = []
    ses, ref = _by_side_kind(session.events), _by_side_kind(reference.events)
    used = given_s if given_s is not None else clock
    try:
        offset, half, method, runner, ratio = _search(session, reference)
    except InputError:
        if used is None:
            raise
        offset, half, method, runner, ratio = math.nan, math.nan, "", math.nan, math.nan
    ambiguous = math.isfinite(ratio) and ratio >= AMBIGUOUS_SCORE_RATIO
    found, disagree = None, False
    if used is not None:  # the search is the check of a given offset or of the clocks'
        disagree = math.isfinite(offset) and abs(used - offset) > max(
            0.02, 3 * half if math.isfinite(half) else 0.02)
        if disagree:
            whose = "the given one" if given_s is not None else "the clocks'"
            warnings.append(
                f"the offset the events give ({offset:+.3f} s) differs from {whose} "
                f"({used:+.3f} s), which is used"
            )
        found = offset if math.isfinite(offset) else None
        half = math.nan if given_s is not None else 0.0
        offset, method, ambiguous = used, ("given" if given_s is not None else "clocks"), False
    elif ambiguous:
        warnings.append(
            f"the clock offset is ambiguous: {runner:+.3f} s fits the events almost as well "
            f"({100 * ratio:.0f} % of the best's score) as {offset:+.3f} s; check it or give it "
            "(--offset)"
        )
    swapped = sides_look_swapped(session.events, reference.events)
    if swapped:
        warnings.append(
            "the reference's left and right look exchanged: its events fit gaitlab's much "
            "better with the sides swapped; check its side labels"
        )
    residuals = _residuals(ses, ref, offset)
    n = sum(r.size for r in residuals.values())
    if n == 0:
        warnings.append(
            f"no event of the session lies within {EVENT_WINDOW_S * 1e3:.0f} ms of the "
            f"reference's at the offset {offset:+.3f} s"
        )
    return ClockOffset(offset, half, method, n, _event_summary(residuals), runner, ratio,
                       clock, found, ambiguous, disagree, swapped, warnings)


def _search(session: Any, reference: Any, /) -> tuple[float, float, str, float, float]:
    """The events' offset, refined by the keypoints where both have them.

    Returns offset, 95 % half-width, method, runner-up and its score ratio.
    """
    offset, half, runner, ratio, _ = _event_offset(session.events, reference.events)
    if session.keypoints is not None and reference.keypoints is not None:
        refined = _keypoint_offset(session.keypoints, reference.keypoints, offset)
        if refined is not None:
            return refined[0], refined[1], "events+keypoints", runner, ratio
    return offset, half, "events", runner, ratio


def resample_keypoints(
    time_s: np.ndarray, keypoints: np.ndarray, at_s: np.ndarray, /, *, max_gap_s: float = 0.05
) -> np.ndarray:
    """Keypoints linearly interpolated at ``at_s``.

    NaN outside the data or further than ``max_gap_s`` from a sample (no keypoint is invented
    across a gap).
    """
    out = np.full((at_s.size, *keypoints.shape[1:]), np.nan)
    for k in range(keypoints.shape[1]):
        ok = np.isfinite(keypoints[:, k]).all(axis=1)
        t = time_s[ok]
        if t.size < 2:
            continue
        idx = np.clip(np.searchsorted(t, at_s), 1, t.size - 1)
        near = np.minimum(np.abs(at_s - t[idx - 1]), np.abs(t[idx] - at_s))
        inside = (at_s >= t[0]) & (at_s <= t[-1]) & (near <= max_gap_s)
        for axis in range(keypoints.shape[2]):
            out[inside, k, axis] = np.interp(at_s[inside], t, keypoints[ok, k, axis])
    return out


@dataclass(frozen=True)
class RigidFit:
    """The reference's keypoints in the session's frame.

    Attributes
    ----------
    model : str
        ``same frame`` (nothing fitted), ``fixed`` (one transform for the whole walk) or
        ``pelvis-following`` (both systems relative to their own pelvis's one-second average,
        then one transform).
    rotation : list of list of float
        3 × 3, reference → session frame.
    translation_m : list of float
        Added after the rotation (for ``pelvis-following``: between the pelvis-relative
        keypoints).
    rotation_deg : float
        The rotation's angle.
    rms_residual_mm : float
        RMS keypoint distance after the fit.
    n_frames, n_points : int
        Frames with both systems, and keypoint pairs the fit rests on.
    """

    model: str
    rotation: list[list[float]]
    translation_m: list[float]
    rotation_deg: float
    rms_residual_mm: float
    n_frames: int
    n_points: int

    def to_dict(self) -> dict[str, Any]:
        """The fields by name."""
        return asdict(self)


def _pelvis_trend(time_s: np.ndarray, kp: np.ndarray, /) -> np.ndarray:
    """The pelvis averaged over :data:`TRAVEL_WINDOW_S` around each frame, (n, 3)."""
    pelvis = kp[:, skeleton.KEYPOINT_INDEX["pelvis"]]
    out = np.full_like(pelvis, np.nan)
    for i, t in enumerate(time_s):
        near = (np.abs(time_s - t) <= 0.5 * TRAVEL_WINDOW_S) & np.isfinite(pelvis).all(axis=1)
        if near.any():
            out[i] = pelvis[near].mean(axis=0)
    return out


def _travels(kp: np.ndarray, /) -> bool:
    pelvis = kp[:, skeleton.KEYPOINT_INDEX["pelvis"], :2]
    ok = np.isfinite(pelvis).all(axis=1)
    return bool(ok.sum() > 1 and np.ptp(pelvis[ok], axis=0).max() > TRAVELLING_M)


def _kabsch(src: np.ndarray, dst: np.ndarray, /) -> tuple[np.ndarray, np.ndarray]:
    """Rotation R and translation t minimising |R src + t − dst| (points as rows)."""
    cs, cd = src.mean(axis=0), dst.mean(axis=0)
    h = (src - cs).T @ (dst - cd)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return r, cd - r @ cs


def fit_frame(
    session: tuple[np.ndarray, np.ndarray], reference: tuple[np.ndarray, np.ndarray],
    offset_s: float, /, *, same_frame: bool = False,
) -> tuple[RigidFit, np.ndarray, np.ndarray]:
    """Fit the reference's keypoints into the session's frame at the session's frames.

    With ``same_frame`` (both in the walker frame: a simulator truth, a Smart Walker Database
    skeleton) nothing is fitted (model ``same frame``, the identity): a fit would absorb an
    error of the session's frame, such as a camera's pitch, into the transform.

    Returns
    -------
    (RigidFit, session_kp, reference_kp)
        The fit, and both systems' keypoints at the session's frame times where the reference
        has them, ``(n, 19, 3)`` in the session's frame (relative to each pelvis's trend for
        ``pelvis-following``).

    Raises
    ------
    InputError
        When the two share fewer than 10 frames with keypoints.
    """
    t_ses, kp_ses = session
    t_ref, kp_ref = reference
    ref_at = resample_keypoints(t_ref, kp_ref, t_ses + offset_s)
    both = np.isfinite(kp_ses).all(axis=2) & np.isfinite(ref_at).all(axis=2)
    frames = both.any(axis=1)
    if frames.sum() < 10:
        raise InputError(
            f"the session and the reference share {int(frames.sum())} frames with keypoints "
            "once their clocks are lined up (10 are needed for the keypoint comparison)"
        )
    if same_frame:
        model = "same frame"
    else:
        model = "pelvis-following" if _travels(ref_at[frames]) else "fixed"
    ses_kp, ref_kp = kp_ses.copy(), ref_at
    if model == "pelvis-following":
        ses_kp = ses_kp - _pelvis_trend(t_ses, ses_kp)[:, None, :]
        ref_kp = ref_kp - _pelvis_trend(t_ses, ref_kp)[:, None, :]
        both = np.isfinite(ses_kp).all(axis=2) & np.isfinite(ref_kp).all(axis=2)
    r, t = (np.eye(3), np.zeros(3)) if same_frame else _kabsch(ref_kp[both], ses_kp[both])
    moved = ref_kp @ r.T + t
    residual = np.linalg.norm(moved[both] - ses_kp[both], axis=1)
    angle = math.degrees(math.acos(float(np.clip((np.trace(r) - 1) / 2, -1, 1))))
    fit = RigidFit(
        model, r.tolist(), t.tolist(), angle, float(np.sqrt(np.mean(residual**2)) * 1e3),
        int(frames.sum()), int(both.sum()),
    )
    return fit, ses_kp, moved
