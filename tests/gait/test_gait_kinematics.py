"""Known-answer tests of every angle on constructed poses, in several frames."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab import skeleton
from gaitlab.gait.frames import find_local_frame
from gaitlab.gait.kinematics import N_PCT, joint_angles, normalise_cycle

KP = skeleton.KEYPOINT_INDEX
THIGH_DEG, KNEE_DEG, FOOT_DEG = 20.0, 30.0, 5.0
TRUNK_SAG_DEG, TRUNK_FRONT_DEG = 12.0, 5.0
ARM_DEG, ELBOW_DEG = 25.0, 40.0


def _down(angle_deg: float) -> np.ndarray:
    """Unit vector in the x–z plane, ``angle_deg`` forward of straight down."""
    a = np.radians(angle_deg)
    return np.array([np.sin(a), 0.0, -np.cos(a)])


def _pose() -> np.ndarray:
    """One pose with known angles in a z-up, x-forward frame."""
    kp = np.zeros((19, 3))
    kp[17:] = np.nan  # no calcaneus
    kp[KP["pelvis"]] = [0, 0, 0.91]
    d = np.array([np.tan(np.radians(TRUNK_SAG_DEG)), np.tan(np.radians(TRUNK_FRONT_DEG)), 1.0])
    kp[KP["neck"]] = kp[KP["pelvis"]] + 0.55 * d / np.linalg.norm(d)
    kp[KP["mid_spine"]] = 0.5 * (kp[KP["pelvis"]] + kp[KP["neck"]])
    for side, y, dz in (("left", 0.1, 0.01), ("right", -0.1, -0.01)):
        p = skeleton.SIDE_PREFIX[side]
        hip = np.array([0, y, 0.91 + dz])
        knee = hip + 0.42 * _down(THIGH_DEG)
        heel = knee + 0.43 * _down(THIGH_DEG - KNEE_DEG)
        f = np.radians(FOOT_DEG)
        toe = heel + 0.2 * np.array([np.cos(f), 0, np.sin(f)])
        kp[KP[p + "hip"]], kp[KP[p + "knee"]] = hip, knee
        kp[KP[p + "ankle"]], kp[KP[p + "toe"]] = heel, toe
        shoulder = kp[KP["neck"]] + [0, y * 1.6, -0.02]
        elbow = shoulder + 0.3 * _down(ARM_DEG)
        fore = _down(ARM_DEG + ELBOW_DEG)  # the forearm turned forward/up by the elbow angle
        kp[KP[p + "shoulder"]], kp[KP[p + "elbow"]] = shoulder, elbow
        kp[KP[p + "wrist"]] = elbow + 0.27 * fore
    return kp


def _yaw(kp: np.ndarray, deg: float) -> np.ndarray:
    a = np.radians(deg)
    r = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    return kp @ r.T


EXPECTED = {
    "thigh_inclination_deg": (THIGH_DEG, THIGH_DEG),
    "knee_flexion_deg": (KNEE_DEG, KNEE_DEG),
    # dorsiflexion = foot angle − shank angle from down = 5 − (20 − 30) = 15°
    "ankle_dorsiflexion_deg": (15.0, 15.0),
    "pelvic_obliquity_deg": (np.degrees(np.arctan2(0.02, 0.2)), -np.degrees(np.arctan2(0.02, 0.2))),
    "trunk_inclination_sagittal_deg": (TRUNK_SAG_DEG, TRUNK_SAG_DEG),
    "trunk_inclination_frontal_deg": (TRUNK_FRONT_DEG, TRUNK_FRONT_DEG),
    "shoulder_flexion_deg": (ARM_DEG + TRUNK_SAG_DEG, ARM_DEG + TRUNK_SAG_DEG),
    "elbow_flexion_deg": (ELBOW_DEG, ELBOW_DEG),
}


@pytest.mark.parametrize(
    ("yaw_deg", "offset", "progression"),
    [(0.0, (0, 0, 0), "+x"), (90.0, (2.0, -1.0, 0.0), "+y"), (180.0, (0, 0, 0), "-x")],
)
def test_angles_known_answer(yaw_deg: float, offset: tuple, progression: str) -> None:
    # The same pose in a walker frame and in lab frames walking along +y and −x: the frame is
    # found from the data and every angle comes back within 1e-6°.
    kp = _yaw(_pose(), yaw_deg) + np.asarray(offset)
    n = 20
    series = np.repeat(kp[None], n, axis=0)
    time_s = np.arange(n) / 30.0
    frame = find_local_frame(time_s, series)
    assert frame.describe()["progression"] == progression
    assert frame.describe()["vertical"] == "+z"
    angles = joint_angles(series, frame)
    for variable, (left, right) in EXPECTED.items():
        np.testing.assert_allclose(angles[variable]["left"], left, atol=1e-6, err_msg=variable)
        np.testing.assert_allclose(angles[variable]["right"], right, atol=1e-6, err_msg=variable)


def test_straight_leg_and_neutral_ankle_are_zero() -> None:
    kp = _pose()
    for p in ("l_", "r_"):
        hip = kp[KP[p + "hip"]]
        kp[KP[p + "knee"]] = hip + np.array([0, 0, -0.42])
        kp[KP[p + "ankle"]] = hip + np.array([0, 0, -0.85])
        kp[KP[p + "toe"]] = kp[KP[p + "ankle"]] + [0.2, 0, 0]
    series = np.repeat(kp[None], 10, axis=0)
    angles = joint_angles(series, find_local_frame(np.arange(10) / 30, series))
    # keypoints give no pelvis frame: no hip angle, the thigh's inclination instead
    assert np.isnan(angles["hip_flexion_deg"]["left"]).all()
    for v in ("thigh_inclination_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg"):
        np.testing.assert_allclose(angles[v]["left"], 0.0, atol=1e-9)


def test_normalise_cycle_sine_and_gaps() -> None:
    t = np.arange(0, 3, 1 / 30)
    v = 30 * np.sin(2 * np.pi * t / 1.2)  # 1.2 s period
    curve = normalise_cycle(t, v, 0.3, 1.5)
    assert curve.shape == (N_PCT,)
    want = 30 * np.sin(2 * np.pi * (0.3 + 1.2 * np.linspace(0, 1, N_PCT)) / 1.2)
    # Cubic through 30 fps samples of a 1.2 s sine: within 0.05°.
    np.testing.assert_allclose(curve, want, atol=0.05)
    v2 = v.copy()
    v2[20:23] = np.nan
    c2 = normalise_cycle(t, v2, 0.3, 1.5)
    assert np.isnan(c2).any() and np.isfinite(c2).sum() > 80
