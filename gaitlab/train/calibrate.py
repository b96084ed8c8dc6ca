"""The confidence threshold a 2D-Stage recommends: fitted on held-out data, kept in its contract.

``analyze`` drops a keypoint whose confidence is below ``conf_threshold`` (the user's, else the
model contract's, else 0.01). A threshold is only worth having when confidence predicts error,
and when a camera that sees no one yields no keypoint above it. :func:`fit_conf_threshold`
measures both on held-out session caches:

- *error*: the 2D error of every keypoint that has a target (hidden ones included), in model
  pixels (224×128), against its confidence;
- *empty views*: the confidences the model gives when the posture half, the gait half or both
  halves of the input are blank (no image, no depth) — nobody in view.

The recommended threshold is the larger of (a) the lowest confidence above which 95 % of the
keypoints kept are within :data:`ERROR_LIMIT_PX`, and (b) the 99th percentile of the
confidences in empty views. Keypoints differ: a knee under trousers scores 0.15 where a
shoulder scores 1.0, so one threshold that rejects empty views also rejects good knees. Each
keypoint therefore also gets its own threshold: the 99th percentile of its confidence in empty
views (its camera's half blank, or the whole input black) when its 5th percentile in real views
lies above that; otherwise its confidence does not tell an empty view from a real one (it is
listed as *uninformative*) and its threshold is 90 % of its 1st percentile in real views, so
that it is kept. :func:`write_conf_threshold` stores both (and how they were fitted) in
``pose2d.onnx``'s metadata; ``analyze`` applies the per-keypoint thresholds unless the user
gives one.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.errors import DatasetError

__all__ = ["ERROR_LIMIT_PX", "fit_conf_threshold", "write_conf_threshold"]

ERROR_LIMIT_PX: float = 6.0
"""2D error that 95 % of kept keypoints respect, model pixels (the 224×128 input: ≈ 30 px
horizontally and 26 px vertically at 640×480)."""

_GRID = np.round(np.linspace(0.0, 0.95, 96), 3)


def _threshold_for_error(conf: np.ndarray, err_px: np.ndarray) -> tuple[float, bool]:
    """Lowest threshold on the grid whose kept keypoints are 95 % within the error limit.

    Returns the threshold and whether the limit was met (when it is not, the grid's top).
    """
    for t in _GRID:
        kept = conf >= t
        if kept.sum() >= 50 and np.percentile(err_px[kept], 95) <= ERROR_LIMIT_PX:
            return float(t), True
    return float(_GRID[-1]), False


def _keypoint_thresholds(
    conf: np.ndarray, empty: list[list[np.ndarray]]
) -> tuple[dict[str, float], list[str]]:
    """Per-keypoint thresholds (module notes) and the keypoints with uninformative confidence."""
    from gaitlab.skeleton import POSE_KEYPOINTS

    out, uninformative = {}, []
    for j, name in enumerate(POSE_KEYPOINTS):
        blank = float(np.percentile(np.concatenate(empty[j]), 99))
        if float(np.percentile(conf[:, j], 5)) > blank:
            out[name] = round(blank, 4)
        else:
            out[name] = round(0.9 * float(np.percentile(conf[:, j], 1)), 4)
            uninformative.append(name)
    return out, uninformative


def fit_conf_threshold(
    models: Path | str, test_roots: list[Path] | list[str], /, *, max_frames: int = 400
) -> dict[str, Any]:
    """Fit the threshold on held-out caches; return it with the figures behind it.

    Returns
    -------
    dict
        ``conf_threshold``; ``by_error`` and ``by_empty_view`` (the two candidates;
        ``error_limit_met`` false when no threshold keeps 95 % within the limit);
        ``kept_pct`` (keypoints with a target kept at the threshold) and ``p95_error_px`` of
        those; ``empty_view_max_conf`` and ``empty_view_kept_pct``; ``frames``.
    """
    from gaitlab.pose.onnx import PoseEstimator
    from gaitlab.pose.preprocess import camera_to_model_px
    from gaitlab.train.dataset import (
        PREFERRED_CAMERA,
        find_session_caches,
        load_session_cache,
    )

    sessions = [load_session_cache(p) for p in find_session_caches(test_roots)]
    if not sessions:
        raise DatasetError("no held-out session caches given for the confidence fit")
    per = max(1, max_frames // len(sessions))
    xs, uvs = [], []
    for s in sessions:
        take = np.unique(np.linspace(0, s.n_frames - 1, min(s.n_frames, per)).round().astype(int))
        xs.append(np.asarray(s["inputs.npy"][take], dtype=np.float32))
        uv_cam = np.asarray(s["keypoints_2d_px.npy"][take], dtype=np.float64)
        uv = camera_to_model_px(np.nan_to_num(uv_cam), np.asarray(s["camera_index.npy"][take]))
        uv[~np.isfinite(uv_cam).all(axis=-1)] = np.nan
        uvs.append(uv)
    x, uv_true = np.concatenate(xs), np.concatenate(uvs)
    est = PoseEstimator(Path(models), threads=1, conf_threshold=0.0)
    uv_pred, conf = est.infer_2d(x)
    has_target = np.isfinite(uv_true).all(axis=-1)
    err = np.linalg.norm(uv_pred - uv_true, axis=-1)[has_target]
    by_error, error_limit_met = _threshold_for_error(conf[has_target], err)
    half = x.shape[2] // 2
    posture_kp = PREFERRED_CAMERA == 0
    empty = []
    per_kp_empty: list[list[np.ndarray]] = [[] for _ in range(len(posture_kp))]
    for rows, blind in ((slice(0, half), posture_kp), (slice(half, None), ~posture_kp),
                        (slice(None), np.ones_like(posture_kp))):
        blank = x.copy()
        blank[:, :, rows] = 0.0
        _, c = est.infer_2d(blank)
        empty.append(c[:, blind].ravel())
        for j in np.flatnonzero(blind):
            per_kp_empty[j].append(c[:, j])
    empty_conf = np.concatenate(empty)
    per_keypoint, uninformative = _keypoint_thresholds(conf, per_kp_empty)
    by_empty = float(np.percentile(empty_conf, 99))
    threshold = round(max(by_error, by_empty), 3)
    kept = conf[has_target] >= threshold
    return {
        "conf_threshold": threshold,
        "by_error": by_error,
        "by_empty_view": round(by_empty, 3),
        "error_limit_px": ERROR_LIMIT_PX,
        "error_limit_met": error_limit_met,
        "kept_pct": float(100.0 * kept.mean()),
        "p95_error_px": float(np.percentile(err[kept], 95)) if kept.any() else float("nan"),
        "empty_view_max_conf": float(empty_conf.max()),
        "empty_view_kept_pct": float(100.0 * np.mean(empty_conf >= threshold)),
        "per_keypoint": per_keypoint,
        "uninformative": uninformative,
        "frames": len(x),
    }


def write_conf_threshold(pose2d_onnx: Path | str, fit: dict[str, Any], /) -> None:
    """Store the fitted threshold (and how it was fitted) in the 2D model's contract.

    Raises
    ------
    DatasetError
        When the fit met no error limit: such a model's confidence predicts nothing, and a
        threshold written from it would only hide that.
    """
    import onnx

    if not fit.get("error_limit_met", False):
        raise DatasetError(
            f"no confidence threshold keeps 95 % of keypoints within {fit['error_limit_px']:g} "
            f"model px on the held-out data; not writing one into {pose2d_onnx}"
        )

    from gaitlab.io.atomic import atomic_path

    path = Path(pose2d_onnx)
    model = onnx.load(str(path))
    entries = {p.key: p.value for p in model.metadata_props}
    entries["conf_threshold"] = str(fit["conf_threshold"])
    if "per_keypoint" in fit:
        from gaitlab.skeleton import POSE_KEYPOINTS

        entries["conf_threshold_per_keypoint"] = ",".join(
            f"{fit['per_keypoint'][k]:g}" for k in POSE_KEYPOINTS
        )
        entries["conf_threshold_uninformative"] = ",".join(fit.get("uninformative", []))
    entries["conf_threshold_fit"] = (
        f"max(lowest confidence keeping 95 % of keypoints within {fit['error_limit_px']:g} px "
        f"= {fit['by_error']:g}, 99th percentile in empty views = {fit['by_empty_view']:g}) "
        f"on {fit['frames']} held-out frame sets"
    )
    del model.metadata_props[:]
    for key, value in entries.items():
        prop = model.metadata_props.add()
        prop.key, prop.value = key, value
    with atomic_path(path) as tmp:
        onnx.save(model, str(tmp))
