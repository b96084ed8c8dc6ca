"""The temporal 3D-Stage: windows of frame sets, the network, its ONNX contract, lifting."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from gaitlab.errors import InputError, ModelError
from gaitlab.pose import PoseEstimator
from gaitlab.pose.temporal import session_window_indices, window_indices

N_FEAT = 17 * 7


def test_a_window_takes_the_frame_set_nearest_each_slot() -> None:
    t = np.arange(12) / 30.0  # a 30 fps recording, a model trained at 10 Hz
    w = window_indices(t, 3, 0.1)
    assert w[6].tolist() == [3, 6, 9]
    assert (w[:, 1] == np.arange(12)).all()


def test_a_window_repeats_the_edge_at_the_ends_and_never_reaches_past_them() -> None:
    t = np.arange(5) * 0.1
    w = window_indices(t, 5, 0.1)
    assert w[0].tolist() == [0, 0, 0, 1, 2]
    assert w[4].tolist() == [2, 3, 4, 4, 4]
    assert window_indices(t[:1], 9, 0.1).tolist() == [[0] * 9]
    assert window_indices(np.zeros(0), 3, 0.1).shape == (0, 3)


def test_a_window_across_a_gap_takes_the_nearest_frame_set_on_each_side() -> None:
    t = np.array([0.0, 0.1, 0.2, 1.5, 1.6])  # 1.3 s lost in the middle
    assert window_indices(t, 3, 0.1)[2].tolist() == [1, 2, 2]
    assert window_indices(t, 3, 0.1)[3].tolist() == [3, 3, 4]


def test_windows_of_many_recordings_stay_each_in_its_own() -> None:
    sessions = np.array([0, 0, 0, 1, 1, 1])
    t = np.array([0.0, 0.1, 0.2, 0.0, 0.1, 0.2])
    w = session_window_indices(sessions, t, 3, 0.1)
    assert w.tolist() == [[0, 0, 1], [0, 1, 2], [1, 2, 2], [3, 3, 4], [3, 4, 5], [4, 5, 5]]


@pytest.mark.parametrize(
    ("time_s", "frames", "interval", "match"),
    [
        (np.arange(3) * 0.1, 4, 0.1, "odd"),
        (np.arange(3) * 0.1, 3, 0.0, "interval_s"),
        (np.array([0.0, 0.2, 0.1]), 3, 0.1, "must not decrease"),
        (np.zeros((2, 2)), 3, 0.1, "one stamp per frame set"),
    ],
)
def test_bad_windows_are_one_line_errors(time_s, frames, interval, match) -> None:
    with pytest.raises(InputError, match=match):
        window_indices(time_s, frames, interval)


@pytest.fixture(scope="module")
def temporal_models(tiny_models: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny 2D-Stage beside an untrained temporal 3D-Stage of 9 frame sets, 0.1 s apart."""
    import torch

    from gaitlab.train.export import export_lifter
    from gaitlab.train.models import Lifter3DConfig, build_lifter

    torch.manual_seed(0)
    folder = tmp_path_factory.mktemp("temporal_models")
    shutil.copy(tiny_models / "pose2d.onnx", folder / "pose2d.onnx")
    lifter = build_lifter(Lifter3DConfig(hidden=32, blocks=1, window_frames=9)).eval()
    export_lifter(lifter, folder / "lift3d.onnx", training_data="untrained test model")
    return folder


def _features(n: int) -> np.ndarray:
    f = np.random.default_rng(1).normal(size=(n, 17, 7)).astype(np.float32)
    f[..., 3] = 0.0  # depth measured everywhere
    return f.reshape(n, N_FEAT)


