"""Signal helpers of the metrics engine: gap filling, zero-phase low-pass, sub-frame peaks.

Written by hand on top of numpy/scipy because the NaN handling is the point: short gaps are
interpolated, long gaps stay NaN and are remembered (kineticstoolkit's filters do the same:
interpolate, filter, restore NaNs).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, sosfiltfilt

__all__ = ["fill_gaps", "gap_mask", "lowpass_nan", "parabolic_offset"]


def gap_mask(values: np.ndarray, /, *, max_gap_frames: int) -> np.ndarray:
    """Mark the frames of NaN runs longer than ``max_gap_frames`` (and runs at the ends).

    Parameters
    ----------
    values : ndarray, shape (n_frames, ...)
        NaN marks missing data; a frame is missing when any of its values is NaN.
    max_gap_frames : int
        Longest run of missing frames that counts as short (to be interpolated).

    Returns
    -------
    ndarray of bool, shape (n_frames,)
        True inside long gaps.
    """
    missing = np.isnan(values.reshape(values.shape[0], -1)).any(axis=1)
    long_gap = np.zeros_like(missing)
    if not missing.any():
        return long_gap
    edges = np.diff(np.concatenate([[0], missing.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1)
    for a, b in zip(starts, ends, strict=True):
        if b - a > max_gap_frames or a == 0 or b == len(missing):
            long_gap[a:b] = True
    return long_gap


def fill_gaps(values: np.ndarray, /, *, max_gap_frames: int) -> np.ndarray:
    """Linearly interpolate NaN runs of at most ``max_gap_frames`` along axis 0.

    Parameters
    ----------
    values : ndarray, shape (n_frames, ...)

    Returns
    -------
    ndarray, same shape
        Short interior gaps filled; long gaps and gaps at the ends left NaN.
    """
    out = np.array(values, dtype=np.float64, copy=True)
    flat = out.reshape(out.shape[0], -1)
    idx = np.arange(out.shape[0])
    for k in range(flat.shape[1]):
        col = flat[:, k]
        bad = np.isnan(col)
        if not bad.any() or bad.all():
            continue
        keep_nan = gap_mask(col, max_gap_frames=max_gap_frames)
        good = ~bad
        col[bad] = np.interp(idx[bad], idx[good], col[good])
        col[keep_nan] = np.nan
    return out


def lowpass_nan(
    values: np.ndarray, /, *, cutoff_hz: float, rate_hz: float, order: int = 2
) -> np.ndarray:
    """Zero-phase Butterworth low-pass along axis 0, run on each NaN-free stretch separately.

    Stretches too short for the filter's padding are left unfiltered; NaN stays NaN.
    """
    out = np.array(values, dtype=np.float64, copy=True)
    if not (0 < cutoff_hz < 0.5 * rate_hz):
        return out
    sos = butter(order, cutoff_hz / (0.5 * rate_hz), output="sos")
    pad = 3 * (2 * len(sos) + 1)
    flat = out.reshape(out.shape[0], -1)
    ok = ~np.isnan(flat).any(axis=1)
    edges = np.diff(np.concatenate([[0], ok.astype(np.int8), [0]]))
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        if b - a > pad:
            flat[a:b] = sosfiltfilt(sos, flat[a:b], axis=0)
    return out


def parabolic_offset(y_prev: np.ndarray, y0: np.ndarray, y_next: np.ndarray, /) -> np.ndarray:
    """Sub-sample offset in (−0.5, 0.5) of a peak from a parabola through three samples."""
    denom = y_prev - 2.0 * y0 + y_next
    with np.errstate(invalid="ignore", divide="ignore"):
        offset = 0.5 * (y_prev - y_next) / denom
    offset = np.where(np.isfinite(offset) & (np.abs(denom) > 1e-15), offset, 0.0)
    return np.clip(offset, -0.5, 0.5)
