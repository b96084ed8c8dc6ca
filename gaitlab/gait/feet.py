"""The foot's rear reference point: the heel (calcaneus) where the data have it, else the ankle.

Heel strikes (Zeni et al. 2008's coordinate method and the heel-landing refinement), step and
stride lengths, step width and the walking direction all rest on one point at the back of each
foot. The calcaneus is the clinical one (a heel marker: GAITRite's and Plug-in Gait's heel); a
pose session has no calcaneus (the pose models give the ankle joint, :mod:`gaitlab.skeleton`)
and a BVH none either, so there the ankle joint centre stands in. The choice is made once per
side and session, never frame by frame (a switch between two points 6 cm apart would be a
step in every signal), and it is said in ``summary.json``'s ``rear_foot``.
"""

from __future__ import annotations

from typing import Final, Literal

import numpy as np

from gaitlab import skeleton

__all__ = ["MIN_HEEL_SHARE", "rear_foot", "rear_foot_index", "rear_foot_part", "rear_foot_parts"]

MIN_HEEL_SHARE: Final[float] = 0.5
"""The heel is the rear point when it is found in at least this share of the frames where the
ankle is (a heel marker lost for a few gaps still counts; a pose session's empty heels do not)."""

RearPart = Literal["heel", "ankle"]


def rear_foot_part(keypoints_m: np.ndarray, side: str, /) -> RearPart:
    """``'heel'`` or ``'ankle'``: the point that stands for the back of this side's foot.

    Parameters
    ----------
    keypoints_m : ndarray, shape (n_frames, 19, 3)
    side : str
        ``'left'`` or ``'right'``.
    """
    kp = np.asarray(keypoints_m)
    heel = np.isfinite(kp[:, skeleton.KEYPOINT_INDEX[skeleton.side_keypoint(side, "heel")]]).all(1)
    ankle = np.isfinite(kp[:, skeleton.KEYPOINT_INDEX[skeleton.side_keypoint(side, "ankle")]])
    n_ankle = int(ankle.all(1).sum())
    if heel.any() and (n_ankle == 0 or heel.sum() >= MIN_HEEL_SHARE * n_ankle):
        return "heel"
    return "ankle" if n_ankle else "heel"


def rear_foot_parts(keypoints_m: np.ndarray, /) -> dict[str, RearPart]:
    """:func:`rear_foot_part` of both sides, by side."""
    return {side: rear_foot_part(keypoints_m, side) for side in skeleton.SIDES}


def rear_foot(keypoints_m: np.ndarray, side: str, /) -> np.ndarray:
    """The rear point of one foot in every frame, shape (n_frames, 3), NaN where missing."""
    name = skeleton.side_keypoint(side, rear_foot_part(keypoints_m, side))
    return np.asarray(keypoints_m)[:, skeleton.KEYPOINT_INDEX[name]]


def rear_foot_index(keypoints_m: np.ndarray, side: str, /) -> int:
    """The keypoint index of :func:`rear_foot`."""
    return skeleton.KEYPOINT_INDEX[skeleton.side_keypoint(side, rear_foot_part(keypoints_m, side))]
