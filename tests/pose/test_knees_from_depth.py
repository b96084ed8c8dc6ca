"""The shank measured in the gait camera's depth, and the knees placed along it.

A shank is ray-cast as a cylinder over the floor into the nominal rig's gait camera; the fitted
axis must come back within a degree, with a thigh in front of its upper end and with the
2D-Stage's points off the leg's middle.
"""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.calibration import default_rig
from gaitlab.pose.preprocess import CAMERA_SIZE
from gaitlab.pose.shank import (
    KNEE_SOURCES,
    ShankObservation,
    ThighObservation,
    _meet,
    observe_shanks,
    observe_thighs,
    place_knees,
)
from gaitlab.skeleton import KEYPOINT_INDEX, N_KEYPOINTS, POSE_KEYPOINTS

RIG = default_rig()
SHANK_M = 0.42
RADIUS_M = 0.055


def _ray_cast(capsules: list[tuple[np.ndarray, np.ndarray, float]], camera: str = "gait",
              ) -> np.ndarray:
    """Depth (mm, uint16) of a camera (the gait camera) seeing cylinders (walker frame) over the
    floor."""
    cam = RIG.gait if camera == "gait" else RIG.posture
    height, width = CAMERA_SIZE
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    rays_c = cam.intrinsics.backproject(np.stack([u, v], -1), np.ones((height, width)))
    rot = cam.walker_from_camera[:3, :3]
    origin = cam.walker_from_camera[:3, 3]
    rays = rays_c @ rot.T  # walker-frame directions, optical z = 1
    t_best = np.full((height, width), np.inf)
    with np.errstate(all="ignore"):
        t_floor = -origin[2] / rays[..., 2]
    t_best = np.where(t_floor > 0, t_floor, t_best)
    for a, b, r in capsules:
        axis = (b - a) / np.linalg.norm(b - a)
        w0 = origin - a
        d_perp = rays - (rays @ axis)[..., None] * axis
        w_perp = w0 - (w0 @ axis) * axis
        qa = np.sum(d_perp**2, -1)
        qb = 2 * np.sum(d_perp * w_perp, -1)
        qc = float(w_perp @ w_perp) - r**2
        disc = qb**2 - 4 * qa * qc
        with np.errstate(all="ignore"):
            t = (-qb - np.sqrt(disc)) / (2 * qa)
        hit = origin + t[..., None] * rays
        along = (hit - a) @ axis
        ok = (disc > 0) & (t > 0) & (along >= 0) & (along <= np.linalg.norm(b - a))
        t_best = np.where(ok & (t < t_best), t, t_best)
    depth_mm = np.where(np.isfinite(t_best), t_best * 1000.0, 0.0)  # optical z: rays have z = 1
    return np.clip(depth_mm, 0, 65535).astype(np.uint16)[None]


def _leg(tilt_deg: float, *, x_m: float = -1.2) -> tuple[np.ndarray, np.ndarray]:
    """Ankle and knee (walker frame): the patient behind the walker (x < 0), facing the cameras,
    the shank tilted by ``tilt_deg`` toward them."""
    ankle = np.array([x_m, -0.1, 0.09])
    t = np.radians(tilt_deg)
    knee = ankle + SHANK_M * np.array([np.sin(t), 0.0, np.cos(t)])
    return ankle, knee


def _keypoints_2d(ankle: np.ndarray, knee: np.ndarray, *, sideways_px: float = 0.0):
    uv = np.full((1, len(POSE_KEYPOINTS), 2), np.nan)
    cam = np.zeros((1, len(POSE_KEYPOINTS)), dtype=np.int8)
    for name, point, du in (("r_ankle", ankle, sideways_px), ("r_knee", knee, -sideways_px)):
        i = POSE_KEYPOINTS.index(name)
        uv[0, i] = RIG.gait.project_walker(point) + np.array([du, 0.0])
        cam[0, i] = 1
    return uv, cam


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b),
                                              -1, 1))))


@pytest.mark.parametrize("tilt_deg", [-25.0, 0.0, 20.0, 35.0])
def test_a_shank_direction_and_axis_come_back_from_its_depth(tilt_deg: float) -> None:
    ankle, knee = _leg(tilt_deg)
    depth = _ray_cast([(ankle, knee, RADIUS_M)])
    uv, cam = _keypoints_2d(ankle, knee)
    obs = observe_shanks(depth, uv, cam, RIG)
    right = 1  # SIDES order: left, right
    assert obs.measured[0, right] and not obs.measured[0, 0]
    assert _angle_deg(obs.direction_walker[0, right], knee - ankle) < 1.0
    # the axis point lies on the true axis (the surface line moved back by the radius)
    p = obs.axis_point_walker[0, right]
    axis = (knee - ankle) / SHANK_M
    off_axis = np.linalg.norm((p - ankle) - ((p - ankle) @ axis) * axis)
    assert off_axis < 0.012


