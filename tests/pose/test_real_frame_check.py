"""The real-frame check runs on the shipped models (examples are run as tests)."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
from support.examples import load_example

ROOT = Path(__file__).resolve().parents[2]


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


def test_both_shanks_are_fitted_in_the_real_depth() -> None:
    # The knees are placed along these axes (--knees shank_depth). Measured on this frame: left
    # support 0.33, right 0.63, RMS 1.8–1.9 mm, tilts 40° (left, behind) and 7°; the axes lie
    # 6–8° from the Xsens shanks in the image, the Xsens knees 10–23 px from them.
    module = _example()
    _errors, shanks, _picture = module.check_all(module.DEFAULT_MODEL_DIR, module.REAL)
    for side in ("left", "right"):
        fit = shanks[side]
        assert fit["support"] >= 0.25 and fit["rms_mm"] < 3.0, (side, fit)
        assert abs(fit["image_angle_error_deg"]) < 12.0, (side, fit)
        assert fit["xsens_knee_off_axis_px"] < 30.0, (side, fit)
    assert shanks["left"]["tilt_deg"] > shanks["right"]["tilt_deg"] + 20  # the left leg behind
