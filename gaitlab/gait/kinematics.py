"""Joint and segment angles from the keypoints, and their time-normalised curves.

Conventions (clinical, after the ISB recommendations and Plug-in Gait's output sign), written
once here and quoted in the report's method section. Every angle is in degrees, computed in
the local frame of :mod:`gaitlab.gait.frames` (forward = local heading, up = vertical,
left = up × forward); sagittal angles use the projections of the segments on the
forward–up plane.

``hip_flexion_deg``
    The thigh against the *pelvis* (Plug-in Gait's hip angle): it needs a pelvis frame, which
    keypoints do not give (no ASIS or PSIS), so it is NaN here; a Plug-in Gait trial gets it from
    its markers (:mod:`gaitlab.gait.plugin_gait`, ``summary.json``'s ``angle_model``).
``pelvic_tilt_deg``, ``pelvic_rotation_deg``, ``hip_adduction_deg``, ``hip_rotation_deg``,
``foot_progression_deg``
    Plug-in Gait's, where a file's markers give them; NaN from keypoints
    (:data:`gaitlab.skeleton.MARKER_MODEL_CURVES`).
``thigh_inclination_deg``
    Thigh (hip → knee) against the downward vertical, sagittal; flexion (knee forward) +: a
    thigh angle, as :mod:`gaitlab.simulate.truth` defines it, on every path. It is the hip
    angle less the pelvis's anterior tilt (≈ 10° in walking): the norms give it as Plug-in
    Gait's hip flexion less pelvic tilt (:func:`gaitlab.report.norms.convert_schwartz`).
``knee_flexion_deg``
    Angle between the thigh (hip → knee) and the shank (knee → ankle joint centre), in 3D (as
    :func:`gaitlab.simulate.truth.knee_flexion_deg`); 0° = straight, flexion +.
``ankle_dorsiflexion_deg``
    Foot (ankle → toe) against the shank (knee → ankle), sagittal; 0° = foot perpendicular to
    the shank, dorsiflexion +. Plug-in Gait's foot axis is the same ankle → toe line, less a
    static offset measured on the subject standing (none without a static trial), so expect
    a constant offset against a lab's Plug-in Gait output.
``pelvic_obliquity_deg``
    Line between the hip centres against the horizontal, frontal; per side, + when that
    side's hip is higher (Plug-in Gait: pelvis up on that side).
``trunk_inclination_sagittal_deg``
    Pelvis → neck line against the vertical, sagittal; forward lean +.
``trunk_inclination_frontal_deg``
    Pelvis → neck line against the vertical, frontal; + when the neck is to the subject's
    left of the pelvis (a lean towards the left, +y of the walker frame), as
    :mod:`gaitlab.simulate.truth` defines it.
``shoulder_flexion_deg``
    Upper arm (shoulder → elbow) against the trunk (neck → pelvis), sagittal; flexion
    (arm forward) +.
``elbow_flexion_deg``
    Angle between upper arm and forearm (elbow → wrist) in 3D; 0° = straight, flexion +.

Against Plug-in Gait on real C3D files (gaitlab's angles from the markers mapped by
:func:`gaitlab.gait.motion.mocap_to_keypoints`; ``examples/metrics_c3d_validation.py``) the thigh
inclination reads lower than the hip angle by the pelvic tilt, and the knee and ankle depend
on how the file's ankle joint centre was built (the file's own, the malleoli's midpoint, or the
lateral marker); the offsets, RMSE and ROM differences: docs/metrics-validation.md.
"""

from __future__ import annotations

from typing import Final

import numpy as np
from scipy.interpolate import CubicSpline

from gaitlab import skeleton
from gaitlab.gait.frames import LocalFrame

__all__ = [
    "ANGLE_KEYPOINTS",
    "ANGLE_VARIABLES",
    "N_PCT",
    "angle_keypoints",
    "joint_angles",
    "normalise_cycle",
    "resample_cycles",
]