def test_the_temporal_stage_exports_with_its_window_and_matches_torch(temporal_models) -> None:
    import torch

    from gaitlab.train.export import parity_3d
    from gaitlab.train.models import Lifter3DConfig, build_lifter

    est = PoseEstimator(temporal_models)
    assert (est.window_frames, est.interval_s) == (9, 0.1)
    assert est.contract.lift3d.extra["temporal_window_frames"] == "9"
    torch.manual_seed(0)
    lifter = build_lifter(Lifter3DConfig(hidden=32, blocks=1, window_frames=9)).eval()
    windows = _features(36).reshape(4, 9, N_FEAT)
    assert parity_3d(lifter, temporal_models / "lift3d.onnx", windows) < 1e-5


def test_a_temporal_stage_lifts_each_frame_set_from_its_neighbours(temporal_models) -> None:
    est = PoseEstimator(temporal_models)
    t = np.arange(30) / 30.0
    f = _features(30)
    base = est.lift(f, time_s=t)
    moved = f.copy()
    moved[18] += 0.5  # frame set 18 is in the window of 15 (0.1 s later), not of 5
    out = est.lift(moved, time_s=t)
    assert not np.allclose(out[15], base[15])
    assert np.allclose(out[5], base[5])
    # without stamps every frame set is lifted alone: its window filled with itself
    alone = est.lift(f[:1])
    assert np.allclose(alone, est.lift(np.repeat(f[:1], 3, axis=0), time_s=np.zeros(3))[:1])
    with pytest.raises(InputError, match="one stamp per frame set"):
        est.lift(f, time_s=t[:5])


def test_a_per_frame_stage_gives_the_same_numbers_with_or_without_stamps(tiny_models) -> None:
    est = PoseEstimator(tiny_models)
    assert est.window_frames == 1
    f = _features(6)
    assert np.array_equal(est.lift(f), est.lift(f, time_s=np.arange(6) * 0.1))


def test_a_window_in_the_contract_of_a_frame_by_frame_model_is_refused(
    tiny_models: Path, tmp_path: Path
) -> None:
    import onnx

    proto = onnx.load(str(tiny_models / "lift3d.onnx"))
    entry = proto.metadata_props.add()
    entry.key, entry.value = "temporal_window_frames", "9"
    shutil.copy(tiny_models / "pose2d.onnx", tmp_path / "pose2d.onnx")
    onnx.save(proto, str(tmp_path / "lift3d.onnx"))
    with pytest.raises(ModelError, match=r"lift3d\.onnx: temporal_window_frames 9"):
        PoseEstimator(tmp_path)


