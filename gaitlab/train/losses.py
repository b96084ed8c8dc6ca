"""Training losses of the paper ("Losses").

- 2D-Stage: the integral loss (Sun et al. 2018), an L1 distance between the soft-argmax
  keypoints and the truth, plus an MSE regulariser on every heatmap set (initial keypoint,
  refined keypoint and connection maps, each after its sigmoid).
- 3D-Stage: log-cosh of the 3D error.
"""

from __future__ import annotations

import torch

HEATMAP_WEIGHT = 1000.0
"""Weight of each heatmap MSE against the integral L1 (px): both end up of similar size."""
LOGCOSH_SCALE_M = 0.01
"""Errors enter the log-cosh in centimetres: quadratic below ~1 cm, linear (robust) above."""


def pose2d_loss(
    out: dict[str, torch.Tensor],
    target_uv: torch.Tensor,
    visible: torch.Tensor,
    keypoint_maps: torch.Tensor,
    connection_maps: torch.Tensor,
    *,
    heatmap_weight: float = HEATMAP_WEIGHT,
) -> tuple[torch.Tensor, dict[str, float]]:
    """Integral L1 + heatmap MSE.

    Parameters
    ----------
    out : dict
        :meth:`gaitlab.train.models.Pose2D.forward` output.
    target_uv : Tensor, shape (N, 17, 2)
        True keypoints in model-image pixels.
    visible : Tensor of bool, shape (N, 17)
        Keypoints seen by a camera; the others are masked out of the L1 term.
    keypoint_maps, connection_maps : Tensor, shape (N, 17 | 16, H/2, W/2)
        Target heatmaps (zero for invisible keypoints and broken connections).

    Returns
    -------
    loss : Tensor (scalar)
    parts : dict of float
        ``l1_px``, ``mse_keypoint``, ``mse_refined``, ``mse_connection``.
    """
    mask = visible.to(out["uv"].dtype)
    l1 = ((out["uv"] - target_uv).abs().sum(-1) * mask).sum() / mask.sum().clamp(min=1.0)
    mse_kp = torch.mean((torch.sigmoid(out["keypoint_logits"]) - keypoint_maps) ** 2)
    mse_ref = torch.mean((torch.sigmoid(out["refined_logits"]) - keypoint_maps) ** 2)
    mse_conn = torch.mean((torch.sigmoid(out["connection_logits"]) - connection_maps) ** 2)
    loss = l1 + heatmap_weight * (mse_kp + mse_ref + mse_conn)
    parts = {
        "l1_px": float(l1.detach()),
        "mse_keypoint": float(mse_kp.detach()),
        "mse_refined": float(mse_ref.detach()),
        "mse_connection": float(mse_conn.detach()),
    }
    return loss, parts


def log_cosh_loss(
    pred_m: torch.Tensor, target_m: torch.Tensor, *, scale_m: float = LOGCOSH_SCALE_M
) -> torch.Tensor:
    """Mean log-cosh of the coordinate errors (in units of ``scale_m``); NaN targets ignored."""
    valid = torch.isfinite(target_m)
    err = (pred_m - torch.nan_to_num(target_m)) / scale_m
    # log(cosh(x)) = |x| + log1p(exp(-2|x|)) - log 2, stable for large |x|
    a = err.abs()
    lc = a + torch.log1p(torch.exp(-2.0 * a)) - torch.log(torch.tensor(2.0, dtype=err.dtype))
    return (lc * valid).sum() / valid.sum().clamp(min=1)
