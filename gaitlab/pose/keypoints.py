"""Post-processing of the 2D-Stage and the 3D-Stage's input features (numpy only).

- :func:`soft_argmax`: the reference of the operator the 2D-Stage ends with (Sun et al. 2018,
  "Integral Human Pose Regression"), used by tests to check the exported graph.
- :func:`sample_depth`: the depth at each keypoint in its camera's full-resolution depth frame,
  robust to dead pixels: the median of the valid pixels in a small window, NaN and a flag when
  the window has none.
- :func:`normalize_2d` and :func:`lifter_features`: what the 3D-Stage takes in.
- :func:`at_the_top_edge`: the gait camera's ankles that may lie beyond its image's top edge.
"""

from __future__ import annotations

from typing import Final

import numpy as np

from gaitlab.calibration import Rig
from gaitlab.errors import InputError
from gaitlab.pose.preprocess import CAMERA_SIZE, DEPTH_RANGE_M
from gaitlab.pose.projection import backproject_to_posture
from gaitlab.skeleton import KEYPOINT_INDEX
from gaitlab.skeleton import N_POSE_KEYPOINTS as N_KEYPOINTS

DEPTH_WINDOW_PX: Final[int] = 5
"""Side of the square window, in 640×480 pixels, whose valid-pixel median is a keypoint's depth."""

LIFTER_FEATURES: Final[tuple[str, ...]] = (
    "u_norm",
    "v_norm",
    "depth_norm",
    "depth_missing",
    "x_posture_m",
    "y_posture_m",
    "z_posture_m",
)
"""Per-keypoint input features of the 3D-Stage, in order (the model input is (N, 17 × 7))."""

LIFTER_DEPTH: Final[int] = LIFTER_FEATURES.index("depth_norm")
LIFTER_DEPTH_MISSING: Final[int] = LIFTER_FEATURES.index("depth_missing")
LIFTER_XYZ: Final[slice] = slice(
    LIFTER_FEATURES.index("x_posture_m"), LIFTER_FEATURES.index("z_posture_m") + 1
)
"""Where a keypoint's depth, missing-depth flag and back-projection stand among its features."""

RIG_FEATURES: Final[tuple[str, ...]] = tuple(
    f"{camera}_{name}"
    for camera in ("posture", "gait")
    for name in ("r00", "r10", "r20", "r01", "r11", "r21", "x_m", "y_m", "z_m")
)
"""Per-frame-set rig features a 3D-Stage may take after the keypoints' (contract
``rig_features``): for each camera, the first two columns of the rotation of its
``walker_from_camera`` transform (the 6D rotation representation of Zhou et al. 2019) and its
position in the walker frame, m."""


TOP_EDGE_BAND_PX: Final[float] = 20.0
"""Rows of the gait camera's image, from its top edge (640×480 px), where a 2D-Stage ankle is not
taken as seen: a heatmap puts a keypoint beyond the edge on its first rows, with full
confidence. With a tall subject or a steep mounting the ankle leaves the top of the image in
swing. Chosen on the validation sessions: docs/measurements.md, "Ankles beyond the top edge"."""

TOP_EDGE_KEYPOINTS: Final[tuple[int, ...]] = (KEYPOINT_INDEX["r_ankle"], KEYPOINT_INDEX["l_ankle"])
"""The keypoints :func:`at_the_top_edge` applies to. The knees at the top edge are the shank's
business (:mod:`gaitlab.pose.shank`); the toes never reach it."""


def at_the_top_edge(uv_camera_px: np.ndarray, camera_index: np.ndarray, /) -> np.ndarray:
    """(N, 17) bool: gait-camera ankles within :data:`TOP_EDGE_BAND_PX` of the image's top edge.

    Where the ankle is beyond the edge the 2D-Stage still marks it on the edge's rows, and its
    3D is then 12–16 cm off. analyze keeps such an ankle's position for the events and steps
    and marks it unseen for the angles (confidence :data:`gaitlab.skeleton.UNSEEN_CONF`,
    :func:`gaitlab.analyze.pipeline._mark_unseen`).
    """
    uv = np.asarray(uv_camera_px, dtype=np.float64)
    cam = np.asarray(camera_index)
    if uv.ndim != 3 or uv.shape[1:] != (N_KEYPOINTS, 2) or cam.shape != uv.shape[:2]:
        raise InputError(
            f"at_the_top_edge: expected keypoints (N, {N_KEYPOINTS}, 2) and camera indices "
            f"(N, {N_KEYPOINTS}), got {uv.shape} and {cam.shape}"
        )
    out = np.zeros(cam.shape, dtype=bool)
    rows = uv[:, TOP_EDGE_KEYPOINTS, 1]
    out[:, TOP_EDGE_KEYPOINTS] = (cam[:, TOP_EDGE_KEYPOINTS] == 1) & (
        np.nan_to_num(rows, nan=np.inf) < TOP_EDGE_BAND_PX
    )
    return out


