"""The shipped pose models: they load, carry their contract, and on a short simulated session of
an unseen subject give errors within the model card's figures (loose bounds, not a benchmark)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gaitlab.calibration import default_rig
from gaitlab.io.bagread import open_session
from gaitlab.io.sync import iter_frame_sets
from gaitlab.pose import metrics
from gaitlab.pose.onnx import DEFAULT_MODEL_DIR, load_default_models
from gaitlab.pose.preprocess import preprocess_frame_set
from gaitlab.simulate.scenario import Scenario
from gaitlab.simulate.session import simulate_session
from gaitlab.skeleton import KEYPOINTS, table_to_keypoints

CARD = DEFAULT_MODEL_DIR / "evaluation.json"


def card_figure(row: str, key: str) -> float:
    return float(json.loads(CARD.read_text())["rows"][row][key])


def test_shipped_models_carry_their_contract():
    est = load_default_models()
    for c in (est.contract.pose2d, est.contract.lift3d):
        assert c.keypoints == KEYPOINTS
        assert c.input_size_hw == (224, 128) and c.depth_range_m == 10.0
        assert c.channels == "gray,depth" and c.version and len(c.git_hash) >= 7
        assert "simulated" in c.training_data
        assert len(c.sha256) == 64
    assert est.contract.pose2d.output_frame == "model_image_px"
    assert est.contract.lift3d.output_frame == "posture_camera"
    assert CARD.is_file()


@pytest.fixture(scope="module")
def unseen_session(tmp_path_factory):
    bag = tmp_path_factory.mktemp("shipped") / "unseen.bag"
    # A subject whose seed and body are in no training or test split of the model card.
    truth = simulate_session(
        bag,
        Scenario(
            seed=4242, duration_s=1.5, fps=10.0, height_m=1.77, body_width=1.05, speed_m_s=0.45
        ),
        workers=1,
        progress=False,
    )
    return bag, truth


def test_shipped_models_on_an_unseen_simulated_subject(unseen_session):
    bag, truth = unseen_session
    est = load_default_models()
    t_truth, kp_truth, _ = table_to_keypoints(truth.trajectories_posture_camera)
    xs, dps, dgs, rows = [], [], [], []
    with open_session(bag) as reader:
        rig = reader.rig
        for fs in iter_frame_sets(reader):
            xs.append(
                preprocess_frame_set(
                    fs.posture_color, fs.posture_depth, fs.gait_color, fs.gait_depth
                )
            )
            dps.append(fs.posture_depth)
            dgs.append(fs.gait_depth)
            t = (fs.time_ns - truth.start_stamp_ns) / 1e9
            rows.append(int(np.argmin(np.abs(t_truth - t))))
    e = est.estimate(np.stack(xs), (np.stack(dps), np.stack(dgs)), rig)
    gt = kp_truth[rows]
    assert e.keypoints_2d_px.shape == (len(rows), 17, 2)
    assert set(np.unique(e.camera_index)) <= {0, 1}
    mpjpe_mm = 1000 * metrics.mpjpe(e.keypoints_posture_m, gt)
    a_mpjpe_mm = 1000 * metrics.a_mpjpe(e.keypoints_posture_m, gt)
    # Loose: 15 frames of one new subject against the card's held-out mean.
    assert mpjpe_mm <= 1.5 * card_figure("default model", "mpjpe_mm") + 20.0
    assert a_mpjpe_mm <= 1.5 * card_figure("default model", "a_mpjpe_mm") + 30.0
    # Upper-body keypoints come from the posture camera, feet from the gait camera.
    assert np.mean(e.camera_index[:, KEYPOINTS.index("neck")] == 0) > 0.8
    assert np.mean(e.camera_index[:, KEYPOINTS.index("l_toe")] == 1) > 0.8


def test_shipped_thresholds_keep_seen_keypoints_and_drop_an_empty_view():
    """The shipped contract's per-keypoint thresholds: a black input yields no 3D keypoint."""
    est = load_default_models()
    assert est.keypoint_thresholds is not None
    black = np.zeros((1, 2, 224, 128), dtype=np.float32)
    depth = np.zeros((1, 480, 640), dtype=np.uint16)
    e = est.estimate(black, (depth, depth), default_rig())
    extra = est.contract.pose2d.extra
    uninformative = set(extra.get("conf_threshold_uninformative", "").split(","))
    informative = [j for j, k in enumerate(KEYPOINTS) if k not in uninformative]
    assert np.isnan(e.keypoints_posture_m[0, informative]).all()
