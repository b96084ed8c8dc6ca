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
