"""Evaluation of the two pose stages as the paper reports them ("Performance Metrics", "Results").

On a test set of session caches (:mod:`gaitlab.train.dataset`), with the ONNX models through
the same :class:`~gaitlab.pose.onnx.PoseEstimator` that ``analyze`` uses:

- rows: the default model; Projection_Raw (the default 2D keypoints back-projected with the
  measured depth); lifting from ground-truth 2D; the image channel removed; the depth removed
  (zero depth channel and no depth at the keypoints);
- columns: MPJPE_2D at model resolution and at 640×480, PCK_2D@6 px (model resolution, as the
  paper), MPJPE (root = pelvis), PA-MPJPE, A-MPJPE (posture camera frame), PCK@75 mm
  (root-aligned), and the share of keypoints with a 3D estimate;
- per-keypoint box plots (PNG) of the 2D and the 3D errors;
- CPU latency per stage at batch 1 (pre-processing, 2D-Stage, depth sampling + features,
  3D-Stage) and parameter counts.

Numpy + onnxruntime only: evaluation needs no PyTorch.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.errors import DatasetError
from gaitlab.io.atomic import atomic_path
from gaitlab.pose import metrics
from gaitlab.pose.keypoints import lifter_features, sample_depth
from gaitlab.pose.onnx import PoseEstimator
from gaitlab.pose.preprocess import CAMERA_SIZE, model_to_camera_px, preprocess_frame_set
from gaitlab.pose.projection import projection_raw
from gaitlab.skeleton import POSE_KEYPOINTS
from gaitlab.timing import median_ms

log = logging.getLogger(__name__)

PAPER_FIGURES: dict[str, float] = {
    "mpjpe_2d_px": 3.73,
    "pck_2d_6px": 85.27,
    "mpjpe_mm": 44.05,
    "pa_mpjpe_mm": 33.35,
    "a_mpjpe_mm": 59.5,
    "pck_75mm": 83.03,
}
"""The paper's figures on its real test subjects (default model), for the comparison row."""
TARGETS: dict[str, str] = {
    "mpjpe_2d_px": "≤ 3.0",
    "pck_2d_6px": "≥ 90",
    "mpjpe_mm": "≤ 30",
    "pck_75mm": "≥ 92",
}
"""The issue's targets on the held-out simulated split."""

COLUMNS: tuple[tuple[str, str], ...] = (
    ("mpjpe_2d_px", "MPJPE_2D (px, 224×128)"),
    ("mpjpe_2d_full_px", "MPJPE_2D (px, 640×480)"),
    ("pck_2d_6px", "PCK_2D@6 (%)"),
    ("mpjpe_mm", "MPJPE (mm)"),
    ("pa_mpjpe_mm", "PA-MPJPE (mm)"),
    ("a_mpjpe_mm", "A-MPJPE (mm)"),
    ("pck_75mm", "PCK@75 (%)"),
    ("coverage_pct", "3D coverage (%)"),
    ("knee_amplitude_pct", "knee amplitude (%)"),
)


