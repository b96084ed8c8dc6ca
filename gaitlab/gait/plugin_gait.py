"""Lower-limb joint angles from a C3D trial's markers, in Plug-in Gait's conventions.

This is the conventional gait model (Davis et al. 1991; Kadaba et al. 1990) as Vicon's
Plug-in Gait (PiG) computes it for the lower body, from the raw markers of one dynamic trial and
the subject parameters of its ``PROCESSING`` group. It exists so that gaitlab's angles can be
compared one-to-one with the ``LHipAngles`` … points a lab's software wrote into the same file
(``examples/pig_validation.py``; the numbers: docs/metrics-validation.md), and so that the
metrics engine can use true joint centres (the knee and the ankle joint centre, ``*_ankle``).

Markers
    Pelvis ``LASI``, ``RASI`` and ``LPSI`` + ``RPSI`` (their midpoint), else ``SACR``, else
    ``VSAC``; per side ``THI`` (thigh wand), ``KNE`` (lateral epicondyle), ``TIB`` (tibia wand),
    ``ANK`` (lateral malleolus), ``TOE`` (second metatarsal head).

Subject parameters (``PROCESSING``, mm and radians as Vicon writes them)
    ``LLegLength`` / ``RLegLength``, ``InterAsisDistance``, ``L/RAsisTrocanterDistance``,
    ``L/RKneeWidth``, ``L/RAnkleWidth``, ``MarkerDiameter`` (the leg lengths, widths and marker
    diameter also under Qualisys' names, ``Leg length left``, ``Knee width left``, ``Marker
    diameter`` …: :data:`gaitlab.gait.joint_centres.SUBJECT_PARAMETER_NAMES`),
    ``L/RTibialTorsion``, ``L/RThighRotation``, ``L/RShankRotation``, ``L/RStaticPlantFlex``,
    ``L/RStaticRotOff``. What is missing is assumed and said in
    :attr:`PluginGaitAngles.assumptions`.

Lab frame
    The vertical is the lab axis along which the body spreads most
    (:func:`gaitlab.gait.joint_centres.vertical_axis`), up where the ASIS lie above the malleoli.
    The progression frame (PiG's "lab frame aligned with the walk") has its x axis along the
    horizontal lab axis closest to the pelvis's displacement over the trial (signed), z up,
    y = z × x (to the walker's left).

Segment frames (every one: x anterior, y to the subject's left, z superior — the left
direction for both sides, as PiG does; right-handed, as columns of a rotation matrix)
    *Pelvis*: origin mid-ASIS; y along RASI → LASI; x in the plane of the ASIS and the
    posterior point (mid-PSIS), perpendicular to y, forward; z = x × y.
    *Hip joint centre* (Davis 1991 as PiG writes it, in the pelvis frame, mm):
    ``C = 0.115·L̄ − 15.3`` (L̄ the mean leg length), ``x = C·cosθ·sinβ − (d + r)·cosβ``,
    ``y = ±(a − C·sinθ)`` (+ left), ``z = −C·cosθ·cosβ − (d + r)·sinβ`` with θ = 0.5 rad,
    β = 0.314 rad, a half the inter-ASIS distance, r the marker radius and d the ASIS–trochanter
    distance (its parameter, else ``0.1288·L − 48.56``).
    *Knee joint centre*: the chord function of (HJC, THI, KNE) — the point K in the plane of
    the three such that ``|K − KNE| = (knee width + marker diameter) / 2`` and the angle
    HJC–K–KNE is 90°, medial to KNE (on the side of the line KNE → HJC away from the wand). A
    thigh rotation offset turns that plane about the line KNE → HJC (mirrored on the left); on a
    KAD-calibrated file with offsets near −100° this leaves the knee centre 36 mm from Vicon's
    (docs/metrics-validation.md): PiG applies large offsets in a way not reproduced here (such
    a file's own ``LKJC`` is used where it carries one: "The file's own model" below).
    *Ankle joint centre*: the same chord function of (KJC, TIB, ANK), half (ankle width + marker
    diameter), turned by the shank rotation offset.
    *Thigh (femur)*: origin KJC, z KJC → HJC, y along KJC → KNE (left side) or KNE → KJC (right
    side), x = y × z.
    *Shank (tibia)*: origin AJC, z AJC → KJC, y along the AJC → ANK line likewise: the
    **torsioned** tibia, whose y is the ankle flexion axis (the tibia wand is set in its plane);
    the untorsioned tibia, used for the knee angles, is it turned about z by the tibial torsion.
    *Foot*: PiG's uncorrected foot has z from TOE to AJC, y the torsioned tibia's y
    (orthogonalised), x = y × z; the static offsets turn it about its y by the static
    plantar flexion and then about its x by the static rotation offset, which puts z along the
    foot as it was flat in the static trial. For the angles the foot is re-expressed with
    x = −z (towards the toe), z = x (dorsal), so that it coincides with the shank at a neutral
    ankle: PiG's "dorsiflexion = 90° − the angle of the foot's long axis on the shank".

Joint angles
    The rotation of the distal frame in the proximal one, ``R = Pᵀ·D``, decomposed in PiG's
    order — flexion about the proximal y, then ab/adduction about the floated x, then rotation
    about the distal z: ``R = R_y(a)·R_x(b)·R_z(c)``. Signs as PiG outputs them:
    hip flexion ``−a`` (the thigh's x tilts up), knee flexion ``+a``; adduction (knee: varus)
    ``−b`` on the left, ``+b`` on the right; internal rotation ``−c`` on the left, ``+c`` on
    the right. The pelvis is decomposed against the progression frame in the same order:
    anterior tilt ``+a``; obliquity (that side up +) ``+b`` left, ``−b`` right; rotation
    (that side forward, internal +) ``−c`` left, ``+c`` right. The ankle (the corrected foot
    in the torsioned tibia) is decomposed flexion first, then rotation about the floated z,
    then inversion about the foot's long axis, ``R = R_y(a)·R_z(c)·R_x(b)``: dorsiflexion
    ``−a``; inversion ``+b`` left, ``−b`` right; internal foot rotation ``−c`` left, ``+c``
    right. Foot progression is the z angle of the corrected foot against the progression frame
    in the ankle's order (flexion, then the floated z, then the long axis), internal (toe
    towards the midline) +: ``−c`` left, ``+c`` right.

The file's own model
    Where the file carries the joint centres or segment points Vicon wrote with the angles
    (:func:`file_model_labels`), they are used as the lab computed them: the hip centre
    ``LHJC``, else the femur's proximal point ``LFEP``; the knee centre ``LKJC``, else the femur
    origin ``LFEO``; the ankle centre ``LAJC``, else the tibia origin ``LTIO``; and the segment
    frames from the origin (O), left (L) and proximal (P) points, z O → P, y O → L: the pelvis
    ``PELO`` …, the thigh ``LFEO`` …, the **untorsioned** tibia ``LTIO`` … (the knee's distal
    frame) and the corrected foot ``LFOO`` … (z towards the heel, re-expressed as above). The
    torsioned tibia is always built from the centres and ``ANK`` as above (Vicon writes no point
    for it). Such angles re-decompose the lab's model (they match its outputs to the points'
    precision) instead of re-deriving it; frames missing those points are re-derived from the
    markers, and :attr:`PluginGaitAngles.sources` says which came from where.
    :func:`markers_only` strips them, to validate the re-derivation itself.

Agreement with Vicon's outputs (``examples/pig_validation.py``, docs/metrics-validation.md)
    From the file's own centres and frames every angle of three files matches to 0.01°; on a
    60 Hz file whose points are stored with less precision, within 0.1° (curve and offset) and
    0.2° (ROM). Re-derived from the
    markers, two files with their subject parameters complete reproduce every angle to 0.01°;
    the pelvis (which needs no parameter) to 0.1° on all four; where widths, marker diameter or
    calibration offsets are missing or unusual the table says what remains and why.

CGM 2.1-style (:data:`CGM21_STYLE`, the model of a CGM 2.x trial)
    pyCGM2 describes CGM 2.1 as CGM 1.1 (Leboeuf et al. 2019: Plug-in Gait with a reversed
    pelvis sequence, one tibia frame, moments in the joint frame) with Harrington et al. 2007's
    hip joint centres. Computed here: every structure above (segment frames, chord-function
    knee and ankle centres, Cardan orders and signs), on hip centres placed by Harrington's
    regression in the pelvis frame (:func:`hip_centres`), or on the file's own hip centres
    where it carries them. What was done for the file (which centres and frames are the file's,
    which method placed the hips, whether medial markers exist: :attr:`PluginGaitAngles.
    origins`), what one dynamic trial cannot give (the static calibration, a KAD), and what
    differs from pyCGM2's CGM 2.1 (its pelvis sequence; its later releases' Hara et al. 2016
    hip centres), is in :func:`model_notes`, the first lines of the assumptions. No CGM 2
    reference outputs
    are at hand: the hip centres are checked against an independent computation of the
    regression, the knee against the keypoints' (docs/metrics-validation.md).

References
----------
Davis RB, Õunpuu S, Tyburski D, Gage JR (1991), "A gait analysis data collection and reduction
technique", Hum Mov Sci 10:575–587.
Kadaba MP, Ramakrishnan HK, Wootten ME (1990), "Measurement of lower extremity kinematics
during level walking", J Orthop Res 8:383–392.
Vicon Motion Systems, *Plug-in Gait Reference Guide* (Nexus 2 documentation): the marker set,
the chord function, the segment axes, the Y-X-Z Cardan order and the static offsets.
Harrington ME, Zavatsky AB, Lawson SEM, Yuan Z, Theologis TN (2007), "Prediction of the hip
joint centre in adults, children, and patients with cerebral palsy based on magnetic resonance
imaging", J Biomech 40:595–602.
Leboeuf F, Baker R, Barré A, Reay J, Jones R, Sangeux M (2019), "The conventional gait model, an
open-source implementation that reproduces the past but prepares for the future", Gait Posture
69:126–129; and pyCGM2's documentation, "CGM2.1 Overview" (pycgm2.github.io).
Baker R (2001), "Pelvic angles: a mathematically rigorous definition which is consistent with a
conventional clinical understanding of the terms", Gait Posture 13:1–6.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Final

import numpy as np

from gaitlab.errors import InputError
from gaitlab.gait.joint_centres import (
    MARKER_DIAMETER_NAMES,
    SUBJECT_PARAMETER_NAMES,
    davis_hip_centres,
    harrington_hip_centres,
    subject_value,
    vertical_axis,
)
from gaitlab.mocap.c3d import MocapTrial
from gaitlab.mocap.markersets import expand_label, marker_sets, normalise_label
from gaitlab.skeleton import SIDES

__all__ = [
    "ANGLE_NAMES",
    "CGM21_STYLE",
    "MODEL_FOR_MARKER_SET",
    "ORIGINS",
    "PLAUSIBLE_RANGES",
    "PLUGIN_GAIT",
    "LowerLimbModel",
    "OutputComparison",
    "PluginGaitAngles",
    "PluginGaitSubject",
    "angles_in_use",
    "chord_joint_centre",
    "compare_with_outputs",
    "davis_hip_centres_pig",
    "fallback_reason",
    "file_model_labels",
    "hip_centres",
    "markers_only",
    "missing_inputs",
    "model_notes",
    "plugin_gait_angles",
    "subject_parameters",
]

_LETTER: Final[dict[str, str]] = {"left": "L", "right": "R"}

ANGLE_NAMES: Final[tuple[str, ...]] = (
    "pelvic_tilt_deg",
    "pelvic_obliquity_deg",
    "pelvic_rotation_deg",
    "hip_flexion_deg",
    "hip_adduction_deg",
    "hip_rotation_deg",
    "knee_flexion_deg",
    "knee_varus_deg",
    "knee_rotation_deg",
    "ankle_dorsiflexion_deg",
    "ankle_inversion_deg",
    "ankle_rotation_deg",
    "foot_progression_deg",
)
"""The variables of :attr:`PluginGaitAngles.angles`, each per side, degrees."""

PIG_OUTPUT: Final[dict[str, tuple[str, int]]] = {
    "pelvic_tilt_deg": ("PelvisAngles", 0),
    "pelvic_obliquity_deg": ("PelvisAngles", 1),
    "pelvic_rotation_deg": ("PelvisAngles", 2),
    "hip_flexion_deg": ("HipAngles", 0),
    "hip_adduction_deg": ("HipAngles", 1),
    "hip_rotation_deg": ("HipAngles", 2),
    "knee_flexion_deg": ("KneeAngles", 0),
    "knee_varus_deg": ("KneeAngles", 1),
    "knee_rotation_deg": ("KneeAngles", 2),
    "ankle_dorsiflexion_deg": ("AnkleAngles", 0),
    "ankle_inversion_deg": ("AnkleAngles", 1),
    "ankle_rotation_deg": ("AnkleAngles", 2),
    "foot_progression_deg": ("FootProgressAngles", 2),
}
"""Each variable's Plug-in Gait output point (without the side letter) and component."""



