"""Target heatmaps of the 2D-Stage: Gaussian keypoint maps and 1D-Gaussian connection maps.

Used by training (targets and the heatmap regulariser) and by tests and plots; numpy only.
Keypoint heatmaps follow Tompson et al. (2015): a Gaussian of standard deviation σ centred on
each keypoint, peak 1. Connection heatmaps follow Moccia et al. (2020) as the paper does: a 1D
Gaussian of the distance to the segment between two connected keypoints, peak 1 along it.
Both are built at the heatmap resolution (half the model input), in that grid's pixels.
"""

from __future__ import annotations

import numpy as np

from gaitlab.errors import InputError
from gaitlab.skeleton import N_POSE_KEYPOINTS as N_KEYPOINTS
from gaitlab.skeleton import POSE_CONNECTION_INDICES as CONNECTION_INDICES

HEATMAP_SIGMA_PX: float = 3.0
"""σ of the keypoint and connection Gaussians, in heatmap pixels."""


def model_to_heatmap_px(uv_model: np.ndarray, /, *, stride: int = 2) -> np.ndarray:
    """Map model-image pixels to heatmap pixels (pixel-centre convention)."""
    return (np.asarray(uv_model, dtype=np.float64) + 0.5) / stride - 0.5


def keypoint_heatmaps(
    uv_px: np.ndarray,
    visible: np.ndarray,
    /,
    *,
    shape: tuple[int, int],
    sigma_px: float = HEATMAP_SIGMA_PX,
) -> np.ndarray:
    """Gaussian heatmaps, one per keypoint.

    Parameters
    ----------
    uv_px : ndarray, shape (K, 2)
        Keypoint positions (u, v) in heatmap pixels.
    visible : ndarray of bool, shape (K,)
        Keypoints without a heatmap (not visible) get an all-zero map.
    shape : (int, int)
        (height, width) of the heatmaps.
    sigma_px : float
        Standard deviation of the Gaussian, heatmap pixels.

    Returns
    -------
    ndarray, shape (K, height, width), float32
        ``exp(-((u - u_k)² + (v - v_k)²) / (2 σ²))``, peak 1 at the keypoint.
    """
    uv = np.asarray(uv_px, dtype=np.float64)
    vis = np.asarray(visible, dtype=bool) & np.isfinite(uv).all(axis=-1)
    if uv.ndim != 2 or uv.shape[1] != 2 or vis.shape != (uv.shape[0],):
        raise InputError(f"uv_px must have shape (K, 2) and visible (K,), got {uv.shape}")
    if not sigma_px > 0:
        raise InputError(f"sigma_px must be positive, got {sigma_px!r}")
    height, width = shape
    u = np.arange(width, dtype=np.float64)
    v = np.arange(height, dtype=np.float64)
    safe = np.where(vis[:, None], uv, 0.0)
    gu = np.exp(-((u[None, :] - safe[:, :1]) ** 2) / (2 * sigma_px**2))  # (K, W)
    gv = np.exp(-((v[None, :] - safe[:, 1:]) ** 2) / (2 * sigma_px**2))  # (K, H)
    maps = gv[:, :, None] * gu[:, None, :]
    maps[~vis] = 0.0
    return maps.astype(np.float32)


def connection_heatmaps(
    uv_px: np.ndarray,
    visible: np.ndarray,
    /,
    *,
    shape: tuple[int, int],
    connections: np.ndarray = CONNECTION_INDICES,
    sigma_px: float = HEATMAP_SIGMA_PX,
    same_part: np.ndarray | None = None,
) -> np.ndarray:
    """1D-Gaussian heatmaps along each connection (limb segment).

    Parameters
    ----------
    uv_px : ndarray, shape (K, 2)
        Keypoint positions in heatmap pixels.
    visible : ndarray of bool, shape (K,)
        A connection gets a map only when both its keypoints are visible.
    shape : (int, int)
        (height, width) of the heatmaps.
    connections : ndarray of int, shape (C, 2)
        (proximal, distal) keypoint indices; the skeleton's 16 connections by default.
    sigma_px : float
        Standard deviation across the segment, heatmap pixels.
    same_part : ndarray of int, shape (K,), optional
        A label per keypoint (the camera it lies in); a connection whose ends carry different
        labels crosses the seam between the stacked views and gets no map.

    Returns
    -------
    ndarray, shape (C, height, width), float32
        ``exp(-d² / (2 σ²))`` with ``d`` the distance of a pixel to the segment.
    """
    uv = np.asarray(uv_px, dtype=np.float64)
    vis = np.asarray(visible, dtype=bool) & np.isfinite(uv).all(axis=-1)
    if uv.ndim != 2 or uv.shape[1] != 2 or vis.shape != (uv.shape[0],):
        raise InputError(f"uv_px must have shape (K, 2) and visible (K,), got {uv.shape}")
    height, width = shape
    conn = np.asarray(connections, dtype=np.intp)
    ok = vis[conn[:, 0]] & vis[conn[:, 1]]
    if same_part is not None:
        part = np.asarray(same_part)
        ok &= part[conn[:, 0]] == part[conn[:, 1]]
    a = np.where(ok[:, None], uv[conn[:, 0]], 0.0)
    b = np.where(ok[:, None], uv[conn[:, 1]], 0.0)
    vv, uu = np.mgrid[0:height, 0:width].astype(np.float64)
    p = np.stack([uu, vv], axis=-1)[None]  # (1, H, W, 2)
    ab = (b - a)[:, None, None, :]
    ap = p - a[:, None, None, :]
    denom = np.maximum((ab**2).sum(-1), 1e-12)
    t = np.clip((ap * ab).sum(-1) / denom, 0.0, 1.0)
    d2 = ((ap - t[..., None] * ab) ** 2).sum(-1)
    maps = np.exp(-d2 / (2 * sigma_px**2))
    maps[~ok] = 0.0
    return maps.astype(np.float32)


def target_heatmaps(
    uv_model_px: np.ndarray,
    visible: np.ndarray,
    camera_index: np.ndarray,
    /,
    *,
    model_size: tuple[int, int],
    stride: int = 2,
    sigma_px: float = HEATMAP_SIGMA_PX,
) -> tuple[np.ndarray, np.ndarray]:
    """Keypoint and connection targets of one sample at ``1/stride`` of the model input.

    Parameters
    ----------
    uv_model_px : ndarray, shape (17, 2)
        Keypoints in model-image pixels.
    visible : ndarray of bool, shape (17,)
    camera_index : ndarray of int, shape (17,)
        Camera each keypoint lies in (0 posture, 1 gait).
    model_size : (int, int)
        (height, width) of the model input.

    Returns
    -------
    keypoint_maps : ndarray, shape (17, H/stride, W/stride)
    connection_maps : ndarray, shape (16, H/stride, W/stride)
    """
    uv = np.asarray(uv_model_px, dtype=np.float64)
    if uv.shape != (N_KEYPOINTS, 2):
        raise InputError(f"uv_model_px must have shape ({N_KEYPOINTS}, 2), got {uv.shape}")
    shape = (model_size[0] // stride, model_size[1] // stride)
    hm = model_to_heatmap_px(uv, stride=stride)
    return (
        keypoint_heatmaps(hm, visible, shape=shape, sigma_px=sigma_px),
        connection_heatmaps(hm, visible, shape=shape, sigma_px=sigma_px, same_part=camera_index),
    )