ANGLE_VARIABLES: Final[tuple[str, ...]] = skeleton.CURVE_VARIABLES
"""Variables of the curves table, in report order."""

N_PCT: Final[int] = 101
"""Samples of a time-normalised cycle: 0, 1, …, 100 % of the cycle."""


KP = skeleton.KEYPOINT_INDEX

ANGLE_KEYPOINTS: Final[dict[str, tuple[str, ...]]] = {
    "thigh_inclination_deg": ("{s}hip", "{s}knee"),
    "knee_flexion_deg": ("{s}hip", "{s}knee", "{s}ankle"),
    "ankle_dorsiflexion_deg": ("{s}knee", "{s}ankle", "{s}toe"),
    "pelvic_obliquity_deg": ("l_hip", "r_hip"),
    "trunk_inclination_sagittal_deg": ("pelvis", "neck"),
    "trunk_inclination_frontal_deg": ("pelvis", "neck"),
    "shoulder_flexion_deg": ("pelvis", "neck", "{s}shoulder", "{s}elbow"),
    "elbow_flexion_deg": ("{s}shoulder", "{s}elbow", "{s}wrist"),
}
"""The keypoints :func:`joint_angles` computes each angle from (``{s}`` = the side's prefix,
``l_`` or ``r_``). The marker-model curves (:data:`gaitlab.skeleton.MARKER_MODEL_CURVES`) rest on
no keypoint: they come from a file's markers or not at all."""


def angle_keypoints(variable: str, side: str, /) -> tuple[str, ...]:
    """The keypoints ``variable`` of ``side`` is computed from (:data:`ANGLE_KEYPOINTS`)."""
    prefix = skeleton.SIDE_PREFIX[side]
    return tuple(name.format(s=prefix) for name in ANGLE_KEYPOINTS.get(variable, ()))


