"""The 3D-Stage's output parameterisation and its missing-depth augmentation."""

from __future__ import annotations

import numpy as np
import torch

from gaitlab.pose.keypoints import LIFTER_FEATURES
from gaitlab.skeleton import N_POSE_KEYPOINTS
from gaitlab.train.loop import _hide_depth
from gaitlab.train.models import Lifter3D, Lifter3DConfig

N_FEAT = len(LIFTER_FEATURES)


def _features(n: int = 8) -> torch.Tensor:
    rng = np.random.default_rng(0)
    f = rng.normal(size=(n, N_POSE_KEYPOINTS, N_FEAT)).astype(np.float32)
    f[..., LIFTER_FEATURES.index("depth_missing")] = 0.0
    f[0, 3, LIFTER_FEATURES.index("depth_missing")] = 1.0  # one keypoint without depth
    return torch.from_numpy(f.reshape(n, -1))


def test_the_output_is_a_residual_on_the_back_projection_where_depth_was_measured() -> None:
    x = _features()
    model = Lifter3D(Lifter3DConfig(hidden=16, blocks=1)).eval()
    with torch.no_grad():
        model.out.weight.zero_()
        model.out.bias.zero_()  # a zero residual: the output is the anchor itself
        y = model(x).numpy()
    f = x.numpy().reshape(len(x), N_POSE_KEYPOINTS, N_FEAT)
    xyz = f[..., LIFTER_FEATURES.index("x_posture_m") : LIFTER_FEATURES.index("z_posture_m") + 1]
    expected = xyz.copy()
    expected[0, 3] = 0.0  # no depth: no anchor, the network alone places the keypoint
    np.testing.assert_allclose(y, expected, atol=1e-6)
    plain = Lifter3D(Lifter3DConfig(hidden=16, blocks=1, residual_to_projection=False)).eval()
    with torch.no_grad():
        plain.out.weight.zero_()
        plain.out.bias.zero_()
        assert not plain(x).abs().any()


def test_the_output_starts_at_the_mean_target() -> None:
    x = _features(64)
    targets = torch.randn(64, N_POSE_KEYPOINTS, 3)
    model = Lifter3D(Lifter3DConfig(hidden=16, blocks=1)).eval()
    model.start_output_at_mean(x, targets)
    with torch.no_grad():
        model.out.weight.zero_()
        residual_mean = (model(x) - targets).mean(dim=0)
    assert residual_mean.abs().max() < 1e-5


def test_hidden_depth_looks_like_a_hole_in_the_depth_image() -> None:
    x = _features()
    gen = torch.Generator().manual_seed(0)
    np.testing.assert_array_equal(_hide_depth(x, 0.0, gen).numpy(), x.numpy())
    hidden = _hide_depth(x, 1.0, gen).reshape(len(x), N_POSE_KEYPOINTS, N_FEAT)
    assert (hidden[..., LIFTER_FEATURES.index("depth_missing")] == 1).all()
    assert (hidden[..., LIFTER_FEATURES.index("depth_norm")] == 0).all()
    assert (hidden[..., 4:7] == 0).all()
    np.testing.assert_array_equal(hidden[..., :2].numpy(),
                                  x.reshape(len(x), N_POSE_KEYPOINTS, N_FEAT)[..., :2].numpy())
    some = _hide_depth(x, 0.3, torch.Generator().manual_seed(1))
    flags = some.reshape(len(x), N_POSE_KEYPOINTS, N_FEAT)
    flags = flags[..., LIFTER_FEATURES.index("depth_missing")]
    assert 0.1 < flags.float().mean() < 0.5


def test_keypoints_without_depth_get_no_3d_where_most_of_a_frame_set_lacks_it() -> None:
    from gaitlab.pose.onnx import _placed_without_enough_depth

    depth = np.ones((3, N_POSE_KEYPOINTS))
    depth[1, :2] = np.nan  # 2 of 17: the 3D-Stage places them from the others
    depth[2, :10] = np.nan  # 10 of 17: outside what it was trained on
    out = _placed_without_enough_depth(depth, 0.25)
    assert not out[:2].any()
    np.testing.assert_array_equal(out[2], np.isnan(depth[2]))
    assert not _placed_without_enough_depth(depth, 1.0).any()  # a contract without the limit


def test_the_lifter_set_is_built_once_per_2d_stage_and_data(tmp_path) -> None:
    from gaitlab.train.loop import _cached_lifter_set

    calls = []

    def build() -> tuple[np.ndarray, np.ndarray]:
        calls.append(1)
        return np.full((2, 119), float(len(calls)), np.float32), np.zeros((2, 17, 3), np.float32)

    first, _ = _cached_lifter_set(tmp_path, build, key="pose2d A")
    again, _ = _cached_lifter_set(tmp_path, build, key="pose2d A")
    assert len(calls) == 1 and np.array_equal(first, again)
    other, _ = _cached_lifter_set(tmp_path, build, key="pose2d B")  # another 2D-Stage
    assert len(calls) == 2 and other[0, 0] == 2.0
    (tmp_path / "lifter_set.npz").write_bytes(b"not an npz")
    _cached_lifter_set(tmp_path, build, key="pose2d B")
    assert len(calls) == 3 and not list(tmp_path.glob("*.partial*"))


def test_the_lifter_set_is_keyed_by_the_2d_weights_not_the_checkpoint_file(tmp_path) -> None:
    """A resumed run rewrites pose2d.pt (its wall and CPU time); its lifter set stays valid."""
    import torch

    from gaitlab.train.loop import _weights_digest

    weights = {"a.weight": torch.arange(6.0).reshape(2, 3), "b.bias": torch.ones(2)}
    torch.save({"model": weights, "elapsed_s": 10.0}, tmp_path / "one.pt")
    torch.save({"model": dict(weights), "elapsed_s": 99.0, "cpu_s": 5.0}, tmp_path / "two.pt")
    moved = {**weights, "b.bias": torch.tensor([1.0, 1.5])}
    torch.save({"model": moved, "elapsed_s": 10.0}, tmp_path / "three.pt")
    assert _weights_digest(tmp_path / "one.pt") == _weights_digest(tmp_path / "two.pt")
    assert _weights_digest(tmp_path / "one.pt") != _weights_digest(tmp_path / "three.pt")
