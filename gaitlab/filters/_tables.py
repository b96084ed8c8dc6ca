"""Converting between trajectory tables and (time, signal) arrays for the filters."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from gaitlab.errors import InputError
from gaitlab.skeleton import AXES, KEYPOINTS, TIME_COLUMN


@dataclass(frozen=True)
class _Meta:
    table: pd.DataFrame | None
    columns: list[str]


def as_signal(
    track: pd.DataFrame | np.ndarray, /, *, time_s: np.ndarray | None, what: str
) -> tuple[np.ndarray, np.ndarray, _Meta]:
    """Return ``(time_s, signal, meta)``; signal has time as its first axis (float64, a copy)."""
    if isinstance(track, pd.DataFrame):
        coord = [f"{k}_{a}" for k in KEYPOINTS for a in AXES]
        columns = [c for c in coord if c in track.columns]
        if not columns:
            raise InputError(
                f"{what}: table has no keypoint coordinate columns "
                "(expected {keypoint}_x/_y/_z of gaitlab.skeleton)"
            )
        if time_s is None:
            if TIME_COLUMN not in track.columns:
                raise InputError(f"{what}: table has no {TIME_COLUMN} column")
            time_s = track[TIME_COLUMN].to_numpy(dtype=np.float64)
        signal = track[columns].to_numpy(dtype=np.float64, copy=True)
        meta = _Meta(table=track, columns=columns)
    else:
        signal = np.array(track, dtype=np.float64, copy=True)
        if signal.ndim == 0:
            raise InputError(f"{what}: expected an array with time as its first axis")
        if time_s is None:
            raise InputError(f"{what}: an array needs time_s (one time per row, s)")
        meta = _Meta(table=None, columns=[])
    t = np.asarray(time_s, dtype=np.float64)
    if t.shape != (signal.shape[0],):
        raise InputError(f"{what}: time_s must have shape ({signal.shape[0]},), got {t.shape}")
    if not np.all(np.isfinite(t)):
        raise InputError(f"{what}: time_s has non-finite values")
    if t.size > 1 and not np.all(np.diff(t) > 0):
        raise InputError(f"{what}: time_s must increase strictly")
    return t, signal, meta


def from_signal(signal: np.ndarray, meta: _Meta, /) -> pd.DataFrame | np.ndarray:
    """Put a filtered signal back into the input's form (a new table or the array)."""
    if meta.table is None:
        return signal
    out = meta.table.copy()
    out[meta.columns] = signal
    return out
