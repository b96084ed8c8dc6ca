"""Where the knee's error comes from; whether the posture camera's depth could give the thigh.

Usage::

    .venv/bin/python benchmarks/diagnose_knee_error.py [--cache data-cache/impairment]
        [--knees shank_depth] [--frames 300] [SEED ...]

Reads the sessions ``benchmarks/impairment_table.py`` simulated and analysed (its cache), and
prints per session and side:

1. **The knee angle's error, taken apart.** The knee flexion from the analysed hip, knee and
   ankle (``trajectories.csv``) against the truth, as the error of its range (98th − 2nd
   percentile over the session, estimate − truth), then the same with one part replaced by the
   truth: the hip's position, the thigh's direction (hip → knee), the shank's direction
   (knee → ankle). A part whose truth removes the error is where the error is.
2. **The thigh in the posture camera's depth** (an experiment, not the pipeline): the depth
   along the thigh below the 2D-Stage's hip in the posture image (24 samples from 0.15 to
   0.95 of the way to the image's bottom edge, each centred on the leg's run of depth on its
   row as :mod:`gaitlab.pose.shank` does, a first pass straight down and a second along the
   line fitted through the first), fitted by the same robust line. Its direction against the
   true thigh's and the 3D-Stage's: median and 90th percentile of the angle, and the sagittal
   bias and SD, with the hip's image row (how much thigh the image holds).

Measured 2026-12-24 on the 16 held-out sessions: docs/measurements.md, "Where the knee's error
is".
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from gaitlab.bags.read import open_session
from gaitlab.bags.sync import iter_frame_sets
from gaitlab.calibration import Rig
from gaitlab.evaluation.accuracy import align_to_truth
from gaitlab.pose import shank

SIDES = (("left", "l_"), ("right", "r_"))
FRACTIONS = np.linspace(0.15, 0.95, 24)
"""Where the posture depth is read below the hip, as fractions of the way to the image's edge."""
BOTTOM_PX = 470.0
"""The last image row sampled (the edge's rows have no valid depth)."""
MIN_SPAN_PX = 30.0


def _points(table: pd.DataFrame, name: str) -> np.ndarray:
    return table[[f"{name}_x", f"{name}_y", f"{name}_z"]].to_numpy(np.float64)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cos = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _range_deg(values: np.ndarray, keep: np.ndarray) -> float:
    return float(np.percentile(values[keep], 98) - np.percentile(values[keep], 2))


def aligned(cache: Path, seed: int, knees: str) -> tuple[pd.DataFrame, pd.DataFrame, Path]:
    """The analysed trajectories and the truth at the same instants, and the session folder."""
    folder = cache / f"s{seed}.{knees}.gaitlab"
    truth = cache / f"s{seed}.truth"
    run = json.loads((folder / "run.json").read_text("utf-8"))
    scenario = json.loads((truth / "scenario.json").read_text("utf-8"))
    shift_s = (int(run["time_origin_ns"]) - int(scenario["start_stamp_ns"])) * 1e-9
    est, gt = align_to_truth(pd.read_csv(folder / "trajectories.csv"),
                             pd.read_csv(truth / "trajectories_walker.csv"), shift_s=shift_s)
    return est.reset_index(drop=True), gt.reset_index(drop=True), folder


def knee_parts(est: pd.DataFrame, gt: pd.DataFrame, prefix: str) -> dict[str, float]:
    """The knee flexion range's error, with each part in turn taken from the truth."""
    hip, knee, ankle = (_points(est, prefix + j) for j in ("hip", "knee", "ankle"))
    t_hip, t_knee, t_ankle = (_points(gt, prefix + j) for j in ("hip", "knee", "ankle"))
    truth = _angle_deg(t_knee - t_hip, t_ankle - t_knee)
    variants = {
        "estimate": _angle_deg(knee - hip, ankle - knee),
        "true hip": _angle_deg(knee - t_hip, ankle - knee),
        "true thigh direction": _angle_deg(t_knee - t_hip, ankle - knee),
        "true shank direction": _angle_deg(knee - hip, t_ankle - t_knee),
    }
    keep = np.isfinite(truth) & np.isfinite(variants["estimate"])
    if keep.sum() < 30:  # no knee angle (a hip between the views): nothing to take apart
        return {name: np.nan for name in (*variants, "hip_error_mm", "knee_error_mm")}
    true_range = _range_deg(truth, keep)
    out = {name: _range_deg(v, keep) - true_range for name, v in variants.items()}
    out["hip_error_mm"] = float(1e3 * np.median(np.linalg.norm(hip - t_hip, axis=1)[keep]))
    out["knee_error_mm"] = float(1e3 * np.median(np.linalg.norm(knee - t_knee, axis=1)[keep]))
    return out


def posture_depths(bag: Path, n_frames: int) -> tuple[np.ndarray, Rig]:
    """The first ``n_frames`` posture depth images (mm) and the session's rig."""
    frames = []
    with open_session(bag, depth_only=True) as reader:
        rig = reader.rig
        for k, frame_set in enumerate(iter_frame_sets(reader)):
            if k >= n_frames:
                break
            frames.append(np.array(frame_set.posture_depth))
    return np.stack(frames), rig