def rig_features(rig: Rig, /) -> np.ndarray:
    """The rig as the 3D-Stage sees it: the :data:`RIG_FEATURES` of a calibration, (18,)."""
    out = [
        np.concatenate([m[:3, :2].T.reshape(-1), m[:3, 3]])
        for m in (rig.posture.walker_from_camera, rig.gait.walker_from_camera)
    ]
    return np.concatenate(out).astype(np.float32)


def soft_argmax(logits: np.ndarray, /) -> tuple[np.ndarray, np.ndarray]:
    """Expected pixel position under the spatial softmax of each heatmap, and a confidence.

    Parameters
    ----------
    logits : ndarray, shape (..., H, W)
        Heatmap logits (the 2D-Stage's refined keypoint maps before the sigmoid).

    Returns
    -------
    uv_px : ndarray, shape (..., 2)
        ``(Σ p·u, Σ p·v)`` with ``p = softmax(logits)`` over the H × W pixels and (u, v) the
        column and row index of each pixel.
    conf : ndarray, shape (...)
        ``sigmoid(max logits)``: the peak value of the heatmap, in [0, 1].
    """
    z = np.asarray(logits, dtype=np.float64)
    if z.ndim < 2:
        raise InputError(f"logits must have shape (..., H, W), got {z.shape}")
    height, width = z.shape[-2:]
    flat = z.reshape(*z.shape[:-2], height * width)
    peak = flat.max(axis=-1, keepdims=True)
    p = np.exp(flat - peak)
    p /= p.sum(axis=-1, keepdims=True)
    p = p.reshape(z.shape)
    u = (p.sum(axis=-2) * np.arange(width)).sum(axis=-1)
    v = (p.sum(axis=-1) * np.arange(height)).sum(axis=-1)
    conf = 1.0 / (1.0 + np.exp(-peak[..., 0]))
    return np.stack([u, v], axis=-1), conf


def sample_depth(
    depth_frames_mm: tuple[np.ndarray, np.ndarray],
    uv_camera_px: np.ndarray,
    camera_index: np.ndarray,
    /,
    *,
    window_px: int = DEPTH_WINDOW_PX,
) -> tuple[np.ndarray, np.ndarray]:
    """Depth at each keypoint: the median of the valid pixels in a small window.

    Parameters
    ----------
    depth_frames_mm : (ndarray, ndarray)
        Posture and gait depth frames, each shape (N, 480, 640), uint16 mm, 0 = no reading.
    uv_camera_px : ndarray, shape (N, K, 2)
        Keypoints in the 640×480 pixels of their camera.
    camera_index : ndarray of int, shape (N, K)
        0 posture, 1 gait.
    window_px : int
        Odd window side, px.

    Returns
    -------
    depth_m : ndarray, shape (N, K)
        Median depth of the window's non-zero pixels, m; NaN where there are none (or the
        keypoint is outside the image or NaN).
    missing : ndarray of bool, shape (N, K)
        True where ``depth_m`` is NaN.
    """
    if window_px < 1 or window_px % 2 == 0:
        raise InputError(f"window_px must be a positive odd number, got {window_px!r}")
    posture, gait = (np.asarray(d) for d in depth_frames_mm)
    uv = np.asarray(uv_camera_px, dtype=np.float64)
    cam = np.asarray(camera_index)
    n = uv.shape[0]
    if posture.shape != (n, *CAMERA_SIZE) or gait.shape != (n, *CAMERA_SIZE):
        raise InputError(
            f"depth frames must have shape ({n}, {CAMERA_SIZE[0]}, {CAMERA_SIZE[1]}) each to "
            f"match {n} keypoint sets, got {posture.shape} and {gait.shape}"
        )
    if uv.ndim != 3 or uv.shape[2] != 2 or cam.shape != uv.shape[:2]:
        raise InputError(
            f"uv_camera_px must be (N, K, 2) and camera_index (N, K), got {uv.shape}, {cam.shape}"
        )
    r = window_px // 2
    height, width = CAMERA_SIZE
    finite = np.isfinite(uv).all(axis=-1)
    ui = np.rint(np.where(finite, uv[..., 0], -1e6)).astype(np.int64)
    vi = np.rint(np.where(finite, uv[..., 1], -1e6)).astype(np.int64)
    inside = finite & (ui >= 0) & (ui < width) & (vi >= 0) & (vi < height)
    offsets = np.arange(-r, r + 1)
    rows = np.clip(vi[..., None, None] + offsets[:, None], 0, height - 1)  # (N, K, w, 1)
    cols = np.clip(ui[..., None, None] + offsets[None, :], 0, width - 1)  # (N, K, 1, w)
    # Window pixels clipped at the border repeat the edge pixel; harmless for a median.
    frame = np.arange(n)[:, None, None, None]
    win_p = posture[frame, rows, cols]
    win_g = gait[frame, rows, cols]
    win = np.where((cam == 1)[..., None, None], win_g, win_p).reshape(*cam.shape, -1)
    values = np.where(win > 0, win.astype(np.float64), np.nan)
    values[~inside] = np.nan
    with np.errstate(all="ignore"):
        valid: np.ndarray = np.asarray(np.isfinite(values).any(axis=-1))
        med = np.full(cam.shape, np.nan)
        if valid.any():
            med[valid] = np.nanmedian(values[valid], axis=-1)
    depth_m = med / 1000.0
    return depth_m, ~valid


