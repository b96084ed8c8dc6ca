"""Bad input to the dataset and model tools → one-line errors naming what was expected."""

from __future__ import annotations

import shutil

import numpy as np
import onnx
import pytest
from typer.testing import CliRunner

from gaitlab.calibration import default_rig
from gaitlab.cli import main
from gaitlab.errors import DatasetError, ModelError
from gaitlab.pose.onnx import PoseEstimator, read_contract
from gaitlab.train.dataset import (
    CACHE_FILES,
    PoseDataset,
    load_session_cache,
    write_session_cache,
)
from gaitlab.train.export import export_lifter, export_pose2d
from gaitlab.train.models import Lifter3D, Lifter3DConfig, Pose2D, Pose2DConfig

TINY_2D = Pose2DConfig(
    width=0.25, depth=0.5, aspp_channels=8, decoder_channels=8, refine_channels=8
)


def fake_arrays(n: int = 3) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    return {
        "inputs.npy": rng.random((n, 2, 224, 128)).astype(np.float16),
        "depth_posture_mm.npy": np.full((n, 480, 640), 1500, np.uint16),
        "depth_gait_mm.npy": np.full((n, 480, 640), 900, np.uint16),
        "keypoints_2d_px.npy": rng.uniform(0, 400, (n, 17, 2)).astype(np.float32),
        "camera_index.npy": np.zeros((n, 17), np.int8),
        "visible.npy": np.ones((n, 17), bool),
        "keypoints_posture_m.npy": rng.normal(size=(n, 17, 3)).astype(np.float32),
        "time_s.npy": np.arange(n) / 10.0,
    }


@pytest.fixture
def cache(tmp_path):
    return write_session_cache(
        tmp_path / "s0", arrays=fake_arrays(), info={"rig": default_rig().to_dict(), "kind": "test"}
    )


def one_line(err: BaseException) -> str:
    text = str(err)
    assert "\n" not in text
    return text


def test_good_cache_loads(cache):
    c = load_session_cache(cache)
    assert c.n_frames == 3 and c.rig.posture.intrinsics.width == 640
    assert len(PoseDataset([cache.parent])) == 3


def test_missing_file_is_named(cache):
    (cache / "visible.npy").unlink()
    with pytest.raises(DatasetError) as info:
        load_session_cache(cache)
    msg = one_line(info.value)
    assert "lacks visible.npy" in msg and "expected inputs.npy" in msg


def test_mismatched_frame_counts_are_named(cache):
    np.save(cache / "keypoints_posture_m.npy", np.zeros((2, 17, 3), np.float32))
    with pytest.raises(DatasetError) as info:
        load_session_cache(cache)
    msg = one_line(info.value)
    assert "mismatched frame counts" in msg and "keypoints_posture_m.npy has 2" in msg
    assert "time_s.npy has 3" in msg


def test_wrong_shape_is_named(cache):
    np.save(cache / "camera_index.npy", np.zeros((3, 16), np.int8))
    with pytest.raises(DatasetError, match=r"camera_index.npy has shape \(3, 16\)"):
        load_session_cache(cache)


def test_folder_without_caches(tmp_path):
    (tmp_path / "empty" / "junk").mkdir(parents=True)
    with pytest.raises(DatasetError, match="holds no session caches"):
        PoseDataset([tmp_path / "empty"])


def test_writer_refuses_inconsistent_arrays(tmp_path):
    arrays = fake_arrays()
    arrays["visible.npy"] = arrays["visible.npy"][:2]
    with pytest.raises(DatasetError, match=r"visible\.npy has shape"):
        write_session_cache(tmp_path / "bad", arrays=arrays, info={"rig": {}})
    assert not (tmp_path / "bad").exists()
    assert set(CACHE_FILES) == set(fake_arrays())


@pytest.fixture(scope="module")
def tiny_models(tmp_path_factory):
    d = tmp_path_factory.mktemp("models")
    export_pose2d(Pose2D(TINY_2D).eval(), d / "pose2d.onnx", training_data="test")
    export_lifter(
        Lifter3D(Lifter3DConfig(hidden=16, blocks=1)).eval(),
        d / "lift3d.onnx",
        training_data="test",
    )
    return d


def _rewrite(src, dst, *, drop=None, set_=None):
    m = onnx.load(str(src))
    props = {p.key: p.value for p in m.metadata_props}
    if drop:
        props.pop(drop)
    props.update(set_ or {})
    del m.metadata_props[:]
    for k, v in props.items():
        e = m.metadata_props.add()
        e.key, e.value = k, v
    onnx.save(m, str(dst))


def test_models_load_with_contract(tiny_models):
    est = PoseEstimator(tiny_models)
    assert est.contract.pose2d.input_size_hw == (224, 128)
    assert est.contract.lift3d.output_frame == "posture_camera"
    x = np.zeros((2, 2, 224, 128), np.float32)
    depth = np.full((2, 480, 640), 1000, np.uint16)
    e = est.estimate(x, (depth, depth), default_rig())
    assert e.keypoints_2d_px.shape == (2, 17, 2) and e.keypoints_posture_m.shape == (2, 17, 3)