@dataclass
class Evaluation:
    """Result of :func:`evaluate_models`.

    Attributes
    ----------
    rows : dict of str to dict of str to float
        Metrics per row (see :data:`COLUMNS`).
    latency_ms : dict of str to float
        Median CPU latency per stage at batch 1, ms.
    parameters : dict of str to int
        Parameters of each ONNX model.
    n_frames, n_sessions : int
    errors_2d_px, errors_3d_mm : ndarray, shape (n_frames, 17)
        Per-keypoint errors of the default model (for the box plots).
    """

    rows: dict[str, dict[str, float]]
    latency_ms: dict[str, float]
    parameters: dict[str, int]
    n_frames: int
    n_sessions: int
    errors_2d_px: np.ndarray = field(repr=False)
    errors_3d_mm: np.ndarray = field(repr=False)
    models: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready result (no per-frame arrays)."""
        return {
            "rows": self.rows,
            "latency_ms": self.latency_ms,
            "parameters": self.parameters,
            "n_frames": self.n_frames,
            "n_sessions": self.n_sessions,
            "paper": PAPER_FIGURES,
            "targets": TARGETS,
            "models": self.models,
            "per_keypoint_mean_2d_px": dict(
                zip(POSE_KEYPOINTS, _col_means(self.errors_2d_px), strict=True)
            ),
            "per_keypoint_mean_3d_mm": dict(
                zip(POSE_KEYPOINTS, _col_means(self.errors_3d_mm), strict=True)
            ),
        }

    def table(self) -> str:
        """The results as a Markdown table (rows × metrics), with the paper's and targets."""
        head = "| row | " + " | ".join(label for _, label in COLUMNS) + " |"
        lines = [head, "|" + "---|" * (len(COLUMNS) + 1)]
        for name, row in self.rows.items():
            cells = [_fmt(row.get(key)) for key, _ in COLUMNS]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        lines.append(
            "| issue target (sim) | " + " | ".join(TARGETS.get(k, "") for k, _ in COLUMNS) + " |"
        )
        lines.append(
            "| paper (real data) | "
            + " | ".join(_fmt(PAPER_FIGURES.get(k)) for k, _ in COLUMNS)
            + " |"
        )
        lat = ", ".join(f"{k} {v:.2f} ms" for k, v in self.latency_ms.items())
        par = ", ".join(f"{k} {v / 1e6:.2f} M" for k, v in self.parameters.items())
        lines += [
            "",
            f"{self.n_frames} test frame sets from {self.n_sessions} sessions. "
            f"CPU latency at batch 1, one thread: {lat}. Parameters: {par}.",
        ]
        return "\n".join(lines)


def _fmt(v: float | None) -> str:
    if v is None or not np.isfinite(v):
        return "–"
    return f"{v:.2f}"


def _col_means(err: np.ndarray) -> list[float]:
    out = []
    for j in range(err.shape[1]):
        col = err[:, j]
        col = col[np.isfinite(col)]
        out.append(float(col.mean()) if col.size else float("nan"))
    return out


def _stacked_full_px(uv_cam: np.ndarray, cam: np.ndarray) -> np.ndarray:
    out = np.array(uv_cam, dtype=np.float64, copy=True)
    out[..., 1] += np.asarray(cam, dtype=np.float64) * CAMERA_SIZE[0]
    return out


def _row(
    pred_model_px: np.ndarray | None,
    uv_cam: np.ndarray | None,
    cam: np.ndarray | None,
    xyz: np.ndarray,
    truth: dict[str, np.ndarray],
) -> tuple[dict[str, float], np.ndarray, np.ndarray]:
    row: dict[str, float] = {}
    e2 = np.full(truth["visible"].shape, np.nan)
    if pred_model_px is not None and uv_cam is not None and cam is not None:
        vis = truth["visible"]
        e2 = metrics.keypoint_errors_2d(pred_model_px, np.nan_to_num(truth["uv_model"]), mask=vis)
        e2full = metrics.keypoint_errors_2d(
            _stacked_full_px(uv_cam, cam),
            _stacked_full_px(np.nan_to_num(truth["uv_cam"]), truth["cam"]),
            mask=vis,
        )
        row["mpjpe_2d_px"] = float(np.nanmean(e2))
        row["mpjpe_2d_full_px"] = float(np.nanmean(e2full))
        row["pck_2d_6px"] = float(100 * np.nanmean(np.where(np.isnan(e2), np.nan, e2 < 6.0)))
    gt = truth["xyz"]
    e3 = metrics.keypoint_errors_3d(xyz, gt, align="root")
    row["mpjpe_mm"] = 1000 * metrics.mpjpe(xyz, gt)
    row["pa_mpjpe_mm"] = 1000 * metrics.pa_mpjpe(xyz, gt)
    row["a_mpjpe_mm"] = 1000 * metrics.a_mpjpe(xyz, gt)
    row["pck_75mm"] = metrics.pck_3d(xyz, gt, threshold_m=0.075)
    row["coverage_pct"] = metrics.coverage(metrics.keypoint_errors_3d(xyz, gt, align="none"))
    row["knee_amplitude_pct"] = 100 * knee_amplitude_ratio(xyz, gt, truth["session"])
    return row, e2, 1000 * e3


