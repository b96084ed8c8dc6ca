import numpy as np
import pandas as pd
import pytest

from gaitlab import skeleton
from gaitlab.analyze.accuracy import align_to_truth, compare_gait, jitter_m_s2, track_errors
from gaitlab.errors import InputError


def _truth(n=60):
    t = np.arange(n) / 30.0
    rng = np.random.default_rng(3)
    kp = rng.normal(size=(1, 17, 3)) * 0.3 + np.array([-0.5, 0.0, 0.9])
    kp = np.repeat(kp, n, axis=0)
    kp[:, :, 0] += 0.2 * np.sin(2 * np.pi * t)[:, None]
    return skeleton.keypoints_to_table(t, kp)


def test_known_offsets_give_known_errors():
    truth = _truth()
    t, kp, _ = skeleton.table_to_keypoints(truth)
    est = kp.copy()
    est += np.array([0.01, 0.0, 0.0])  # whole body 10 mm off: no root-relative error
    heel = skeleton.KEYPOINT_INDEX["l_heel"]
    est[:, heel] += np.array([0.03, 0.04, 0.0])  # one keypoint 50 mm further off
    errs = track_errors(skeleton.keypoints_to_table(t, est), truth)
    assert errs["mpjpe_mm"] == pytest.approx(50.0 / 16, abs=1e-6)
    assert errs["per_keypoint_mm"]["pelvis"] == pytest.approx(10.0)
    assert errs["pck75_pct"] == pytest.approx(100.0)
    assert errs["found_pct"] == pytest.approx(100.0)


def test_alignment_uses_the_shift_and_drops_unpaired_rows():
    truth = _truth()
    est = truth.iloc[5:].copy()
    est["time_s"] = est["time_s"] - 0.5  # estimate clock starts 0.5 s later
    a, b = align_to_truth(est, truth, shift_s=0.5)
    assert len(a) == len(truth) - 5
    np.testing.assert_allclose(a["time_s"], b["time_s"])
    with pytest.raises(InputError, match="lines up"):
        align_to_truth(est, truth, shift_s=10.0)


def test_jitter_of_a_parabola_is_its_acceleration():
    t = np.linspace(0, 1, 31)
    kp = np.zeros((31, 17, 3))
    kp[:, :, 2] = 0.5 * 2.0 * t[:, None] ** 2  # 2 m/s² everywhere
    assert jitter_m_s2(t, kp) == pytest.approx(2.0)


def test_gait_comparison_matches_cycles_by_side_and_start():
    truth = pd.DataFrame(
        {"side": ["left", "right"], "start_s": [1.0, 1.6], "cadence_steps_per_min": [80.0, 82.0],
         "step_length_m": [0.40, 0.42]}
    )
    est = pd.DataFrame(
        {"side": ["left", "right", "left"], "start_s": [0.52, 1.13, 5.0],
         "cadence_steps_per_min": [81.0, 82.0, 70.0], "step_length_m": [0.41, 0.40, 0.1]}
    )
    out = compare_gait(est, truth, shift_s=0.5)
    assert out["matched"] == 2
    assert out["cadence_steps_per_min"]["mean_abs_error"] == pytest.approx(0.5)
    assert out["step_length_m"]["mean_abs_error"] == pytest.approx(1.5)