def test_missing_contract_key(tiny_models, tmp_path):
    _rewrite(tiny_models / "pose2d.onnx", tmp_path / "p.onnx", drop="keypoints")
    with pytest.raises(ModelError) as info:
        read_contract(tmp_path / "p.onnx", stage="pose2d")
    msg = one_line(info.value)
    assert "lacks metadata 'keypoints'" in msg and "expected gaitlab's pose-model contract" in msg


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [
        ("keypoints", "nose,pelvis", "gaitlab's 17 pose keypoints in order"),
        ("input_size_hw", "224x128", "'H,W' in pixels"),
        ("channels", "rgb,depth", "'gray,depth'"),
        ("stage", "lift3d", "'pose2d'"),
        ("gaitlab_contract", "9", "'1'"),
    ],
)
def test_wrong_contract_values(tiny_models, tmp_path, key, value, expected):
    _rewrite(tiny_models / "pose2d.onnx", tmp_path / "p.onnx", set_={key: value})
    with pytest.raises(ModelError) as info:
        read_contract(tmp_path / "p.onnx", stage="pose2d")
    msg = one_line(info.value)
    assert f"metadata {key!r}" in msg and expected in msg


def test_not_an_onnx_file_and_missing_model(tiny_models, tmp_path):
    (tmp_path / "pose2d.onnx").write_bytes(b"not a model")
    shutil.copy(tiny_models / "lift3d.onnx", tmp_path / "lift3d.onnx")
    with pytest.raises(ModelError, match="is not a loadable ONNX model"):
        PoseEstimator(tmp_path)
    with pytest.raises(ModelError, match="does not exist"):
        PoseEstimator(tmp_path / "nowhere")


def test_swapped_stage_files(tiny_models, tmp_path):
    shutil.copy(tiny_models / "lift3d.onnx", tmp_path / "pose2d.onnx")
    shutil.copy(tiny_models / "pose2d.onnx", tmp_path / "lift3d.onnx")
    with pytest.raises(ModelError, match="metadata 'stage' is 'lift3d', expected 'pose2d'"):
        PoseEstimator(tmp_path)


def test_cli_errors_are_one_line(tmp_path, capsys, cache):
    (cache / "inputs.npy").unlink()
    code = main(["evaluate", str(cache), "--models", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.startswith("error: ") and "\n" not in err
    code = main(["dataset", "build", str(tmp_path / "nope.bag"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "nope.bag does not exist" in err
    assert CliRunner  # typer's runner is used by the CLI tests elsewhere


def test_estimator_batching_threshold_and_input_checks(tiny_models):
    rng = np.random.default_rng(3)
    x = rng.random((5, 2, 224, 128)).astype(np.float32)
    depth = np.full((5, 480, 640), 1200, np.uint16)
    rig = default_rig()
    a = PoseEstimator(tiny_models, batch_size=2).estimate(x, (depth, depth), rig)
    b = PoseEstimator(tiny_models, batch_size=16).estimate(x, (depth, depth), rig)
    np.testing.assert_allclose(a.keypoints_2d_px, b.keypoints_2d_px, atol=1e-4)
    np.testing.assert_allclose(a.keypoints_posture_m, b.keypoints_posture_m, atol=1e-5)
    np.testing.assert_allclose(a.depth_m[np.isfinite(a.depth_m)], 1.2)
    none = PoseEstimator(tiny_models, conf_threshold=1.0).estimate(x, (depth, depth), rig)
    assert np.isnan(none.keypoints_posture_m).all()  # nothing is confident: all gaps
    from gaitlab.errors import InputError

    with pytest.raises(InputError, match=r"\(N, 2, 224, 128\)"):
        PoseEstimator(tiny_models).estimate(x[:, :1], (depth, depth), rig)
    with pytest.raises(InputError, match="depth frames must have shape"):
        PoseEstimator(tiny_models).estimate(x, (depth[:2], depth), rig)


def test_models_named_before_the_ankle_are_read_as_today(tiny_models, tmp_path):
    """A model exported with the ankle called ``*_heel`` (the shipped v5 models) loads; its
    contract speaks today's names; a model with another order is refused."""
    from gaitlab.pose.onnx import connection_names
    from gaitlab.skeleton import LEGACY_POSE_KEYPOINTS, POSE_KEYPOINTS

    fresh = read_contract(tiny_models / "pose2d.onnx", stage="pose2d")
    assert fresh.keypoints == POSE_KEYPOINTS
    legacy = {"keypoints": ",".join(LEGACY_POSE_KEYPOINTS),
              "connections": connection_names(legacy=True)}
    _rewrite(tiny_models / "pose2d.onnx", tmp_path / "old.onnx", set_=legacy)
    old = read_contract(tmp_path / "old.onnx", stage="pose2d")
    assert old.keypoints == POSE_KEYPOINTS
    assert "r_heel" in connection_names(legacy=True) and "r_heel" not in connection_names()
    mixed = {"keypoints": ",".join(LEGACY_POSE_KEYPOINTS), "connections": connection_names()}
    _rewrite(tiny_models / "pose2d.onnx", tmp_path / "mixed.onnx", set_=mixed)
    with pytest.raises(ModelError, match="connections"):
        read_contract(tmp_path / "mixed.onnx", stage="pose2d")
