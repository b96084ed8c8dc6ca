"""Spatial parameters of each cycle: step length and width, stride length, gait speed.

Definitions (GAITRite's, Webster et al. 2005, Gait Posture 22:317–321, with the foot's rear
point as its reference: the heel where the data have it, else the ankle,
:func:`gaitlab.gait.feet.rear_foot`), for a cycle of side *i* ending with the heel strike at *t₁*:

* ``step_length_m``: distance along the local heading from the contralateral heel to the
  ipsilateral heel at *t₁*;
* ``step_width_m``: distance between the two heels at *t₁* perpendicular to the heading, in
  the horizontal plane;
* ``stride_length_m``: the ipsilateral heel's displacement over the cycle in the world.
  Overground (lab frame) it is measured directly (horizontal distance between the heel's
  positions at the two heel strikes). In a frame that travels with the subject (the walker
  frame, a treadmill) the heel's two positions are carried into the world by the walker's
  pose, integrated from its odometry (forward speed, yaw rate) when it is given — the
  straight-line distance, on a curve too; without odometry the stride is the sum of the
  cycle's two step lengths (the contralateral step ending inside the cycle and the ipsilateral
  one ending it), exact for steady straight walking, longer than the chord on a curve
  (measured on a simulated corner: docs/metrics-validation.md);
* ``speed_m_s``: the walker's mean forward speed over the cycle (odometry) when given, else
  stride length / stride time.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from gaitlab import skeleton
from gaitlab.errors import InputError
from gaitlab.gait.feet import rear_foot
from gaitlab.gait.frames import LocalFrame

__all__ = ["Odometry", "spatial_parameters"]

KP = skeleton.KEYPOINT_INDEX

_ODOM_VX = ("linear_x_m_s", "vx_m_s", "twist_linear_x", "linear_x", "vx")
_ODOM_VY = ("linear_y_m_s", "vy_m_s", "twist_linear_y", "linear_y", "vy")
_ODOM_WZ = ("angular_z_rad_s", "wz_rad_s", "twist_angular_z", "angular_z", "wz")


class Odometry:
    """The walker's odometry: forward speed (lateral speed, yaw rate) in the walker frame.

    Parameters
    ----------
    table : DataFrame
        ``time_s`` on the trajectories' time base and the forward speed, m/s, in one of the
        columns ``linear_x_m_s`` (preferred), ``vx_m_s``, ``twist_linear_x``, ``linear_x``,
        ``vx``; optionally the lateral speed (to the walker's left +), m/s, in
        ``linear_y_m_s`` (or ``vy_m_s``, ``twist_linear_y``, ``linear_y``, ``vy``: a walker
        frame whose origin is not on the axle of its turns moves sideways when it turns) and
        the yaw rate, rad/s, in ``angular_z_rad_s`` (or ``wz_rad_s``, ``twist_angular_z``,
        ``angular_z``, ``wz``).
    """

    def __init__(self, table: pd.DataFrame, /) -> None:
        if "time_s" not in table:
            raise InputError("odometry lacks a time_s column")
        vx = next((c for c in _ODOM_VX if c in table), None)
        if vx is None:
            raise InputError(
                f"odometry lacks a forward-speed column (one of {', '.join(_ODOM_VX)}); "
                f"found {', '.join(map(str, table.columns))}"
            )
        order = np.argsort(table["time_s"].to_numpy(np.float64))
        self.time_s = table["time_s"].to_numpy(np.float64)[order]
        if len(self.time_s) < 2:
            raise InputError("odometry has fewer than 2 samples")
        self.vx_m_s = table[vx].to_numpy(np.float64)[order]
        wz = next((c for c in _ODOM_WZ if c in table), None)
        self.wz_rad_s = table[wz].to_numpy(np.float64)[order] if wz else None
        dt = np.diff(self.time_s)
        self._dist = np.concatenate(
            [[0.0], np.cumsum(0.5 * dt * (self.vx_m_s[1:] + self.vx_m_s[:-1]))]
        )
        self._yaw = (
            np.concatenate([[0.0], np.cumsum(0.5 * dt * (self.wz_rad_s[1:] + self.wz_rad_s[:-1]))])
            if self.wz_rad_s is not None
            else None
        )

        vy = next((c for c in _ODOM_VY if c in table), None)
        lateral = table[vy].to_numpy(np.float64)[order] if vy else np.zeros_like(self.vx_m_s)
        yaw = self._yaw if self._yaw is not None else np.zeros_like(self.time_s)
        vx_w = self.vx_m_s * np.cos(yaw) - lateral * np.sin(yaw)
        vy_w = self.vx_m_s * np.sin(yaw) + lateral * np.cos(yaw)
        self._xy = np.stack(
            [
                np.concatenate([[0.0], np.cumsum(0.5 * dt * (vx_w[1:] + vx_w[:-1]))]),
                np.concatenate([[0.0], np.cumsum(0.5 * dt * (vy_w[1:] + vy_w[:-1]))]),
            ],
            axis=1,
        )
        self._yaw_or_zero = yaw

    def to_world(self, t: np.ndarray, forward_m: np.ndarray, left_m: np.ndarray) -> np.ndarray:
        """Walker-frame horizontal positions at times ``t`` in the odometry's world, (n, 2) m.

        The walker's pose is integrated from its forward and lateral speed and yaw rate
        (trapezoids), from the pose (0, 0, 0) at the first odometry sample.
        """
        x = np.interp(t, self.time_s, self._xy[:, 0])
        y = np.interp(t, self.time_s, self._xy[:, 1])
        th = np.interp(t, self.time_s, self._yaw_or_zero)
        c, s = np.cos(th), np.sin(th)
        return np.stack([x + c * forward_m - s * left_m, y + s * forward_m + c * left_m], axis=1)

    def covers(self, a: float, b: float) -> bool:
        """Whether the odometry spans [a, b]."""
        return bool(self.time_s[0] <= a and b <= self.time_s[-1])

    def distance_m(self, a: float, b: float) -> float:
        """Forward distance travelled between two times, m (trapezoidal integral)."""
        return float(np.interp(b, self.time_s, self._dist) - np.interp(a, self.time_s, self._dist))

    def yaw_change_deg(self, a: float, b: float) -> float:
        """Absolute yaw change between two times, degrees (NaN without a yaw rate)."""
        if self._yaw is None:
            return np.nan
        return abs(
            float(
                np.degrees(
                    np.interp(b, self.time_s, self._yaw) - np.interp(a, self.time_s, self._yaw)
                )
            )
        )


def _at(time_s: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Positions (n_frames, 3) linearly interpolated at times ``t`` (NaN outside/at NaN)."""
    out = np.full((len(t), 3), np.nan)
    ok = np.isfinite(t)
    if not ok.any():
        return out
    for k in range(3):
        out[ok, k] = np.interp(t[ok], time_s, values[:, k], left=np.nan, right=np.nan)
    return out


def _frame_index(time_s: np.ndarray, t: np.ndarray) -> np.ndarray:
    idx = np.searchsorted(time_s, np.where(np.isfinite(t), t, time_s[0]))
    return np.clip(idx, 0, len(time_s) - 1)


def spatial_parameters(
    cycles: pd.DataFrame,
    time_s: np.ndarray,
    keypoints_m: np.ndarray,
    frame: LocalFrame,
    /,
    *,
    odometry: Odometry | None = None,
) -> tuple[dict[str, np.ndarray], str, str]:
    """Step length, step width, stride length and speed of each cycle.

    Parameters
    ----------
    cycles : DataFrame
        From :func:`gaitlab.gait.cycles.cycle_timing`.
    time_s : ndarray, shape (n_frames,)
    keypoints_m : ndarray, shape (n_frames, 19, 3)
    frame : LocalFrame
    odometry : Odometry, optional

    Returns
    -------
    values : dict of str to ndarray, shape (n_cycles,)
        ``step_length_m, step_width_m, stride_length_m, speed_m_s``.
    speed_source : str
        ``"odometry"`` or ``"stride"``.
    stride_method : str
        How the stride length was measured (for the summary).
    """
    n = len(cycles)
    out = {
        k: np.full(n, np.nan)
        for k in ("step_length_m", "step_width_m", "stride_length_m", "speed_m_s")
    }
    if n == 0:
        return out, "stride", "none"
    start = cycles["start_s"].to_numpy(np.float64)
    end = cycles["end_s"].to_numpy(np.float64)
    contra = cycles["contra_hs_s"].to_numpy(np.float64)
    sides = cycles["side"].to_numpy(str)
    heel: dict[str, np.ndarray] = {
        s: rear_foot(keypoints_m, s) for s in skeleton.SIDES
    }
    fwd_end = frame.forward[_frame_index(time_s, end)]
    left_end = frame.left[_frame_index(time_s, end)]
    fwd_c = frame.forward[_frame_index(time_s, contra)]
    vertical = frame.vertical
    use_odom = odometry is not None and not frame.travelling
    for s in skeleton.SIDES:
        o = "right" if s == "left" else "left"
        sel = sides == s
        hi_end = _at(time_s, heel[s], end[sel])
        hc_end = _at(time_s, heel[o], end[sel])
        d = hi_end - hc_end
        out["step_length_m"][sel] = np.einsum("ij,ij->i", d, fwd_end[sel])
        out["step_width_m"][sel] = np.abs(np.einsum("ij,ij->i", d, left_end[sel]))
        if frame.travelling:
            hi_start = _at(time_s, heel[s], start[sel])
            disp = hi_end - hi_start
            disp -= np.outer(disp @ vertical, vertical)
            out["stride_length_m"][sel] = np.linalg.norm(disp, axis=1)
        elif use_odom:
            assert odometry is not None
            hi_start = _at(time_s, heel[s], start[sel])
            fwd_start = frame.forward[_frame_index(time_s, start)][sel]
            left_start = frame.left[_frame_index(time_s, start)][sel]
            w0 = odometry.to_world(
                start[sel],
                np.einsum("ij,ij->i", hi_start, fwd_start),
                np.einsum("ij,ij->i", hi_start, left_start),
            )
            w1 = odometry.to_world(
                end[sel],
                np.einsum("ij,ij->i", hi_end, fwd_end[sel]),
                np.einsum("ij,ij->i", hi_end, left_end[sel]),
            )
            covered = np.array(
                [odometry.covers(a, b) for a, b in zip(start[sel], end[sel], strict=True)]
            )
            out["stride_length_m"][sel] = np.where(covered, np.linalg.norm(w1 - w0, axis=1), np.nan)
        else:
            # The contralateral step: from the ipsilateral heel to the contralateral heel at
            # the contralateral heel strike inside the cycle.
            hc_c = _at(time_s, heel[o], contra[sel])
            hi_c = _at(time_s, heel[s], contra[sel])
            step_c = np.einsum("ij,ij->i", hc_c - hi_c, fwd_c[sel])
            out["stride_length_m"][sel] = step_c + out["step_length_m"][sel]
    stride_time = end - start
    if use_odom:
        assert odometry is not None
        out["speed_m_s"] = np.array(
            [
                odometry.distance_m(a, b) / (b - a) if odometry.covers(a, b) else np.nan
                for a, b in zip(start, end, strict=True)
            ]
        )
        return out, "odometry", "heel displacement in the world (walker pose from odometry)"
    out["speed_m_s"] = out["stride_length_m"] / stride_time
    if frame.travelling:
        method = "heel displacement in the lab frame"
    else:
        method = "sum of the cycle's two step lengths (no odometry)"
    return out, "stride", method
