"""Windows of frame sets for a temporal 3D-Stage (numpy only).

A temporal 3D-Stage (Pavllo et al. 2019, "3D human pose estimation in video with temporal
convolutions and semi-supervised training") lifts each frame set from the lifter features of
a window of frame sets around it: ``window_frames`` of them (odd), ``interval_s`` apart, the
frame set itself in the middle. Its contract names both (``temporal_window_frames``,
``temporal_interval_s``), so the window is a span of time, not a number of frames: a model
trained at 10 frame sets per second takes every third frame set of a 30 fps recording.

Each slot of a window holds the frame set nearest in time to where the slot falls. At the
start and end of a recording, and across a gap, that repeats the frame set at the edge (the
"replicate" padding Pavllo et al. use at a sequence's ends); a slot never reaches further
than the recording does.
"""

from __future__ import annotations

import itertools

import numpy as np

from gaitlab.errors import InputError


def window_offsets_s(window_frames: int, interval_s: float, /) -> np.ndarray:
    """Where each slot of a window falls, s from its centre: ``k · interval_s``, k = −h … h."""
    if window_frames < 1 or window_frames % 2 == 0:
        raise InputError(f"window_frames must be a positive odd number, got {window_frames!r}")
    if not 0 < interval_s < np.inf:
        raise InputError(f"interval_s must be positive, got {interval_s!r}")
    half = window_frames // 2
    return np.arange(-half, half + 1, dtype=np.float64) * float(interval_s)


def window_indices(time_s: np.ndarray, window_frames: int, interval_s: float, /) -> np.ndarray:
    """For each frame set, the frame sets of its window: (N, window_frames) indices.

    Parameters
    ----------
    time_s : ndarray, shape (N,)
        Stamps of one recording's frame sets, non-decreasing, s.
    window_frames : int
        Slots per window, odd; 1 gives each frame set alone.
    interval_s : float
        Time between slots, s.

    Returns
    -------
    ndarray of intp, shape (N, window_frames)
        Row i: the index of the frame set nearest to ``time_s[i] + k · interval_s`` for each
        slot k; the middle column is i itself.
    """
    t = np.asarray(time_s, dtype=np.float64)
    if t.ndim != 1:
        raise InputError(f"time_s must be one stamp per frame set, got shape {t.shape}")
    if not np.isfinite(t).all():
        raise InputError("time_s must hold finite stamps (a frame set without a stamp)")
    if t.size > 1 and np.any(np.diff(t) < 0):
        raise InputError("time_s must not decrease (sort the frame sets by stamp first)")
    offsets = window_offsets_s(window_frames, interval_s)
    if t.size == 0:
        return np.zeros((0, len(offsets)), dtype=np.intp)
    want = t[:, None] + offsets[None, :]
    after = np.searchsorted(t, want)
    hi = np.minimum(after, t.size - 1)
    lo = np.maximum(after - 1, 0)
    nearest = np.where(np.abs(t[hi] - want) < np.abs(want - t[lo]), hi, lo)
    nearest[:, len(offsets) // 2] = np.arange(t.size)
    return nearest.astype(np.intp)


def session_window_indices(
    session_of: np.ndarray,
    time_s: np.ndarray,
    window_frames: int,
    interval_s: float,
    /,
) -> np.ndarray:
    """:func:`window_indices` over frame sets of many recordings, no window crossing two.

    Parameters
    ----------
    session_of : ndarray of int, shape (N,)
        Which recording each frame set belongs to; each recording's frame sets contiguous
        and in time order.
    time_s : ndarray, shape (N,)
        Stamps, s.

    Returns
    -------
    ndarray of intp, shape (N, window_frames)
        Indices into the N frame sets.
    """
    sessions = np.asarray(session_of)
    t = np.asarray(time_s, dtype=np.float64)
    if sessions.shape != t.shape:
        raise InputError(
            f"session_of and time_s must have the same shape, got {sessions.shape} and {t.shape}"
        )
    out = np.empty((t.size, window_frames), dtype=np.intp)
    starts = np.flatnonzero(np.r_[True, sessions[1:] != sessions[:-1]]) if t.size else np.zeros(0)
    bounds = [*(int(a) for a in starts), t.size]
    for a, b in itertools.pairwise(bounds):
        out[a:b] = a + window_indices(t[a:b], window_frames, interval_s)
    return out
