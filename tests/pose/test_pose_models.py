"""The shipped pose models: they load, carry their contract, and on a short simulated session of
an unseen subject give errors within the model card's figures (loose bounds, not a benchmark)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gaitlab.bags.read import open_session
from gaitlab.bags.sync import iter_frame_sets
from gaitlab.calibration import default_rig
from gaitlab.pose import metrics
from gaitlab.pose.onnx import DEFAULT_MODEL_DIR, load_default_models
from gaitlab.pose.preprocess import preprocess_frame_set
from gaitlab.simulate.scenario import Scenario
from gaitlab.simulate.session import simulate_session
from gaitlab.skeleton import POSE_KEYPOINTS, table_to_keypoints

CARD = DEFAULT_MODEL_DIR / "evaluation.json"


def card_figure(row: str, key: str) -> float:
    return float(json.loads(CARD.read_text())["rows"][row][key])


def test_shipped_models_carry_their_contract():
    est = load_default_models()
    for c in (est.contract.pose2d, est.contract.lift3d):
        assert c.keypoints == POSE_KEYPOINTS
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
    gt = kp_truth[rows][:, :17]  # the pose keypoints (the truth has the calcaneus too)
    assert e.keypoints_2d_px.shape == (len(rows), 17, 2)
    assert set(np.unique(e.camera_index)) <= {0, 1}
    mpjpe_mm = 1000 * metrics.mpjpe(e.keypoints_posture_m, gt)
    a_mpjpe_mm = 1000 * metrics.a_mpjpe(e.keypoints_posture_m, gt)
    # Loose: 15 frames of one new subject against the card's held-out mean.
    assert mpjpe_mm <= 1.5 * card_figure("default model", "mpjpe_mm") + 20.0
    assert a_mpjpe_mm <= 1.5 * card_figure("default model", "a_mpjpe_mm") + 30.0
    # Upper-body keypoints come from the posture camera, feet from the gait camera.
    assert np.mean(e.camera_index[:, POSE_KEYPOINTS.index("neck")] == 0) > 0.8
    assert np.mean(e.camera_index[:, POSE_KEYPOINTS.index("l_toe")] == 1) > 0.8


def test_shipped_thresholds_keep_seen_keypoints_and_drop_an_empty_view():
    """The shipped contract's per-keypoint thresholds: a black input yields no 3D keypoint."""
    est = load_default_models()
    assert est.thresholds.source == "contract per keypoint"
    black = np.zeros((1, 2, 224, 128), dtype=np.float32)
    depth = np.zeros((1, 480, 640), dtype=np.uint16)
    e = est.estimate(black, (depth, depth), default_rig())
    extra = est.contract.pose2d.extra
    uninformative = set(extra.get("conf_threshold_uninformative", "").split(","))
    informative = [j for j, k in enumerate(POSE_KEYPOINTS) if k not in uninformative]
    assert np.isnan(e.keypoints_posture_m[0, informative]).all()


@pytest.mark.parametrize("camera", [0, 1], ids=["posture camera", "gait camera"])
def test_a_camera_that_sees_nothing_or_no_depth_gives_no_3d_keypoints(unseen_session, camera):
    """For each camera: a black view (no image, no depth), then a view with its depth all zero.

    The keypoints that camera holds in the real frames must get no 3D position: a black view
    falls below the contract's thresholds (but for keypoints it lists as uninformative), and a
    view without depth leaves too many keypoints without it (``max_missing_depth_fraction``).
    """
    bag, _ = unseen_session
    est = load_default_models()
    xs, depths = [], ([], [])
    with open_session(bag) as reader:
        rig = reader.rig
        for fs in iter_frame_sets(reader):
            xs.append(preprocess_frame_set(fs.posture_color, fs.posture_depth, fs.gait_color,
                                           fs.gait_depth))
            depths[0].append(fs.posture_depth)
            depths[1].append(fs.gait_depth)
    x, depth = np.stack(xs), [np.stack(d) for d in depths]
    real = est.estimate(x, (depth[0], depth[1]), rig)
    held = np.mean(real.camera_index == camera, axis=0) > 0.8  # keypoints this camera holds
    extra = est.contract.pose2d.extra
    uninformative = set(extra.get("conf_threshold_uninformative", "").split(","))
    judged = held & np.array([k not in uninformative for k in POSE_KEYPOINTS])
    assert judged.sum() >= 4
    rows = slice(0, 112) if camera == 0 else slice(112, 224)
    black, no_depth = x.copy(), x.copy()
    black[:, :, rows] = 0.0
    no_depth[:, 1, rows] = 0.0
    zeros = np.zeros_like(depth[camera])
    blank_depth = [d.copy() for d in depth]
    blank_depth[camera] = zeros
    for inputs in (black, no_depth):
        e = est.estimate(inputs, (blank_depth[0], blank_depth[1]), rig)
        found = np.isfinite(e.keypoints_posture_m[:, judged]).all(axis=-1)
        names = np.array(POSE_KEYPOINTS)[judged]
        assert found.mean() <= 0.05, f"{found.mean():.0%} of {names} found"
