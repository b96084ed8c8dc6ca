"""The real-frame check runs on the shipped models (examples are run as tests)."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
from examples_loader import load_example

ROOT = Path(__file__).resolve().parents[1]


def _example():
    return load_example("real_frame_check")


def test_xsens_pixels_follow_the_documented_convention() -> None:
    px = _example().xsens_px(ROOT / "tests" / "data" / "real-asbgo" / "gait_camera_xsens_2d.csv")
    # u = 626 − x, v = 480 − y: the right knee (lower_leg 331, 442 in the file) at (295, 38)
    assert px["r_knee"] == (295.0, 38.0)
    assert all(0 <= u < 640 and 0 <= v < 480 for u, v in px.values())


def test_shipped_models_on_the_real_frame(tmp_path: Path) -> None:
    module = _example()
    out = tmp_path / "overlay.png"
    assert module.main(["x", str(module.DEFAULT_MODEL_DIR), str(out)]) == 0
    assert cv2.imread(str(out)).shape == (480, 640, 3)
    errors, _ = module.check(module.DEFAULT_MODEL_DIR, module.REAL)
    assert sorted(errors) == ["l_ankle", "l_knee", "l_toe", "r_ankle", "r_knee", "r_toe"]
    assert all(math.isfinite(e) for e in errors.values())  # all six found in the gait view


def test_a_missing_real_frame_is_a_one_line_error(tmp_path: Path, capsys) -> None:
    module = _example()
    out = tmp_path / "o.png"
    assert module.main(["x", str(module.DEFAULT_MODEL_DIR), str(out), str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and str(tmp_path) in err and err.count("\n") == 1
    assert not out.exists()
