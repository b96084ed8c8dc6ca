"""The 2D-Stage on the real ASBGo gait-camera frame: pixel errors against the Xsens projection.

The real frame (tests/data/real-asbgo) has no posture-camera image, so the posture half of the
input is blank — as a recording from a walker whose upper camera sees no one. The 2D-Stage's
knees, heels (the simulator's and the paper's ankle joint) and toes are compared with the Xsens
skeleton projected into the image (its ``*_lower_leg``, ``*_foot`` and ``*_toe`` segment
origins; pixel convention u = 626 − x, v = 480 − y, see the folder's README), in pixels at
640×480, and drawn: circles the model, crosses the Xsens projection (left blue, right
vermillion as in the report). One frame is a development check, not an evaluation: report it,
do not tune to it.

Run: ``.venv/bin/python examples/real_frame_check.py [MODELS] [OUT.png] [REAL_FOLDER]``
(defaults: the shipped models, real_frame_check.png, tests/data/real-asbgo).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from gaitlab.pose.onnx import DEFAULT_MODEL_DIR, PoseEstimator
from gaitlab.pose.preprocess import model_to_camera_px, preprocess_frame_set
from gaitlab.skeleton import KEYPOINT_INDEX, SIDE_COLOURS

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT / "tests" / "data" / "real-asbgo"
XSENS = {"knee": "lower_leg", "heel": "foot", "toe": "toe"}
"""gaitlab keypoint → Xsens segment whose origin is that joint in the projected skeleton."""


def xsens_px(csv: Path) -> dict[str, tuple[float, float]]:
    """The Xsens legs in image pixels (u, v) at 640×480, keyed by gaitlab keypoint name."""
    row = pd.read_csv(csv).iloc[0]
    out = {}
    for side, prefix in (("left", "l_"), ("right", "r_")):
        for kp, segment in XSENS.items():
            out[prefix + kp] = (626.0 - float(row[f"{side}_{segment}_x"]),
                                480.0 - float(row[f"{side}_{segment}_y"]))
    return out


def _hex_bgr(colour: str) -> tuple[int, int, int]:
    h = colour.lstrip("#")
    r, g, b = (int(h[i:i + 2], 16) for i in (0, 2, 4))
    return (b, g, r)


def check(models: Path, real: Path) -> tuple[dict[str, float], np.ndarray]:
    """Per-keypoint pixel errors and the overlay picture (BGR)."""
    colour = cv2.cvtColor(cv2.imread(str(real / "gait_camera_colour.png")), cv2.COLOR_BGR2RGB)
    depth = cv2.imread(str(real / "gait_camera_depth_mm.png"), cv2.IMREAD_UNCHANGED)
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
        bgr = _hex_bgr(SIDE_COLOURS["left" if name.startswith("l_") else "right"])
        cv2.drawMarker(picture, (int(tu), int(tv)), bgr, cv2.MARKER_CROSS, 16, 2)
        cv2.circle(picture, (int(u), int(v)), 7, bgr, 2)
        cv2.putText(picture, f"{name} {errors[name]:.0f}px c{conf[0, j]:.2f}", (int(u) + 9,
                    int(v) + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, bgr, 1, cv2.LINE_AA)
    return errors, picture


def main(argv: list[str]) -> int:
    models = Path(argv[1]) if len(argv) > 1 else DEFAULT_MODEL_DIR
    out = Path(argv[2]) if len(argv) > 2 else Path("real_frame_check.png")
    real = Path(argv[3]) if len(argv) > 3 else REAL
    errors, picture = check(models, real)
    cv2.imwrite(str(out), picture)
    finite = [e for e in errors.values() if np.isfinite(e)]
    summary = {"errors_px": errors, "median_px": float(np.median(finite)) if finite else None}
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
