"""A 3D-Stage that takes the rig: its features, contract and runtime input."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from gaitlab.calibration import default_rig
from gaitlab.errors import InputError, ModelError
from gaitlab.pose import PoseEstimator
from gaitlab.pose.keypoints import RIG_FEATURES, rig_features

N_KP_FEAT = 17 * 7


def test_rig_features_are_each_cameras_rotation_columns_and_position() -> None:
    rig = default_rig()
    f = dict(zip(RIG_FEATURES, rig_features(rig), strict=True))
    assert len(RIG_FEATURES) == 18
    m = rig.gait.walker_from_camera
    assert f["gait_z_m"] == pytest.approx(m[2, 3])
    assert [f["gait_r00"], f["gait_r10"], f["gait_r20"]] == pytest.approx(m[:3, 0])
    assert [f["gait_r01"], f["gait_r11"], f["gait_r21"]] == pytest.approx(m[:3, 1])
    lower = default_rig(gait_height_m=0.85)
    assert rig_features(lower)[RIG_FEATURES.index("gait_z_m")] == pytest.approx(0.85)


@pytest.fixture(scope="module")
def rig_models(tiny_models: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny 2D-Stage beside an untrained 3D-Stage that takes the rig."""
    import torch

    from gaitlab.train.export import export_lifter
    from gaitlab.train.models import Lifter3DConfig, build_lifter

    torch.manual_seed(0)
    folder = tmp_path_factory.mktemp("rig_models")
    shutil.copy(tiny_models / "pose2d.onnx", folder / "pose2d.onnx")
    lifter = build_lifter(Lifter3DConfig(hidden=32, blocks=1, rig_features=True)).eval()
    export_lifter(lifter, folder / "lift3d.onnx", training_data="untrained test model")
    return folder


def test_a_stage_that_takes_the_rig_gets_it_after_the_keypoints(rig_models: Path) -> None:
    est = PoseEstimator(rig_models)
    assert est.takes_rig and est.n_lifter_inputs == N_KP_FEAT + 18
    f = np.random.default_rng(0).normal(size=(4, N_KP_FEAT)).astype(np.float32)
    rig, lower = default_rig(), default_rig(gait_height_m=0.8, gait_pitch_deg=45.0)
    x = est.lifter_input(f, rig)
    assert x.shape == (4, N_KP_FEAT + 18) and np.array_equal(x[:, :N_KP_FEAT], f)
    assert np.allclose(x[:, N_KP_FEAT:], rig_features(rig))
    # the same keypoints under another mounting lift elsewhere
    assert not np.allclose(est.lift(x), est.lift(est.lifter_input(f, lower)))
    with pytest.raises(InputError, match="keypoints and rig"):
        est.lift(f)


def test_a_stage_without_the_rig_takes_the_keypoints_alone(tiny_models: Path) -> None:
    est = PoseEstimator(tiny_models)
    f = np.zeros((2, N_KP_FEAT), np.float32)
    assert not est.takes_rig
    assert est.lifter_input(f, default_rig()).shape == (2, N_KP_FEAT)


def test_rig_features_named_otherwise_are_refused(rig_models: Path, tmp_path: Path) -> None:
    import onnx

    proto = onnx.load(str(rig_models / "lift3d.onnx"))
    for entry in proto.metadata_props:
        if entry.key == "rig_features":
            entry.value = "posture_pitch_deg"
    shutil.copy(rig_models / "pose2d.onnx", tmp_path / "pose2d.onnx")
    onnx.save(proto, str(tmp_path / "lift3d.onnx"))
    with pytest.raises(ModelError, match="'rig_features' is 'posture_pitch_deg'"):
        PoseEstimator(tmp_path)


def test_hiding_depth_in_training_leaves_the_rig_columns_alone() -> None:
    import torch

    from gaitlab.train.loop import _hide_depth

    f = torch.ones(64, N_KP_FEAT + 18)
    f[:, :N_KP_FEAT].reshape(64, 17, 7)[..., 3] = 0.0  # every depth measured
    out = _hide_depth(f, 0.5, torch.Generator().manual_seed(0))
    assert torch.equal(out[:, N_KP_FEAT:], f[:, N_KP_FEAT:])
    kp = out[:, :N_KP_FEAT].reshape(64, 17, 7)
    hidden = kp[..., 3] == 1.0
    assert 0.4 < float(hidden.float().mean()) < 0.6
    assert torch.all(kp[hidden][:, 4:] == 0.0) and torch.all(kp[~hidden][:, 4:] == 1.0)
