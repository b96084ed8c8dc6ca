import numpy as np
import pandas as pd
import pytest

from gaitlab import skeleton as sk
from gaitlab.errors import InputError


def test_order_matches_design_table():
    assert sk.KEYPOINTS[0] == "pelvis"
    assert sk.KEYPOINTS[5] == "r_wrist"
    assert sk.KEYPOINTS[6] == "l_shoulder"
    assert sk.KEYPOINTS[9] == "r_hip"
    assert sk.KEYPOINTS[12] == "r_toe"
    assert sk.KEYPOINTS[16] == "l_toe"
    assert sk.N_KEYPOINTS == 19 and sk.N_CONNECTIONS == 18
    assert sk.N_POSE_KEYPOINTS == 17 and sk.N_POSE_CONNECTIONS == 16
    assert sk.KEYPOINTS[11] == "r_ankle" and sk.KEYPOINTS[17] == "r_heel"


def test_connections_form_a_tree_rooted_at_pelvis():
    parents = {b: a for a, b in sk.CONNECTIONS}
    assert set(parents) == set(sk.KEYPOINTS) - {"pelvis"}
    for name in sk.KEYPOINTS:
        seen = set()
        while name != "pelvis":
            assert name not in seen
            seen.add(name)
            name = parents[name]


def test_mirror_is_an_involution_that_swaps_sides():
    m = sk.MIRROR_INDEX
    assert np.array_equal(m[m], np.arange(sk.N_KEYPOINTS))
    assert sk.KEYPOINTS[m[sk.KEYPOINT_INDEX["l_heel"]]] == "r_heel"
    assert m[sk.KEYPOINT_INDEX["neck"]] == sk.KEYPOINT_INDEX["neck"]
    assert len(sk.LEFT_RIGHT_PAIRS) == 8


def test_table_round_trip_keeps_nan_and_conf():
    rng = np.random.default_rng(0)
    kp = rng.normal(size=(5, 19, 3))
    kp[2, 4] = np.nan
    t = np.arange(5) / 30
    table = sk.keypoints_to_table(t, kp)
    assert list(table.columns) == sk.trajectory_columns()
    t2, kp2, conf = sk.table_to_keypoints(table)
    np.testing.assert_array_equal(t2, t)
    np.testing.assert_array_equal(kp2, kp)
    assert conf[2, 4] == 0 and conf[0, 0] == 1


def test_table_missing_columns_is_a_one_line_error():
    with pytest.raises(InputError, match="lacks trajectory columns pelvis_x"):
        sk.table_to_keypoints(pd.DataFrame({"time_s": [0.0]}), source="x.csv")


def test_events_table_rejects_unknown_kind():
    with pytest.raises(InputError, match="event kind"):
        sk.events_table([(0.1, "left", "foot_strike")])
    ev = sk.events_table([(0.5, "left", "toe_off"), (0.1, "right", "heel_strike")])
    assert list(ev["time_s"]) == [0.1, 0.5]


def test_one_meaning_per_name_and_the_pose_subset():
    assert sk.POSE_KEYPOINTS == sk.KEYPOINTS[:17]
    assert "l_ankle" in sk.POSE_KEYPOINTS and "l_heel" not in sk.POSE_KEYPOINTS
    assert ("l_ankle", "l_heel") in sk.CONNECTIONS and sk.POSE_CONNECTIONS == sk.CONNECTIONS[:16]
    assert all(a in sk.POSE_KEYPOINTS and b in sk.POSE_KEYPOINTS for a, b in sk.POSE_CONNECTIONS)
    # a legacy name list is the same 17 points, the ankle called heel
    assert sk.LEGACY_POSE_KEYPOINTS[11] == "r_heel" and sk.LEGACY_POSE_KEYPOINTS[15] == "l_heel"
    assert all("heel" not in k for k in sk.CAMERA_KEYPOINTS["gait_camera"])
    assert set(sk.POSE_KEYPOINT_GROUPS) == set(sk.KEYPOINT_GROUPS) - {"heels"}


def test_pose_keypoints_pad_to_the_skeleton_and_back():
    kp = np.arange(2 * 17 * 3, dtype=float).reshape(2, 17, 3)
    padded = sk.pad_pose_keypoints(kp)
    assert padded.shape == (2, 19, 3)
    np.testing.assert_array_equal(padded[:, :17], kp)
    assert np.isnan(padded[:, 17:]).all()
    conf = sk.pad_pose_keypoints(np.ones((2, 17, 1)), fill=0.0)
    assert conf.shape == (2, 19, 1) and (conf[:, 17:] == 0).all()
    with pytest.raises(InputError, match="17 keypoints on their second-last axis"):
        sk.pad_pose_keypoints(np.zeros((2, 19, 3)))
    only = sk.pose_keypoints_only(padded + 1.0)
    assert np.isnan(only[:, 17:]).all() and np.isfinite(only[:, :17]).all()


def test_legacy_tables_read_their_heel_as_the_ankle():
    rng = np.random.default_rng(1)
    kp = sk.pad_pose_keypoints(rng.normal(size=(4, 17, 3)))
    table = sk.keypoints_to_table(np.arange(4.0), kp)
    legacy = table[[c for c in table.columns if "_heel" not in c]].rename(
        columns=lambda c: c.replace("_ankle", "_heel")
    )
    assert "l_heel_x" in legacy and "l_ankle_x" not in legacy
    _, back, conf = sk.table_to_keypoints(legacy)
    np.testing.assert_allclose(back[:, :17], kp[:, :17])
    assert np.isnan(back[:, 17:]).all() and (conf[:, 17:] == 0).all()
    # a table with ankles is today's: its heel columns are the calcaneus
    assert sk.upgrade_legacy_columns(table) is table
    pixels = pd.DataFrame(columns=["time_s", "gait_camera_r_heel_u", "gait_camera_r_heel_v"])
    assert list(sk.upgrade_legacy_columns(pixels)) == [
        "time_s", "gait_camera_r_ankle_u", "gait_camera_r_ankle_v"]
