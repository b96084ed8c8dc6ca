"""The skeleton, the frames and the table layouts that every stage of gaitlab shares.

This is the one place where the 19 keypoints, their 18 connections, the left/right pairs, the
coordinate-frame names and the column layout of the trajectory and event tables are defined
(see docs/design.md, "Skeleton", "Frames and units" and "Data between stages"). Every other module
imports them from here; none redefines them.

Keypoint order is the order of arrays and CSV columns everywhere::

    0 pelvis      6 l_shoulder  12 r_toe
    1 mid_spine   7 l_elbow     13 l_hip
    2 neck        8 l_wrist     14 l_knee
    3 r_shoulder  9 r_hip       15 l_ankle
    4 r_elbow    10 r_knee      16 l_toe
    5 r_wrist    11 r_ankle     17 r_heel
                                18 l_heel

One anatomical meaning per name, on every path (motion capture, the simulator's truth, the pose
pipeline):

``*_hip``, ``*_knee``, ``*_ankle``
    Joint centres: the hip, knee and ankle (talocrural) joint centres. The ankle is the shank's
    distal end.
``*_toe``
    The forefoot's tip point on the foot's long axis (toe marker, the second metatarsal head,
    the simulated foot's toe point).
``*_heel``
    The calcaneus: the back of the heel (a heel marker, the simulated foot's heel point).

The pose models give the first 17 (:data:`POSE_KEYPOINTS`): they have no calcaneus, so a pose
session's heels are NaN and the gait engine takes the foot's rear point from the ankle
(:func:`gaitlab.gait.feet.rear_foot`). Models and tables written before the ankle got its own
name called the same point ``*_heel`` (:data:`LEGACY_POSE_KEYPOINTS`,
:func:`upgrade_legacy_columns`).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Final, Literal

import numpy as np
import pandas as pd

from gaitlab.errors import InputError

KEYPOINTS: Final[tuple[str, ...]] = (
    "pelvis",
    "mid_spine",
    "neck",
    "r_shoulder",
    "r_elbow",
    "r_wrist",
    "l_shoulder",
    "l_elbow",
    "l_wrist",
    "r_hip",
    "r_knee",
    "r_ankle",
    "r_toe",
    "l_hip",
    "l_knee",
    "l_ankle",
    "l_toe",
    "r_heel",
    "l_heel",
)
"""Names of the 19 keypoints, in the order used everywhere."""

N_KEYPOINTS: Final[int] = len(KEYPOINTS)
KEYPOINT_INDEX: Final[dict[str, int]] = {name: i for i, name in enumerate(KEYPOINTS)}

POSE_KEYPOINTS: Final[tuple[str, ...]] = KEYPOINTS[:17]
"""The 17 keypoints the pose models give, in their output order (no calcaneus)."""
N_POSE_KEYPOINTS: Final[int] = len(POSE_KEYPOINTS)

LEGACY_POSE_KEYPOINTS: Final[tuple[str, ...]] = tuple(
    n.replace("_ankle", "_heel") for n in POSE_KEYPOINTS
)
"""The pose keypoints as models and tables named them before the ankle had its own name: the
same 17 points, the ankle joint called ``*_heel``."""

CONNECTIONS: Final[tuple[tuple[str, str], ...]] = (
    ("pelvis", "mid_spine"),
    ("mid_spine", "neck"),
    ("neck", "r_shoulder"),
    ("r_shoulder", "r_elbow"),
    ("r_elbow", "r_wrist"),
    ("neck", "l_shoulder"),
    ("l_shoulder", "l_elbow"),
    ("l_elbow", "l_wrist"),
    ("pelvis", "r_hip"),
    ("r_hip", "r_knee"),
    ("r_knee", "r_ankle"),
    ("r_ankle", "r_toe"),
    ("pelvis", "l_hip"),
    ("l_hip", "l_knee"),
    ("l_knee", "l_ankle"),
    ("l_ankle", "l_toe"),
    ("r_ankle", "r_heel"),
    ("l_ankle", "l_heel"),
)
"""The 18 connections (limb segments) as (proximal, distal) keypoint names."""

N_CONNECTIONS: Final[int] = len(CONNECTIONS)
CONNECTION_INDICES: Final[np.ndarray] = np.array(
    [(KEYPOINT_INDEX[a], KEYPOINT_INDEX[b]) for a, b in CONNECTIONS], dtype=np.intp
)
"""Connections as an integer array of shape (18, 2): (proximal index, distal index)."""

POSE_CONNECTIONS: Final[tuple[tuple[str, str], ...]] = CONNECTIONS[:16]
"""The 16 connections between pose keypoints (the 2D-Stage's limb fields, in their order)."""
N_POSE_CONNECTIONS: Final[int] = len(POSE_CONNECTIONS)
POSE_CONNECTION_INDICES: Final[np.ndarray] = CONNECTION_INDICES[:16]
"""Pose connections as an integer array of shape (16, 2)."""

Side = Literal["left", "right"]
SIDES: Final[tuple[Side, Side]] = ("left", "right")
SIDE_PREFIX: Final[dict[str, str]] = {"left": "l_", "right": "r_"}

LEFT_RIGHT_PAIRS: Final[tuple[tuple[str, str], ...]] = tuple(
    (name, "r_" + name[2:]) for name in KEYPOINTS if name.startswith("l_")
)
"""(left, right) keypoint-name pairs: shoulder, elbow, wrist, hip, knee, ankle, toe, heel."""

MIRROR_INDEX: Final[np.ndarray] = np.array(
    [
        KEYPOINT_INDEX[
            "r_" + n[2:] if n.startswith("l_") else "l_" + n[2:] if n.startswith("r_") else n
        ]
        for n in KEYPOINTS
    ],
    dtype=np.intp,
)
"""For each keypoint, the index of its left/right mirror (itself on the midline)."""


def keypoint_side(name: str) -> Side | None:
    """Return ``'left'``, ``'right'`` or ``None`` (midline) for a keypoint name."""
    if name.startswith("l_"):
        return "left"
    if name.startswith("r_"):
        return "right"
    return None


def side_keypoint(side: str, part: str) -> str:
    """The keypoint name of a body part on one side, e.g. ``('left', 'ankle') → 'l_ankle'``."""
    if side not in SIDE_PREFIX:
        raise InputError(f"side must be one of {', '.join(SIDES)}, got {side!r}")
    name = SIDE_PREFIX[side] + part
    if name not in KEYPOINT_INDEX:
        raise InputError(f"no keypoint {name!r} in the skeleton (known: {', '.join(KEYPOINTS)})")
    return name


SIDE_COLOURS: Final[dict[str, str]] = {"left": "#0072B2", "right": "#D55E00"}
"""The colour of each side wherever gaitlab draws one (report figures and stylesheet, the
overlay strip, the history): Okabe–Ito blue for left, vermillion for right, distinct under the
common colour-vision deficiencies and in greyscale (different lightness)."""
MIDLINE_COLOUR: Final[str] = "#A0A0A0"
"""The colour of midline keypoints (pelvis, mid-spine, neck) and their connections."""

KEYPOINT_GROUPS: Final[dict[str, tuple[str, ...]]] = {
    "trunk": ("pelvis", "mid_spine", "neck"),
    **{f"{part}s": (f"l_{part}", f"r_{part}")
       for part in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle", "toe", "heel")},
}
"""The keypoints by body part, for data quality (``run.json``'s ``mean_conf_by_group``): the
midline, then each left/right pair (trunk, shoulders, elbows, wrists, hips, knees, ankles, toes,
heels)."""
POSE_KEYPOINT_GROUPS: Final[dict[str, tuple[str, ...]]] = {
    group: names for group, names in KEYPOINT_GROUPS.items() if set(names) <= set(POSE_KEYPOINTS)
}
"""The groups of the pose keypoints (all but the heels): what a pose session's data quality
(``run.json``) reports."""


# --- frames -------------------------------------------------------------------------------

WALKER_FRAME: Final[str] = "walker"
"""Walker frame: origin on the floor below the posture camera, x forward, y left, z up (REP-103)."""
POSTURE_CAMERA: Final[str] = "posture_camera"
"""Upper camera (torso and arms); its optical frame is x right, y down, z forward."""
GAIT_CAMERA: Final[str] = "gait_camera"
"""Lower camera (legs and feet); its optical frame is x right, y down, z forward."""
CAMERAS: Final[tuple[str, str]] = (POSTURE_CAMERA, GAIT_CAMERA)
FRAMES: Final[tuple[str, ...]] = (WALKER_FRAME, POSTURE_CAMERA, GAIT_CAMERA)


GAIT_CAMERA_KEYPOINTS: Final[tuple[str, ...]] = (
    "r_knee", "r_ankle", "r_toe", "l_knee", "l_ankle", "l_toe",
)
CAMERA_KEYPOINTS: Final[dict[str, tuple[str, ...]]] = {
    POSTURE_CAMERA: tuple(k for k in POSE_KEYPOINTS if k not in GAIT_CAMERA_KEYPOINTS),
    GAIT_CAMERA: tuple(k for k in POSE_KEYPOINTS if k in GAIT_CAMERA_KEYPOINTS),
}
"""The pose keypoints each camera is meant to see: the posture camera the trunk, arms and hips,
the gait camera the knees and feet (the hip–knee connections cross between the two images)."""


def optical_frame_id(camera: str) -> str:
    """Return the ROS ``frame_id`` of a camera's optical frame (depth is registered to colour)."""
    if camera not in CAMERAS:
        raise InputError(f"camera must be one of {', '.join(CAMERAS)}, got {camera!r}")
    return f"{camera}_optical_frame"


# --- trajectory table ---------------------------------------------------------------------

TIME_COLUMN: Final[str] = "time_s"
AXES: Final[tuple[str, str, str]] = ("x", "y", "z")
PIXEL_AXES: Final[tuple[str, str]] = ("u", "v")


UNSEEN_CONF: Final[float] = 0.0
"""The confidence of a keypoint whose position in a trajectory table is an estimate the cameras
did not see (a gait-camera ankle at its image's top edge,
:func:`gaitlab.pose.keypoints.at_the_top_edge`): the gait events and steps use the position, the
joint angles leave it out (:func:`gaitlab.gait.compute_gait`). A keypoint missing altogether
is NaN, whatever its confidence."""


def trajectory_columns(keypoints: Sequence[str] = KEYPOINTS) -> list[str]:
    """Column names of a trajectory table: ``time_s``, then ``{name}_x/_y/_z/_conf`` each."""
    cols = [TIME_COLUMN]
    for name in keypoints:
        cols.extend([f"{name}_x", f"{name}_y", f"{name}_z", f"{name}_conf"])
    return cols


def keypoints_to_table(
    time_s: np.ndarray,
    keypoints_m: np.ndarray,
    /,
    *,
    conf: np.ndarray | None = None,
) -> pd.DataFrame:
    """Build a trajectory table from arrays.

    Parameters
    ----------
    time_s : ndarray, shape (n_frames,)
        Frame times in seconds.
    keypoints_m : ndarray, shape (n_frames, 19, 3)
        Keypoint positions in metres, in one named frame (the walker frame for trajectories).
        NaN marks a keypoint that is missing in a frame.
    conf : ndarray, shape (n_frames, 19), optional
        Confidence in [0, 1] per keypoint (:data:`UNSEEN_CONF` with a position: an unseen
        estimate); 1 where a keypoint is present and 0 where it is NaN when not given.

    Returns
    -------
    DataFrame
        Columns as :func:`trajectory_columns`.
    """
    time_s = np.asarray(time_s, dtype=np.float64)
    kp = np.asarray(keypoints_m, dtype=np.float64)
    if kp.ndim != 3 or kp.shape[1:] != (N_KEYPOINTS, 3):
        raise InputError(f"keypoints must have shape (n_frames, {N_KEYPOINTS}, 3), got {kp.shape}")
    if time_s.shape != (kp.shape[0],):
        raise InputError(
            f"time_s must have shape ({kp.shape[0]},) to match the keypoints, got {time_s.shape}"
        )
    if conf is None:
        conf = np.where(np.isnan(kp).any(axis=2), 0.0, 1.0)
    conf = np.asarray(conf, dtype=np.float64)
    if conf.shape != kp.shape[:2]:
        raise InputError(f"conf must have shape {kp.shape[:2]}, got {conf.shape}")
    data = np.concatenate([kp, conf[:, :, None]], axis=2).reshape(kp.shape[0], -1)
    table = pd.DataFrame(data, columns=trajectory_columns()[1:])
    table.insert(0, TIME_COLUMN, time_s)
    return table


def table_to_keypoints(
    table: pd.DataFrame, /, *, source: str = "trajectory table"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split a trajectory table into arrays.

    Parameters
    ----------
    table : DataFrame
        Columns as :func:`trajectory_columns`; extra columns are ignored; the heel columns are
        optional; legacy names are read as :func:`upgrade_legacy_columns` says. A missing
        ``_conf`` column reads as confidence 1 where the keypoint is present.
    source : str
        Name of the table's origin (a file name), used in error messages.

    Returns
    -------
    time_s : ndarray, shape (n_frames,)
    keypoints_m : ndarray, shape (n_frames, 19, 3)
        The heels NaN (confidence 0) where the table has no heel columns (a pose session's).
    conf : ndarray, shape (n_frames, 19)
    """
    table = upgrade_legacy_columns(table)
    missing = [
        c for c in trajectory_columns(POSE_KEYPOINTS) if not c.endswith("_conf") and c not in table
    ]
    if missing:
        shown = ", ".join(missing[:6]) + (" …" if len(missing) > 6 else "")
        raise InputError(
            f"{source} lacks trajectory columns {shown} (expected time_s and "
            f"{{keypoint}}_x/_y/_z for the {N_POSE_KEYPOINTS} pose keypoints of gaitlab.skeleton)"
        )
    time_s = table[TIME_COLUMN].to_numpy(dtype=np.float64)
    kp = np.full((len(table), N_KEYPOINTS, 3), np.nan)
    conf = np.zeros((len(table), N_KEYPOINTS))
    for i, name in enumerate(KEYPOINTS):
        xyz = [f"{name}_{a}" for a in AXES]
        if not all(c in table for c in xyz):
            continue  # an optional keypoint (the heels) the table does not have
        kp[:, i] = table[xyz].to_numpy(dtype=np.float64)
        col = f"{name}_conf"
        if col in table:
            conf[:, i] = table[col].to_numpy(dtype=np.float64)
        else:
            conf[:, i] = np.where(np.isnan(kp[:, i]).any(axis=1), 0.0, 1.0)
    return time_s, kp, conf


def upgrade_legacy_columns(table: pd.DataFrame, /) -> pd.DataFrame:
    """A table with its keypoint columns in today's names.

    Tables written before the ankle had its own name (trajectories, the simulator's truth,
    per-keypoint tables) call the ankle joint ``*_heel`` and have no ``*_ankle`` column; their
    heel columns are renamed to the ankle's (:data:`LEGACY_POSE_KEYPOINTS`). A table that has
    ankle columns is returned unchanged.
    """
    names = [str(c) for c in table.columns]
    if any(_ANKLE_NAME.search(c) for c in names):
        return table
    renames = {c: _LEGACY_HEEL_NAME.sub(r"\1_ankle", c) for c in names}
    renames = {a: b for a, b in renames.items() if a != b}
    return table.rename(columns=renames) if renames else table


_ANKLE_NAME = re.compile(r"(?<![a-z])[lr]_ankle(?=_|$)")
_LEGACY_HEEL_NAME = re.compile(r"(?<![a-z])([lr])_heel(?=_|$)")


def pose_keypoints_only(keypoints_m: np.ndarray, /) -> np.ndarray:
    """A copy with only what a pose session can have: the heels (calcaneus) set to NaN.

    The simulator's truth carries the calcaneus, but its cycle parameters are defined at the
    ankle, the foot's rear point of a pose session (:mod:`gaitlab.simulate.truth`); run the
    metrics engine on this to compare with them.

    Parameters
    ----------
    keypoints_m : ndarray, shape (..., 19, 3)
    """
    out = np.array(keypoints_m, dtype=np.float64, copy=True)
    out[..., N_POSE_KEYPOINTS:, :] = np.nan
    return out


def pad_pose_keypoints(keypoints: np.ndarray, /, *, fill: float = np.nan) -> np.ndarray:
    """Pose-model keypoints (…, 17, k) as the skeleton's 19, the heels filled with ``fill``.

    Parameters
    ----------
    keypoints : ndarray, shape (..., 17, k)
        In :data:`POSE_KEYPOINTS` order (positions, pixels or confidences with a last axis).
    fill : float
        The value of the keypoints the models do not give (NaN for positions, 0 for confidence).

    Returns
    -------
    ndarray, shape (..., 19, k)
    """
    kp = np.asarray(keypoints)
    if kp.ndim < 2 or kp.shape[-2] != N_POSE_KEYPOINTS:
        raise InputError(
            f"pose keypoints must have {N_POSE_KEYPOINTS} keypoints on their second-last axis, "
            f"got shape {kp.shape}"
        )
    pad = [(0, 0)] * kp.ndim
    pad[-2] = (0, N_KEYPOINTS - N_POSE_KEYPOINTS)
    return np.pad(kp.astype(np.result_type(kp.dtype, np.float64)), pad, constant_values=fill)


def pixel_columns(camera: str, keypoints: Sequence[str] = KEYPOINTS) -> list[str]:
    """Column names of a 2D keypoint table for one camera: ``{camera}_{name}_u/_v/_visible``."""
    if camera not in CAMERAS:
        raise InputError(f"camera must be one of {', '.join(CAMERAS)}, got {camera!r}")
    cols = []
    for name in keypoints:
        cols.extend([f"{camera}_{name}_u", f"{camera}_{name}_v", f"{camera}_{name}_visible"])
    return cols


# --- events --------------------------------------------------------------------------------

EventKind = Literal["heel_strike", "toe_off"]
EVENT_KINDS: Final[tuple[EventKind, EventKind]] = ("heel_strike", "toe_off")
EVENT_COLUMNS: Final[tuple[str, str, str]] = ("time_s", "side", "kind")
"""Columns of an events table: time in s, ``side`` in SIDES, ``kind`` in EVENT_KINDS."""


def events_table(rows: Sequence[tuple[float, str, str]] = ()) -> pd.DataFrame:
    """Build an events table sorted by time from ``(time_s, side, kind)`` rows, checking values."""
    for _, side, kind in rows:
        if side not in SIDES:
            raise InputError(f"event side must be one of {', '.join(SIDES)}, got {side!r}")
        if kind not in EVENT_KINDS:
            raise InputError(f"event kind must be one of {', '.join(EVENT_KINDS)}, got {kind!r}")
    table = pd.DataFrame(list(rows), columns=list(EVENT_COLUMNS))
    table["time_s"] = table["time_s"].astype(np.float64)
    table["side"] = table["side"].astype(str)
    table["kind"] = table["kind"].astype(str)
    return table.sort_values("time_s", kind="stable").reset_index(drop=True)


# --- cycles ---------------------------------------------------------------------------------

CYCLE_ID_COLUMNS: Final[tuple[str, ...]] = ("side", "cycle", "start_s", "end_s", "toe_off_s")
"""Which cycle a row is: side, running number, start/end heel strikes and toe off (s)."""

CYCLE_SPATIOTEMPORAL_PARAMETERS: Final[tuple[str, ...]] = (
    "stride_time_s",
    "step_time_s",
    "cadence_steps_per_min",
    "stance_pct",
    "swing_pct",
    "double_support_pct",
    "single_support_pct",
    "step_length_m",
    "stride_length_m",
    "step_width_m",
    "speed_m_s",
)
"""Per-cycle timing and distance parameters."""

CYCLE_ANGLE_PARAMETERS: Final[tuple[str, ...]] = (
    "knee_rom_deg",
    "knee_flexion_max_deg",
    "knee_flexion_max_timing_pct",
    "hip_rom_deg",
    "thigh_rom_deg",
    "ankle_rom_deg",
    "pelvic_obliquity_rom_deg",
    "trunk_inclination_sagittal_deg",
    "trunk_inclination_frontal_deg",
    "shoulder_flexion_rom_deg",
    "elbow_flexion_rom_deg",
)
"""Per-cycle summaries of the joint and trunk angles."""

ANGLE_PARAMETER_CURVES: Final[dict[str, str]] = {
    "knee_rom_deg": "knee_flexion_deg",
    "knee_flexion_max_deg": "knee_flexion_deg",
    "knee_flexion_max_timing_pct": "knee_flexion_deg",
    "hip_rom_deg": "hip_flexion_deg",
    "thigh_rom_deg": "thigh_inclination_deg",
    "ankle_rom_deg": "ankle_dorsiflexion_deg",
    "pelvic_obliquity_rom_deg": "pelvic_obliquity_deg",
    "trunk_inclination_sagittal_deg": "trunk_inclination_sagittal_deg",
    "trunk_inclination_frontal_deg": "trunk_inclination_frontal_deg",
    "shoulder_flexion_rom_deg": "shoulder_flexion_deg",
    "elbow_flexion_rom_deg": "elbow_flexion_deg",
}
"""The curve (:data:`CURVE_VARIABLES`) each angle parameter of a cycle is taken from."""

CYCLE_PARAMETERS: Final[tuple[str, ...]] = (
    CYCLE_SPATIOTEMPORAL_PARAMETERS + CYCLE_ANGLE_PARAMETERS
)
"""The measured per-cycle parameters, unit-suffixed (definitions: ``gaitlab.simulate.truth``)."""

CYCLE_QUALITY_COLUMNS: Final[tuple[str, ...]] = (
    "mean_conf", "valid", "invalid_reason", "unmeasured"
)
"""Data quality of a measured cycle: the mean confidence of the keypoints its timing and steps
rest on, its validity flag and the reason it is invalid, and the angles it does not measure
(``"knee_flexion_deg: missing data (62 % of frames)"``, several joined by ``"; "``)."""

CYCLE_COLUMNS: Final[tuple[str, ...]] = CYCLE_ID_COLUMNS + CYCLE_PARAMETERS + CYCLE_QUALITY_COLUMNS
"""Columns of the cycles table that the metrics engine writes (one row per gait cycle)."""


CURVE_VARIABLES: Final[tuple[str, ...]] = (
    "hip_flexion_deg",
    "thigh_inclination_deg",
    "knee_flexion_deg",
    "ankle_dorsiflexion_deg",
    "pelvic_obliquity_deg",
    "pelvic_tilt_deg",
    "pelvic_rotation_deg",
    "hip_adduction_deg",
    "hip_rotation_deg",
    "foot_progression_deg",
    "trunk_inclination_sagittal_deg",
    "trunk_inclination_frontal_deg",
    "shoulder_flexion_deg",
    "elbow_flexion_deg",
)
"""Variables of the curves table (degrees over 0–100 % of the gait cycle), in report order."""

MARKER_MODEL_CURVES: Final[tuple[str, ...]] = (
    "hip_flexion_deg",
    "pelvic_tilt_deg",
    "pelvic_rotation_deg",
    "hip_adduction_deg",
    "hip_rotation_deg",
    "foot_progression_deg",
)
"""Curves that need segment frames keypoints do not give (a pelvis from ASIS and PSIS, a foot
with its own axes): a marker model's (Plug-in Gait's), NaN in a pose session."""