def test_a_temporal_stage_trains_on_windows_that_stay_in_their_recording(tmp_path) -> None:
    import torch

    from gaitlab.train.loop import RunConfig, StageConfig, train_lifter
    from gaitlab.train.models import Lifter3DConfig

    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    n = 40
    truth = rng.normal(size=(n, 17, 3)).astype(np.float32)
    feats = _features(n).reshape(n, 17, 7)
    feats[..., 4:] = truth
    cfg = RunConfig(
        lift3d=Lifter3DConfig(hidden=16, blocks=1, window_frames=3),
        stage3d=StageConfig(steps=3, batch_size=8, checkpoint_every_s=60),
    )
    with pytest.raises(Exception, match="window of 3 samples"):
        train_lifter(feats.reshape(n, -1), truth, tmp_path / "a", config=cfg)
    windows = session_window_indices(np.repeat([0, 1], n // 2), np.tile(np.arange(n // 2), 2)
                                     * 0.1, 3, 0.1)
    model = train_lifter(feats.reshape(n, -1), truth, tmp_path / "b", config=cfg, windows=windows)
    out = model(torch.from_numpy(feats.reshape(n, -1)[windows]))
    assert out.shape == (n, 17, 3) and torch.isfinite(out).all()


def test_the_pose_loop_lifts_across_batches_as_one_recording(
    temporal_models: Path, short_session: Path
) -> None:
    from gaitlab.bags.read import SessionReader
    from gaitlab.bags.sync import iter_frame_sets
    from gaitlab.pose.stream import estimate_track

    est = PoseEstimator(temporal_models)
    tracks = []
    for batch_size, workers in ((4, 2), (64, 1)):
        with SessionReader(short_session) as reader:
            stream = iter_frame_sets(reader, gray=True)
            tracks.append(estimate_track(stream, est, reader.rig, batch_size=batch_size,
                                         pose_workers=workers, knees="shank_depth"))
            rig = reader.rig
    small, whole = tracks
    # windows reach across batches of 4: the same numbers as one batch holding everything
    assert np.array_equal(small.time_ns, whole.time_ns)
    assert np.allclose(small.keypoints_walker_m, whole.keypoints_walker_m, equal_nan=True,
                       atol=1e-9)
    # and the same as lifting the recording's frame sets by hand
    with SessionReader(short_session) as reader:
        from gaitlab.pose.preprocess import preprocess_frame_set

        sets = list(iter_frame_sets(reader, gray=True))
    x = np.stack([preprocess_frame_set(fs.posture_color, fs.posture_depth, fs.gait_color,
                                       fs.gait_depth) for fs in sets])
    depth = (np.stack([fs.posture_depth for fs in sets]), np.stack([fs.gait_depth for fs in sets]))
    t = np.array([fs.time_ns for fs in sets])
    obs = est.observe(x, depth, rig)
    xyz = est.lift_observed(obs.features, obs.rejected, time_s=(t - t[0]) * 1e-9)
    assert np.allclose(rig.posture.to_walker(xyz), whole.keypoints_walker_m[:, :17], equal_nan=True,
                       atol=1e-6)


def _with_metadata(src: Path, dst: Path, **meta: str) -> Path:
    import onnx

    proto = onnx.load(str(src / "lift3d.onnx"))
    for key, value in meta.items():
        for entry in proto.metadata_props:
            if entry.key == key:
                entry.value = value
                break
        else:
            entry = proto.metadata_props.add()
            entry.key, entry.value = key, value
    dst.mkdir(parents=True, exist_ok=True)
    shutil.copy(src / "pose2d.onnx", dst / "pose2d.onnx")
    onnx.save(proto, str(dst / "lift3d.onnx"))
    return dst


@pytest.mark.parametrize(
    ("meta", "match"),
    [
        ({"max_missing_depth_fraction": "most"}, r"'max_missing_depth_fraction' is 'most'"),
        ({"max_missing_depth_fraction": "1.5"}, r"expected a number in \[0, 1\]"),
        ({"depth_window_px": "2.5"}, r"'depth_window_px' is '2.5', expected an integer"),
        ({"temporal_window_frames": "3"}, r"takes inputs of shape \['batch', 9, 119\]"),
        ({"temporal_interval_s": "inf"}, "expected an odd count, a positive interval"),
    ],
)
def test_a_3d_stage_whose_contract_does_not_fit_is_refused_in_one_line(
    temporal_models: Path, tmp_path: Path, meta: dict[str, str], match: str
) -> None:
    with pytest.raises(ModelError, match=match):
        PoseEstimator(_with_metadata(temporal_models, tmp_path / "m", **meta))


def test_frame_sets_without_a_stamp_are_refused() -> None:
    with pytest.raises(InputError, match="finite stamps"):
        window_indices(np.array([0.0, np.nan, 0.2]), 3, 0.1)


def test_a_frame_by_frame_stage_has_no_window_interval(tiny_models: Path) -> None:
    est = PoseEstimator(tiny_models)
    assert (est.window_frames, est.interval_s) == (1, None)


@pytest.mark.parametrize(
    ("option", "match"),
    [(["--window-3d", "4"], "window_frames must be 1, 3, 9, 27"),
     (["--window-3d", "3", "--interval-3d-s", "0"], "interval_s must be positive")],
)
def test_train_refuses_a_window_it_cannot_build_in_one_line(tmp_path, option, match) -> None:
    from typer.testing import CliRunner

    from gaitlab.cli._app import app

    r = CliRunner().invoke(app, ["train", str(tmp_path), "--run", str(tmp_path / "run"), *option])
    assert r.exit_code != 0 and match in r.output and "Traceback" not in r.output
    assert not (tmp_path / "run").exists()