def thigh_directions(
    depth: np.ndarray, hip_uv: np.ndarray, rig: Rig
) -> tuple[np.ndarray, np.ndarray]:
    """The thigh's direction (hip → knee, walker frame) fitted in the posture depth; inliers."""
    n = len(depth)
    span = BOTTOM_PX - hip_uv[:, 1]
    seen = np.isfinite(hip_uv).all(axis=1) & (span >= MIN_SPAN_PX)
    v = hip_uv[:, 1:2] + FRACTIONS[None, :] * span[:, None]
    uv = np.stack([np.repeat(hip_uv[:, :1], len(FRACTIONS), axis=1), v], axis=-1)
    for first in (True, False):
        z = shank._sample_depth_m(depth, uv, shank.SAMPLE_WINDOW_PX)
        z[~seen] = np.nan
        uv, _ = shank._centre_on_leg(depth, uv, z)
        if first:  # the second pass runs along the image line through the centred samples
            for m in range(n):
                ok = np.isfinite(z[m])
                if ok.sum() >= 4:
                    slope, offset = np.polyfit(uv[m, ok, 1], uv[m, ok, 0], 1)
                    uv[m, :, 0] = slope * uv[m, :, 1] + offset
    z = shank._sample_depth_m(depth, uv, shank.SAMPLE_WINDOW_PX)
    z[~seen] = np.nan
    points = rig.posture.intrinsics.backproject(uv, z)
    direction, inliers, _ = shank._robust_lines(points, np.isfinite(points).all(axis=-1))
    walker = direction @ rig.posture.walker_from_camera[:3, :3].T
    walker *= np.where(walker[:, 2] > 0, -1.0, 1.0)[:, None]  # from the hip down to the knee
    return walker, inliers


def thigh_check(folder: Path, bag: Path, est: pd.DataFrame, gt: pd.DataFrame, n_frames: int,
                ) -> dict[str, dict[str, float]]:
    """Per side: the depth-fitted and the 3D-Stage's thigh directions against the truth."""
    depth, rig = posture_depths(bag, n_frames)
    n = min(len(depth), len(est))
    depth = depth[:n]
    image = pd.read_csv(folder / "keypoints_2d.csv").iloc[:n]
    out = {}
    for side, p in SIDES:
        hip_uv = image[[f"posture_camera_{p}hip_u", f"posture_camera_{p}hip_v"]].to_numpy(float)
        fitted, inliers = thigh_directions(depth, hip_uv, rig)
        true = _points(gt, p + "knee")[:n] - _points(gt, p + "hip")[:n]
        lifted = _points(est, p + "knee")[:n] - _points(est, p + "hip")[:n]
        good = np.isfinite(fitted).all(axis=1) & (inliers.sum(axis=1) >= 6)
        good &= np.isfinite(true).all(axis=1) & np.isfinite(lifted).all(axis=1)
        if not good.any():
            out[side] = {"measured": 0.0}
            continue

        def sagittal(v: np.ndarray) -> np.ndarray:
            return np.degrees(np.arctan2(v[:, 0], -v[:, 2]))

        row = {"measured": float(good.mean()),
               "hip_row_px": float(np.nanmedian(hip_uv[:, 1]))}
        for name, v in (("fitted", fitted), ("lifted", lifted)):
            err = _angle_deg(v[good], true[good])
            sag = sagittal(v[good]) - sagittal(true[good])
            row.update({f"{name}_median_deg": float(np.median(err)),
                        f"{name}_p90_deg": float(np.percentile(err, 90)),
                        f"{name}_sagittal_bias_deg": float(np.median(sag)),
                        f"{name}_sagittal_sd_deg": float(np.std(sag))})
        out[side] = row
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("seeds", type=int, nargs="*", default=list(range(9800, 9816)))
    ap.add_argument("--cache", type=Path, default=Path("data-cache/impairment"))
    ap.add_argument("--knees", default="shank_depth")
    ap.add_argument("--frames", type=int, default=300, help="frame sets read per session")
    args = ap.parse_args()
    for seed in args.seeds:
        est, gt, folder = aligned(args.cache, seed, args.knees)
        thighs = thigh_check(folder, args.cache / f"s{seed}.bag", est, gt, args.frames)
        for side, p in SIDES:
            parts = knee_parts(est, gt, p)
            t = thighs[side]
            line = (f"s{seed} {side:5s} knee range error {parts['estimate']:+5.1f}° | with the "
                    f"true hip {parts['true hip']:+5.1f}, thigh direction "
                    f"{parts['true thigh direction']:+5.1f}, shank direction "
                    f"{parts['true shank direction']:+5.1f} | hip {parts['hip_error_mm']:.0f} "
                    f"mm, knee {parts['knee_error_mm']:.0f} mm")
            if t.get("measured"):
                line += (f" || thigh from the posture depth (hip row {t['hip_row_px']:.0f} px, "
                         f"{100 * t['measured']:.0f} % fitted): median "
                         f"{t['fitted_median_deg']:.1f}° p90 {t['fitted_p90_deg']:.1f}°, "
                         f"3D-Stage {t['lifted_median_deg']:.1f}° p90 {t['lifted_p90_deg']:.1f}°")
            print(line, flush=True)


if __name__ == "__main__":
    main()