def knee_amplitude_ratio(xyz: np.ndarray, truth_xyz: np.ndarray, session: np.ndarray, /) -> float:
    """How much of the knees' motion the estimate keeps: 1 = all of it.

    The least-squares slope, through the origin, of estimated against true knee flexion
    (:func:`gaitlab.simulate.truth.knee_flexion_deg`, both knees), each recording's values
    taken about their own mean, over the frame sets where both are defined. A model that pulls
    every pose toward the mean scores below 1 however small its MPJPE.
    """
    from gaitlab.simulate.truth import knee_flexion_deg

    est, true = [], []
    for side in ("left", "right"):
        e, t = knee_flexion_deg(xyz, side), knee_flexion_deg(truth_xyz, side)
        for s in np.unique(session):
            ok = (session == s) & np.isfinite(e) & np.isfinite(t)
            if ok.sum() >= 2:
                est.append(e[ok] - e[ok].mean())
                true.append(t[ok] - t[ok].mean())
    if not est:
        return float("nan")
    e_all, t_all = np.concatenate(est), np.concatenate(true)
    motion = float(np.dot(t_all, t_all))
    return float(np.dot(e_all, t_all) / motion) if motion > 0 else float("nan")


def _latency(
    est: PoseEstimator,
    inputs: np.ndarray,
    depth: tuple[np.ndarray, np.ndarray],
    rig: Any,
    *,
    repeats: int,
) -> dict[str, float]:
    rng = np.random.default_rng(0)
    color = rng.integers(0, 256, (*CAMERA_SIZE, 3), dtype=np.uint8)
    pd, gd = depth[0][0], depth[1][0]

    def med(fn: Any) -> float:
        return median_ms(fn, repeats=repeats)

    x1 = inputs[:1]
    uv_model, _ = est.infer_2d(x1)
    uv_cam, cam = model_to_camera_px(uv_model)
    d1 = (depth[0][:1], depth[1][:1])

    def features() -> np.ndarray:
        dm, _ = sample_depth(d1, uv_cam, cam, window_px=est.depth_window_px)
        feats = lifter_features(uv_cam, cam, dm, rig, depth_range_m=est.contract.depth_range_m)
        return est.lifter_input(feats, rig)

    f1 = features()
    out = {
        "preprocess": med(lambda: preprocess_frame_set(color, pd, color, gd)),
        "pose2d": med(lambda: est.infer_2d(x1)),
        "depth+features": med(features),
        "lift3d": med(lambda: est.lift(f1)),
    }
    out["total"] = float(sum(out.values()))
    return out


def _onnx_parameters(path: Path) -> int:
    import onnx

    model = onnx.load(str(path))
    return int(sum(int(np.prod(t.dims)) for t in model.graph.initializer))


