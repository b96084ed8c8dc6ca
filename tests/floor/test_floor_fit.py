"""The camera's pose from the floor it sees (gaitlab.floor), and the rig self-check built on it.

Known answers: the simulator's own rigs, drawn at random around the ASBGo mounting (height
±5 cm, pitch ±8°, roll ±2°, yaw ±3° per camera), with the user and the walker's frame in view;
and the real ASBGo gait frame of tests/data/real-asbgo, whose RANSAC floor gave 0.902–0.906 m
and 40.4–40.5° on three frames (docs/contracts.md).
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from gaitlab.calibration import DEFAULT_INTRINSICS, camera_mount, default_rig
from gaitlab.floor import (
    FloorNotFoundError,
    check_against_floor,
    fit_floor,
    mounting_of,
)
from gaitlab.skeleton import CAMERA_KEYPOINTS, GAIT_CAMERA, KEYPOINT_INDEX

N_RIGS = 20
FRAMES = (8, 38)  # two instants of a 1.5 s walk, a step apart: the legs in different places
SIZE = (160, 120)  # small images: the fit samples ~5 000 points of a 640×480 image anyway


@pytest.mark.parametrize("pitch_deg, roll_deg, yaw_deg", [(-40.5, 0.0, 0.0), (-47.3, 1.7, -2.4),
                                                         (8.0, -1.2, 2.9), (-33.0, -2.0, 0.5)])
def test_mounting_of_reads_back_camera_mount(pitch_deg, roll_deg, yaw_deg):
    t = camera_mount(x_m=0.01, y_m=-0.02, z_m=0.91, pitch_deg=pitch_deg, roll_deg=roll_deg,
                     yaw_deg=yaw_deg)
    got = mounting_of(t)
    assert got["height_m"] == pytest.approx(0.91, abs=1e-12)
    assert got["pitch_deg"] == pytest.approx(pitch_deg, abs=1e-9)
    assert got["roll_deg"] == pytest.approx(roll_deg, abs=1e-9)


@pytest.fixture(scope="module")
def drawn_rigs():
    """20 simulated sessions' rigs, each with the gait depth of two frame sets."""
    from gaitlab.simulate.scenario import Scenario
    from gaitlab.simulate.session import plan_session, render_frame

    out = []
    for seed in range(N_RIGS):
        plan, _ = plan_session(Scenario(seed=seed, duration_s=1.5), render_size=SIZE)
        frames = [render_frame(plan, i) for i in FRAMES]
        out.append((plan, frames, _fit(plan, frames)))
    return out


def _fit(plan, frames):
    cam = plan.rig.gait
    return fit_floor([f.depth[GAIT_CAMERA] for f in frames], cam.intrinsics, camera=GAIT_CAMERA,
                     expected=default_rig().gait.walker_from_camera)


def test_floor_gives_height_within_1_cm_and_angles_within_1_degree_over_20_drawn_rigs(drawn_rigs):
    errors = []
    legs = [KEYPOINT_INDEX[k] for k in CAMERA_KEYPOINTS[GAIT_CAMERA]]
    for plan, frames, fit in drawn_rigs:
        # the user's legs are in view in every frame, and the walker's parts in the corners
        assert all(f.visible[GAIT_CAMERA][legs].sum() >= 3 for f in frames)
        true = mounting_of(plan.rig.gait.walker_from_camera)
        assert fit.frames_used == len(FRAMES) and fit.floor_fraction < 0.7
        errors.append([fit.height_m - true["height_m"], fit.pitch_deg - true["pitch_deg"],
                       fit.roll_deg - true["roll_deg"]])
    worst = np.abs(np.array(errors)).max(axis=0)
    # measured: at most 0.7 mm, 0.05°, 0.04° (docs/floor-calibration.md)
    assert worst[0] < 0.01 and worst[1] < 1.0 and worst[2] < 1.0, worst


def test_the_real_asbgo_frame_gives_0_90_m_and_40_5_degrees(test_data):
    depth = cv2.imread(str(test_data / "real-asbgo" / "gait_camera_depth_mm.png"),
                       cv2.IMREAD_UNCHANGED)
    fit = fit_floor([depth], DEFAULT_INTRINSICS[GAIT_CAMERA], camera=GAIT_CAMERA,
                    expected=default_rig().gait.walker_from_camera)
    # measured: 0.902 m, −40.4°, roll 1.6°
    assert fit.height_m == pytest.approx(0.90, abs=0.01)
    assert fit.pitch_deg == pytest.approx(-40.5, abs=1.0)
    assert abs(fit.roll_deg) < 3.0
    assert fit.rms_mm < 10.0


