"""The 2D-Stage on the real ASBGo gait-camera frame: pixel errors against the Xsens projection.

The real frame (tests/data/real-asbgo) has no posture-camera image, so the posture half of the
input is blank — as a recording from a walker whose upper camera sees no one. The 2D-Stage's
knees, ankles (the simulator's and the paper's ankle joint) and toes are compared with the Xsens
skeleton projected into the image (its ``*_lower_leg``, ``*_foot`` and ``*_toe`` segment
origins; pixel convention u = 626 − x, v = 480 − y, see the folder's README), in pixels at
640×480, and drawn: circles the model, crosses the Xsens projection (left blue, right
vermillion as in the report). The shanks the knees are placed on
(:func:`gaitlab.pose.shank.observe_shanks`, the ASBGo mounting measured on this recording) are
fitted in the frame's depth, drawn as lines along their axes (thin white: the Xsens ankle →
knee), and compared with the Xsens shank's direction in the image. One frame is a development
check, not an evaluation: report it, do not tune to it.

Run: ``.venv/bin/python examples/real_frame_check.py [MODELS] [OUT.png] [REAL_FOLDER]``
(defaults: the shipped models, real_frame_check.png, tests/data/real-asbgo).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from gaitlab.analyze.overlay import bgr
from gaitlab.bags.swdb import XSENS_TO_GAITLAB
from gaitlab.calibration import apply_transform, default_rig, invert_transform
from gaitlab.errors import GaitlabError
from gaitlab.pose.onnx import DEFAULT_MODEL_DIR, PoseEstimator
from gaitlab.pose.preprocess import model_to_camera_px, preprocess_frame_set
from gaitlab.pose.shank import observe_shanks
from gaitlab.skeleton import KEYPOINT_INDEX, SIDE_COLOURS, SIDE_PREFIX, SIDES

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT / "tests" / "data" / "real-asbgo"
LEGS = ("l_knee", "l_ankle", "l_toe", "r_knee", "r_ankle", "r_toe")
"""The gait camera's keypoints compared (their Xsens segments: :data:`XSENS_TO_GAITLAB`)."""


def xsens_px(csv: Path) -> dict[str, tuple[float, float]]:
    """The Xsens legs in image pixels (u, v) at 640×480, keyed by gaitlab keypoint name."""
    row = pd.read_csv(csv).iloc[0]
    out = {}
    for name in LEGS:
        segment = XSENS_TO_GAITLAB[name]
        out[name] = (626.0 - float(row[f"{segment}_x"]), 480.0 - float(row[f"{segment}_y"]))
    return out


def _read_real(real: Path) -> tuple[np.ndarray, np.ndarray]:
    """The real frame's colour (RGB) and depth (uint16 mm); a one-line error if absent."""
    colour = cv2.imread(str(real / "gait_camera_colour.png"))
    depth = cv2.imread(str(real / "gait_camera_depth_mm.png"), cv2.IMREAD_UNCHANGED)
    if colour is None or depth is None or depth.dtype != np.uint16:
        raise GaitlabError(f"{real}: expected gait_camera_colour.png and a 16-bit "
                           "gait_camera_depth_mm.png (tests/data/real-asbgo)")
    return cv2.cvtColor(colour, cv2.COLOR_BGR2RGB), depth


def _image_angle_deg(low: np.ndarray, high: np.ndarray) -> float:
    """Direction of an image line from ``low`` up to ``high``, deg from the image's vertical."""
    return float(np.degrees(np.arctan2(high[0] - low[0], low[1] - high[1])))


