"""Constant segment lengths: one thigh and one shank length per session, every frame fitted to them.

A frame-by-frame pose estimate lets the bones stretch and shrink from frame to frame; the knee,
hardest to place of the leg's keypoints, drifts toward the mean pose and the knee flexion it
gives is too small. Bones do not change length during a session, so gaitlab estimates each
leg bone once from the whole session and then moves every knee onto the place where both bones
fit: given the hip, the ankle and the two lengths, the knee lies on a circle (the intersection of
a sphere of radius *thigh* around the hip and one of radius *shank* around the ankle); the fitted
knee is the point of that circle nearest the estimated knee. The knee's flexion angle is then
fixed by the hip–ankle distance through the law of cosines, which the better-placed hip and ankle
measure with less shrinkage than the knee alone.
*Shank* is the knee–ankle (joint centre) distance, constant for a rigid shank.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Final

import numpy as np

from gaitlab.errors import InputError
from gaitlab.skeleton import KEYPOINT_INDEX, N_KEYPOINTS, SIDE_PREFIX

MIN_FRAMES_FOR_LENGTHS: Final[int] = 30
"""Fewest frames with hip, knee and ankle all found that a session's bone lengths may rest on."""

FORWARD_WALKER: Final[np.ndarray] = np.array([1.0, 0.0, 0.0])
"""The walker frame's forward axis: the way a knee bends when its estimate gives no direction."""


@dataclass(frozen=True)
class SegmentLengths:
    """A session's leg bone lengths, both sides pooled.

    Attributes
    ----------
    thigh_m : float
        Hip–knee distance, m (median over frames and sides).
    shank_m : float
        Knee–ankle distance, m.
    n_frames : int
        Frame × side pairs the medians rest on.
    """

    thigh_m: float
    shank_m: float
    n_frames: int

    def to_dict(self) -> dict[str, float | int]:
        """JSON-ready values."""
        return asdict(self)


def _leg(side: str) -> tuple[int, int, int]:
    p = SIDE_PREFIX[side]
    return KEYPOINT_INDEX[p + "hip"], KEYPOINT_INDEX[p + "knee"], KEYPOINT_INDEX[p + "ankle"]


def _check(keypoints_m: np.ndarray) -> np.ndarray:
    kp = np.asarray(keypoints_m, dtype=np.float64)
    if kp.ndim != 3 or kp.shape[1:] != (N_KEYPOINTS, 3):
        raise InputError(
            f"keypoints_m must have shape (n_frames, {N_KEYPOINTS}, 3), got {kp.shape}"
        )
    return kp


def estimate_segment_lengths(
    keypoints_m: np.ndarray, /, *, min_frames: int = MIN_FRAMES_FOR_LENGTHS
) -> SegmentLengths | None:
    """The session's thigh and shank lengths: medians over every frame where a leg is found.

    Left and right are pooled: the long bones of the two legs differ by well under a centimetre
    in most adults, and an impairment changes how a leg moves, not how long its bones are.

    Parameters
    ----------
    keypoints_m : ndarray, shape (n_frames, 19, 3)
        Trajectories in any metric frame, m; NaN where a keypoint was not found.
    min_frames : int
        Fewest frame × side pairs with hip, knee and ankle found.

    Returns
    -------
    SegmentLengths or None
        None when fewer than ``min_frames`` pairs are available.
    """
    kp = _check(keypoints_m)
    thigh, shank = [], []
    for side in SIDE_PREFIX:
        hip, knee, ankle = (kp[:, j] for j in _leg(side))
        found = np.isfinite(hip).all(1) & np.isfinite(knee).all(1) & np.isfinite(ankle).all(1)
        thigh.append(np.linalg.norm(knee[found] - hip[found], axis=1))
        shank.append(np.linalg.norm(ankle[found] - knee[found], axis=1))
    thigh_m, shank_m = np.concatenate(thigh), np.concatenate(shank)
    if len(thigh_m) < min_frames:
        return None
    return SegmentLengths(float(np.median(thigh_m)), float(np.median(shank_m)), len(thigh_m))


def _knee_on_circle(
    hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray, lengths: SegmentLengths
) -> np.ndarray:
    """Nearest point to each knee (n, 3) where thigh and shank both fit between hip and ankle."""
    thigh, shank = lengths.thigh_m, lengths.shank_m
    axis = ankle - hip
    d = np.linalg.norm(axis, axis=1)
    u = axis / np.where(d > 0, d, 1.0)[:, None]
    # the leg stretched beyond its bones (noise at full extension): straight, the knee on the line
    straight = d >= thigh + shank
    a = np.where(straight, thigh, (d**2 + thigh**2 - shank**2) / (2 * np.where(d > 0, d, 1.0)))
    radius = np.sqrt(np.clip(thigh**2 - a**2, 0.0, None))
    centre = hip + a[:, None] * u
    off = knee - centre
    perp = off - (off * u).sum(1, keepdims=True) * u
    norm = np.linalg.norm(perp, axis=1)
    # no direction from the estimate (knee on the hip-ankle line): the knee bends forward
    fallback = FORWARD_WALKER - (FORWARD_WALKER * u).sum(1, keepdims=True) * u
    perp = np.where((norm > 1e-9)[:, None], perp, fallback)
    perp /= np.linalg.norm(perp, axis=1, keepdims=True).clip(1e-12)
    fitted = centre + radius[:, None] * perp
    # hip and ankle closer than the bones allow (|thigh - shank|): no knee fits; keep the estimate
    impossible = d <= abs(thigh - shank)
    return np.where(impossible[:, None], knee, fitted)


def fit_segment_lengths(keypoints_m: np.ndarray, lengths: SegmentLengths, /) -> np.ndarray:
    """Move every knee to where the session's thigh and shank fit between its hip and ankle.

    Parameters
    ----------
    keypoints_m : ndarray, shape (n_frames, 19, 3)
        Trajectories, m; NaN where not found. The forward axis (for a knee whose estimate lies
        on the hip–ankle line) is the walker frame's x.
    lengths : SegmentLengths
        From :func:`estimate_segment_lengths`.

    Returns
    -------
    ndarray, shape (n_frames, 19, 3)
        A copy with the knees moved; frames where the hip, knee or ankle of a leg is missing are
        left as they were.

    Notes
    -----
    The knee lies on the circle where the sphere of radius ``thigh_m`` about the hip meets the
    sphere of radius ``shank_m`` about the ankle: its centre is ``a`` along the hip→ankle line with
    ``a = (d² + thigh² − shank²) / 2d`` and its radius ``√(thigh² − a²)`` (``d`` the hip–ankle
    distance). The knee flexion angle θ then satisfies
    ``d² = thigh² + shank² + 2·thigh·shank·cos θ``.
    Constant bone lengths are the first of the two ways to amplitude-faithful 3D poses that
    Palermo et al. name as future work; bone lengths shared across a sequence are also the basis
    of Chen et al. (2021), "Anatomy-aware 3D human pose estimation with bone-based pose
    decomposition", IEEE TCSVT 32(1).
    """
    kp = _check(keypoints_m)
    out = kp.copy()
    for side in SIDE_PREFIX:
        i_hip, i_knee, i_ankle = _leg(side)
        hip, knee, ankle = kp[:, i_hip], kp[:, i_knee], kp[:, i_ankle]
        found = np.isfinite(hip).all(1) & np.isfinite(knee).all(1) & np.isfinite(ankle).all(1)
        if found.any():
            out[found, i_knee] = _knee_on_circle(hip[found], knee[found], ankle[found], lengths)
    return out
