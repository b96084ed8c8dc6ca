"""One entry for every recorded-motion file: C3D, OpenSim TRC and BVH → gaitlab's keypoints.

:func:`read_motion` reads the file, recognises its marker set or joint naming
(:mod:`gaitlab.mocap.markersets`), applies a user's mapping (:mod:`gaitlab.mocap.mapping`) and turns
the lab frame Z up. BVH units and up axis come from the file's own skeleton (its rest-pose leg),
unless given.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from gaitlab import skeleton
from gaitlab.errors import InputError, MotionFileError
from gaitlab.gait.joint_centres import map_points
from gaitlab.mocap.axes import turn_z_up
from gaitlab.mocap.c3d import MocapTrial, read_c3d
from gaitlab.mocap.mapping import parse_mapping
from gaitlab.mocap.markersets import expand_label, normalise_label, recognise

logger = logging.getLogger(__name__)

__all__ = [
    "MOTION_SUFFIXES",
    "UPRIGHT_LEG_FRACTION",
    "RecordedMotion",
    "bvh_trial",
    "describe",
    "mocap_to_keypoints",
    "read_motion",
]

MOTION_SUFFIXES: tuple[str, ...] = (".c3d", ".trc", ".bvh")


@dataclass
class RecordedMotion:
    """A motion file mapped onto the 17 keypoints.

    Attributes
    ----------
    trial : MocapTrial
        The file's points (m), rate, time base and labelled events (C3D only).
    time_s : ndarray, shape (n_frames,)
        On the file's time base.
    keypoints_m : ndarray, shape (n_frames, 17, 3)
        Lab frame turned Z up, m; NaN where absent.
    info : dict
        :func:`mocap_to_keypoints`'s, plus ``format``, ``vertical`` (how the
        file's vertical was found) and, for BVH, ``units``.
    """

    trial: MocapTrial
    time_s: np.ndarray
    keypoints_m: np.ndarray
    info: dict[str, Any]

    @property
    def events(self) -> pd.DataFrame:
        """The file's labelled events (empty for TRC and BVH)."""
        return self.trial.events