def evaluate_models(
    models: PoseEstimator | Path | str,
    test_roots: list[Path] | list[str],
    /,
    *,
    out_dir: Path | str | None = None,
    latency_repeats: int = 30,
    max_frames: int | None = None,
) -> Evaluation:
    """Evaluate both stages on a test set; optionally write the table, JSON and box plots.

    Parameters
    ----------
    models : PoseEstimator or Path
        The estimator, or a folder with ``pose2d.onnx`` and ``lift3d.onnx`` (loaded on one
        thread, as the latency is measured).
    test_roots : list of Path
        Session caches or folders of them (held-out subjects).
    out_dir : Path, optional
        Folder to write ``results.md``, ``results.json``, ``boxplot_2d.png``,
        ``boxplot_3d.png`` (atomically, replacing an existing folder).
    latency_repeats : int
        Timed runs per stage.
    max_frames : int, optional
        Evaluate at most this many frame sets (evenly spread), for quick checks.
    """
    from gaitlab.train.dataset import find_session_caches, load_session_cache

    est = (
        models
        if isinstance(models, PoseEstimator)
        else PoseEstimator(Path(models), threads=1, conf_threshold=0.0)
    )
    sessions = [load_session_cache(p) for p in find_session_caches(test_roots)]
    if not sessions:
        raise DatasetError("no test sessions given")
    parts: dict[str, list[np.ndarray]] = {
        k: [] for k in ("x", "dp", "dg", "uv_cam", "cam", "vis", "xyz", "t", "session")
    }
    rig_of: list[Any] = []
    for s in sessions:
        n = s.n_frames
        take = np.arange(n)
        if max_frames is not None:
            per = max(1, max_frames // len(sessions))
            take = np.unique(np.linspace(0, n - 1, min(n, per)).round().astype(int))
        parts["x"].append(np.asarray(s["inputs.npy"][take], dtype=np.float32))
        parts["dp"].append(np.asarray(s["depth_posture_mm.npy"][take]))
        parts["dg"].append(np.asarray(s["depth_gait_mm.npy"][take]))
        parts["uv_cam"].append(np.asarray(s["keypoints_2d_px.npy"][take], dtype=np.float64))
        parts["cam"].append(np.asarray(s["camera_index.npy"][take]))
        parts["vis"].append(np.asarray(s["visible.npy"][take]))
        parts["xyz"].append(np.asarray(s["keypoints_posture_m.npy"][take], dtype=np.float64))
        parts["t"].append(np.asarray(s["time_s.npy"][take], dtype=np.float64))
        parts["session"].append(np.full(len(take), len(parts["session"])))
        rig_of.extend([s.rig] * len(take))
    a = {k: np.concatenate(v) for k, v in parts.items()}
    from gaitlab.pose.preprocess import camera_to_model_px

    uv_model_gt = camera_to_model_px(np.nan_to_num(a["uv_cam"]), a["cam"])
    uv_model_gt[~a["vis"]] = np.nan
    truth = {
        "uv_cam": a["uv_cam"],
        "cam": a["cam"],
        "visible": a["vis"],
        "xyz": a["xyz"],
        "uv_model": uv_model_gt,
        "session": a["session"],
    }
    n = len(a["x"])
    # Sessions may carry different rigs: run per session, concatenate.
    bounds = np.cumsum([0] + [len(p) for p in parts["x"]])

    def estimate(x: np.ndarray, dp: np.ndarray, dg: np.ndarray) -> dict[str, np.ndarray]:
        outs: dict[str, list[np.ndarray]] = {k: [] for k in ("uvm", "uvc", "cam", "xyz", "d")}
        for i in range(len(bounds) - 1):
            sl = slice(bounds[i], bounds[i + 1])
            e = est.estimate(x[sl], (dp[sl], dg[sl]), rig_of[bounds[i]], time_s=a["t"][sl])
            outs["uvm"].append(e.keypoints_model_px)
            outs["uvc"].append(e.keypoints_2d_px)
            outs["cam"].append(e.camera_index)
            outs["xyz"].append(e.keypoints_posture_m)
            outs["d"].append(e.depth_m)
        return {k: np.concatenate(v) for k, v in outs.items()}

    rows: dict[str, dict[str, float]] = {}
    base = estimate(a["x"], a["dp"], a["dg"])
    rows["default model"], e2, e3 = _row(base["uvm"], base["uvc"], base["cam"], base["xyz"], truth)
    raw = np.concatenate(
        [
            projection_raw(
                base["uvc"][bounds[i] : bounds[i + 1]],
                base["cam"][bounds[i] : bounds[i + 1]],
                base["d"][bounds[i] : bounds[i + 1]],
                rig_of[bounds[i]],
            )
            for i in range(len(bounds) - 1)
        ]
    )
    rows["Projection_Raw"], _, _ = _row(base["uvm"], base["uvc"], base["cam"], raw, truth)
    # every keypoint's true projection in its own camera, hidden or not, as the 2D-Stage gives
    gt_uv = a["uv_cam"]
    gt_xyz = []
    for i in range(len(bounds) - 1):
        sl = slice(bounds[i], bounds[i + 1])
        d, _ = sample_depth(
            (a["dp"][sl], a["dg"][sl]), gt_uv[sl], a["cam"][sl], window_px=est.depth_window_px
        )
        rig = rig_of[bounds[i]]
        keypoint_feats = lifter_features(
            gt_uv[sl], a["cam"][sl], d, rig, depth_range_m=est.contract.lift3d.depth_range_m
        )
        feats = est.lifter_input(keypoint_feats, rig)
        gt_xyz.append(est.lift(feats, time_s=a["t"][sl]))
    rows["GT 2D + 3D-Stage"], _, _ = _row(None, None, None, np.concatenate(gt_xyz), truth)
    no_img = a["x"].copy()
    no_img[:, 0] = 0.0
    r = estimate(no_img, a["dp"], a["dg"])
    rows["image removed"], _, _ = _row(r["uvm"], r["uvc"], r["cam"], r["xyz"], truth)
    no_depth = a["x"].copy()
    no_depth[:, 1] = 0.0
    zeros = np.zeros_like(a["dp"])
    r = estimate(no_depth, zeros, zeros)
    rows["depth removed"], _, _ = _row(r["uvm"], r["uvc"], r["cam"], r["xyz"], truth)

    latency = _latency(est, a["x"], (a["dp"], a["dg"]), rig_of[0], repeats=latency_repeats)
    params = {
        "pose2d": _onnx_parameters(est.contract.pose2d.path),
        "lift3d": _onnx_parameters(est.contract.lift3d.path),
    }
    result = Evaluation(
        rows=rows,
        latency_ms=latency,
        parameters=params,
        n_frames=n,
        n_sessions=len(sessions),
        errors_2d_px=e2,
        errors_3d_mm=e3,
        models=est.contract.to_dict(),
    )
    if out_dir is not None:
        write_evaluation(result, out_dir)
    return result


def write_evaluation(result: Evaluation, out_dir: Path | str, /) -> Path:
    """Write ``results.md``, ``results.json`` and the two box plots into ``out_dir``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    with atomic_path(out_dir, directory=True) as tmp:
        (tmp / "results.md").write_text(result.table() + "\n", encoding="utf-8")
        (tmp / "results.json").write_text(json.dumps(result.to_dict(), indent=2), encoding="utf-8")
        for name, err, unit, thr in (
            ("boxplot_2d.png", result.errors_2d_px, "px", 6.0),
            ("boxplot_3d.png", result.errors_3d_mm, "mm", 75.0),
        ):
            fig, ax = plt.subplots(figsize=(10, 4), dpi=110)
            cols = [c[np.isfinite(c)] for c in err.T]
            ax.boxplot(cols, showfliers=False)
            ticks = range(1, len(POSE_KEYPOINTS) + 1)
            ax.set_xticks(ticks, POSE_KEYPOINTS, rotation=60, ha="right")
            ax.axhline(thr, ls="--", color="grey", lw=1)
            ax.set_ylabel(f"error ({unit})")
            title = (
                "2D keypoint error (model resolution)"
                if unit == "px"
                else "3D keypoint error, root-aligned"
            )
            ax.set_title(title)
            fig.tight_layout()
            fig.savefig(tmp / name)
            plt.close(fig)
    return out_dir