@pytest.mark.parametrize(
    "shift, flagged",
    [({"z_m": 0.03}, ["height_m"]), ({"pitch_deg": 3.0}, ["pitch_deg"]),
     ({"roll_deg": -3.0}, ["roll_deg"]), ({"z_m": -0.005}, []), ({"pitch_deg": 0.5}, []),
     ({"roll_deg": 0.5, "z_m": 0.005}, [])],
)
def test_a_calibration_shifted_3_cm_or_3_degrees_is_flagged_and_half_as_much_is_not(
    drawn_rigs, shift, flagged
):
    for plan, _, fit in drawn_rigs[:8]:
        mount = {k: v for k, v in plan.mounting["cameras"][GAIT_CAMERA].items() if k != "offsets"}
        calibration = camera_mount(**{k: v + shift.get(k, 0.0) for k, v in mount.items()})
        check = check_against_floor(calibration, fit)
        assert check.exceeded == flagged, (shift, check.difference)
        text = check.warning("bag")
        assert (text is None) == (not flagged)
        if text:
            assert "rig self-check" in text and "\n" not in text and "gait_camera" in text


def _plane_depth(normal_cam, height_m, k, *, noise=0.0):
    """Depth (mm) of a plane n·p = −h seen by a pinhole camera; 0 where the ray misses it."""
    v, u = np.mgrid[0 : k.height, 0 : k.width]
    rays = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u, dtype=float)], -1)
    denom = rays @ normal_cam
    with np.errstate(divide="ignore", invalid="ignore"):
        z = -height_m / denom
    z = np.where((denom < 0) & (z < 8.0), z, 0.0)
    return np.round(z * 1000.0).astype(np.uint16)


def test_no_floor_in_view_is_one_line_naming_what_was_looked_at():
    k = DEFAULT_INTRINSICS[GAIT_CAMERA].scaled(160, 120)
    expected = default_rig().gait.walker_from_camera
    zeros = np.zeros((120, 160), np.uint16)
    wall = _plane_depth(np.array([0.0, 0.0, -1.0]), 0.8, k)  # the user's body filling the view
    for depths in ([zeros, zeros], [wall]):
        with pytest.raises(FloorNotFoundError, match="floor could not be found") as err:
            fit_floor(depths, k, camera=GAIT_CAMERA, expected=expected, where="gait depth of x.bag")
        assert "\n" not in str(err.value) and "x.bag" in str(err.value)


def test_a_synthetic_floor_is_read_exactly():
    k = DEFAULT_INTRINSICS[GAIT_CAMERA].scaled(160, 120)
    t = camera_mount(x_m=0.0, y_m=0.0, z_m=0.87, pitch_deg=-44.0, roll_deg=1.5)
    up = t[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    fit = fit_floor([_plane_depth(up, 0.87, k)], k, camera=GAIT_CAMERA,
                    expected=default_rig().gait.walker_from_camera)
    assert fit.height_m == pytest.approx(0.87, abs=0.002)  # mm quantisation of the depth
    assert fit.pitch_deg == pytest.approx(-44.0, abs=0.1)
    assert fit.roll_deg == pytest.approx(1.5, abs=0.1)


@pytest.mark.parametrize("text, expected", [
    ('{"gait_camera": {"yaw_deg": NaN}}', "gait_camera has yaw_deg not a finite number"),
    ('{"posture_camera": {"z_m": 1e400}}', "posture_camera has z_m not a finite number"),
    ('{"gait_camera": {"height": 1}}', "gait_camera has height"),
    ("{", "is not valid JSON"),
])
def test_a_bad_mounting_file_is_one_line_naming_it_and_nothing_is_written(tmp_path, text,
                                                                          expected):
    from gaitlab.errors import CalibrationError
    from gaitlab.floor import calibrate_session

    mounting = tmp_path / "mounting.json"
    mounting.write_text(text, encoding="utf-8")
    out = tmp_path / "rig.json"
    with pytest.raises(CalibrationError, match=expected) as err:
        calibrate_session(tmp_path / "s.bag", out, mounting=mounting)
    assert "mounting.json" in str(err.value) and "\n" not in str(err.value)
    assert not out.exists()


@pytest.mark.parametrize("frames", [0, 201])
def test_calibrate_session_refuses_a_frame_count_out_of_range_before_reading(tmp_path, frames):
    from gaitlab.errors import InputError
    from gaitlab.floor import calibrate_session

    with pytest.raises(InputError, match=rf"--frames must be between 1 and 200 .* got {frames}"):
        calibrate_session(tmp_path / "s.bag", tmp_path / "rig.json", frames=frames)
    assert not (tmp_path / "rig.json").exists()


def test_calibrate_session_never_replaces_a_folder_with_the_file(tmp_path):
    from gaitlab.errors import OutputError
    from gaitlab.floor import calibrate_session

    folder = tmp_path / "sessions"
    folder.mkdir()
    (folder / "kept.txt").write_text("a user's file")
    with pytest.raises(OutputError, match="is a folder: give a file name"):
        calibrate_session(tmp_path / "s.bag", folder, overwrite=True)
    assert (folder / "kept.txt").read_text() == "a user's file"