def shanks(
    depth: np.ndarray, uv_cam: np.ndarray, cam: np.ndarray, truth: dict[str, tuple[float, float]],
    picture: np.ndarray,
) -> dict[str, dict[str, float]]:
    """Each shank fitted in the real depth, against the Xsens shank in the image; drawn.

    Per side: ``support`` (share of the samples on the line), ``rms_mm``, ``tilt_deg`` (3D, from
    the vertical), ``image_angle_error_deg`` (the fitted axis projected into the image against
    the Xsens ankle → knee line) and ``xsens_knee_off_axis_px``; NaN where not measured.
    """
    rig = default_rig()
    obs = observe_shanks(depth[None], uv_cam, cam, rig)
    camera_from_walker = invert_transform(rig.gait.walker_from_camera)
    intrinsics = rig.gait.intrinsics

    def project(point_walker: np.ndarray) -> np.ndarray:
        x, y, z = apply_transform(camera_from_walker, point_walker[None])[0]
        return np.array([intrinsics.fx * x / z + intrinsics.cx,
                         intrinsics.fy * y / z + intrinsics.cy])

    out = {}
    for s, side in enumerate(SIDES):
        p = SIDE_PREFIX[side]
        ankle, knee = np.array(truth[p + "ankle"]), np.array(truth[p + "knee"])
        direction, point = obs.direction_walker[0, s], obs.axis_point_walker[0, s]
        row = {"support": float(obs.support[0, s]), "rms_mm": 1e3 * float(obs.rms_m[0, s]),
               "tilt_deg": math.nan, "image_angle_error_deg": math.nan,
               "xsens_knee_off_axis_px": math.nan}
        cv2.line(picture, (int(ankle[0]), int(ankle[1])), (int(knee[0]), int(knee[1])),
                 (255, 255, 255), 1, cv2.LINE_AA)
        if np.isfinite(direction).all():
            low, high = project(point - 0.1 * direction), project(point + 0.6 * direction)
            along = (high - low) / np.linalg.norm(high - low)
            off = knee - low
            row.update(
                tilt_deg=float(np.degrees(np.arccos(np.clip(direction[2], -1.0, 1.0)))),
                image_angle_error_deg=_image_angle_deg(low, high) - _image_angle_deg(ankle, knee),
                xsens_knee_off_axis_px=float(abs(off[0] * along[1] - off[1] * along[0])),
            )
            cv2.line(picture, (int(low[0]), int(low[1])), (int(high[0]), int(high[1])),
                     bgr(SIDE_COLOURS[side]), 2, cv2.LINE_AA)
        out[side] = row
    return out


def check(models: Path, real: Path) -> tuple[dict[str, float], np.ndarray]:
    """Per-keypoint pixel errors and the overlay picture (BGR); the shanks: :func:`check_all`."""
    errors, _shanks, picture = check_all(models, real)
    return errors, picture


def check_all(
    models: Path, real: Path
) -> tuple[dict[str, float], dict[str, dict[str, float]], np.ndarray]:
    """Per-keypoint pixel errors, the shanks (:func:`shanks`) and the overlay picture (BGR)."""
    colour, depth = _read_real(real)
    blank_depth = np.zeros_like(depth)
    x = preprocess_frame_set(np.zeros_like(colour), blank_depth, colour, depth)[None]
    est = PoseEstimator(models, threads=1, conf_threshold=0.0)
    uv_model, conf = est.infer_2d(x)
    uv_cam, cam = model_to_camera_px(uv_model, size=est.contract.input_size_hw)
    truth = xsens_px(real / "gait_camera_xsens_2d.csv")
    errors, picture = {}, cv2.cvtColor(colour, cv2.COLOR_RGB2BGR)
    for name, (tu, tv) in truth.items():
        j = KEYPOINT_INDEX[name]
        u, v = uv_cam[0, j]
        errors[name] = float(np.hypot(u - tu, v - tv)) if cam[0, j] == 1 else float("nan")
        colour_bgr = bgr(SIDE_COLOURS["left" if name.startswith("l_") else "right"])
        cv2.drawMarker(picture, (int(tu), int(tv)), colour_bgr, cv2.MARKER_CROSS, 16, 2)
        cv2.circle(picture, (int(u), int(v)), 7, colour_bgr, 2)
        cv2.putText(picture, f"{name} {errors[name]:.0f}px c{conf[0, j]:.2f}", (int(u) + 9,
                    int(v) + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, colour_bgr, 1, cv2.LINE_AA)
    return errors, shanks(depth, uv_cam, cam, truth, picture), picture


def main(argv: list[str]) -> int:
    models = Path(argv[1]) if len(argv) > 1 else DEFAULT_MODEL_DIR
    out = Path(argv[2]) if len(argv) > 2 else Path("real_frame_check.png")
    real = Path(argv[3]) if len(argv) > 3 else REAL
    try:
        errors, fitted, picture = check_all(models, real)
    except GaitlabError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    cv2.imwrite(str(out), picture)
    finite = [e for e in errors.values() if np.isfinite(e)]
    summary = {"errors_px": errors, "median_px": float(np.median(finite)) if finite else None,
               "shanks": fitted}
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
