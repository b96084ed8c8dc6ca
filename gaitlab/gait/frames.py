"""Vertical, progression and local heading found from the keypoints themselves.

The metrics engine gets keypoints in one of three kinds of frame: the walker frame (the user
stays behind the walker, stance feet slide backwards at walker speed), a lab frame of an
overground trial (the pelvis travels), or a lab frame on a treadmill (the pelvis stays, the feet
slide backwards at belt speed). None of them is assumed; this module finds

* the **vertical**: the mean direction from the feet up to the pelvis, snapped to the nearest
  coordinate axis when within 20° of it (every frame we know has an axis-aligned vertical);
* the **progression**: the mean heel→toe direction of both feet in the horizontal plane
  (toe-out angles of the two feet cancel), snapped to an axis the same way;
* whether the pelvis **travels** (overground) or stays (walker frame, treadmill);
* the **local heading** per frame: the smoothed horizontal pelvis velocity when the pelvis
  travels (a corner turns it), else the fixed progression (the walker frame turns with the
  walker; a treadmill does not turn).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import uniform_filter1d

from gaitlab import skeleton
from gaitlab.errors import MetricsError
from gaitlab.gait.feet import rear_foot

__all__ = ["LocalFrame", "axis_name", "find_local_frame", "stance_foot_turn_deg"]

_SNAP_DEG = 20.0
_TRAVEL_SPEED_M_S = 0.15
_HEADING_WINDOW_S = 1.0

KP = skeleton.KEYPOINT_INDEX


def axis_name(vector: np.ndarray, /) -> str:
    """Describe a unit vector: ``'+z'`` when axis-aligned, else ``'(0.71, 0.71, 0.00)'``."""
    v = np.asarray(vector, dtype=np.float64)
    k = int(np.argmax(np.abs(v)))
    if abs(abs(v[k]) - 1.0) < 1e-9:
        return ("+" if v[k] > 0 else "-") + skeleton.AXES[k]
    return "(" + ", ".join(f"{c:.2f}" for c in v) + ")"


def _snap(vector: np.ndarray) -> np.ndarray:
    v = vector / np.linalg.norm(vector)
    k = int(np.argmax(np.abs(v)))
    if np.degrees(np.arccos(min(1.0, abs(v[k])))) <= _SNAP_DEG:
        out = np.zeros(3)
        out[k] = np.sign(v[k])
        return out
    return v


@dataclass(frozen=True)
class LocalFrame:
    """The frame the metrics are computed in.

    Attributes
    ----------
    vertical : ndarray, shape (3,)
        Unit vector up, in the input frame.
    progression : ndarray, shape (3,)
        Unit vector of the mean walking direction, horizontal.
    forward : ndarray, shape (n_frames, 3)
        Local heading per frame (horizontal unit vectors).
    left : ndarray, shape (n_frames, 3)
        ``vertical × forward``.
    travelling : bool
        True when the pelvis travels (overground lab data); False in the walker frame or on a
        treadmill, where the stance foot slides backwards instead.
    pelvis_speed_m_s : float
        Median horizontal pelvis speed in the input frame.
    """

    vertical: np.ndarray
    progression: np.ndarray
    forward: np.ndarray
    left: np.ndarray
    travelling: bool
    pelvis_speed_m_s: float

    def describe(self) -> dict[str, object]:
        """Plain-data description for the summary."""
        return {
            "vertical": axis_name(self.vertical),
            "progression": axis_name(self.progression),
            "pelvis_travels": self.travelling,
            "frame_kind": "overground (pelvis travels)"
            if self.travelling
            else "stationary pelvis (walker frame or treadmill)",
            "median_pelvis_speed_m_s": round(self.pelvis_speed_m_s, 4),
        }

    def heading_change_deg(self, i0: int, i1: int) -> float:
        """Absolute change of the local heading between two frame indices, degrees."""
        a, b = self.forward[i0], self.forward[i1]
        cross = float(np.dot(np.cross(a, b), self.vertical))
        return abs(float(np.degrees(np.arctan2(cross, float(np.dot(a, b))))))


def smooth_nan(x: np.ndarray, size: int) -> np.ndarray:
    """Moving average along axis 0 that ignores NaN (NaN where a window has no data)."""
    valid = ~np.isnan(x)
    num = uniform_filter1d(np.where(valid, x, 0.0), size, axis=0, mode="nearest")
    den = uniform_filter1d(valid.astype(np.float64), size, axis=0, mode="nearest")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 1e-9, num / np.maximum(den, 1e-12), np.nan)


def find_local_frame(
    time_s: np.ndarray, keypoints_m: np.ndarray, /, *, source: str = "trajectories"
) -> LocalFrame:
    """Find vertical, progression, travel and local heading of a walking trial.

    Parameters
    ----------
    time_s : ndarray, shape (n_frames,)
    keypoints_m : ndarray, shape (n_frames, 19, 3)
        Any right-handed frame in metres; NaN where missing.
    source : str
        Name for error messages.

    Returns
    -------
    LocalFrame

    Raises
    ------
    MetricsError
        When the pelvis, heels or toes are never seen together.
    """
    kp = keypoints_m
    left, right = rear_foot(kp, "left"), rear_foot(kp, "right")
    feet = np.stack([left, right, kp[:, KP["l_toe"]], kp[:, KP["r_toe"]]], axis=1)
    with warnings.catch_warnings():  # all-NaN is the error below, not a warning
        warnings.simplefilter("ignore", RuntimeWarning)
        up_vectors = kp[:, KP["pelvis"]] - np.nanmean(feet, axis=1)
        up_mean = np.nanmean(up_vectors, axis=0)
    if not np.all(np.isfinite(up_mean)) or np.linalg.norm(up_mean) < 0.2:
        raise MetricsError(
            f"{source}: cannot find the vertical (pelvis and feet are never seen together "
            "or lie less than 0.2 m apart)"
        )
    vertical = _snap(up_mean)
    foot_dirs = np.concatenate(
        [kp[:, KP["l_toe"]] - left, kp[:, KP["r_toe"]] - right]
    )
    foot_dirs = foot_dirs - np.outer(foot_dirs @ vertical, vertical)
    norms = np.linalg.norm(foot_dirs, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        units = foot_dirs / norms
    prog_mean = np.nanmean(units, axis=0)
    if not np.all(np.isfinite(prog_mean)) or np.linalg.norm(prog_mean) < 0.3:
        raise MetricsError(
            f"{source}: cannot find the walking direction (heel→toe directions missing or "
            "inconsistent)"
        )
    prog_mean = prog_mean - np.dot(prog_mean, vertical) * vertical
    progression = _snap(prog_mean)
    progression = progression - np.dot(progression, vertical) * vertical
    progression /= np.linalg.norm(progression)

    n = len(time_s)
    dt = float(np.nanmedian(np.diff(time_s))) if n > 1 else 1.0
    pelvis = kp[:, KP["pelvis"]]
    horiz = pelvis - np.outer(pelvis @ vertical, vertical)
    window = max(3, round(_HEADING_WINDOW_S / dt) | 1)
    smooth = smooth_nan(horiz, window)
    velocity = np.gradient(smooth, time_s, axis=0) if n > 2 else np.zeros_like(smooth)
    speed = np.linalg.norm(velocity, axis=1)
    pelvis_speed = float(np.nanmedian(speed)) if np.isfinite(speed).any() else 0.0
    travelling = pelvis_speed > _TRAVEL_SPEED_M_S
    if travelling:
        forward = velocity.copy()
        slow = ~(speed > 0.5 * _TRAVEL_SPEED_M_S)
        forward[slow] = np.nan
        # Walking backwards is not a case we meet: orient the heading with the feet.
        with np.errstate(invalid="ignore"):
            forward /= np.linalg.norm(forward, axis=1, keepdims=True)
        ok = np.isfinite(forward).all(axis=1)
        if ok.any():
            idx = np.arange(n)
            for k in range(3):
                forward[~ok, k] = np.interp(idx[~ok], idx[ok], forward[ok, k])
            forward /= np.linalg.norm(forward, axis=1, keepdims=True)
        else:
            forward[:] = progression
        if np.nanmean(forward @ progression) < 0:
            forward = -forward
    else:
        forward = np.tile(progression, (n, 1))
    left = np.cross(vertical[None, :], forward)
    return LocalFrame(
        vertical=vertical,
        progression=progression,
        forward=forward,
        left=left,
        travelling=bool(travelling),
        pelvis_speed_m_s=pelvis_speed,
    )


def stance_foot_turn_deg(
    time_s: np.ndarray,
    keypoints_m: np.ndarray,
    frame: LocalFrame,
    side: str,
    start_s: np.ndarray,
    end_s: np.ndarray,
    /,
) -> np.ndarray:
    """Turn of the body over each cycle, estimated from the stance foot, degrees (unsigned).

    In a frame that turns with the subject (the walker frame) a corner does not show in the
    heading; but a planted foot stays fixed in the world, so in that frame it rotates by the
    frame's own turn. The heel→toe direction of the cycle's foot is compared between 12 % and
    38 % of the cycle (foot flat: after the heel rocker, before heel off) and the rotation is
    scaled to the whole cycle.

    Parameters
    ----------
    side : str
        The cycles' side (its foot is in stance at the start of the cycle).
    start_s, end_s : ndarray, shape (n_cycles,)

    Returns
    -------
    ndarray, shape (n_cycles,)
        NaN where the foot is missing at either instant.
    """
    p = skeleton.SIDE_PREFIX[side]
    foot = keypoints_m[:, KP[p + "toe"]] - rear_foot(keypoints_m, side)
    a_frac, b_frac = 0.12, 0.38
    ta = start_s + a_frac * (end_s - start_s)
    tb = start_s + b_frac * (end_s - start_s)

    def at(t: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(t, time_s, foot[:, k]) for k in range(3)], axis=1)

    fa, fb = at(ta), at(tb)
    fa = fa - np.outer(fa @ frame.vertical, frame.vertical)
    fb = fb - np.outer(fb @ frame.vertical, frame.vertical)
    cross = np.cross(fa, fb) @ frame.vertical
    dot = np.einsum("ij,ij->i", fa, fb)
    turn = np.abs(np.degrees(np.arctan2(cross, dot)))
    return turn / (b_frac - a_frac)
