"""The empty-view augmentation: one camera's half blanked, its keypoints without targets."""

from __future__ import annotations

import numpy as np

from gaitlab.train.augment import AugmentConfig, augment_sample

ONLY_EMPTY_VIEW = AugmentConfig(affine_p=0, photometric_p=0, depth_dropout_p=0, occluder_p=0,
                                remove_image_p=0, empty_view_p=1.0)


def test_a_blanked_half_takes_its_keypoints_targets_with_it() -> None:
    x = np.ones((2, 224, 128), dtype=np.float32)
    v = np.r_[np.full(9, 50.0), np.full(8, 170.0)]  # 9 posture keypoints above, 8 gait below
    uv = np.stack([np.full(17, 60.0), v], axis=1)
    halves = set()
    for seed in range(12):
        out, uv_out, vis = augment_sample(x, uv, np.ones(17, bool), np.random.default_rng(seed),
                                          config=ONLY_EMPTY_VIEW)
        np.testing.assert_array_equal(uv_out, uv)
        posture_blank = not out[:, :112].any()
        gait_blank = not out[:, 112:].any()
        assert posture_blank != gait_blank
        assert (out[:, 112:] == 1).all() if posture_blank else (out[:, :112] == 1).all()
        assert np.array_equal(vis, v > 112) if posture_blank else np.array_equal(vis, v < 112)
        halves.add(posture_blank)
    assert halves == {True, False}


def test_off_by_default() -> None:
    assert AugmentConfig().empty_view_p == 0.0