@dataclass(frozen=True)
class LowerLimbModel:
    """One variant of the conventional gait model this module computes.

    Attributes
    ----------
    key : str
        ``summary.json``'s ``angle_model`` (:data:`gaitlab.gait.api.ANGLE_MODELS`).
    name : str
        What the messages call it (``Plug-in Gait``, ``CGM 2.1-style``).
    hip_centres : str
        ``"davis"`` (:func:`davis_hip_centres_pig`) or ``"harrington"``
        (:func:`gaitlab.gait.joint_centres.harrington_hip_centres`).
    keep_medial_midpoints : bool
        Whether a knee or ankle keypoint built as the midpoint of a lateral and a medial marker
        stays so (CGM 2.x, whose calibration places the knee and ankle centres between the
        epicondyles and malleoli) rather than take the chord function's centre (Plug-in Gait):
        :func:`gaitlab.gait.api.metrics_from_motion`.
    """

    key: str
    name: str
    hip_centres: str
    keep_medial_midpoints: bool = False


PLUGIN_GAIT: Final = LowerLimbModel(key="plugin_gait", name="Plug-in Gait", hip_centres="davis")
"""Vicon's Plug-in Gait lower body (CGM 1.0): Davis hip centres with PiG's constants."""

CGM21_STYLE: Final = LowerLimbModel(
    key="cgm2_1_style", name="CGM 2.1-style", hip_centres="harrington", keep_medial_midpoints=True
)
"""The CGM 2.1 idea (pyCGM2: CGM 1.1 with Harrington's hip centres) on Plug-in Gait's segments,
from one dynamic trial; what was done for a file is in :func:`model_notes`."""

MODEL_FOR_MARKER_SET: Final[dict[str, LowerLimbModel]] = {
    "plugin_gait": PLUGIN_GAIT,
    "cgm2": CGM21_STYLE,
}
"""The model a recognised marker set (:func:`gaitlab.mocap.markersets.recognise`'s key) gets its
lower-limb angles from: the hip centres of the file's own model (Davis for Plug-in Gait,
Harrington for CGM 2.x)."""

_DEFAULT_MARKER_DIAMETER_MM: Final = 14.0
_DEFAULT_KNEE_WIDTH_MM: Final = 100.0
_DEFAULT_ANKLE_WIDTH_MM: Final = 70.0
_DAVIS_THETA_RAD: Final = 0.5
_DAVIS_BETA_RAD: Final = 0.314
_PROGRESSION_MIN_M: Final = 0.5
"""Pelvis displacement under which the walk has no direction and the pelvis's facing is used."""

PLAUSIBLE_RANGES: Final[dict[str, tuple[float, float]]] = {
    "LegLength": (400.0, 1300.0),
    "KneeWidth": (50.0, 200.0),
    "AnkleWidth": (40.0, 150.0),
    "MarkerDiameter": (5.0, 30.0),
    "AsisTrocanterDistance": (20.0, 200.0),
    "InterAsisDistance": (100.0, 450.0),
}
"""The subject parameters' plausible values, mm (a person's, PiG's markers): outside them a
value is treated as absent (:func:`subject_parameters`)."""

_MAX_ANGLE_RAD: Final = math.pi
"""Rotation, torsion and static offsets beyond ± this (radians) are treated as absent."""
_MAX_ANGLE_DEG: Final = 90.0
"""The same bound for a file whose angle parameters are read as degrees."""

MIN_UNTRACKED_FRACTION: Final = 0.1
"""A marker missing in at least this fraction of the frames is said in the assumptions."""

PREFERRED_MIN_FRACTION: Final = 0.9
"""Plug-in Gait's value is used in place of another model's (the keypoints') where it is finite
in at least this fraction of the frames where the other is (:func:`fallback_reason`)."""


@dataclass(frozen=True)
class PluginGaitSubject:
    """The subject parameters of the model, per side where PiG has one per side.

    Attributes
    ----------
    leg_length_mm, asis_trochanter_mm, knee_width_mm, ankle_width_mm : dict of str to float
        By side (``"left"``, ``"right"``), mm. ``asis_trochanter_mm`` 0 means "by the Davis
        regression from the leg length".
    inter_asis_mm : float or None
        Inter-ASIS distance, mm; None: measured from the markers (their median over the trial).
    marker_diameter_mm : float
        Marker diameter, mm.
    tibial_torsion_rad, thigh_rotation_rad, shank_rotation_rad : dict of str to float
        By side, radians, as PiG stores them.
    static_plantar_flexion_rad, static_rotation_offset_rad : dict of str to float
        The foot's static offsets by side, radians.
    """

    leg_length_mm: dict[str, float]
    asis_trochanter_mm: dict[str, float]
    knee_width_mm: dict[str, float]
    ankle_width_mm: dict[str, float]
    inter_asis_mm: float | None
    marker_diameter_mm: float
    tibial_torsion_rad: dict[str, float]
    thigh_rotation_rad: dict[str, float]
    shank_rotation_rad: dict[str, float]
    static_plantar_flexion_rad: dict[str, float]
    static_rotation_offset_rad: dict[str, float]


@dataclass
class PluginGaitAngles:
    """Plug-in Gait-compatible angles and joint centres of one trial.

    Attributes
    ----------
    time_s : ndarray, shape (n_frames,)
        Frame times on the trial's time base.
    angles : dict of str to dict of str to ndarray, shape (n_frames,)
        ``angles[variable][side]`` in degrees, the variables of :data:`ANGLE_NAMES`; NaN where a
        marker is missing.
    joint_centres : dict of str to dict of str to ndarray, shape (n_frames, 3)
        ``joint_centres[joint][side]``, joint ``"hip"``, ``"knee"`` or ``"ankle"``, m, lab frame.
    progression : str
        The lab axis of the progression frame's x, e.g. ``"+x"``.
    vertical : str
        The lab's up axis, e.g. ``"+z"``.
    subject : PluginGaitSubject
        The parameters used.
    model : LowerLimbModel
        The variant computed (:data:`PLUGIN_GAIT`, :data:`CGM21_STYLE`).
    sources : list of str
        The markers each structure was built from.
    assumptions : list of str
        What was assumed (a parameter absent from the file or implausible, the units read), and
        each marker the model uses that is missing in at least
        :data:`MIN_UNTRACKED_FRACTION` of the frames (present but not tracked), with what it
        leaves undefined there.
    inputs : dict of str to dict of str to tuple of str
        ``inputs[what][side]``: the labels (raw markers, and the file's own model points where
        used) that a joint centre (``"hip"``, ``"knee"``, ``"ankle"``) or an angle variable was
        built from; :func:`missing_inputs` names those missing where a value is.
    marker_gaps : dict of str to ndarray of bool, shape (n_frames,)
        Per label of :attr:`inputs`, the frames where it is missing (NaN).
    origins : dict of str to dict of str to str
        ``origins[structure][side]`` (:data:`ORIGINS`), structure ``hip``, ``knee``, ``ankle``
        (joint centres), ``thigh``, ``tibia``, ``foot`` (segment frames): ``"file"`` (the
        file's own point or frame throughout), the method that placed it (``"davis"``,
        ``"harrington"``, ``"chord"``, ``"markers"``), or ``"file+"`` and the method (the file's
        where present, the method in the frames without); ``foot_offsets`` too:
        ``"processing"`` (a non-zero ``StaticPlantFlex`` / ``StaticRotOff`` applied),
        ``"none"`` (both 0) or ``"file"`` (the file's foot frame throughout).
    file_points : dict of str to dict of str to tuple of str
        ``file_points[structure][side]``: the file's own points that structure used.
    medial_markers : dict of str to tuple of str
        Per side, the medial knee and ankle markers the file carries (the marker set's
        ``knee_med`` and ``ankle_med`` roles); these angles never use them.
    """

    time_s: np.ndarray
    angles: dict[str, dict[str, np.ndarray]]
    joint_centres: dict[str, dict[str, np.ndarray]]
    progression: str
    vertical: str
    subject: PluginGaitSubject
    model: LowerLimbModel = PLUGIN_GAIT
    sources: list[str] = field(default_factory=list)
    assumptions: list[str] = field(default_factory=list)
    inputs: dict[str, dict[str, tuple[str, ...]]] = field(default_factory=dict)
    marker_gaps: dict[str, np.ndarray] = field(default_factory=dict)
    origins: dict[str, dict[str, str]] = field(default_factory=dict)
    file_points: dict[str, dict[str, tuple[str, ...]]] = field(default_factory=dict)
    medial_markers: dict[str, tuple[str, ...]] = field(default_factory=dict)