def _off_axis_m(obs: ShankObservation, ankle: np.ndarray, knee: np.ndarray) -> float:
    p = obs.axis_point_walker[0, 1]
    axis = (knee - ankle) / np.linalg.norm(knee - ankle)
    return float(np.linalg.norm((p - ankle) - ((p - ankle) @ axis) * axis))


@pytest.mark.parametrize("lost", [0.35, 0.5, 0.6])
def test_dark_trousers_with_holes_in_their_depth_keep_the_axis(lost: float) -> None:
    """Black fabric returns little infrared: a share of the leg's pixels has no reading.

    The leg's run on each row crosses those holes, so its width, and the axis one radius
    behind the surface, stay where they are (a run that stopped at its first hole put the axis
    3-5 cm too near the camera on simulated black trousers)."""
    ankle, knee = _leg(20.0)
    depth = _ray_cast([(ankle, knee, RADIUS_M)])
    whole = observe_shanks(depth, *_keypoints_2d(ankle, knee), RIG)
    on_leg = _ray_cast([]).astype(np.int64) - depth.astype(np.int64) > 30  # nearer than floor
    rng = np.random.default_rng(5)
    holed = np.where(on_leg & (rng.random(depth.shape) < lost), 0, depth).astype(np.uint16)
    obs = observe_shanks(holed, *_keypoints_2d(ankle, knee), RIG)
    assert obs.measured[0, 1]
    assert _angle_deg(obs.direction_walker[0, 1], knee - ankle) < 1.5
    assert _off_axis_m(obs, ankle, knee) < 0.012
    assert _off_axis_m(obs, ankle, knee) == pytest.approx(_off_axis_m(whole, ankle, knee),
                                                          abs=0.005)


def test_a_thigh_in_front_and_2d_points_off_the_leg_do_not_tilt_the_shank() -> None:
    ankle, knee = _leg(30.0)
    thigh_end = knee + 0.3 * np.array([0.6, 0.0, 0.8])  # toward the camera and up
    depth = _ray_cast([(ankle, knee, RADIUS_M), (knee, thigh_end, 0.08)])
    uv, cam = _keypoints_2d(ankle, knee, sideways_px=12.0)
    obs = observe_shanks(depth, uv, cam, RIG)
    assert obs.measured[0, 1]
    assert _angle_deg(obs.direction_walker[0, 1], knee - ankle) < 1.5


def test_no_shank_is_made_up_where_the_depth_has_none() -> None:
    ankle, knee = _leg(10.0)
    depth = np.zeros((1, *CAMERA_SIZE), dtype=np.uint16)
    uv, cam = _keypoints_2d(ankle, knee)
    obs = observe_shanks(depth, uv, cam, RIG)
    assert not obs.measured.any()
    assert np.isnan(obs.direction_walker).all() and (obs.support == 0).all()


def test_a_knee_above_the_image_is_measured_from_the_shank_below_it() -> None:
    ankle, knee = _leg(-25.0, x_m=-1.6)  # far and leaning away: the knee is above the image
    depth = _ray_cast([(ankle, knee, RADIUS_M)])
    uv, cam = _keypoints_2d(ankle, knee)
    knee_i = POSE_KEYPOINTS.index("r_knee")
    assert uv[0, knee_i, 1] < -10
    uv[0, knee_i] = [uv[0, knee_i, 0], 0.0]  # the 2D-Stage puts it at the top edge
    obs = observe_shanks(depth, uv, cam, RIG)
    assert obs.measured[0, 1]
    assert _angle_deg(obs.direction_walker[0, 1], knee - ankle) < 2.0
    cam[0, knee_i] = 0  # or in the posture camera's image: straight up from the ankle
    obs = observe_shanks(depth, uv, cam, RIG)
    assert obs.measured[0, 1]
    assert _angle_deg(obs.direction_walker[0, 1], knee - ankle) < 2.0


