"""Constant segment lengths (gaitlab.filters.segments): known answers on synthetic legs."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.errors import InputError
from gaitlab.filters.segments import (
    SegmentLengths,
    estimate_segment_lengths,
    fit_segment_lengths,
)
from gaitlab.skeleton import KEYPOINT_INDEX, N_KEYPOINTS

THIGH_M, SHANK_M = 0.42, 0.45


def _legs(flexion_deg: np.ndarray) -> np.ndarray:
    """Both legs in the walker's sagittal (x, z) plane, hip at 0.9 m, the knee bending forward."""
    n = len(flexion_deg)
    kp = np.full((n, N_KEYPOINTS, 3), np.nan)
    thigh_dir = np.radians(20.0 * np.sin(np.linspace(0, 6 * np.pi, n)))  # from the vertical
    shank_dir = thigh_dir - np.radians(flexion_deg)
    for side, y in (("l", 0.1), ("r", -0.1)):
        hip = np.stack([np.zeros(n), np.full(n, y), np.full(n, 0.9)], 1)
        knee = hip + THIGH_M * np.stack([np.sin(thigh_dir), np.zeros(n), -np.cos(thigh_dir)], 1)
        heel = knee + SHANK_M * np.stack([np.sin(shank_dir), np.zeros(n), -np.cos(shank_dir)], 1)
        kp[:, KEYPOINT_INDEX[f"{side}_hip"]] = hip
        kp[:, KEYPOINT_INDEX[f"{side}_knee"]] = knee
        kp[:, KEYPOINT_INDEX[f"{side}_ankle"]] = heel
    return kp


def _flexion_deg(kp: np.ndarray, side: str) -> np.ndarray:
    hip, knee, heel = (kp[:, KEYPOINT_INDEX[f"{side}_{j}"]] for j in ("hip", "knee", "ankle"))
    a, b = knee - hip, heel - knee
    cos = (a * b).sum(1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def test_lengths_are_the_medians_of_both_legs() -> None:
    kp = _legs(np.linspace(0, 60, 200))
    rng = np.random.default_rng(0)
    kp += rng.normal(0, 0.005, kp.shape)
    lengths = estimate_segment_lengths(kp)
    assert lengths is not None and lengths.n_frames == 400
    assert lengths.thigh_m == pytest.approx(THIGH_M, abs=0.003)
    assert lengths.shank_m == pytest.approx(SHANK_M, abs=0.003)


def test_a_knee_pulled_toward_the_mean_pose_gets_its_flexion_back() -> None:
    true_flexion = 5 + 55 * (0.5 - 0.5 * np.cos(np.linspace(0, 8 * np.pi, 300)))
    truth = _legs(true_flexion)
    shrunk = truth.copy()
    for side in ("l", "r"):
        hip, knee, heel = (KEYPOINT_INDEX[f"{side}_{j}"] for j in ("hip", "knee", "ankle"))
        # the estimate's knee sits halfway to the hip-heel line: flexion reads about half
        mid = truth[:, hip] + THIGH_M / (THIGH_M + SHANK_M) * (truth[:, heel] - truth[:, hip])
        shrunk[:, knee] = 0.5 * (truth[:, knee] + mid)
    assert np.ptp(_flexion_deg(shrunk, "l")) < 0.6 * np.ptp(true_flexion)
    fitted = fit_segment_lengths(shrunk, SegmentLengths(THIGH_M, SHANK_M, 600))
    for side in ("l", "r"):
        np.testing.assert_allclose(_flexion_deg(fitted, side), true_flexion, atol=1e-6)
        knee = KEYPOINT_INDEX[f"{side}_knee"]
        np.testing.assert_allclose(fitted[:, knee], truth[:, knee], atol=1e-9)
    # only the knees move
    others = [i for i in range(N_KEYPOINTS) if i not in
              (KEYPOINT_INDEX["l_knee"], KEYPOINT_INDEX["r_knee"])]
    np.testing.assert_array_equal(fitted[:, others], shrunk[:, others])


def test_a_leg_stretched_beyond_its_bones_is_straight() -> None:
    kp = _legs(np.zeros(40))
    heel = KEYPOINT_INDEX["l_ankle"]
    kp[:, heel, 2] -= 0.03  # the heel 3 cm too low: hip-heel longer than thigh + shank
    fitted = fit_segment_lengths(kp, SegmentLengths(THIGH_M, SHANK_M, 80))
    assert _flexion_deg(fitted, "l") == pytest.approx(np.zeros(40), abs=1e-6)
    hip, knee = KEYPOINT_INDEX["l_hip"], KEYPOINT_INDEX["l_knee"]
    assert np.linalg.norm(fitted[:, knee] - fitted[:, hip], axis=1) == pytest.approx(THIGH_M)


def test_missing_keypoints_leave_the_leg_alone_and_too_few_frames_give_no_lengths() -> None:
    kp = _legs(np.full(50, 30.0))
    kp[10:20, KEYPOINT_INDEX["l_ankle"]] = np.nan
    fitted = fit_segment_lengths(kp, SegmentLengths(0.40, 0.47, 100))
    l_knee, r_knee = KEYPOINT_INDEX["l_knee"], KEYPOINT_INDEX["r_knee"]
    np.testing.assert_array_equal(fitted[10:20, l_knee], kp[10:20, l_knee])
    assert not np.allclose(fitted[:10, l_knee], kp[:10, l_knee])  # other lengths: moved
    assert not np.allclose(fitted[10:20, r_knee], kp[10:20, r_knee])
    assert estimate_segment_lengths(kp[:10]) is None
    with pytest.raises(InputError, match="keypoints_m must have shape"):
        estimate_segment_lengths(np.zeros((5, 3)))
