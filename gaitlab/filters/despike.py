"""Spikes of a keypoint against its parent: a Hampel filter on the offset between the two.

The pose models' toe jumps now and then by a large part of the foot's length for a frame or a
few (a foot crossing the other, a shoe's edge mistaken for its tip), and a range of motion is
the extreme of a cycle's curve: one such frame sets the ankle's range. The low-pass spreads a
spike over its neighbours instead of removing it. So, before the low-pass, each toe's offset
from its ankle is compared with the offset's running median, and where it departs by more than
:data:`K_MAD` scaled median absolute deviations of the window (and by more than
:data:`FLOOR_M`), the toe is put at the ankle plus that median: the Hampel identifier (Hampel
1974; Pearson 2002, "Outliers in process modeling and identification", IEEE Trans. Control
Syst. Technol. 10:55–63) applied to the segment's vector, so that the ankle's own motion, and
a stiff or a normal ankle, pass through unchanged. Measured in docs/measurements.md, "Toe
spikes".
"""

from __future__ import annotations

from typing import Final

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from gaitlab.errors import InputError
from gaitlab.skeleton import KEYPOINT_INDEX, N_KEYPOINTS

DESPIKED_SEGMENTS: Final[tuple[tuple[str, str], ...]] = (("l_ankle", "l_toe"), ("r_ankle", "r_toe"))
"""(parent, child) pairs whose child is despiked against its parent."""

HALF_WINDOW_S: Final[float] = 0.1
"""Half the running window, s (7 frame sets at 30 fps, 3 at 10 fps)."""

K_MAD: Final[float] = 3.0
"""Hampel's threshold, in scaled median absolute deviations (1.4826 × MAD: the SD of a normal
sample)."""

FLOOR_M: Final[float] = 0.02
"""Least departure from the running median that counts as a spike, m: within it the toe's
offset is noise of the size of the models' own error, whatever the window's MAD."""


def despike_segments(
    time_s: np.ndarray, keypoints_m: np.ndarray, /,
) -> tuple[np.ndarray, dict[str, float]]:
    """Replace each :data:`DESPIKED_SEGMENTS` child's spikes against its parent.

    Parameters
    ----------
    time_s : ndarray, shape (n,)
        Frame-set times, s (their median step sets the window's length in frames).
    keypoints_m : ndarray, shape (n, 19, 3)
        Trajectories, NaN where missing.

    Returns
    -------
    keypoints_m : ndarray, shape (n, 19, 3)
        A copy, each spike of a child at its parent plus the running median offset.
    replaced : dict of str to float
        Per child keypoint, the share of the frames where both keypoints are present that were
        replaced.

    Notes
    -----
    A frame is judged where its window (``± HALF_WINDOW_S`` as a number of frames at the median
    frame step: wider in time across dropped frames) has at least half its frames with both
    keypoints present (at 10 fps a window of 3: a single-frame spike only); the median and the
    MAD are taken per axis, the departure as the Euclidean norm of the offset's difference from
    the median, the threshold as ``max(K_MAD × 1.4826 × |MAD|, FLOOR_M)``.
    """
    kp = np.array(keypoints_m, dtype=np.float64, copy=True)
    t = np.asarray(time_s, dtype=np.float64)
    if kp.ndim != 3 or kp.shape[1:] != (N_KEYPOINTS, 3) or t.shape != kp.shape[:1]:
        raise InputError(
            f"despike_segments needs times (n,) and keypoints (n, {N_KEYPOINTS}, 3), got "
            f"{t.shape} and {kp.shape}"
        )
    replaced: dict[str, float] = {child: 0.0 for _, child in DESPIKED_SEGMENTS}
    steps = np.diff(t)
    steps = steps[np.isfinite(steps) & (steps > 0)]
    if steps.size == 0:
        return kp, replaced
    half = max(1, round(HALF_WINDOW_S / float(np.median(steps))))
    if len(t) < 2 * half + 1:
        return kp, replaced
    for parent, child in DESPIKED_SEGMENTS:
        p, c = KEYPOINT_INDEX[parent], KEYPOINT_INDEX[child]
        offset = kp[:, c] - kp[:, p]
        present = np.isfinite(offset).all(axis=1)
        median, spread = _running_median_and_mad(offset, half)
        departure = np.linalg.norm(offset - median, axis=1)
        threshold = np.maximum(K_MAD * 1.4826 * np.linalg.norm(spread, axis=1), FLOOR_M)
        spike = present & np.isfinite(median).all(axis=1) & (departure > threshold)
        kp[spike, c] = kp[spike, p] + median[spike]
        replaced[child] = float(spike.sum() / present.sum()) if present.any() else 0.0
    return kp, replaced


def _running_median_and_mad(values: np.ndarray, half: int, /) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis running median and MAD of (n, 3) ``values`` over ``2·half + 1`` frames.

    NaN where fewer than ``half + 1`` of the window's frames are present.
    """
    padded = np.pad(values, ((half, half), (0, 0)), constant_values=np.nan)
    windows = sliding_window_view(padded, 2 * half + 1, axis=0)  # (n, 3, w)
    enough = np.isfinite(windows).all(axis=1).sum(axis=-1) >= half + 1
    median = np.full(values.shape, np.nan)
    mad = np.full(values.shape, np.nan)
    if enough.any():
        w = windows[enough]
        median[enough] = np.nanmedian(w, axis=-1)
        mad[enough] = np.nanmedian(np.abs(w - median[enough][..., None]), axis=-1)
    return median, mad
