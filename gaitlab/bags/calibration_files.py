"""Calibration files that override what a bag says about its cameras.

Two formats are read:

* **gaitlab JSON**: the layout of :meth:`gaitlab.calibration.Rig.to_dict` (per camera
  ``width, height, fx, fy, cx, cy, walker_from_camera``), as written into ``run.json`` and the
  simulator's ``scenario.json`` (there under the key ``rig``, which is accepted too).
* **Smart Walker Database** (SMARTWALKER-DATABASE.md): ``participantNN_intrinsic_calibration.json``
  (``posture_camera`` / ``gait_camera``, each a 4×4 or 3×3 matrix with fx, fy, cx, cy in the
  places of K) and ``participantNN_extrinsic_calibration.json`` (``CamGaitToPostureTransform``,
  4×4, the gait camera's optical frame → the posture camera's). Either file, or the folder that
  holds both, may be given; the other file is found beside it.

The database gives no mounting of the cameras on the walker, only the gait camera relative to the
posture camera. The posture camera is therefore placed at a documented default mounting,
:data:`SWDB_POSTURE_MOUNT` (the posture camera's mounting of
:data:`gaitlab.calibration.ASBGO_MOUNTING`, 1.00 m above the floor on the walker frame's
origin, 8° up: the simulator's, so models trained on simulated sessions see the same
geometry), and the gait camera follows from the file's transform. Heights and distances in the
walker frame thus carry the error of that assumption; posture-camera-frame
results (the paper's) do not. Image sizes are not in the files: 640×480, the Astra's, is assumed.
"""

from __future__ import annotations

import json
import logging
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.calibration import (
    ASBGO_MOUNTING,
    CameraCalibration,
    Intrinsics,
    Rig,
    camera_mount,
)
from gaitlab.errors import CalibrationError
from gaitlab.skeleton import GAIT_CAMERA, POSTURE_CAMERA

__all__ = [
    "SWDB_IMAGE_SIZE",
    "SWDB_POSTURE_MOUNT",
    "load_calibration",
    "load_posture_from_gait",
    "read_json",
    "read_swdb_calibration",
    "swdb_calibration_paths",
]

log = logging.getLogger(__name__)

SWDB_POSTURE_MOUNT: dict[str, float] = dict(ASBGO_MOUNTING[POSTURE_CAMERA])
"""Assumed mounting of the posture camera for Smart Walker Database calibrations."""
SWDB_IMAGE_SIZE: tuple[int, int] = (640, 480)
"""(width, height) assumed for Smart Walker Database intrinsics."""

_INTRINSIC_RE = re.compile(r"^(participant\d+)_intrinsic_calibration\.json$")
_EXTRINSIC_RE = re.compile(r"^(participant\d+)_extrinsic_calibration\.json$")