def _dot(v: np.ndarray, axis: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", v, np.broadcast_to(axis, v.shape))


def _sagittal_from_down(v: np.ndarray, frame: LocalFrame) -> np.ndarray:
    """Sagittal angle of a segment vector from straight down, forward +, degrees."""
    return np.degrees(np.arctan2(_dot(v, frame.forward), -_dot(v, frame.vertical)))


def _angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between row vectors in 3D, degrees (0 when parallel)."""
    cos = _dot(a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def joint_angles(kp: np.ndarray, frame: LocalFrame, /) -> dict[str, dict[str, np.ndarray]]:
    """Angles of every frame, per variable and side.

    Parameters
    ----------
    kp : ndarray, shape (n_frames, 19, 3)
        Keypoints, m, NaN where missing.
    frame : LocalFrame

    Returns
    -------
    dict
        ``variable → side → ndarray (n_frames,)``, degrees, variables as
        :data:`ANGLE_VARIABLES`; midline variables (trunk) have the same values for both
        sides.
    """
    pelvis, neck = kp[:, KP["pelvis"]], kp[:, KP["neck"]]
    trunk = neck - pelvis
    trunk_sag = np.degrees(np.arctan2(_dot(trunk, frame.forward), _dot(trunk, frame.vertical)))
    trunk_front = np.degrees(np.arctan2(_dot(trunk, frame.left), _dot(trunk, frame.vertical)))
    out: dict[str, dict[str, np.ndarray]] = {v: {} for v in ANGLE_VARIABLES}
    for side in skeleton.SIDES:
        p = skeleton.SIDE_PREFIX[side]
        other = skeleton.SIDE_PREFIX["right" if side == "left" else "left"]
        hip, knee, ankle, toe = (kp[:, KP[p + j]] for j in ("hip", "knee", "ankle", "toe"))
        shoulder, elbow, wrist = (kp[:, KP[p + j]] for j in ("shoulder", "elbow", "wrist"))
        thigh = _sagittal_from_down(knee - hip, frame)
        shank = _sagittal_from_down(ankle - knee, frame)
        foot = toe - ankle
        foot_up = np.degrees(np.arctan2(_dot(foot, frame.vertical), _dot(foot, frame.forward)))
        arm = _sagittal_from_down(elbow - shoulder, frame)
        across = hip - kp[:, KP[other + "hip"]]
        rise = _dot(across, frame.vertical)
        flat = np.linalg.norm(across - rise[:, None] * frame.vertical, axis=1)
        for variable in skeleton.MARKER_MODEL_CURVES:  # no pelvis or foot frame
            out[variable][side] = np.full(len(kp), np.nan)
        out["thigh_inclination_deg"][side] = thigh
        out["knee_flexion_deg"][side] = _angle_between(knee - hip, ankle - knee)
        out["ankle_dorsiflexion_deg"][side] = foot_up - shank
        out["pelvic_obliquity_deg"][side] = np.degrees(np.arctan2(rise, flat))
        out["trunk_inclination_sagittal_deg"][side] = trunk_sag
        out["trunk_inclination_frontal_deg"][side] = trunk_front
        out["shoulder_flexion_deg"][side] = arm + trunk_sag
        out["elbow_flexion_deg"][side] = _angle_between(elbow - shoulder, wrist - elbow)
    return out


def resample_cycles(
    time_s: np.ndarray,
    values: np.ndarray,
    start_s: np.ndarray,
    end_s: np.ndarray,
    /,
    *,
    n_samples: int = N_PCT,
) -> np.ndarray:
    """Resample many cycles of a signal at ``n_samples`` instants from 0 to 100 % each.

    One cubic spline per NaN-free stretch of the signal (at 30 fps linear interpolation clips
    the sharp swing peak of the knee by several degrees, a cubic does not), evaluated at every
    cycle's instants at once; instants outside a NaN-free stretch are NaN. Stretches of two or
    three frames are interpolated linearly.

    Parameters
    ----------
    time_s : ndarray, shape (n_frames,)
    values : ndarray, shape (n_frames,)
    start_s, end_s : ndarray, shape (n_cycles,)

    Returns
    -------
    ndarray, shape (n_cycles, n_samples)
    """
    start_s = np.atleast_1d(np.asarray(start_s, dtype=np.float64))
    end_s = np.atleast_1d(np.asarray(end_s, dtype=np.float64))
    frac = np.linspace(0.0, 1.0, n_samples)
    query = start_s[:, None] + (end_s - start_s)[:, None] * frac[None, :]
    out = np.full(query.shape, np.nan)
    ok = np.isfinite(values)
    if ok.sum() < 2 or len(start_s) == 0:
        return out
    edges = np.diff(np.concatenate([[0], ok.astype(np.int8), [0]]))
    flat_q = query.ravel()
    flat_out = out.ravel()
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        if b - a < 2:
            continue
        t, v = time_s[a:b], values[a:b]
        inside = (flat_q >= t[0] - 1e-9) & (flat_q <= t[-1] + 1e-9)
        if not inside.any():
            continue
        if b - a >= 4:
            flat_out[inside] = CubicSpline(t, v, bc_type="not-a-knot")(flat_q[inside])
        else:
            flat_out[inside] = np.interp(flat_q[inside], t, v)
    return flat_out.reshape(query.shape)


def normalise_cycle(
    time_s: np.ndarray,
    values: np.ndarray,
    start_s: float,
    end_s: float,
    /,
    *,
    n_samples: int = N_PCT,
) -> np.ndarray:
    """Resample one cycle at ``n_samples`` instants from 0 to 100 % (see :func:`resample_cycles`).

    Returns
    -------
    ndarray, shape (n_samples,)
    """
    i0 = max(0, int(np.searchsorted(time_s, start_s)) - 3)
    i1 = min(len(time_s), int(np.searchsorted(time_s, end_s)) + 3)
    return resample_cycles(
        time_s[i0:i1], values[i0:i1], np.array([start_s]), np.array([end_s]), n_samples=n_samples
    )[0]
