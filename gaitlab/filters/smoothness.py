"""How smooth a keypoint track is: the figure run.json records of every analysis.

A property of a track alone, without any truth (the accuracy figures against the simulator's
truth, :mod:`gaitlab.evaluation.accuracy`, use it on both sides).
"""

from __future__ import annotations

import numpy as np

__all__ = ["jitter_m_s2"]

def jitter_m_s2(time_s: np.ndarray, keypoints_m: np.ndarray, /) -> float:
    """Mean frame-to-frame acceleration magnitude over all keypoints and frames, m/s².

    Parameters
    ----------
    time_s : ndarray, shape (n,)
    keypoints_m : ndarray, shape (n, 19, 3)

    Notes
    -----
    Second differences over non-uniform steps: ``a_i = (v_{i+1/2} − v_{i−1/2}) / Δt_i``. A frame
    missing a keypoint drops the two accelerations that need it (NaN-aware mean).
    """
    if len(time_s) < 3:
        return float("nan")
    dt = np.diff(time_s)
    vel = np.diff(keypoints_m, axis=0) / dt[:, None, None]
    acc = np.diff(vel, axis=0) / (0.5 * (dt[1:] + dt[:-1]))[:, None, None]
    mag = np.linalg.norm(acc, axis=2)
    return float(np.nanmean(mag)) if np.isfinite(mag).any() else float("nan")