def read_json(path: Path, *, what: str = "calibration file") -> Any:
    """The JSON in ``path``; any failure a one-line :class:`CalibrationError` naming ``what``."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as err:
        raise CalibrationError(f"{what} {path} does not exist") from err
    except (OSError, UnicodeDecodeError) as err:
        raise CalibrationError(f"cannot read {what} {path}: {err}") from err
    except json.JSONDecodeError as err:
        raise CalibrationError(
            f"{what} {path} is not valid JSON (line {err.lineno}: {err.msg})"
        ) from err


def swdb_calibration_paths(path: Path | str, /) -> tuple[Path, Path]:
    """Find the intrinsic and extrinsic files of a Smart Walker Database participant.

    Parameters
    ----------
    path : Path
        One of the two files, or a folder holding ``participantNN_intrinsic_calibration.json`` and
        ``participantNN_extrinsic_calibration.json``.

    Returns
    -------
    intrinsic, extrinsic : Path
    """
    path = Path(path)
    if path.is_dir():
        intr = sorted(p for p in path.iterdir() if _INTRINSIC_RE.match(p.name))
        extr = sorted(p for p in path.iterdir() if _EXTRINSIC_RE.match(p.name))
        if len(intr) != 1 or len(extr) != 1:
            raise CalibrationError(
                f"{path} must hold exactly one participantNN_intrinsic_calibration.json and one "
                f"participantNN_extrinsic_calibration.json (found {len(intr)} and {len(extr)})"
            )
        return intr[0], extr[0]
    if m := _INTRINSIC_RE.match(path.name):
        return path, path.with_name(f"{m.group(1)}_extrinsic_calibration.json")
    if m := _EXTRINSIC_RE.match(path.name):
        return path.with_name(f"{m.group(1)}_intrinsic_calibration.json"), path
    raise CalibrationError(
        f"{path} is not named like a Smart Walker Database calibration file "
        "(participantNN_intrinsic_calibration.json / participantNN_extrinsic_calibration.json)"
    )


def _matrix(value: Any, shape: tuple[int, ...], what: str) -> np.ndarray:
    try:
        m = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise CalibrationError(f"{what} is not a numeric matrix") from err
    if m.shape != shape or not np.all(np.isfinite(m)):
        raise CalibrationError(
            f"{what} must be a finite {'×'.join(map(str, shape))} matrix, got shape {m.shape}"
        )
    return m


def _swdb_intrinsics(entry: Any, what: str) -> Intrinsics:
    m = np.asarray(entry, dtype=object)
    shape = (4, 4) if m.shape == (4, 4) else (3, 3)
    k = _matrix(entry, shape, what)
    width, height = SWDB_IMAGE_SIZE
    return Intrinsics(width=width, height=height, fx=k[0, 0], fy=k[1, 1], cx=k[0, 2], cy=k[1, 2])


def read_swdb_calibration(
    intrinsic: Path | str,
    extrinsic: Path | str | None = None,
    /,
    *,
    posture_mount: dict[str, float] | None = None,
) -> Rig:
    """Read a Smart Walker Database calibration as a :class:`Rig`.

    Parameters
    ----------
    intrinsic : Path
        ``participantNN_intrinsic_calibration.json``, the other file or the folder of both.
    extrinsic : Path, optional
        ``participantNN_extrinsic_calibration.json``; found beside ``intrinsic`` when not given.
    posture_mount : dict, optional
        ``x_m, y_m, z_m, pitch_deg`` of the posture camera on the walker
        (:func:`gaitlab.calibration.camera_mount`); :data:`SWDB_POSTURE_MOUNT` when not given.

    Returns
    -------
    Rig
        Intrinsics from the file (640×480 assumed), ``walker_from_posture`` from the mounting and
        ``walker_from_gait = walker_from_posture @ CamGaitToPostureTransform``.

    Notes
    -----
    A translation longer than 10 (m) is taken to be in millimetres and converted, with a warning.
    """
    if extrinsic is None:
        intr_path, extr_path = swdb_calibration_paths(intrinsic)
    else:
        intr_path, extr_path = Path(intrinsic), Path(extrinsic)
    intr = read_json(intr_path)
    extr = read_json(extr_path)
    if not isinstance(intr, dict):
        raise CalibrationError(f"{intr_path} must hold a JSON object")
    if not isinstance(extr, dict):
        raise CalibrationError(f"{extr_path} must hold a JSON object")
    missing = [c for c in (POSTURE_CAMERA, GAIT_CAMERA) if c not in intr]
    if missing:
        found = ", ".join(map(str, intr))
        raise CalibrationError(
            f"{intr_path} lacks {', '.join(missing)} (expected keys posture_camera and "
            f"gait_camera with a 4×4 camera matrix each; found {found or 'none'})"
        )
    if "CamGaitToPostureTransform" not in extr:
        raise CalibrationError(
            f"{extr_path} lacks CamGaitToPostureTransform (expected a 4×4 matrix; found "
            f"{', '.join(map(str, extr)) or 'none'})"
        )
    k_posture = _swdb_intrinsics(intr[POSTURE_CAMERA], f"{intr_path}: {POSTURE_CAMERA}")
    k_gait = _swdb_intrinsics(intr[GAIT_CAMERA], f"{intr_path}: {GAIT_CAMERA}")
    posture_from_gait = _matrix(
        extr["CamGaitToPostureTransform"], (4, 4), f"{extr_path}: CamGaitToPostureTransform"
    ).copy()
    if np.linalg.norm(posture_from_gait[:3, 3]) > 10.0:
        log.warning(
            "%s: CamGaitToPostureTransform translation %.0f is taken to be in mm",
            extr_path,
            np.linalg.norm(posture_from_gait[:3, 3]),
        )
        posture_from_gait[:3, 3] /= 1000.0
    mount = dict(SWDB_POSTURE_MOUNT if posture_mount is None else posture_mount)
    walker_from_posture = camera_mount(**mount)
    try:
        return Rig(
            posture=CameraCalibration(
                name=POSTURE_CAMERA, intrinsics=k_posture, walker_from_camera=walker_from_posture
            ),
            gait=CameraCalibration(
                name=GAIT_CAMERA,
                intrinsics=k_gait,
                walker_from_camera=walker_from_posture @ posture_from_gait,
            ),
        )
    except CalibrationError as err:
        raise CalibrationError(f"{extr_path}: {err}") from err


def load_calibration(path: Path | str | Sequence[Path | str], /) -> Rig:
    """Read a calibration file: gaitlab JSON or the Smart Walker Database files.

    Parameters
    ----------
    path : Path or sequence of Path
        A gaitlab JSON file (``Rig.to_dict`` layout, or an object with it under ``rig``); a Smart
        Walker Database intrinsic or extrinsic file, the folder of both, or the pair of them.

    Returns
    -------
    Rig

    Raises
    ------
    CalibrationError
        Naming the file and what it lacks.
    """
    if not isinstance(path, (str, Path)):
        paths = [Path(p) for p in path]
        if len(paths) == 1:
            return load_calibration(paths[0])
        if len(paths) != 2:
            raise CalibrationError(
                f"expected one calibration file or the intrinsic/extrinsic pair, got {len(paths)}"
            )
        names = [p.name for p in paths]
        if _EXTRINSIC_RE.match(names[0]) and _INTRINSIC_RE.match(names[1]):
            paths.reverse()
        return read_swdb_calibration(paths[0], paths[1])
    p = Path(path)
    if p.is_dir() or _INTRINSIC_RE.match(p.name) or _EXTRINSIC_RE.match(p.name):
        return read_swdb_calibration(p)
    data = read_json(p)
    if isinstance(data, dict) and isinstance(data.get("rig"), dict):
        data = data["rig"]
    if not isinstance(data, dict):
        raise CalibrationError(f"calibration file {p} must hold a JSON object")
    if POSTURE_CAMERA in data and not isinstance(data[POSTURE_CAMERA], dict):
        # A Smart Walker Database intrinsic file under another name.
        raise CalibrationError(
            f"{p} looks like a Smart Walker Database intrinsic file: name it "
            "participantNN_intrinsic_calibration.json beside its extrinsic file, or pass both"
        )
    return Rig.from_dict(data, source=f"calibration file {p}")


def load_posture_from_gait(path: Path | str, /) -> np.ndarray:
    """Read the transform between the walker's cameras (gait optical frame → posture optical).

    Accepted: a Smart Walker Database extrinsic file (``CamGaitToPostureTransform``); the walker
    recorder's ``extrinsics.json`` (a bare 4×4 matrix, or an object holding one under
    ``CamGaitToPostureTransform``, ``posture_from_gait`` or ``gait_to_posture``); or a gaitlab
    calibration (``Rig.to_dict`` layout, e.g. written by ``gaitlab calibrate``), whose two
    mountings give it.

    Returns
    -------
    ndarray, shape (4, 4)
        ``posture_from_gait``; a translation longer than 10 is taken to be in mm and converted.

    Raises
    ------
    CalibrationError
        Naming the file and what it lacks.
    """
    p = Path(path)
    data = read_json(p)
    if isinstance(data, dict) and isinstance(data.get("rig"), dict):
        data = data["rig"]
    if isinstance(data, dict) and isinstance(data.get(POSTURE_CAMERA), dict):
        return Rig.from_dict(data, source=f"calibration file {p}").posture_from_gait
    value = data
    if isinstance(data, dict):
        keys = ("CamGaitToPostureTransform", "posture_from_gait", "gait_to_posture")
        value = next((data[k] for k in keys if k in data), None)
        if value is None:
            raise CalibrationError(
                f"{p} holds no gait → posture transform (expected a 4×4 matrix, or one under "
                f"{', '.join(keys)}, or a gaitlab calibration; found {', '.join(map(str, data))})"
            )
    m = _matrix(value, (4, 4), f"{p}: gait → posture transform").copy()
    if np.linalg.norm(m[:3, 3]) > 10.0:
        log.warning("%s: translation %.0f is taken to be in mm", p, np.linalg.norm(m[:3, 3]))
        m[:3, 3] /= 1000.0
    r = m[:3, :3]
    rigid = np.allclose(r @ r.T, np.eye(3), atol=1e-5) and np.linalg.det(r) > 0
    if not rigid or not np.allclose(m[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise CalibrationError(
            f"{p}: the gait → posture transform is not rigid (expected a rotation and a "
            "translation, last row 0 0 0 1)"
        )
    return m
