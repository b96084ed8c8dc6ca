"""Zero-phase low-pass filtering of trajectories with gaps (offline).

:func:`lowpass` applies a Butterworth filter forwards and backwards (``scipy.signal.butter`` +
``sosfiltfilt``): the magnitude response is squared and the phase is zero, so events keep their
timing. Gaps are handled first, as kineticstoolkit does: a gap no longer than ``max_gap_s`` is
filled by cubic interpolation (:func:`interpolate_gaps`), a longer one stays NaN and splits the
signal into runs that are filtered separately. NaN is never replaced by zero.

Timestamps of a session are nearly but not exactly uniform (capture jitter, dropped frames). A
run whose sampling intervals vary by more than 1 % of their median is resampled onto a uniform
grid at the median interval (cubic spline), filtered there, and interpolated back to its own
times.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd
from scipy.interpolate import CubicSpline
from scipy.signal import butter, sosfiltfilt

from gaitlab.errors import InputError
from gaitlab.filters._tables import as_signal, from_signal

__all__ = ["interpolate_gaps", "lowpass"]

CUTOFF_HZ = 6.0
MAX_GAP_S = 0.2
_UNIFORM_TOL = 0.01


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index ranges where ``mask`` is True."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))


def _fill_column(t: np.ndarray, x: np.ndarray, max_gap_s: float, method: str) -> np.ndarray:
    """Fill interior NaN runs no longer than ``max_gap_s`` (see :func:`interpolate_gaps`)."""
    valid = np.isfinite(x)
    if valid.all() or not valid.any():
        return x
    out = x.copy()
    idx = np.flatnonzero(valid)
    short = []
    for start, stop in _runs(~valid):
        if start == 0 or stop == len(x):
            continue  # no extrapolation at the ends
        before, after = start - 1, stop
        # The gap's duration: the time span without a sample, less one nominal step.
        step = min(t[start] - t[before], t[after] - t[stop - 1])
        if t[after] - t[before] - step <= max_gap_s + 1e-9:
            short.append((start, stop))
    if not short:
        return out
    where = np.concatenate([np.arange(a, b) for a, b in short])
    if method == "cubic" and idx.size >= 4:
        out[where] = CubicSpline(t[idx], x[idx])(t[where])
    else:
        out[where] = np.interp(t[where], t[idx], x[idx])
    return out


def interpolate_gaps(
    track: pd.DataFrame | np.ndarray,
    /,
    *,
    time_s: np.ndarray | None = None,
    max_gap_s: float = MAX_GAP_S,
    method: str = "cubic",
) -> pd.DataFrame | np.ndarray:
    """Fill short gaps (NaN runs) by interpolation in time; keep long ones as NaN.

    Parameters
    ----------
    track : DataFrame or ndarray
        A trajectory table or an array of shape (n_frames, ...) (time first).
    time_s : ndarray, shape (n_frames,), optional
        Sample times, s; a table's ``time_s`` column when not given.
    max_gap_s : float
        Longest gap filled, s: the time without a sample between the valid neighbours, less
        one sampling step (a single missing frame at 30 fps is a 0.033 s gap).
    method : {"cubic", "linear"}
        A cubic spline through the valid samples (trajectories are smooth; its error over a
        0.1 s gap in a 1 Hz motion is well under a millimetre per metre of amplitude) or
        straight lines.

    Returns
    -------
    DataFrame or ndarray
        Same type and shape. NaN runs at the start or end are never filled.
    """
    if not (math.isfinite(max_gap_s) and max_gap_s >= 0):
        raise InputError(f"max_gap_s must be ≥ 0, got {max_gap_s!r}")
    if method not in ("cubic", "linear"):
        raise InputError(f"method must be 'cubic' or 'linear', got {method!r}")
    t, signal, meta = as_signal(track, time_s=time_s, what="interpolate_gaps input")
    flat = signal.reshape(signal.shape[0], -1)
    for j in range(flat.shape[1]):
        flat[:, j] = _fill_column(t, flat[:, j], max_gap_s, method)
    return from_signal(flat.reshape(signal.shape), meta)


def _filter_run(t: np.ndarray, x: np.ndarray, sos: np.ndarray, fs: float) -> np.ndarray:
    n = len(x)
    # sosfiltfilt's default padding; shorter runs are padded as far as they allow.
    padlen = min(
        3 * (2 * len(sos) + 1 - min((sos[:, 2] == 0).sum(), (sos[:, 5] == 0).sum())), n - 1
    )
    dt = np.diff(t)
    if n > 3 and np.max(np.abs(dt - np.median(dt))) > _UNIFORM_TOL * np.median(dt):
        # Cubic resampling: linear interpolation would itself cut the peaks by (Δt ω)²/8.
        step = 1.0 / fs
        grid = np.arange(t[0], t[-1] + 0.5 * step, step)
        grid = grid[grid <= t[-1]]
        xs = CubicSpline(t, x)(grid)
        pad = min(padlen, len(grid) - 1)
        ys = sosfiltfilt(sos, xs, padlen=pad) if pad > 0 else xs
        return np.asarray(CubicSpline(grid, ys)(t)) if len(grid) >= 4 else x
    return np.asarray(sosfiltfilt(sos, x, padlen=padlen))


def lowpass(
    track: pd.DataFrame | np.ndarray,
    /,
    *,
    cutoff_hz: float = CUTOFF_HZ,
    order: int = 4,
    max_gap_s: float = MAX_GAP_S,
    time_s: np.ndarray | None = None,
    min_run: int | None = None,
) -> pd.DataFrame | np.ndarray:
    """Zero-phase Butterworth low-pass of a trajectory, gap-aware.

    Parameters
    ----------
    track : DataFrame or ndarray
        A trajectory table (coordinates filtered, confidences kept) or an array of shape
        (n_frames, ...) with time first.
    cutoff_hz : float
        −3 dB frequency of the Butterworth design, Hz (the forward-backward pass puts it at
        −6 dB). Must be below the Nyquist frequency of the sampling.
    order : int
        Filter order (of one pass).
    max_gap_s : float
        Longest gap interpolated before filtering, s (:func:`interpolate_gaps`).
    time_s : ndarray, shape (n_frames,), optional
        Sample times, s; a table's ``time_s`` column when not given.
    min_run : int, optional
        Runs of valid samples shorter than this are left unfiltered (default ``3 × order``).

    Returns
    -------
    DataFrame or ndarray
        Same type and shape; short gaps filled, long gaps NaN.

    Notes
    -----
    The sampling rate is the inverse of the median interval. References: Winter, *Biomechanics
    and Motor Control of Human Movement* (4th ed., 2009), ch. 3, for forward-backward
    Butterworth filtering of gait trajectories at about 6 Hz.
    """
    if not isinstance(order, (int, np.integer)) or order < 1:
        raise InputError(f"order must be a positive integer, got {order!r}")
    if not (math.isfinite(cutoff_hz) and cutoff_hz > 0):
        raise InputError(f"cutoff_hz must be positive, got {cutoff_hz!r}")
    t, signal, meta = as_signal(track, time_s=time_s, what="lowpass input")
    if signal.shape[0] < 2:
        return from_signal(signal, meta)
    fs = 1.0 / float(np.median(np.diff(t)))
    if cutoff_hz >= fs / 2:
        raise InputError(
            f"cutoff_hz {cutoff_hz} must be below the Nyquist frequency {fs / 2:.3g} Hz "
            f"of the sampling ({fs:.3g} Hz)"
        )
    min_run = 3 * order if min_run is None else int(min_run)
    sos = butter(int(order), cutoff_hz, btype="low", fs=fs, output="sos")
    flat = signal.reshape(signal.shape[0], -1)
    # Breaks in time (no sample for longer than max_gap_s) split every column.
    breaks = np.flatnonzero(np.diff(t) > max_gap_s + 1.0 / fs) + 1
    bounds = [0, *breaks.tolist(), len(t)]
    for j in range(flat.shape[1]):
        col = _fill_column(t, flat[:, j], max_gap_s, "cubic")
        out = np.full_like(col, np.nan)
        for seg_start, seg_stop in itertools.pairwise(bounds):
            seg = col[seg_start:seg_stop]
            for a, b in _runs(np.isfinite(seg)):
                lo, hi = seg_start + a, seg_start + b
                if hi - lo < min_run:
                    out[lo:hi] = col[lo:hi]
                else:
                    out[lo:hi] = _filter_run(t[lo:hi], col[lo:hi], sos, fs)
        flat[:, j] = out
    return from_signal(flat.reshape(signal.shape), meta)