def _track(n: int, ankle: np.ndarray, knee: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    kp = np.full((n, N_KEYPOINTS, 3), np.nan)
    kp[:, KEYPOINT_INDEX["r_ankle"]] = ankle
    kp[:, KEYPOINT_INDEX["r_knee"]] = knee
    conf = np.full((n, N_KEYPOINTS), 0.5)
    return kp, conf


def test_knees_are_placed_a_shank_length_up_the_measured_axis() -> None:
    n = 40
    ankle, _ = _leg(0.0)
    lifted_knee = ankle + np.array([0.0, 0.0, 0.40])  # the 3D-Stage: upright, 0.40 m
    kp, conf = _track(n, ankle + np.array([0.0, 0.02, 0.0]), lifted_knee)  # ankle 2 cm aside
    tilt = np.radians(30.0)
    direction = np.array([-np.sin(tilt), 0.0, np.cos(tilt)])
    shanks = ShankObservation(
        direction_walker=np.tile([[np.nan] * 3, direction], (n, 1, 1)),
        support=np.tile([0.0, 0.8], (n, 1)),
        rms_m=np.tile([np.nan, 0.002], (n, 1)),
        axis_point_walker=np.tile([[np.nan] * 3, ankle + 0.2 * direction], (n, 1, 1)),
    )
    shanks.direction_walker[-5:, 1] = np.nan  # the last frames: shank not seen
    placed = place_knees(kp, conf, shanks, index=KEYPOINT_INDEX)
    k, a = KEYPOINT_INDEX["r_knee"], KEYPOINT_INDEX["r_ankle"]
    assert placed.shank_m["right"] == pytest.approx(np.hypot(0.40, 0.02))
    assert np.isnan(placed.shank_m["left"])  # no left leg at all
    np.testing.assert_allclose(placed.keypoints_m[0, a], ankle, atol=1e-9)  # onto the axis
    np.testing.assert_allclose(
        placed.keypoints_m[0, k], ankle + placed.shank_m["right"] * direction, atol=1e-9
    )
    assert placed.conf[0, k] == pytest.approx(conf[0, a])  # the ankle's
    np.testing.assert_allclose(placed.keypoints_m[-1, k], lifted_knee)  # the 3D-Stage's kept
    sources = [KNEE_SOURCES[c] for c in placed.source[:, 1]]
    assert sources[:n - 5] == ["shank_depth"] * (n - 5)
    assert sources[n - 5:] == ["lifted"] * 5
    assert (placed.source[:, 0] == KNEE_SOURCES.index("none")).all()


def test_a_shank_longer_than_half_the_leg_is_half_the_leg() -> None:
    # The 3D-Stage's knees off their place (beyond both images): 0.80 m from the ankle on a leg
    # of 0.96 m. The shank is placed at half the leg instead; a plausible median is kept.
    n = 60
    ankle, _ = _leg(0.0)
    up = np.array([0.0, 0.0, 1.0])
    for knee_m, hip_m, expected in ((0.80, 0.96, 0.48), (0.44, 0.90, 0.44), (0.58, 0.96, 0.58)):
        kp, conf = _track(n, ankle, ankle + knee_m * up)
        kp[:, KEYPOINT_INDEX["r_hip"]] = ankle + hip_m * up
        kp[: n // 2, KEYPOINT_INDEX["r_hip"], 2] -= 0.05  # a flexed knee: a shorter hip–ankle
        shanks = ShankObservation(
            direction_walker=np.tile([[np.nan] * 3, up], (n, 1, 1)),
            support=np.tile([0.0, 0.8], (n, 1)), rms_m=np.tile([np.nan, 0.002], (n, 1)),
            axis_point_walker=np.tile([[np.nan] * 3, ankle], (n, 1, 1)),
        )
        placed = place_knees(kp, conf, shanks, index=KEYPOINT_INDEX)
        assert placed.shank_m["right"] == pytest.approx(expected, abs=1e-6)
        np.testing.assert_allclose(placed.keypoints_m[:, KEYPOINT_INDEX["r_knee"]],
                                   np.tile(ankle + expected * up, (n, 1)), atol=1e-9)


THIGH_M = 0.42
THIGH_RADIUS_M = 0.075


def _thigh(flexion_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Hip and knee (walker frame), the thigh swung forward (toward the cameras) by the angle."""
    hip = np.array([-1.25, -0.1, 0.92])
    t = np.radians(flexion_deg)
    return hip, hip + THIGH_M * np.array([np.sin(t), 0.0, -np.cos(t)])


@pytest.mark.parametrize("flexion_deg", [-15.0, 0.0, 20.0, 30.0])
def test_a_thigh_direction_comes_back_from_the_posture_depth(flexion_deg: float) -> None:
    hip, knee = _thigh(flexion_deg)
    depth = _ray_cast([(hip, knee, THIGH_RADIUS_M)], camera="posture")
    uv = np.full((1, len(POSE_KEYPOINTS), 2), np.nan)
    cam = np.full((1, len(POSE_KEYPOINTS)), 1, dtype=np.int8)
    i = POSE_KEYPOINTS.index("r_hip")
    uv[0, i], cam[0, i] = RIG.posture.project_walker(hip), 0
    assert 480 - uv[0, i, 1] > 90  # enough thigh in the image
    obs = observe_thighs(depth, uv, cam, RIG)
    right = 1
    assert obs.measured[0, right] and not obs.measured[0, 0]
    assert _angle_deg(obs.direction_walker[0, right], knee - hip) < 1.5
    assert obs.rms_m[0, right] < 0.002


def test_no_thigh_from_too_little_of_it() -> None:
    # the hip near the posture image's bottom edge: what is there is the groin, not a thigh
    hip, knee = _thigh(0.0)
    depth = _ray_cast([(hip, knee, THIGH_RADIUS_M)], camera="posture")
    uv = np.full((1, len(POSE_KEYPOINTS), 2), np.nan)
    cam = np.full((1, len(POSE_KEYPOINTS)), 1, dtype=np.int8)
    i = POSE_KEYPOINTS.index("r_hip")
    uv[0, i], cam[0, i] = np.array([320.0, 420.0]), 0
    assert not observe_thighs(depth, uv, cam, RIG).measured.any()


def test_the_knee_where_thigh_and_shank_meet() -> None:
    hip, knee = _thigh(25.0)
    ankle = knee + 0.42 * np.array([-np.sin(np.radians(15.0)), 0.0, -np.cos(np.radians(15.0))])
    thigh = (knee - hip) / np.linalg.norm(knee - hip)
    shank = (knee - ankle) / np.linalg.norm(knee - ankle)
    # with the true lengths, the knee itself; with lengths 8 and 7 cm off, the knee slides along
    # the two lines (a flexion of 40°: 2 cm) but the angle between them stays
    met = _meet(hip[None], thigh[None], ankle[None], shank[None], 0.42, 0.42)
    assert np.allclose(met[0], knee, atol=1e-9)
    met = _meet(hip[None], thigh[None], ankle[None], shank[None], 0.50, 0.35)
    assert np.linalg.norm(met[0] - knee) < 0.025
    assert _angle_deg(met[0] - hip, ankle - met[0]) == pytest.approx(
        _angle_deg(knee - hip, ankle - knee), abs=0.2)
    # a straight leg: the two lines run together, the lengths hold the knee
    straight_knee = hip + np.array([0.0, 0.0, -0.42])
    low = straight_knee + np.array([0.0, 0.0, -0.42])
    down = np.array([[0.0, 0.0, -1.0]])
    met = _meet(hip[None], down, low[None], -down, 0.42, 0.42)
    assert np.allclose(met[0], straight_knee, atol=1e-6)


def test_place_knees_with_the_thighs_gives_the_true_flexion() -> None:
    n = 40
    hip, knee = _thigh(30.0)
    ankle = knee + 0.40 * np.array([-np.sin(np.radians(20.0)), 0.0, -np.cos(np.radians(20.0))])
    kp = np.full((n, N_KEYPOINTS, 3), np.nan)
    names = {"r_hip": hip, "r_knee": knee + np.array([0.0, 0.0, 0.03]), "r_ankle": ankle}
    for name, point in names.items():  # the 3D-Stage's knee 3 cm too high
        kp[:, KEYPOINT_INDEX[name]] = point
    shank_up = (knee - ankle) / np.linalg.norm(knee - ankle)
    shanks = ShankObservation(
        direction_walker=np.stack([np.full((n, 3), np.nan), np.tile(shank_up, (n, 1))], 1),
        support=np.zeros((n, 2)), rms_m=np.zeros((n, 2)),
        axis_point_walker=np.stack([np.full((n, 3), np.nan), np.tile(ankle, (n, 1))], 1),
    )
    thighs = ThighObservation(
        direction_walker=np.stack([np.full((n, 3), np.nan),
                                   np.tile((knee - hip) / np.linalg.norm(knee - hip), (n, 1))], 1),
        support=np.ones((n, 2)), rms_m=np.zeros((n, 2)),
    )
    conf = np.ones((n, N_KEYPOINTS))
    placed = place_knees(kp, conf, shanks, index=KEYPOINT_INDEX, thighs=thighs)
    assert (placed.source[:, 1] == KNEE_SOURCES.index("leg_depth")).all()
    got = placed.keypoints_m[0, KEYPOINT_INDEX["r_knee"]]
    flexion = _angle_deg(got - hip, ankle - got)
    assert flexion == pytest.approx(_angle_deg(knee - hip, ankle - knee), abs=0.3)
    assert np.linalg.norm(got - knee) < 0.01
    without = place_knees(kp, conf, shanks, index=KEYPOINT_INDEX)
    assert (without.source[:, 1] == KNEE_SOURCES.index("shank_depth")).all()
