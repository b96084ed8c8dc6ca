import numpy as np
import pandas as pd
import pytest

from gaitlab import skeleton
from gaitlab.errors import InputError
from gaitlab.evaluation.accuracy import align_to_truth, compare_gait, jitter_m_s2, track_errors


def _truth(n=60):
    t = np.arange(n) / 30.0
    rng = np.random.default_rng(3)
    kp = rng.normal(size=(1, 19, 3)) * 0.3 + np.array([-0.5, 0.0, 0.9])
    kp = np.repeat(kp, n, axis=0)
    kp[:, :, 0] += 0.2 * np.sin(2 * np.pi * t)[:, None]
    return skeleton.keypoints_to_table(t, kp)


def test_known_offsets_give_known_errors():
    truth = _truth()
    t, kp, _ = skeleton.table_to_keypoints(truth)
    est = kp.copy()
    est += np.array([0.01, 0.0, 0.0])  # whole body 10 mm off: no root-relative error
    heel = skeleton.KEYPOINT_INDEX["l_ankle"]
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
    kp = np.zeros((31, 19, 3))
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
    # the matched cycles' step-length symmetry: estimate 200·(41−40)/81, truth 200·(40−42)/82
    si = out["symmetry_index_step_length_m"]
    assert si["estimate"] == pytest.approx(200 * 0.01 / 0.81)
    assert si["truth"] == pytest.approx(200 * -0.02 / 0.82)
    assert si["abs_error"] == pytest.approx(si["estimate"] - si["truth"])


def test_symmetry_index_is_zero_when_symmetric_and_nan_with_one_side():
    from gaitlab.evaluation.accuracy import symmetry_index_pct

    both = pd.DataFrame({"side": ["left", "right", "left"], "stance_pct": [60.0, 60.0, 60.0]})
    assert symmetry_index_pct(both, "stance_pct") == pytest.approx(0.0)
    assert np.isnan(symmetry_index_pct(both[both.side == "left"], "stance_pct"))


def test_event_comparison_pairs_nearest_same_side_and_kind():
    from gaitlab.evaluation.accuracy import compare_events

    truth = pd.DataFrame({
        "time_s": [1.0, 2.0, 1.5, 1.2],
        "side": ["left", "left", "right", "left"],
        "kind": ["heel_strike", "heel_strike", "heel_strike", "toe_off"],
    })
    # on the estimate's clock (0.5 s earlier): left +10 ms, left −30 ms, right +20 ms, one stray
    est = pd.DataFrame({
        "time_s": [0.51, 1.47, 1.02, 3.0, 0.70],
        "side": ["left", "left", "right", "right", "left"],
        "kind": ["heel_strike", "heel_strike", "heel_strike", "heel_strike", "toe_off"],
    })
    out = compare_events(est, truth, shift_s=0.5)
    hs = out["heel_strike"]
    assert (hs["matched"], hs["true"]) == (3, 3)
    assert hs["median_abs_ms"] == pytest.approx(20.0)
    assert hs["mean_signed_ms"] == pytest.approx(0.0, abs=1e-9)
    assert out["toe_off"]["median_abs_ms"] == pytest.approx(0.0, abs=1e-9)