ORIGINS: Final[dict[str, str]] = {
    "file": "the file's own point or frame (the lab's model)",
    "davis": "Davis 1991 with Plug-in Gait's constants, from the pelvis markers",
    "harrington": "Harrington 2007 from the pelvis markers (pelvis width and depth)",
    "chord": "Plug-in Gait's chord function",
    "markers": "Plug-in Gait's axes from the markers and centres",
    "processing": "the PROCESSING group's static offsets",
    "none": "no static offset (0)",
}
"""The values of :attr:`PluginGaitAngles.origins` (``"file+"`` and a method: the file's where
present, the method in the frames without)."""


# --- vector helpers (rows are frames) ---------------------------------------------------------


def _unit(v: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def _rotate_about(v: np.ndarray, axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rodrigues' rotation of the rows of ``v`` about the unit rows of ``axis``."""
    if angle_rad == 0.0:
        return v
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return v * c + np.cross(axis, v) * s + axis * _dot(axis, v)[..., None] * (1.0 - c)


def _frame(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Stack unit axes as the columns of rotation matrices, shape (n, 3, 3)."""
    return np.stack([x, y, z], axis=-1)


def _frame_from_zy(z_dir: np.ndarray, y_dir: np.ndarray) -> np.ndarray:
    """Frame with z along ``z_dir`` and y the part of ``y_dir`` perpendicular to it."""
    z = _unit(z_dir)
    x = _unit(np.cross(y_dir, z))
    y = np.cross(z, x)
    return _frame(x, y, z)


def _cardan_yxz(proximal: np.ndarray, distal: np.ndarray) -> tuple[np.ndarray, ...]:
    """Angles (a, b, c) of ``Pᵀ·D = R_y(a)·R_x(b)·R_z(c)``, degrees."""
    r = np.einsum("nji,njk->nik", proximal, distal)
    a = np.arctan2(r[:, 0, 2], r[:, 2, 2])
    b = np.arcsin(np.clip(-r[:, 1, 2], -1.0, 1.0))
    c = np.arctan2(r[:, 1, 0], r[:, 1, 1])
    return np.degrees(a), np.degrees(b), np.degrees(c)


def _cardan_yzx(proximal: np.ndarray, distal: np.ndarray) -> tuple[np.ndarray, ...]:
    """Angles (a, b, c) of ``Pᵀ·D = R_y(a)·R_z(c)·R_x(b)``, degrees (PiG's ankle order)."""
    r = np.einsum("nji,njk->nik", proximal, distal)
    a = np.arctan2(-r[:, 2, 0], r[:, 0, 0])
    c = np.arcsin(np.clip(r[:, 1, 0], -1.0, 1.0))
    b = np.arctan2(-r[:, 1, 2], r[:, 1, 1])
    return np.degrees(a), np.degrees(b), np.degrees(c)


# --- joint centres ------------------------------------------------------------------------------


def chord_joint_centre(
    wand: np.ndarray,
    proximal: np.ndarray,
    lateral: np.ndarray,
    /,
    *,
    offset_m: float,
    rotation_rad: float = 0.0,
) -> np.ndarray:
    """A joint centre by Plug-in Gait's chord function.

    Parameters
    ----------
    wand : ndarray, shape (n_frames, 3)
        The wand (or plane) marker, THI for the knee, TIB for the ankle, m.
    proximal : ndarray, shape (n_frames, 3)
        The proximal joint centre, HJC for the knee, KJC for the ankle, m.
    lateral : ndarray, shape (n_frames, 3)
        The lateral marker at the joint, KNE or ANK, m.
    offset_m : float
        Distance of the joint centre from the lateral marker: half (joint width + marker
        diameter), m.
    rotation_rad : float
        Rotation of the plane of the three points about the line lateral → proximal (PiG's
        thigh and shank rotation offsets), radians, right-handed about that line.

    Returns
    -------
    ndarray, shape (n_frames, 3)
        The point J in the plane of the three markers with ``|J − lateral| = offset_m`` and a
        right angle proximal–J–lateral, on the side of the line lateral → proximal away from
        the wand (medial).
    """
    to_prox = proximal - lateral
    dist = np.linalg.norm(to_prox, axis=-1)
    u = _unit(to_prox)
    w = wand - lateral
    w_perp = _unit(w - _dot(w, u)[..., None] * u)
    w_perp = _rotate_about(w_perp, u, rotation_rad)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos_a = np.clip(offset_m / dist, -1.0, 1.0)
    sin_a = np.sqrt(1.0 - cos_a**2)
    return lateral + offset_m * (cos_a[..., None] * u - sin_a[..., None] * w_perp)


def _pelvis_frame(lasi: np.ndarray, rasi: np.ndarray, posterior: np.ndarray) -> np.ndarray:
    """Pelvis axes (x anterior, y left, z up) as matrix columns."""
    y = _unit(lasi - rasi)
    back_to_front = 0.5 * (lasi + rasi) - posterior
    z = _unit(np.cross(back_to_front, y))
    x = np.cross(y, z)
    return _frame(x, y, z)


def davis_hip_centres_pig(
    lasi: np.ndarray,
    rasi: np.ndarray,
    posterior: np.ndarray,
    /,
    *,
    subject: PluginGaitSubject,
) -> dict[str, np.ndarray]:
    """Hip joint centres by the Davis et al. 1991 regression with PiG's constants.

    Parameters
    ----------
    lasi, rasi, posterior : ndarray, shape (n_frames, 3)
        ASIS markers and the mid-PSIS (or sacral) point, m.
    subject : PluginGaitSubject
        Leg lengths, ASIS–trochanter distances, inter-ASIS distance, marker diameter.

    Returns
    -------
    dict of str to ndarray, shape (n_frames, 3)
        ``{"left": …, "right": …}``, m, in the frame of the inputs.

    Notes
    -----
    :func:`gaitlab.gait.joint_centres.davis_hip_centres` with the inter-ASIS and ASIS–trochanter
    distances from the subject parameters where measured, the markers' diameter, and PiG's
    θ = 0.5 rad and β = 0.314 rad (Davis' 28.4° and 18°); the formula is in the module's
    docstring.
    """
    left, right, _lateral = davis_hip_centres(
        lasi, rasi, posterior,
        leg_length_m={side: 1e-3 * subject.leg_length_mm[side] for side in ("left", "right")},
        marker_radius_m=0.5e-3 * subject.marker_diameter_mm,
        asis_trochanter_m={side: 1e-3 * subject.asis_trochanter_mm[side]
                           for side in ("left", "right")},
        inter_asis_m=None if subject.inter_asis_mm is None else 1e-3 * subject.inter_asis_mm,
        theta_rad=_DAVIS_THETA_RAD, beta_rad=_DAVIS_BETA_RAD,
    )
    return {"left": left, "right": right}


def hip_centres(
    lasi: np.ndarray,
    rasi: np.ndarray,
    posterior: np.ndarray,
    /,
    *,
    subject: PluginGaitSubject,
    model: LowerLimbModel,
) -> tuple[dict[str, np.ndarray], str]:
    """The hip joint centres of ``model``, and how they were placed (for the sources).

    Parameters
    ----------
    lasi, rasi, posterior : ndarray, shape (n_frames, 3)
        ASIS markers and the mid-PSIS (or sacral) point, m.
    subject : PluginGaitSubject
        The subject parameters (Davis' only: Harrington's regression takes none).
    model : LowerLimbModel
        :data:`PLUGIN_GAIT` (Davis) or :data:`CGM21_STYLE` (Harrington).

    Returns
    -------
    centres : dict of str to ndarray, shape (n_frames, 3)
        ``{"left": …, "right": …}``, m, in the frame of the inputs.
    how : str
        The method, for :attr:`PluginGaitAngles.sources`.

    Notes
    -----
    Davis: :func:`davis_hip_centres_pig`. Harrington et al. 2007 (J Biomech 40:595–602), the
    regression on pelvis width PW and depth PD: in the pelvis frame (origin mid-ASIS, x anterior,
    y superior, z to the right), x = −0.24·PD − 9.9 mm, y = −0.30·PW − 10.9 mm,
    z = ±(0.33·PW + 7.3) mm; PW the LASI–RASI distance and PD the mid-ASIS to mid-PSIS distance
    along x, their medians over the trial (:func:`gaitlab.gait.joint_centres.
    harrington_hip_centres`, the one implementation). The pelvis frame is Plug-in Gait's (y along
    RASI → LASI, x in the plane of the ASIS and the posterior point), the same axes.
    """
    if model.hip_centres == "davis":
        return (davis_hip_centres_pig(lasi, rasi, posterior, subject=subject),
                "Davis 1991 (PiG constants) from the pelvis markers")
    if model.hip_centres != "harrington":
        raise ValueError(f"hip_centres must be 'davis' or 'harrington', got {model.hip_centres!r}")
    left, right, _lateral = harrington_hip_centres(lasi, rasi, posterior)
    return {"left": left, "right": right}, "Harrington 2007 from the pelvis markers (PW, PD)"


# --- subject parameters -------------------------------------------------------------------------


def _first(processing: Mapping[str, float], *keys: str) -> float | None:
    """The first of ``keys`` the group carries as a finite number (0 and negatives included)."""
    for key in keys:
        value = processing.get(key)
        if value is not None and math.isfinite(value):
            return float(value)
    return None


def subject_parameters(
    processing: Mapping[str, float], /, *, leg_length_from_markers_mm: float | None = None
) -> tuple[PluginGaitSubject, list[str]]:
    """The model's subject parameters from a ``PROCESSING`` group, and what was assumed.

    Parameters
    ----------
    processing : mapping of str to float
        :attr:`gaitlab.mocap.c3d.MocapTrial.processing` (mm and radians as Vicon writes them;
        the leg lengths, knee and ankle widths and the marker diameter also under Qualisys'
        names, ``Knee width left`` …: :data:`gaitlab.gait.joint_centres.SUBJECT_PARAMETER_NAMES`,
        read as the keypoints read them, :func:`gaitlab.gait.joint_centres.subject_value`: a 0
        under one name reads the next).
    leg_length_from_markers_mm : float, optional
        Leg length to use where the file has none (e.g. ASIS → lateral malleolus), mm.

    Returns
    -------
    PluginGaitSubject
    list of str
        One line per assumption: a parameter missing or zero (not measured), one outside its
        plausible range (named with its value and the range, then treated as missing), and the
        units the static offsets were read in.

    Notes
    -----
    Vicon stores the angle parameters in radians. Files written by older software carry the
    static plantar flexion in degrees (a value above π/2, impossible in radians, gives it away);
    a file whose ``L/RStaticPlantFlex`` exceeds π/2 in magnitude (and not 90) has all its angle
    parameters read as degrees.

    Lengths outside :data:`PLAUSIBLE_RANGES` (a typing slip, another unit) are treated as absent:
    the default, the regression or the markers' measure is used instead, as for a missing value.
    The rotation, torsion and static offsets must lie within ±π rad (±90° when read as degrees);
    beyond, 0 is used.
    """
    notes: list[str] = []

    def plausible(key: str, kind: str, value: float | None) -> float | None:
        """``value`` where inside its :data:`PLAUSIBLE_RANGES`; else None, said in the notes."""
        if value is None or value <= 0:
            return None
        lo, hi = PLAUSIBLE_RANGES[kind]
        if lo <= value <= hi:
            return value
        notes.append(f"{key} = {value:g} mm outside the plausible {lo:g}–{hi:g} mm: ignored")
        return None

    def width(kind: str, side: str, default: float) -> float:
        found, key = subject_value(processing, SUBJECT_PARAMETER_NAMES[f"{kind}Width"][side])
        value = plausible(key, f"{kind}Width", found)
        if value is None:
            notes.append(f"{key} absent or 0: {default:.0f} mm assumed")
            return default
        return value

    leg: dict[str, float] = {}
    from_markers = plausible(
        "LegLength from the markers", "LegLength", leg_length_from_markers_mm
    )
    for side in SIDES:
        found, key = subject_value(processing, SUBJECT_PARAMETER_NAMES["LegLength"][side])
        value = plausible(key, "LegLength", found)
        if value is None:
            if from_markers is not None:
                value = from_markers
                notes.append(
                    f"{key} absent: {value:.0f} mm from the markers (ASIS to lateral malleolus)"
                )
            else:
                value = 850.0
                notes.append(f"{key} absent: 850 mm assumed")
        leg[side] = value
    asis_troc: dict[str, float] = {}
    for side in SIDES:
        key = f"{_LETTER[side]}AsisTrocanterDistance"
        value = plausible(key, "AsisTrocanterDistance", _first(processing, key))
        if value is None:
            value = 0.0
            notes.append(f"{key} absent or 0: 0.1288·leg length − 48.56 mm")
        asis_troc[side] = value
    inter_asis = plausible(
        "InterAsisDistance", "InterAsisDistance", _first(processing, "InterAsisDistance")
    )
    if inter_asis is None:
        notes.append("InterAsisDistance absent or 0: measured from LASI–RASI (trial median)")
    found, key = subject_value(processing, MARKER_DIAMETER_NAMES)
    diameter = plausible(key, "MarkerDiameter", found)
    if diameter is None:
        diameter = _DEFAULT_MARKER_DIAMETER_MM
        notes.append(f"{key} absent: {diameter:.0f} mm assumed")
    plant_raw = [_first(processing, f"{_LETTER[s]}StaticPlantFlex") for s in SIDES]
    # Above π/2 is impossible in radians; above 90 impossible in degrees too (ignored below).
    in_degrees = any(
        v is not None and math.pi / 2 < abs(v) <= _MAX_ANGLE_DEG for v in plant_raw
    )
    if in_degrees:
        notes.append("static offsets read as degrees (L/RStaticPlantFlex above π/2)")
    bound, unit = (_MAX_ANGLE_DEG, "°") if in_degrees else (_MAX_ANGLE_RAD, " rad")

    def angle(name: str, side: str, *, say: bool) -> float:
        key = f"{_LETTER[side]}{name}"
        value = _first(processing, key)
        if value is not None and abs(value) > bound:
            notes.append(
                f"{key} = {value:g}{unit} outside the plausible ±{bound:g}{unit}: 0 assumed"
            )
            return 0.0
        if value is None:
            if say:
                notes.append(f"{key} absent: 0 assumed")
            return 0.0
        return math.radians(value) if in_degrees else value

    subject = PluginGaitSubject(
        leg_length_mm=leg,
        asis_trochanter_mm=asis_troc,
        knee_width_mm={s: width("Knee", s, _DEFAULT_KNEE_WIDTH_MM) for s in SIDES},
        ankle_width_mm={s: width("Ankle", s, _DEFAULT_ANKLE_WIDTH_MM) for s in SIDES},
        inter_asis_mm=inter_asis,
        marker_diameter_mm=diameter,
        tibial_torsion_rad={s: angle("TibialTorsion", s, say=False) for s in SIDES},
        thigh_rotation_rad={s: angle("ThighRotation", s, say=False) for s in SIDES},
        shank_rotation_rad={s: angle("ShankRotation", s, say=False) for s in SIDES},
        static_plantar_flexion_rad={s: angle("StaticPlantFlex", s, say=True) for s in SIDES},
        static_rotation_offset_rad={s: angle("StaticRotOff", s, say=True) for s in SIDES},
    )
    return subject, notes


# --- the model ----------------------------------------------------------------------------------


def _marker(trial: MocapTrial, *names: str, model: LowerLimbModel) -> tuple[np.ndarray, str]:
    for name in names:
        if name in trial.markers:
            return np.asarray(trial.markers[name], dtype=np.float64), name
    raise InputError(
        f"{trial.path}: no {' / '.join(names)} marker, which the {model.name} lower body needs"
    )


def _lab_axes(
    trial: MocapTrial, lasi: np.ndarray, rasi: np.ndarray, ank: np.ndarray
) -> tuple[np.ndarray, str, str]:
    """The progression frame (n, 3, 3), and the names of the up and progression axes."""
    vert = vertical_axis({k: trial.markers[k] for k in ("LASI", "RASI", "LANK", "RANK")})
    up = np.zeros(3)
    up[vert] = 1.0
    if np.nanmedian(lasi[:, vert]) < np.nanmedian(ank[:, vert]):
        up = -up
    vertical = f"{'+' if up[vert] > 0 else '-'}{'xyz'[vert]}"
    mid = 0.5 * (lasi + rasi)
    seen = np.flatnonzero(~np.isnan(mid).any(axis=1))
    horizontal = [i for i in range(3) if i != vert]
    move = mid[seen[-1]] - mid[seen[0]] if seen.size else np.zeros(3)
    if np.linalg.norm(move[horizontal]) < _PROGRESSION_MIN_M:
        # Standing or turning on the spot: the pelvis's mean facing gives the direction.
        left = _unit(lasi - rasi)
        move = np.nanmean(np.cross(left, np.broadcast_to(up, left.shape)), axis=0)
    axis = horizontal[int(np.argmax(np.abs(move[horizontal])))]
    x = np.zeros(3)
    x[axis] = math.copysign(1.0, move[axis])
    y = np.cross(up, x)
    lab = _frame(x, y, up)[None].repeat(lasi.shape[0], axis=0)
    progression = f"{'+' if x[axis] > 0 else '-'}{'xyz'[axis]}"
    return lab, vertical, progression


def _leg_length_from_markers_mm(trial: MocapTrial) -> float | None:
    values = []
    for s in SIDES:
        asis = trial.markers.get(f"{_LETTER[s]}ASI")
        ank = trial.markers.get(f"{_LETTER[s]}ANK")
        if asis is not None and ank is not None:
            values.append(float(np.nanmedian(np.linalg.norm(asis - ank, axis=1))))
    return 1e3 * float(np.mean(values)) if values else None


_FILE_CENTRES: Final[dict[str, tuple[str, ...]]] = {
    "hip": ("HJC", "FEP"),
    "knee": ("KJC", "FEO"),
    "ankle": ("AJC", "TIO"),
}
"""Per joint, the labels (after the side letter) of the file's own centre, in preference order:
the joint centre Vicon writes as a point, then the segment point that lies on it (the femur's
proximal point on the hip centre, its origin on the knee centre, the tibia's origin on the ankle
centre)."""

_FILE_SEGMENTS: Final[dict[str, str]] = {"thigh": "FE", "tibia": "TI", "foot": "FO"}
"""Per segment, the stem of the file's segment points ``{L,R}{stem}{O,A,L,P}`` (origin,
anterior, left, proximal points as Plug-in Gait writes them); the pelvis's are ``PELO`` …"""

_FILE_CENTRE_MAX_M: Final[dict[str, tuple[str, float]]] = {
    "hip": ("ASI", 0.25),
    "knee": ("KNE", 0.15),
    "ankle": ("ANK", 0.15),
}
"""A file's centre is only used where its median distance to this marker is under the bound (m):
a point of that name from an unrelated model is ignored."""

_HIP_PARAMETERS: Final[dict[str, tuple[str, ...]]] = {
    "davis": ("LegLength", "AsisTrocanterDistance", "InterAsisDistance", "MarkerDiameter"),
    "harrington": (),
}
"""The subject parameters each hip-centre method (:attr:`LowerLimbModel.hip_centres`) needs:
Harrington's regression takes the pelvis's width and depth from the markers."""

_PARAMETERS_OF: Final[dict[str, tuple[str, ...]]] = {
    "knee": ("KneeWidth", "MarkerDiameter", "ThighRotation"),
    "ankle": ("AnkleWidth", "MarkerDiameter", "ShankRotation"),
    "foot": ("StaticPlantFlex", "StaticRotOff", "static offsets"),
}
"""The subject parameters each other derived structure needs (to keep only the notes that
matter)."""


_MODEL_POINT_LABELS: Final[frozenset[str]] = frozenset(
    [f"PEL{k}" for k in "OALP"]
    + [f"{letter}{j}" for letter in "LR" for j in ("HJC", "KJC", "AJC")]
    + [f"{letter}{stem}{k}" for letter in "LR" for stem in ("FE", "TI", "FO") for k in "OALP"]
)
"""Every label :func:`file_model_labels` looks for."""


def file_model_labels(trial: MocapTrial, /) -> list[str]:
    """The labels of the file's own Plug-in Gait joint centres and segment points it carries.

    Parameters
    ----------
    trial : MocapTrial
        A trial from :func:`gaitlab.mocap.c3d.read_c3d`.

    Returns
    -------
    list of str
        Those of ``L/RHJC``, ``L/RKJC``, ``L/RAJC``, ``PELO`` …, ``L/RFEO`` …, ``L/RTIO`` …,
        ``L/RFOO`` … (origin, anterior, left and proximal points) present in ``trial.markers``.
    """
    names = [f"PEL{k}" for k in "OALP"]
    for letter in _LETTER.values():
        names += [f"{letter}{j}" for j in ("HJC", "KJC", "AJC")]
        names += [f"{letter}{stem}{k}" for stem in _FILE_SEGMENTS.values() for k in "OALP"]
    return [n for n in names if n in trial.markers]


def markers_only(trial: MocapTrial, /) -> MocapTrial:
    """A copy of the trial without the file's own model points (:func:`file_model_labels`).

    :func:`plugin_gait_angles` of it re-derives every joint centre and segment frame from the raw
    markers and the subject parameters (the path taken for files that carry no model outputs).
    """
    drop = set(file_model_labels(trial))
    return dataclasses.replace(
        trial, markers={k: v for k, v in trial.markers.items() if k not in drop}
    )


def _filled(preferred: np.ndarray, fallback: np.ndarray, what: str, notes: list[str]) -> np.ndarray:
    """``preferred`` where complete in a frame, else ``fallback`` (the count said in ``notes``)."""
    bad = np.isnan(preferred).reshape(preferred.shape[0], -1).any(axis=1)
    fill = bad & ~np.isnan(fallback).reshape(fallback.shape[0], -1).any(axis=1)
    if not fill.any():
        return preferred
    notes.append(
        f"{what}: {int(fill.sum())} frame(s) without the file's own points re-derived from the "
        "markers"
    )
    shape = (-1,) + (1,) * (preferred.ndim - 1)
    return np.where(fill.reshape(shape), fallback, preferred)


def _file_centre(
    trial: MocapTrial, joint: str, side: str
) -> tuple[np.ndarray | None, str | None, str | None]:
    """The file's own centre of a joint, its label, and why one present was not used."""
    letter = _LETTER[side]
    near, bound = _FILE_CENTRE_MAX_M[joint]
    for suffix in _FILE_CENTRES[joint]:
        name = f"{letter}{suffix}"
        if name not in trial.markers:
            continue
        point = np.asarray(trial.markers[name], dtype=np.float64)
        marker = trial.markers.get(f"{letter}{near}")
        if marker is not None:
            with np.errstate(invalid="ignore"):
                dist = np.linalg.norm(point - marker, axis=1)
            if not np.isfinite(dist).any():
                return None, None, f"{name} ignored: never tracked together with {letter}{near}"
            if float(np.nanmedian(dist)) > bound:
                return None, None, f"{name} ignored: not within {bound:.2f} m of {letter}{near}"
        return point, name, None
    return None, None, None


def _file_frame(trial: MocapTrial, prefix: str) -> np.ndarray | None:
    """A segment frame from the file's points ``{prefix}O/A/L/P``: z O → P, y O → L."""
    names = [f"{prefix}{k}" for k in "OALP"]
    if not all(n in trial.markers for n in names):
        return None
    o, _a, left, p = (np.asarray(trial.markers[n], dtype=np.float64) for n in names)
    return _frame_from_zy(p - o, left - o)


def plugin_gait_angles(
    trial: MocapTrial,
    /,
    *,
    subject: PluginGaitSubject | None = None,
    model: LowerLimbModel = PLUGIN_GAIT,
) -> PluginGaitAngles:
    """Plug-in Gait-compatible lower-limb angles and joint centres of a trial.

    With ``model`` :data:`CGM21_STYLE` the same segments, centres and angles rest on Harrington
    et al. 2007's hip centres instead of Davis' (:func:`hip_centres`); :func:`model_notes`
    (what was done for this file) opens the assumptions.

    Where the file carries the lab's own model outputs (Vicon's ``LKJC`` … joint centres, the
    ``LFEO`` … segment points: :func:`file_model_labels`), its joint centres and segment frames
    are used as the lab computed them and only decomposed here; otherwise (and in frames where
    those points are missing) everything is re-derived from the raw markers and the subject
    parameters. :attr:`PluginGaitAngles.sources` says which.

    Parameters
    ----------
    trial : MocapTrial
        From :func:`gaitlab.mocap.c3d.read_c3d`, with PiG's lower-body markers.
    subject : PluginGaitSubject, optional
        Subject parameters; by default :func:`subject_parameters` of the trial's
        ``PROCESSING`` group.
    model : LowerLimbModel
        :data:`PLUGIN_GAIT` (default) or :data:`CGM21_STYLE` (:data:`MODEL_FOR_MARKER_SET`).

    Returns
    -------
    PluginGaitAngles
        Angles in degrees per variable and side, joint centres in m, and what was assumed.

    Raises
    ------
    InputError
        A marker the model needs is absent (the message names the file and the marker).
    """
    lasi, _ = _marker(trial, "LASI", model=model)
    rasi, _ = _marker(trial, "RASI", model=model)
    pelvis_sources = "LASI, RASI"
    pelvis_labels = ["LASI", "RASI"]
    if "LPSI" in trial.markers and "RPSI" in trial.markers:
        posterior = 0.5 * (trial.markers["LPSI"] + trial.markers["RPSI"])
        pelvis_sources += ", LPSI+RPSI (midpoint)"
        pelvis_labels += ["LPSI", "RPSI"]
    else:
        posterior, name = _marker(trial, "SACR", "VSAC", model=model)
        pelvis_sources += f", {name}"
        pelvis_labels.append(name)
    legs: dict[str, dict[str, np.ndarray]] = {}
    for side in SIDES:
        letter = _LETTER[side]
        legs[side] = {
            m: _marker(trial, f"{letter}{m}", model=model)[0]
            for m in ("THI", "KNE", "TIB", "ANK", "TOE")
        }
    subject_notes: list[str] = []
    if subject is None:
        subject, subject_notes = subject_parameters(
            trial.processing, leg_length_from_markers_mm=_leg_length_from_markers_mm(trial)
        )
    notes: list[str] = []
    derived: set[str] = set()  # structures re-derived from the markers in some frame
    lab, vertical, progression = _lab_axes(trial, lasi, rasi, legs["left"]["ANK"])
    pelvis = _pelvis_frame(lasi, rasi, posterior)
    file_pelvis = _file_frame(trial, "PEL")
    pelvis_frame_labels = list(pelvis_labels)
    if file_pelvis is not None:
        pelvis = _filled(file_pelvis, pelvis, "pelvis", notes)
        pelvis_frame_labels += [f"PEL{k}" for k in "OALP"]
        sources = [f"pelvis: the file's PELO/PELA/PELL/PELP (frames missing: {pelvis_sources})"]
    else:
        sources = [f"pelvis: {pelvis_sources}"]
    hips, hip_how = hip_centres(lasi, rasi, posterior, subject=subject, model=model)

    used_labels: dict[str, list[str]] = {}  # the file's points each structure ("left knee") used
    origins: dict[str, dict[str, str]] = {}

    def centre(joint: str, side: str, fallback: np.ndarray, how: str, method: str) -> np.ndarray:
        point, name, why = _file_centre(trial, joint, side)
        if why is not None:
            notes.append(why)
        used_labels[f"{side} {joint}"] = [name] if name is not None else []
        if point is None:
            derived.add(joint)
            origins.setdefault(joint, {})[side] = method
            sources.append(f"{side} {joint} joint centre: {how}")
            return fallback
        n_before = len(notes)
        out = _filled(point, fallback, f"{side} {joint} joint centre ({name})", notes)
        if len(notes) > n_before:
            derived.add(joint)
        origins.setdefault(joint, {})[side] = "file" if len(notes) == n_before else f"file+{method}"
        sources.append(f"{side} {joint} joint centre: the file's {name} (the lab's own model)")
        return out

    def segment(seg: str, side: str, fallback: np.ndarray, how: str) -> np.ndarray:
        prefix = f"{_LETTER[side]}{_FILE_SEGMENTS[seg]}"
        frame = _file_frame(trial, prefix)
        used_labels[f"{side} {seg}"] = [] if frame is None else [f"{prefix}{k}" for k in "OALP"]
        if frame is None:
            origins.setdefault(seg, {})[side] = "markers"
            sources.append(f"{side} {seg} frame: {how}")
            if seg == "foot":
                derived.add("foot")
            return fallback
        n_before = len(notes)
        out = _filled(frame, fallback, f"{side} {seg} frame ({prefix}O …)", notes)
        origins.setdefault(seg, {})[side] = "file" if len(notes) == n_before else "file+markers"
        if seg == "foot" and len(notes) > n_before:
            derived.add("foot")
        sources.append(
            f"{side} {seg} frame: the file's {prefix}O/{prefix}A/{prefix}L/{prefix}P "
            "(the lab's own segment axes)"
        )
        return out

    angles: dict[str, dict[str, np.ndarray]] = {name: {} for name in ANGLE_NAMES}
    centres: dict[str, dict[str, np.ndarray]] = {"hip": {}, "knee": {}, "ankle": {}}
    inputs: dict[str, dict[str, tuple[str, ...]]] = {k: {} for k in (*centres, *ANGLE_NAMES)}
    tilt, obliquity, rotation = _cardan_yxz(lab, pelvis)
    for side in SIDES:
        m = legs[side]
        sign = -1.0 if side == "left" else 1.0  # adduction and internal rotation, PiG's sign
        d = subject.marker_diameter_mm
        hjc = centre("hip", side, hips[side], hip_how, model.hip_centres)
        kjc = centre(
            "knee",
            side,
            chord_joint_centre(
                m["THI"],
                hjc,
                m["KNE"],
                offset_m=0.5e-3 * (subject.knee_width_mm[side] + d),
                rotation_rad=sign * subject.thigh_rotation_rad[side],
            ),
            "chord function of HJC, THI, KNE",
            "chord",
        )
        ajc = centre(
            "ankle",
            side,
            chord_joint_centre(
                m["TIB"],
                kjc,
                m["ANK"],
                offset_m=0.5e-3 * (subject.ankle_width_mm[side] + d),
                rotation_rad=sign * subject.shank_rotation_rad[side],
            ),
            "chord function of KJC, TIB, ANK",
            "chord",
        )
        centres["hip"][side], centres["knee"][side], centres["ankle"][side] = hjc, kjc, ajc
        # y to the subject's left on both sides: lateral on the left leg, medial on the right.
        lat_to_left = 1.0 if side == "left" else -1.0
        thigh = segment(
            "thigh",
            side,
            _frame_from_zy(hjc - kjc, lat_to_left * (m["KNE"] - kjc)),
            "z KJC → HJC, y towards KNE",
        )
        # The torsioned tibia (y the ankle's flexion axis) is always PiG's own construction
        # from the centres and ANK: Vicon writes only the untorsioned tibia's points.
        tibia_torsioned = _frame_from_zy(kjc - ajc, lat_to_left * (m["ANK"] - ajc))
        # The untorsioned tibia's y is the knee's flexion axis: the ankle's turned back about
        # the shank's long axis by the tibial torsion (external torsion turns the ankle axis
        # outwards: about +z on the left, −z on the right).
        torsion = subject.tibial_torsion_rad[side]
        tz = tibia_torsioned[..., 2]
        tibia = segment(
            "tibia",
            side,
            _frame(
                _rotate_about(tibia_torsioned[..., 0], tz, -sign * torsion),
                _rotate_about(tibia_torsioned[..., 1], tz, -sign * torsion),
                tz,
            ),
            "z AJC → KJC, y towards ANK, turned back by the tibial torsion",
        )
        if torsion == 0.0 and _file_frame(trial, f"{_LETTER[side]}TI") is not None:
            # The file's untorsioned tibia against PiG's torsioned one: the lab's torsion.
            r = np.einsum("nji,njk->nik", tibia, tibia_torsioned)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                lab_torsion = float(np.nanmedian(np.degrees(np.arctan2(r[:, 1, 0], r[:, 0, 0]))))
            if math.isfinite(lab_torsion) and abs(lab_torsion) > 0.5:
                notes.append(
                    f"{side} tibia: the file's {_LETTER[side]}TI* points are {lab_torsion:+.1f}° "
                    "about the shank from the ankle axis (a tibial torsion its PROCESSING group "
                    "does not carry)"
                )
        raw_foot = _corrected_foot(
            m["TOE"],
            ajc,
            tibia_torsioned[..., 1],
            plantar_flexion_rad=subject.static_plantar_flexion_rad[side],
            rotation_offset_rad=subject.static_rotation_offset_rad[side],
            side=side,
        )
        # The file's foot points give PiG's corrected foot (z towards the heel, x dorsal);
        # re-expressed like ours: x towards the toe, z dorsal.
        foot_pig = segment(
            "foot",
            side,
            _frame(raw_foot[..., 2], raw_foot[..., 1], -raw_foot[..., 0]),
            "AJC → TOE with the static offsets",
        )
        foot = _frame(-foot_pig[..., 2], foot_pig[..., 1], foot_pig[..., 0])
        a, b, c = _cardan_yxz(pelvis, thigh)
        angles["hip_flexion_deg"][side] = -a
        angles["hip_adduction_deg"][side] = sign * b
        angles["hip_rotation_deg"][side] = sign * c
        a, b, c = _cardan_yxz(thigh, tibia)
        angles["knee_flexion_deg"][side] = a
        angles["knee_varus_deg"][side] = sign * b
        angles["knee_rotation_deg"][side] = sign * c
        a, b, c = _cardan_yzx(tibia_torsioned, foot)
        angles["ankle_dorsiflexion_deg"][side] = -a
        angles["ankle_inversion_deg"][side] = -sign * b
        angles["ankle_rotation_deg"][side] = sign * c
        angles["pelvic_tilt_deg"][side] = tilt
        angles["pelvic_obliquity_deg"][side] = -sign * obliquity
        angles["pelvic_rotation_deg"][side] = sign * rotation
        angles["foot_progression_deg"][side] = sign * _cardan_yzx(lab, foot)[2]
        for what, labels in _structure_inputs(
            side, pelvis_labels, pelvis_frame_labels, used_labels
        ).items():
            inputs[what][side] = labels
    marker_gaps: dict[str, np.ndarray] = {
        label: np.asarray(np.isnan(trial.markers[label]).any(axis=1), dtype=bool)
        for label in sorted({n for by_side in inputs.values() for t in by_side.values() for n in t})
        if label in trial.markers
    }
    notes.extend(_untracked_notes(inputs, marker_gaps, file_model_labels(trial)))
    if file_model_labels(trial):
        notes.insert(
            0,
            "joint centres and segment frames from the file's own model outputs where present "
            "(see sources): those angles re-decompose the lab's model rather than re-derive it",
        )
    parameters_of = {**_PARAMETERS_OF, "hip": _HIP_PARAMETERS[model.hip_centres]}
    used = {k for joint in derived for k in parameters_of[joint]}
    assumptions = [n for n in subject_notes if any(k in n.split(" absent")[0] for k in used)]
    origins["foot_offsets"] = {
        side: "file" if origins["foot"][side] == "file" else (
            "processing"
            if subject.static_plantar_flexion_rad[side] or subject.static_rotation_offset_rad[side]
            else "none"
        )
        for side in SIDES
    }
    result = PluginGaitAngles(
        time_s=trial.time_s,
        angles=angles,
        joint_centres=centres,
        progression=progression,
        vertical=vertical,
        subject=subject,
        model=model,
        sources=sources,
        assumptions=[*assumptions, *notes],
        inputs=inputs,
        marker_gaps=marker_gaps,
        origins=origins,
        file_points={
            what: {side: tuple(used_labels[f"{side} {what}"]) for side in SIDES}
            for what in (*centres, *_FILE_SEGMENTS)
        },
        medial_markers={side: _medial_markers(trial, model, side) for side in SIDES},
    )
    result.assumptions[:0] = model_notes(result, trial)
    return result


# --- what a variant was, for one file -----------------------------------------------------------

_METHOD_NAMES: Final[dict[str, str]] = {
    "davis": "Davis 1991",
    "harrington": "Harrington 2007",
    "chord": "the chord function",
    "markers": "Plug-in Gait's axes from the markers",
}
"""How :func:`model_notes` names each method of :data:`ORIGINS`."""


def _tracked_labels(
    trial: MocapTrial, model: LowerLimbModel, side: str, templates_of: str
) -> tuple[str, ...]:
    """The file's tracked labels matching the model's marker sets' templates, for one side.

    ``templates_of`` is ``"medial"`` (the ``knee_med`` and ``ankle_med`` roles) or ``"own"``
    (the markers that tell the set from Plug-in Gait's, its ``detect_any``): the marker sets
    (``gaitlab/data/markersets.toml``) own those names.
    """
    keys = {k for k, m in MODEL_FOR_MARKER_SET.items() if m is model}
    tracked = {
        normalise_label(k): k for k, v in trial.markers.items() if not np.isnan(v).all()
    }
    found: list[str] = []
    for mset in (m for m in marker_sets() if m.key in keys):
        if templates_of == "medial":
            templates = [
                t for role in ("knee_med", "ankle_med") for alt in mset.roles.get(role, ())
                for t in alt
            ]
        else:
            templates = list(mset.detect_any)
        for template in templates:
            label = tracked.get(normalise_label(expand_label(template, side)))
            if label is not None and label not in found:
                found.append(label)
    return tuple(found)


def _medial_markers(trial: MocapTrial, model: LowerLimbModel, side: str) -> tuple[str, ...]:
    return _tracked_labels(trial, model, side, "medial")


def _origin_phrase(result: PluginGaitAngles, structure: str) -> str:
    """How both sides' centre or frame of ``structure`` was placed, in words."""
    by_side: dict[str, str] = {}
    for side in SIDES:
        origin = result.origins[structure][side]
        labels = "/".join(result.file_points[structure][side]) or "—"
        if origin == "file":
            by_side[side] = f"the file's {labels}"
        elif origin.startswith("file+"):
            method = _METHOD_NAMES[origin.removeprefix("file+")]
            by_side[side] = f"the file's {labels}, {method} in the frames without it"
        else:
            by_side[side] = _METHOD_NAMES[origin]
    left, right = by_side["left"], by_side["right"]
    if left == right:
        return left
    if all(result.origins[structure][s] == "file" for s in SIDES):
        both = [label for s in SIDES for label in result.file_points[structure][s]]
        return f"the file's {' and '.join(both)}"
    return f"left {left}, right {right}"


def model_notes(result: PluginGaitAngles, trial: MocapTrial, /) -> list[str]:
    """What a variant other than Plug-in Gait computed for this file, and what it is not.

    The first lines of :attr:`PluginGaitAngles.assumptions` for :data:`CGM21_STYLE` (none for
    :data:`PLUGIN_GAIT`, the model the rest describes): how the hip, knee and ankle centres were
    placed (Harrington's regression, or the file's own points: :attr:`PluginGaitAngles.
    origins`), what a static trial would have given, whether the file's medial markers exist
    (they are never used here), and whether the file's own model points (in a CGM 2.2+ export,
    inverse-kinematics frames) were taken.

    Parameters
    ----------
    result : PluginGaitAngles
        From :func:`plugin_gait_angles`.
    trial : MocapTrial
        The trial it was computed from.

    Returns
    -------
    list of str
        One line each.
    """
    if result.model == PLUGIN_GAIT:
        return []
    origins = result.origins
    return [
        _centres_note(result),
        _static_note(result),
        _knee_axis_note(result),
        "the pelvis angles in Plug-in Gait's order (tilt, obliquity, rotation), not CGM 1.1's "
        "reversed sequence (Baker 2001) that pyCGM2's CGM 2.x reports"
        + (
            "; with no tibial torsion the knee and ankle share one tibia frame, as in CGM 1.1"
            if not any(result.subject.tibial_torsion_rad.values())
            and all(origins["tibia"][s] != "file" for s in SIDES)
            else ""
        ),
        _file_points_note(result, trial),
    ]


def _centres_note(result: PluginGaitAngles) -> str:
    hips = {result.origins["hip"][s] for s in SIDES}
    method = _METHOD_NAMES[result.model.hip_centres]
    from_file = any(h.startswith("file") for h in hips)
    computed = any(h != "file" for h in hips)
    short = (
        f"{method} hip centres" if not from_file
        else "the file's own hip centres" if not computed
        else f"the file's own hip centres, else {method}"
    )
    line = (
        f"{result.model.name} (Plug-in Gait segments, {short}): Plug-in Gait's segment axes and "
        f"Cardan orders; hip centres: {_origin_phrase(result, 'hip')}"
    )
    if computed and result.model.hip_centres == "harrington":
        line += (
            " (the pelvis width and depth from the ASIS and PSIS markers, their median over "
            "this trial, no marker-radius correction)"
        )
    if from_file:
        line += (
            " (the file's hip centres are the lab's model's, placed by a method the file does "
            "not record, and not recomputed here)"
        )
    return (
        f"{line}; knee centres: {_origin_phrase(result, 'knee')}; ankle centres: "
        f"{_origin_phrase(result, 'ankle')}; not pyCGM2's CGM 2.1 output, which no reference "
        "here checks"
    )


def _static_note(result: PluginGaitAngles) -> str:
    origins = result.origins
    placed = [s for s in SIDES if origins["hip"][s] != "file"]
    computed = [
        seg for seg in _FILE_SEGMENTS if any(origins[seg][s] != "file" for s in SIDES)
    ]
    line = (
        "no static trial used: CGM 2.x calibrates the hip centres in the pelvis and the thigh, "
        "shank and foot offsets on a static trial"
    )
    if not placed and not computed:
        return line + "; the file's own centres and segment frames carry the lab's calibration"
    if placed:
        line += "; here the hip centres are placed in every frame of this walk"
    line += (
        "; each offset (thigh and shank rotation, tibial torsion, static plantar flexion and "
        "rotation of the foot) is the PROCESSING group's, else 0"
    )
    offsets = origins["foot_offsets"]
    if all(offsets[s] == "none" for s in SIDES):
        return line + (
            ": the ankle dorsiflexion is then the AJC → TOE line against the shank, not "
            "corrected for the foot's shape"
        )
    parts = []
    for side in SIDES:
        if offsets[side] == "file":
            parts.append(f"{side}: the file's foot frame")
        else:
            plant = math.degrees(result.subject.static_plantar_flexion_rad[side])
            rot = math.degrees(result.subject.static_rotation_offset_rad[side])
            parts.append(f"{side}: StaticPlantFlex {plant:+.1f}°, StaticRotOff {rot:+.1f}°")
    return f"{line}: the foot offsets applied ({'; '.join(parts)})"


def _knee_axis_note(result: PluginGaitAngles) -> str:
    medial = [label for s in SIDES for label in result.medial_markers[s]]
    computed = [s for s in SIDES if result.origins["thigh"][s] != "file"]
    if computed:
        where = "" if len(computed) == len(SIDES) else f" ({computed[0]} side)"
        axis = (
            f"the knee's flexion axis{where} comes from the plane of HJC, THI and KNE (the thigh "
            "wand), so the hip and knee rotations carry the wand's placement"
        )
    else:
        axis = "the knee's flexion axis is the file's own thigh frame"
    if not medial:
        return f"no knee alignment device (KAD) or medial knee marker: {axis}"
    return (
        f"medial markers in the file ({', '.join(medial)}), not used by these angles (CGM 2.x "
        "uses them on its static trial, for the knee and ankle centres and the thigh and shank "
        f"offsets), and no knee alignment device (KAD): {axis}"
    )


def _file_points_note(result: PluginGaitAngles, trial: MocapTrial) -> str:
    used = sorted(
        {label for by_side in result.file_points.values() for t in by_side.values() for label in t}
        | {label for label in file_model_labels(trial) if label.startswith("PEL")}
    )
    own = [label for s in SIDES for label in _tracked_labels(trial, result.model, s, "own")]
    hara = any(result.origins["hip"][s] != "file" for s in SIDES) and (
        result.model.hip_centres == "harrington"
    )
    if used:
        line = (
            f"the file's own model points used ({', '.join(used)}; see sources): in a pyCGM2 or "
            "Nexus CGM 2.2+ export these come from the lab's inverse kinematics (segments fitted "
            "to all their markers), which these angles then carry; gaitlab runs no inverse "
            "kinematics itself"
        )
    else:
        line = (
            "no inverse kinematics (CGM 2.2 and later): every centre and segment frame is "
            "computed here from the Plug-in Gait markers"
        )
    if own:
        line += f"; the file's CGM 2.x markers ({', '.join(own)}) are not used"
    if hara:
        line += (
            "; the CGM 2.1 of pyCGM2's later releases and Vicon's places the hip by Hara et al. "
            "2016 (leg length), not Harrington's regression"
        )
    return line


def _structure_inputs(
    side: str,
    pelvis_labels: list[str],
    pelvis_frame_labels: list[str],
    used_labels: Mapping[str, list[str]],
) -> dict[str, tuple[str, ...]]:
    """The labels each joint centre and angle variable of one side is built from.

    As constructed in :func:`plugin_gait_angles`: the raw markers, and the file's own points
    where those were used (their gaps filled from the markers).
    """
    letter = _LETTER[side]

    def file_points(what: str) -> list[str]:
        return list(used_labels.get(f"{side} {what}", []))

    hip = [*pelvis_labels, *file_points("hip")]
    knee = [*hip, f"{letter}THI", f"{letter}KNE", *file_points("knee")]
    ankle = [*knee, f"{letter}TIB", f"{letter}ANK", *file_points("ankle")]
    thigh = [*knee, *file_points("thigh")]
    torsioned = list(ankle)
    tibia = [*torsioned, *file_points("tibia")]
    foot = [*torsioned, f"{letter}TOE", *file_points("foot")]
    by_segments = {
        "pelvic": pelvis_frame_labels,
        "hip": [*pelvis_frame_labels, *thigh],
        "knee": [*thigh, *tibia],
        "ankle": [*torsioned, *foot],
        "foot": foot,
    }
    out = {"hip": hip, "knee": knee, "ankle": ankle}
    for variable in ANGLE_NAMES:
        out[variable] = by_segments[variable.split("_")[0]]
    return {k: tuple(dict.fromkeys(v)) for k, v in out.items()}


def _untracked_notes(
    inputs: Mapping[str, Mapping[str, tuple[str, ...]]],
    marker_gaps: Mapping[str, np.ndarray],
    file_labels: list[str],
) -> list[str]:
    """One line per raw marker missing in many frames, and the structures built on it.

    There they are undefined unless the file's own points stand in.
    """
    out = []
    for label, gaps in marker_gaps.items():
        frac = float(gaps.mean()) if gaps.size else 0.0
        if label in file_labels or frac < MIN_UNTRACKED_FRACTION:
            continue
        needs = [
            f"{side} {what}" + (" joint centre" if what in ("hip", "knee", "ankle") else "")
            for what, by_side in inputs.items()
            for side, labels in by_side.items()
            if label in labels
        ]
        state = "never tracked" if frac >= 1.0 else f"missing in {100 * frac:.0f} % of the frames"
        out.append(
            f"{label} present but {state}: built on it (there, unless the file's own points "
            f"stand in): {', '.join(needs)}"
        )
    return out


def missing_inputs(
    result: PluginGaitAngles, what: str, side: str, frames: np.ndarray, /
) -> list[str]:
    """The labels ``what`` of ``side`` was built from that are missing in most of ``frames``.

    Parameters
    ----------
    result : PluginGaitAngles
        :func:`plugin_gait_angles`' result.
    what : str
        A joint of :attr:`PluginGaitAngles.joint_centres` or a variable of :data:`ANGLE_NAMES`.
    side : str
        ``"left"`` or ``"right"``.
    frames : ndarray of bool, shape (n_frames,)
        The frames asked about (e.g. where the value is NaN).

    Returns
    -------
    list of str
        Labels (``"LTHI"`` …) missing in at least half of ``frames``, most missing first; empty
        where none is (or ``frames`` selects none).
    """
    frames = np.asarray(frames, dtype=bool)
    if not frames.any():
        return []
    labels = result.inputs.get(what, {}).get(side, ())
    gaps = result.marker_gaps
    share = {n: float(gaps[n][frames].mean()) for n in labels if n in gaps}
    named = sorted((n for n, f in share.items() if f >= 0.5), key=lambda n: -share[n])
    # The raw markers first: the file's own points are filled from them where missing.
    raw = [n for n in named if n not in _MODEL_POINT_LABELS]
    return raw or named


def fallback_reason(
    result: PluginGaitAngles,
    what: str,
    side: str,
    other_finite: np.ndarray,
    /,
    *,
    min_fraction: float = PREFERRED_MIN_FRACTION,
) -> str | None:
    """Why Plug-in Gait's ``what`` of ``side`` should not replace another model's, or None.

    Parameters
    ----------
    result : PluginGaitAngles
        :func:`plugin_gait_angles`' result.
    what : str
        A joint of :attr:`PluginGaitAngles.joint_centres` or a variable of :data:`ANGLE_NAMES`.
    side : str
        ``"left"`` or ``"right"``.
    other_finite : ndarray of bool, shape (n_frames,)
        The frames where the other model (the keypoints) has a value; where it has none at all,
        every frame counts.
    min_fraction : float
        Plug-in Gait's value must be finite in at least this fraction of those frames.

    Returns
    -------
    str or None
        None where Plug-in Gait's value is complete enough; else a sentence with the share of
        frames it lacks and the markers missing there (:func:`missing_inputs`).
    """
    if what in result.joint_centres:
        values = np.asarray(result.joint_centres[what][side], dtype=np.float64)
        finite = np.isfinite(values).all(axis=1)
        name = f"{side} {what} joint centre"
    else:
        finite = np.isfinite(np.asarray(result.angles[what][side], dtype=np.float64))
        name = f"{side} {what}"
    finite = np.asarray(finite, dtype=bool)
    frames = np.asarray(other_finite, dtype=bool)
    if not frames.any():
        frames = np.ones_like(finite)
    share = float(finite[frames].mean())
    if share >= min_fraction:
        return None
    missing = missing_inputs(result, what, side, frames & ~finite)
    why = (
        f"{', '.join(missing)} not tracked there"
        if missing
        else "no marker it needs is missing there"
    )
    return (
        f"{result.model.name}'s {name} is missing in {100 * (1 - share):.0f} % of the "
        f"{int(frames.sum())} frames ({why})"
    )


def angles_in_use(
    result: PluginGaitAngles,
    other: Mapping[str, Mapping[str, np.ndarray]],
    variables: tuple[str, ...],
    /,
    *,
    other_name: str = "keypoint",
    min_fraction: float = PREFERRED_MIN_FRACTION,
) -> tuple[dict[str, dict[str, np.ndarray]], list[str]]:
    """Plug-in Gait's angles where complete enough, per variable and side, else another model's.

    Two models are never mixed inside one curve: each side of each variable is either Plug-in
    Gait's whole curve (NaN where it has none) or the other model's (:func:`fallback_reason`).

    Parameters
    ----------
    result : PluginGaitAngles
        :func:`plugin_gait_angles`' result.
    other : mapping
        ``variable → side → ndarray (n_frames,)``: the other model's angles (the keypoints').
    variables : tuple of str
        The variables to choose (names of :data:`ANGLE_NAMES` that ``other`` also has).
    other_name : str
        The other model's name, for the notes.
    min_fraction : float
        See :func:`fallback_reason`.

    Returns
    -------
    angles : dict
        ``variable → side → ndarray``, only the variables where at least one side is Plug-in
        Gait's (the other side then the other model's curve).
    notes : list of str
        One line per variable and side that kept the other model's curve, and why.
    """
    angles: dict[str, dict[str, np.ndarray]] = {}
    notes: list[str] = []
    for variable in variables:
        chosen: dict[str, np.ndarray] = {}
        own = 0
        for side in SIDES:
            theirs = np.asarray(other[variable][side], dtype=np.float64)
            why = fallback_reason(
                result, variable, side, np.isfinite(theirs), min_fraction=min_fraction
            )
            if why is None:
                chosen[side] = result.angles[variable][side]
                own += 1
            else:
                chosen[side] = theirs
                notes.append(f"{why}; the {other_name} angle kept for this side")
        if own:
            angles[variable] = chosen
    return angles, notes


def _corrected_foot(
    toe: np.ndarray,
    ajc: np.ndarray,
    ankle_axis: np.ndarray,
    *,
    plantar_flexion_rad: float,
    rotation_offset_rad: float,
    side: str,
) -> np.ndarray:
    """The foot frame for the angles: x towards the toe, y left, z dorsal.

    PiG's uncorrected foot (z TOE → AJC, y the ankle axis) is turned about its y by the static
    plantar flexion and then about its new x by the static rotation offset (sign mirrored on
    the right), and re-expressed so that it coincides with the shank at a neutral ankle.
    """
    raw = _frame_from_zy(ajc - toe, ankle_axis)
    x, y, z = raw[..., 0], raw[..., 1], raw[..., 2]
    cb, sb = math.cos(plantar_flexion_rad), math.sin(plantar_flexion_rad)
    x, z = cb * x + sb * z, -sb * x + cb * z
    alpha = -rotation_offset_rad if side == "left" else rotation_offset_rad
    ca, sa = math.cos(alpha), math.sin(alpha)
    y, z = ca * y + sa * z, -sa * y + ca * z
    return _frame(-z, y, x)


# --- comparison with the lab software's own outputs ----------------------------------------------


@dataclass(frozen=True)
class OutputComparison:
    """gaitlab's angle against the file's Plug-in Gait output, over the labelled cycles.

    Attributes
    ----------
    variable, side : str
        A name of :data:`ANGLE_NAMES` and ``"left"`` / ``"right"``.
    output : str
        The file's point and component compared, e.g. ``"LKneeAngles[0]"``.
    n_cycles : int
        Cycles (heel strike to the next of the same side) where both curves are complete.
    rom_error_median_deg : float
        Median over the cycles of |ROM gaitlab − ROM output|.
    curve_rmse_deg : float
        RMSE between the two mean curves (101 samples) after removing their mean difference.
    offset_deg : float
        Mean difference of the mean curves, gaitlab − output.
    """

    variable: str
    side: str
    output: str
    n_cycles: int
    rom_error_median_deg: float
    curve_rmse_deg: float
    offset_deg: float


def _cycle_curve(values: np.ndarray, i0: int, i1: int, n_samples: int) -> np.ndarray:
    seg = values[i0 : i1 + 1]
    if seg.size < 2 or not np.isfinite(seg).all():
        return np.full(n_samples, np.nan)
    return np.interp(np.linspace(0.0, seg.size - 1, n_samples), np.arange(seg.size), seg)


def compare_with_outputs(
    trial: MocapTrial,
    result: PluginGaitAngles,
    /,
    *,
    variables: tuple[str, ...] = ANGLE_NAMES,
    n_samples: int = 101,
) -> list[OutputComparison]:
    """Compare the angles with the Plug-in Gait outputs the file carries, cycle by cycle.

    Parameters
    ----------
    trial : MocapTrial
        The trial, with its labelled heel strikes (``trial.events``) and the lab software's
        angle points (``trial.angles``: ``LKneeAngles`` …).
    result : PluginGaitAngles
        :func:`plugin_gait_angles` of the same trial.
    variables : tuple of str
        Which variables to compare (those without an output in the file are skipped).
    n_samples : int
        Samples of a time-normalised cycle (0–100 %).

    Returns
    -------
    list of OutputComparison
        One per variable and side that has an output and at least one complete cycle.

    Notes
    -----
    A cycle runs from a labelled heel strike to the next one of the same side, both cut at the
    nearest frame; each curve is resampled linearly over the cycle.
    """
    out: list[OutputComparison] = []
    strikes = trial.events[trial.events["kind"] == "heel_strike"]
    for side in SIDES:
        times = np.sort(strikes.loc[strikes["side"] == side, "time_s"].to_numpy(dtype=float))
        frames = np.rint((times - trial.first_time_s) * trial.rate_hz).astype(int)
        cycles = [
            (int(a), int(b)) for a, b in itertools.pairwise(frames) if 0 <= a < b < trial.n_frames
        ]
        for variable in variables:
            point, component = PIG_OUTPUT[variable]
            name = f"{_LETTER[side]}{point}"
            if name not in trial.angles or not cycles:
                continue
            ours = result.angles[variable][side]
            theirs = trial.angles[name][:, component]
            pairs = [
                (_cycle_curve(ours, a, b, n_samples), _cycle_curve(theirs, a, b, n_samples))
                for a, b in cycles
            ]
            pairs = [(o, t) for o, t in pairs if np.isfinite(o).all() and np.isfinite(t).all()]
            if not pairs:
                continue
            rom = [abs(np.ptp(o) - np.ptp(t)) for o, t in pairs]
            diff = np.mean([o for o, _ in pairs], axis=0) - np.mean([t for _, t in pairs], axis=0)
            offset = float(np.mean(diff))
            out.append(
                OutputComparison(
                    variable=variable,
                    side=side,
                    output=f"{name}[{component}]",
                    n_cycles=len(pairs),
                    rom_error_median_deg=float(np.median(rom)),
                    curve_rmse_deg=float(np.sqrt(np.mean((diff - offset) ** 2))),
                    offset_deg=offset,
                )
            )
    return out
