"""Pose-estimation metrics of the paper ("Performance Metrics"), numpy only.

All functions take predictions and ground truth of the same shape, ignore entries whose ground
truth is NaN or masked, and return plain floats (means over every valid keypoint of every frame)
or per-keypoint error arrays for box plots.

- MPJPE_2D: mean Euclidean pixel error; PCK_2D@t: share of keypoints within t px.
- MPJPE: mean per-joint position error after aligning the root (pelvis) of each frame.
- PA-MPJPE: after a per-frame similarity (Procrustes) alignment: rotation, translation, scale
  (Umeyama 1991).
- A-MPJPE: absolute, in the camera frame, without any alignment.
- PCK@75 mm: share of root-aligned keypoints within 75 mm (the paper's 3D threshold).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from gaitlab.errors import InputError
from gaitlab.skeleton import KEYPOINT_INDEX

ROOT_INDEX = KEYPOINT_INDEX["pelvis"]
Alignment = Literal["none", "root", "procrustes"]


def _pair(pred: np.ndarray, gt: np.ndarray, dims: int) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(pred, dtype=np.float64)
    g = np.asarray(gt, dtype=np.float64)
    if p.shape != g.shape or p.ndim != 3 or p.shape[-1] != dims:
        raise InputError(
            f"prediction and ground truth must both have shape (N, K, {dims}), "
            f"got {p.shape} and {g.shape}"
        )
    return p, g


def keypoint_errors_2d(
    pred_px: np.ndarray, gt_px: np.ndarray, /, *, mask: np.ndarray | None = None
) -> np.ndarray:
    """Per-keypoint pixel errors, shape (N, K); NaN where the truth is missing or masked out."""
    p, g = _pair(pred_px, gt_px, 2)
    err = _mark_missing(np.linalg.norm(p - g, axis=-1), g)
    if mask is not None:
        err = np.where(np.asarray(mask, dtype=bool), err, np.nan)
    return err


def mpjpe_2d(pred_px: np.ndarray, gt_px: np.ndarray, /, *, mask: np.ndarray | None = None) -> float:
    """MPJPE_2D, px: mean Euclidean distance over the valid keypoints."""
    return _nanmean(keypoint_errors_2d(pred_px, gt_px, mask=mask))


def pck_2d(
    pred_px: np.ndarray,
    gt_px: np.ndarray,
    /,
    *,
    threshold_px: float = 6.0,
    mask: np.ndarray | None = None,
) -> float:
    """PCK_2D, %: share of valid keypoints with a pixel error below ``threshold_px``."""
    return _pck(keypoint_errors_2d(pred_px, gt_px, mask=mask), threshold_px)


def procrustes_align(pred: np.ndarray, gt: np.ndarray, /) -> np.ndarray:
    """Similarity-align each frame of ``pred`` to ``gt`` (least squares rotation, scale, shift).

    Parameters
    ----------
    pred, gt : ndarray, shape (N, K, 3)
        Keypoints that are NaN in either are left out of the fit (and stay NaN).

    Returns
    -------
    ndarray, shape (N, K, 3)
        ``s R pred + t`` minimising the squared distance to ``gt`` (Umeyama 1991), with a
        proper rotation (no reflection).
    """
    p, g = _pair(pred, gt, 3)
    out = np.full_like(p, np.nan)
    for i in range(p.shape[0]):
        ok = np.isfinite(p[i]).all(-1) & np.isfinite(g[i]).all(-1)
        if ok.sum() < 3:
            continue
        x, y = p[i, ok], g[i, ok]
        mx, my = x.mean(0), y.mean(0)
        xc, yc = x - mx, y - my
        u, s, vt = np.linalg.svd(yc.T @ xc)
        d = np.sign(np.linalg.det(u @ vt))
        fix = np.diag([1.0, 1.0, d])
        r = u @ fix @ vt
        var = (xc**2).sum()
        scale = float((s * np.diag(fix)).sum() / var) if var > 0 else 1.0
        out[i] = scale * (p[i] - mx) @ r.T + my
    return out


def keypoint_errors_3d(
    pred_m: np.ndarray, gt_m: np.ndarray, /, *, align: Alignment = "root"
) -> np.ndarray:
    """Per-keypoint 3D errors, m, shape (N, K), after an alignment.

    NaN where the truth is missing; +inf where the truth exists but the prediction is missing
    (means leave those out, PCK counts them as wrong; see :func:`coverage`).

    ``align='root'`` subtracts each frame's pelvis from both, ``'procrustes'`` similarity-aligns
    the prediction, ``'none'`` compares absolute positions.
    """
    p, g = _pair(pred_m, gt_m, 3)
    if align == "root":
        p = p - p[:, ROOT_INDEX : ROOT_INDEX + 1]
        g = g - g[:, ROOT_INDEX : ROOT_INDEX + 1]
    elif align == "procrustes":
        p = procrustes_align(p, g)
    elif align != "none":
        raise InputError(f"align must be one of none, root, procrustes, got {align!r}")
    return _mark_missing(np.linalg.norm(p - g, axis=-1), g)


def mpjpe(pred_m: np.ndarray, gt_m: np.ndarray, /) -> float:
    """MPJPE, m, root (pelvis) aligned."""
    return _nanmean(keypoint_errors_3d(pred_m, gt_m, align="root"))


def pa_mpjpe(pred_m: np.ndarray, gt_m: np.ndarray, /) -> float:
    """PA-MPJPE, m, after a per-frame Procrustes (similarity) alignment."""
    return _nanmean(keypoint_errors_3d(pred_m, gt_m, align="procrustes"))


def a_mpjpe(pred_m: np.ndarray, gt_m: np.ndarray, /) -> float:
    """A-MPJPE, m, absolute positions in the camera frame."""
    return _nanmean(keypoint_errors_3d(pred_m, gt_m, align="none"))


def pck_3d(
    pred_m: np.ndarray,
    gt_m: np.ndarray,
    /,
    *,
    threshold_m: float = 0.075,
    align: Alignment = "root",
) -> float:
    """PCK@75 mm, %: share of keypoints within ``threshold_m`` after ``align`` (root default)."""
    return _pck(keypoint_errors_3d(pred_m, gt_m, align=align), threshold_m)


def coverage(errors: np.ndarray, /) -> float:
    """Share in % of keypoints with a truth that also have a prediction (finite error)."""
    has_truth = ~np.isnan(errors)
    return float(100.0 * np.isfinite(errors[has_truth]).mean()) if has_truth.any() else float("nan")


def _mark_missing(err: np.ndarray, gt: np.ndarray) -> np.ndarray:
    err = err.copy()
    truth = np.isfinite(gt).all(axis=-1)
    err[truth & ~np.isfinite(err)] = np.inf
    err[~truth] = np.nan
    return err


def _nanmean(err: np.ndarray) -> float:
    valid = np.isfinite(err)
    return float(err[valid].mean()) if valid.any() else float("nan")


def _pck(err: np.ndarray, threshold: float) -> float:
    """Share in % of errors below the threshold (a missing prediction, +inf, counts as wrong)."""
    has_truth = ~np.isnan(err)
    return float(100.0 * np.mean(err[has_truth] < threshold)) if has_truth.any() else float("nan")