def normalize_2d(uv_camera_px: np.ndarray, camera_index: np.ndarray, /) -> np.ndarray:
    """Normalise keypoints to the stacked frame, keeping the aspect ratio.

    Parameters
    ----------
    uv_camera_px : ndarray, shape (..., 2)
        Pixels of each keypoint's camera (640×480).
    camera_index : ndarray of int, shape (...)
        0 posture, 1 gait.

    Returns
    -------
    ndarray, shape (..., 2)
        ``(2u / 640 − 1, 2 v_s / 640 − 1.5)`` where ``v_s = v + 480 · camera`` is the row in the
        640×960 stacked frame: u in [−1, 1], v in [−1.5, 1.5] (Martinez et al. 2017).
    """
    uv = np.asarray(uv_camera_px, dtype=np.float64)
    cam = np.asarray(camera_index, dtype=np.int64)
    height, width = CAMERA_SIZE
    u = 2.0 * uv[..., 0] / width - 1.0
    v = 2.0 * (uv[..., 1] + cam * height) / width - 2.0 * height / width
    return np.stack([u, v], axis=-1)


def lifter_features(
    uv_camera_px: np.ndarray,
    camera_index: np.ndarray,
    depth_m: np.ndarray,
    rig: Rig,
    /,
    *,
    depth_range_m: float = DEPTH_RANGE_M,
) -> np.ndarray:
    """The 3D-Stage's input: per keypoint the features of :data:`LIFTER_FEATURES`.

    Parameters
    ----------
    uv_camera_px : ndarray, shape (N, 17, 2)
        2D keypoints in their camera's pixels (NaN for a keypoint with no 2D position).
    camera_index : ndarray of int, shape (N, 17)
    depth_m : ndarray, shape (N, 17)
        Depth sampled at each keypoint (:func:`sample_depth`), NaN where missing.
    rig : Rig
        Calibration, for the back-projection into the posture camera's frame.
    depth_range_m : float
        Depth scale of ``depth_norm``.

    Returns
    -------
    ndarray, shape (N, 17 × 7), float32

    Notes
    -----
    The paper's 3D-Stage takes the normalised 2D keypoints and the depth at each. The depth of a
    gait-camera keypoint is along the gait camera's axis, so besides the normalised pixel and the
    depth the lifter also gets the keypoint back-projected into the posture camera's frame with
    the rig's calibration (Projection_Raw, zero where the depth is missing); a model therefore
    transfers to a walker whose cameras are mounted differently. Missing depth is a flag, never
    a silent zero distance.
    """
    uv = np.asarray(uv_camera_px, dtype=np.float64)
    cam = np.asarray(camera_index)
    z = np.asarray(depth_m, dtype=np.float64)
    if uv.ndim != 3 or uv.shape[1:] != (N_KEYPOINTS, 2):
        raise InputError(f"uv_camera_px must have shape (N, {N_KEYPOINTS}, 2), got {uv.shape}")
    n = uv.shape[0]
    no_uv: np.ndarray = np.asarray(~np.isfinite(uv).all(axis=-1))
    z = np.where(no_uv, np.nan, z)
    missing = ~np.isfinite(z)
    uvn = np.where(no_uv[..., None], 0.0, normalize_2d(np.nan_to_num(uv), cam))
    xyz = backproject_to_posture(np.nan_to_num(uv), cam, np.where(missing, 0.0, z), rig)
    xyz[missing] = 0.0
    feats = np.empty((n, N_KEYPOINTS, len(LIFTER_FEATURES)), dtype=np.float32)
    feats[..., 0:2] = uvn
    feats[..., LIFTER_DEPTH] = np.where(missing, 0.0, z / depth_range_m)
    feats[..., LIFTER_DEPTH_MISSING] = missing
    feats[..., LIFTER_XYZ] = xyz
    return feats.reshape(n, -1)