def mocap_to_keypoints(
    trial: MocapTrial,
    /,
    *,
    mapping: Mapping[str, Any] | None = None,
    bvh: bool = False,
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Map a trial's markers onto gaitlab's 17 keypoints (lab frame, m).

    The marker set is recognised from the labels (:func:`gaitlab.mocap.markersets.recognise`:
    Plug-in Gait, CGM 2.x, Helen Hayes, CAST / IOR, Codamotion, Xsens MVN, Theia3D, Pose2Sim,
    OpenCap, gaitlab's own export) and the joint centres are built by its method
    (:mod:`gaitlab.gait.joint_centres`); a user's mapping overrides it keypoint by keypoint.

    Parameters
    ----------
    trial : MocapTrial
        From :func:`read_c3d` (or :func:`gaitlab.mocap.trc.read_trc`).
    mapping : mapping, optional
        Keypoint → marker name, expression (``"mid(A, B)"``) or alternatives
        (:func:`gaitlab.mocap.mapping.parse_mapping`).
    bvh : bool
        The points are BVH joints (recognise the BVH joint namings).

    Returns
    -------
    time_s : ndarray, shape (n_frames,)
        On the trial's time base.
    keypoints_m : ndarray, shape (n_frames, 17, 3)
        In :data:`gaitlab.skeleton.KEYPOINTS` order, lab frame, m; NaN where absent.
    info : dict
        ``marker_set``, ``sources`` (keypoint → what it was built from), ``missing``
        (keypoints left NaN), ``hip_centre_method``, ``pelvis_width_m``, ``heel_source`` and
        ``heel_fallback`` (side → the distal point standing in for a missing heel marker),
        ``unused_markers``, ``warnings``.

    Raises
    ------
    MotionFileError
        When a keypoint of :data:`CORE_KEYPOINTS` cannot be built; the one-line message lists
        what is missing, the markers found and the ``--markers`` option.
    InputError
        A mapping key that is not a gaitlab keypoint.
    """
    parsed = parse_mapping(mapping, source="mapping") if mapping else None
    kp, info = map_points(
        trial.markers,
        n_frames=trial.n_frames,
        source=str(trial.path),
        mapping=parsed,
        processing=trial.processing,
        bvh=bvh,
    )
    for line in info["warnings"]:
        logger.warning(line)
    return trial.time_s, kp, info


def _vertical_of_keypoints(kp: np.ndarray) -> tuple[int, float]:
    """The axis (and sign) along which the pelvis lies farthest above the feet (ankles)."""
    pelvis = kp[:, skeleton.KEYPOINT_INDEX["pelvis"]]
    feet = 0.5 * (
        kp[:, skeleton.KEYPOINT_INDEX["l_ankle"]] + kp[:, skeleton.KEYPOINT_INDEX["r_ankle"]]
    )
    diff = np.nanmedian(pelvis - feet, axis=0)
    if not np.isfinite(diff).all():
        return 2, 1.0
    axis = int(np.argmax(np.abs(diff)))
    return axis, (1.0 if diff[axis] > 0 else -1.0)


#: A walking body's hips lie above its ankles by at least this many leg lengths (the hip-to-ankle
#: bones of the rest pose): about 0.9 in mid-stance, more than 0.8 anywhere in a gait cycle; a
#: lying or crawling body, or one turned about the wrong axis, has much less along its vertical.
UPRIGHT_LEG_FRACTION = 0.6


def _posed_up_axis(
    positions_m: np.ndarray, /, *, hip: int, ankle: int, leg_m: float
) -> tuple[int, float] | None:
    """The file axis (and sign) along which the posed hip lies above the ankle by most of a leg.

    Parameters
    ----------
    positions_m : ndarray, shape (n_frames, n_joints, 3)
        Joint positions in the file's axes, m (after forward kinematics: the root's rotation
        applied).
    hip, ankle : int
        Joint indices of one leg.
    leg_m : float
        The rest-pose leg (hip to ankle bones), m.

    Returns
    -------
    tuple or None
        ``(axis, sign)``, or ``None`` when no axis has the hip above the ankle by
        :data:`UPRIGHT_LEG_FRACTION` leg lengths (the posed body is not upright).
    """
    with np.errstate(all="ignore"):
        d = np.nanmedian(positions_m[:, hip] - positions_m[:, ankle], axis=0)
    if not np.isfinite(d).all():
        return None
    axis = int(np.argmax(np.abs(d)))
    if abs(float(d[axis])) < UPRIGHT_LEG_FRACTION * leg_m:
        return None
    return axis, (1.0 if d[axis] > 0 else -1.0)


def _leg_joints(bvh: Any, mapping: Mapping[str, Any] | None) -> tuple[int, int] | None:
    """Indices of the left hip and ankle joints (by the recognised naming, or the mapping)."""
    names = {normalise_label(n): i for i, n in enumerate(bvh.names)}
    mset = recognise(bvh.names, bvh=True)
    hip = ankle = None
    if mset is not None:
        for role, slot in (("hjc", "hip"), ("ajc", "ankle")):
            for alt in mset.roles.get(role, ()):
                idx = names.get(normalise_label(expand_label(alt[0], "left")))
                if idx is not None:
                    hip = idx if slot == "hip" else hip
                    ankle = idx if slot == "ankle" else ankle
                    break
    for key, slot in (("l_hip", "hip"), ("l_ankle", "ankle")):
        if mapping and key in mapping:
            idx = names.get(normalise_label(mapping[key][0][0]))
            if idx is not None:
                hip = idx if slot == "hip" else hip
                ankle = idx if slot == "ankle" else ankle
    if hip is None or ankle is None:
        return None
    return hip, ankle


def bvh_trial(
    path: Path | str,
    /,
    *,
    mapping: Mapping[str, Any] | None = None,
    scale_m: float | None = None,
    up_axis: str | None = None,
) -> tuple[MocapTrial, dict[str, Any]]:
    """A BVH file's joint positions as a trial of points (m, Z up).

    Parameters
    ----------
    path : Path or str
        The BVH file.
    mapping : mapping, optional
        A user's mapping (names the hip and ankle joints when the naming is not known).
    scale_m : float, optional
        Metres per file unit; by default the unit (m, cm, mm, inches, CMU units) that makes the
        rest-pose leg (hip to ankle bones) nearest an adult's.
    up_axis : str, optional
        ``"x"``, ``"y"`` or ``"z"``: the file's vertical; by default the axis along which the
        rest-pose leg hangs.

    Returns
    -------
    trial : MocapTrial
        Points by joint name (End Sites ``<joint>_end``), frame 1 at 0 s, no events.
    info : dict
        ``units`` and ``vertical`` (how they were found).
    """
    from gaitlab.mocap.bvh import infer_unit, read_bvh, rest_up_axis

    path = Path(path)
    bvh = read_bvh(path)
    leg = _leg_joints(bvh, mapping)
    chain: list[int] = []
    if leg is not None:
        j = leg[1]
        while j >= 0 and j != leg[0]:
            chain.append(j)
            j = bvh.joints[j].parent
        chain = [leg[0], *reversed(chain)] if j == leg[0] else []
    if up_axis is not None:
        if up_axis not in skeleton.AXES:
            raise InputError(f"BVH up axis (--bvh-up) must be 'x', 'y' or 'z', got {up_axis!r}")
        axis, sign, how_up = skeleton.AXES.index(up_axis), 1.0, f"{up_axis.upper()} up (given)"
    elif chain:
        axis, sign = rest_up_axis(bvh, leg_chain=chain)
        how_up = f"{'+' if sign > 0 else '−'}{skeleton.AXES[axis].upper()} up (rest-pose leg)"
    else:
        axis, sign, how_up = 1, 1.0, "Y up (BVH's convention; no leg joints to check)"
    if scale_m is None:
        if not chain:
            raise MotionFileError(
                f"{path}: no known BVH joint naming (joints: {', '.join(bvh.names[:30])}); "
                'give a mapping with --markers FILE (keypoint = "JOINT")'
            )
        length = float(sum(np.linalg.norm(bvh.joints[i].offset) for i in chain[1:]))
        if not (np.isfinite(length) and length > 0):
            raise MotionFileError(
                f"{path}: the rest-pose leg ({bvh.names[chain[0]]} to {bvh.names[chain[-1]]}) "
                f"has length {length:g}, so the file's units cannot be inferred from it; "
                "give them (--bvh-scale / bvh_scale_m: metres per file unit)"
            )
        unit, scale_m = infer_unit(length)
        how_units = f"{unit} (rest-pose leg {length:.4g} file units)"
    elif not (np.isfinite(scale_m) and scale_m > 0):
        raise InputError(
            f"BVH scale (--bvh-scale) must be a positive number of metres per unit, got {scale_m!r}"
        )
    else:
        how_units = f"{scale_m:g} m per unit (given)"
    file_m = bvh.positions(scale_m=scale_m)
    if up_axis is None and chain and leg is not None:
        # The rest pose says where up is only if the root's rotation leaves it up; a file whose
        # rest pose lies down (legs along −X, say) and that is stood up by its root's rotation
        # must be turned by its posed body, else it would be read lying on the floor.
        leg_m = float(sum(np.linalg.norm(bvh.joints[i].offset) for i in chain[1:])) * scale_m
        with np.errstate(all="ignore"):
            rest_height_m = sign * float(
                np.nanmedian(file_m[:, leg[0], axis] - file_m[:, leg[1], axis])
            )
        posed = _posed_up_axis(file_m, hip=leg[0], ankle=leg[1], leg_m=leg_m)
        if not rest_height_m >= UPRIGHT_LEG_FRACTION * leg_m and posed is not None:
            rest_how = how_up.split(" (")[0]
            axis, sign = posed
            how_up = (
                f"{'+' if sign > 0 else '−'}{skeleton.AXES[axis].upper()} up (posed body: the "
                f"rest-pose leg says {rest_how}, the root's rotation stands the body up)"
            )
    raw = turn_z_up(file_m, axis=axis, sign=sign)
    points = {name: raw[:, i] for i, name in enumerate(bvh.names)}
    trial = MocapTrial(
        path=path,
        markers=points,
        angles={},
        rate_hz=bvh.rate_hz,
        first_frame=1,
        events=skeleton.events_table(),
    )
    return trial, {"units": how_units, "vertical": how_up}


def read_motion(
    path: Path | str,
    /,
    *,
    mapping: Mapping[str, Any] | None = None,
    bvh_scale_m: float | None = None,
    bvh_up_axis: str | None = None,
) -> RecordedMotion:
    """Read a C3D, TRC or BVH file and map it onto gaitlab's 17 keypoints.

    Parameters
    ----------
    path : Path or str
        ``.c3d``, ``.trc`` or ``.bvh``.
    mapping : mapping, optional
        A user's mapping (:func:`gaitlab.mocap.mapping.parse_mapping` or
        :func:`gaitlab.mocap.mapping.read_mapping_file`).
    bvh_scale_m, bvh_up_axis : optional
        BVH units and vertical, when the file's skeleton should not decide them.

    Returns
    -------
    RecordedMotion

    Raises
    ------
    InputError
        An unknown file type or a bad mapping.
    MotionFileError
        The file cannot be read or its markers cannot be mapped (the message names the missing
        keypoints, the markers found and ``--markers``).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    extra: dict[str, Any] = {"format": suffix.lstrip(".").upper()}
    if mapping:
        mapping = parse_mapping(mapping, source="mapping")
    if suffix == ".c3d":
        trial = read_c3d(path)
    elif suffix == ".trc":
        from gaitlab.mocap.trc import read_trc

        trial = read_trc(path)
    elif suffix == ".bvh":
        trial, bvh_info = bvh_trial(path, mapping=mapping, scale_m=bvh_scale_m, up_axis=bvh_up_axis)
        extra.update(bvh_info)
    else:
        raise InputError(
            f"motion file {path} must be a {', '.join(MOTION_SUFFIXES[:-1])} or "
            f"{MOTION_SUFFIXES[-1]} file"
        )
    time_s, kp, info = mocap_to_keypoints(trial, mapping=mapping, bvh=suffix == ".bvh")
    if suffix != ".bvh":
        axis, sign = _vertical_of_keypoints(kp)
        extra["vertical"] = (
            f"{'+' if sign > 0 else '−'}{skeleton.AXES[axis].upper()} up (pelvis above ankles)"
        )
        if (axis, sign) != (2, 1.0):
            kp = turn_z_up(kp, axis=axis, sign=sign)
            extra["vertical"] += ", turned Z up"
            extra["z_up_turn"] = (axis, sign)
    info.update(extra)
    return RecordedMotion(trial=trial, time_s=time_s, keypoints_m=kp, info=info)


def describe(motion: RecordedMotion, /) -> list[str]:
    """What ``--show-markers`` prints: the set, each keypoint's source, what is missing.

    Returns
    -------
    list of str
        One line each.
    """
    info = motion.info
    lines = [
        f"{motion.trial.path}: {info['format']}, {motion.trial.n_frames} frames at "
        f"{motion.trial.rate_hz:g} Hz",
        f"marker set: {info.get('marker_set') or 'none recognised'}",
    ]
    if info.get("hip_centre_method"):
        lines.append(f"hip centres: {info['hip_centre_method']}")
    for key in ("units", "vertical"):
        if info.get(key):
            lines.append(f"{key}: {info[key]}")
    width = max(len(k) for k in skeleton.KEYPOINTS)
    for name in skeleton.KEYPOINTS:
        src = info["sources"].get(name)
        lines.append(f"  {name:<{width}}  {'; '.join(src) if src else 'MISSING'}")
    if info.get("heel_fallback"):
        for side, what in info["heel_fallback"].items():
            lines.append(f"heel fallback ({side}): {what}")
    if info.get("unused_markers"):
        lines.append(f"not used: {', '.join(info['unused_markers'])}")
    for w in info.get("warnings", []):
        lines.append(f"warning: {w}")
    return lines
