"""Projection_Raw: the paper's geometric baseline for the 3D-Stage.

Each 2D keypoint is back-projected with the depth measured at it and its camera's pinhole
intrinsics; keypoints of the gait camera are then moved into the posture camera's frame with the
rig's gait → posture extrinsics (Palermo et al., "Projection Residual", before the residual
layers). It lands on the body surface, not inside it, and has no answer where depth is missing.
"""

from __future__ import annotations

import numpy as np

from gaitlab.calibration import Rig, apply_transform
from gaitlab.errors import InputError


def backproject_to_posture(
    uv_camera_px: np.ndarray,
    camera_index: np.ndarray,
    depth_m: np.ndarray,
    rig: Rig,
    /,
) -> np.ndarray:
    """Back-project keypoints of either camera into the posture camera's optical frame.

    Parameters
    ----------
    uv_camera_px : ndarray, shape (N, K, 2)
        Keypoints in the 640×480 pixels of their camera.
    camera_index : ndarray of int, shape (N, K)
        0 posture camera, 1 gait camera.
    depth_m : ndarray, shape (N, K)
        Depth (optical z) at each keypoint, m; NaN where none.
    rig : Rig
        Calibration of both cameras.

    Returns
    -------
    ndarray, shape (N, K, 3)
        Points in the posture camera frame, m; NaN where the depth is NaN.
    """
    uv = np.asarray(uv_camera_px, dtype=np.float64)
    cam = np.asarray(camera_index)
    z = np.asarray(depth_m, dtype=np.float64)
    if uv.shape[:-1] != cam.shape or cam.shape != z.shape or uv.shape[-1] != 2:
        raise InputError(
            "uv_camera_px (N, K, 2), camera_index (N, K) and depth_m (N, K) must agree, "
            f"got {uv.shape}, {cam.shape}, {z.shape}"
        )
    p_posture = rig.posture.intrinsics.backproject(uv, z)
    p_gait = apply_transform(rig.posture_from_gait, rig.gait.intrinsics.backproject(uv, z))
    return np.where((cam == 1)[..., None], p_gait, p_posture)


def projection_raw(
    uv_camera_px: np.ndarray,
    camera_index: np.ndarray,
    depth_m: np.ndarray,
    rig: Rig,
    /,
) -> np.ndarray:
    """The Projection_Raw baseline: :func:`backproject_to_posture` of measured keypoint depths.

    Returns
    -------
    ndarray, shape (N, 17, 3)
        Posture-camera-frame keypoints, m; NaN where no depth was measured.
    """
    return backproject_to_posture(uv_camera_px, camera_index, depth_m, rig)
