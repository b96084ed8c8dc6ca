"""Known-answer tests of the pose runtime's numpy parts (no model, no torch)."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.calibration import default_rig
from gaitlab.errors import InputError
from gaitlab.pose import keypoints as kpm
from gaitlab.pose import metrics
from gaitlab.pose.heatmaps import connection_heatmaps, keypoint_heatmaps, target_heatmaps
from gaitlab.pose.preprocess import camera_to_model_px, model_to_camera_px, preprocess_frame_set
from gaitlab.pose.projection import projection_raw
from gaitlab.skeleton import N_POSE_KEYPOINTS


def _frames(seed: int = 0):
    rng = np.random.default_rng(seed)
    pc = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
    gc = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
    pd = rng.integers(0, 12000, (480, 640)).astype(np.uint16)
    gd = rng.integers(0, 12000, (480, 640)).astype(np.uint16)
    return pc, pd, gc, gd


def test_preprocess_shape_range_and_layout():
    pc, pd, gc, gd = _frames()
    pc[:] = 255
    gc[:] = 0
    pd[:] = 2000
    gd[:] = 15000  # beyond 10 m: clipped to 1
    x = preprocess_frame_set(pc, pd, gc, gd)
    assert x.shape == (2, 224, 128) and x.dtype == np.float32
    np.testing.assert_allclose(x[0, :112], 1.0, atol=1e-6)  # posture on top
    np.testing.assert_allclose(x[0, 112:], 0.0, atol=1e-6)
    np.testing.assert_allclose(x[1, :112], 0.2, atol=1e-6)  # 2 m / 10 m
    np.testing.assert_allclose(x[1, 112:], 1.0, atol=1e-6)


def test_preprocess_depth_nearest_never_invents_values():
    _, pd, _, gd = _frames(1)
    pd[:] = 0
    pd[:, ::2] = 3000  # alternating columns: area interpolation would give 1500
    x = preprocess_frame_set(None, pd, None, gd)
    values = np.unique(x[1, :112])
    assert np.all(np.isclose(values, 0.0) | np.isclose(values, 0.3))
    assert np.all(x[0] == 0.0)  # colour None → zero image channel


def test_preprocess_rejects_bad_shapes_with_names():
    pc, pd, gc, gd = _frames()
    with pytest.raises(InputError, match="gait_depth_mm"):
        preprocess_frame_set(pc, pd, gc, gd[:100])
    with pytest.raises(InputError, match="posture_color"):
        preprocess_frame_set(pc[:, :, :2], pd, gc, gd)


def test_model_camera_pixel_round_trip():
    rng = np.random.default_rng(2)
    uv = rng.uniform([0, 0], [639, 479], (50, 17, 2))
    cam = rng.integers(0, 2, (50, 17)).astype(np.int8)
    m = camera_to_model_px(uv, cam)
    back, cam2 = model_to_camera_px(m)
    np.testing.assert_allclose(back, uv, atol=1e-9)
    np.testing.assert_array_equal(cam2, cam)
    # known answer: the camera's centre column maps to the model's centre column
    np.testing.assert_allclose(camera_to_model_px(np.array([319.5, 0.0]), 0)[0], 63.5)


def test_keypoint_heatmap_peak_and_sigma():
    hm = keypoint_heatmaps(
        np.array([[20.0, 30.0], [5.0, 5.0]]), np.array([True, False]), shape=(112, 64), sigma_px=3.0
    )
    assert hm.shape == (2, 112, 64)
    assert hm[0, 30, 20] == pytest.approx(1.0)
    assert hm[0, 30, 23] == pytest.approx(np.exp(-0.5), rel=1e-6)  # one σ away
    assert np.all(hm[1] == 0)  # invisible → empty map


def test_connection_heatmap_is_1d_gaussian_of_segment_distance():
    uv = np.zeros((17, 2))
    uv[0] = (10, 20)
    uv[1] = (10, 60)  # pelvis → mid_spine: a vertical segment at u = 10
    vis = np.zeros(17, bool)
    vis[[0, 1]] = True
    cm = connection_heatmaps(uv, vis, shape=(112, 64), sigma_px=3.0)
    assert cm.shape == (16, 112, 64)
    assert cm[0, 40, 10] == pytest.approx(1.0)  # on the segment
    assert cm[0, 40, 13] == pytest.approx(np.exp(-0.5), rel=1e-6)  # 3 px beside it
    assert cm[0, 66, 10] == pytest.approx(np.exp(-0.5 * 4), rel=1e-6)  # 6 px past the end
    assert np.all(cm[1:] == 0)


def test_target_heatmaps_skip_connections_across_the_seam():
    uv = np.tile([[30.0, 100.0]], (17, 1))
    cam = np.zeros(17, np.int8)
    cam[1] = 1
    km, cm = target_heatmaps(uv, np.ones(17, bool), cam, model_size=(224, 128))
    assert km.shape == (17, 112, 64) and cm.shape == (16, 112, 64)
    assert np.all(cm[0] == 0)  # pelvis (posture) – mid_spine (gait): crosses the seam
    assert cm[8].max() > 0.99


def test_soft_argmax_recovers_subpixel_gaussian_centre():
    # logits = log of a Gaussian: the softmax is that Gaussian, whose mean over the grid is
    # its centre (to ~exp(-2π²σ²) for a well-sampled Gaussian).
    vv, uu = np.mgrid[0:112, 0:64]
    logits = -((uu - 12.3) ** 2 + (vv - 40.7) ** 2) / (2 * 2.0**2)
    uv, conf = kpm.soft_argmax(logits[None])
    np.testing.assert_allclose(uv[0], [12.3, 40.7], atol=1e-6)
    assert conf[0] == pytest.approx(1 / (1 + np.exp(-logits.max())))
    uniform, c0 = kpm.soft_argmax(np.zeros((1, 5, 4)))
    np.testing.assert_allclose(uniform[0], [1.5, 2.0])  # centre of a flat map
    assert c0[0] == pytest.approx(0.5)


def test_sample_depth_median_of_valid_pixels_and_missing_flag():
    post = np.zeros((1, 480, 640), np.uint16)
    gait = np.zeros((1, 480, 640), np.uint16)
    post[0, 98:103, 198:203] = 1000
    post[0, 100, 200] = 0  # a dead pixel at the keypoint itself
    post[0, 99, 199] = 9000  # an outlier in the window
    gait[0, 300, 400] = 2500
    uv = np.array([[[200.0, 100.0], [400.0, 300.0], [50.0, 50.0], [-10.0, 5.0]]])
    cam = np.array([[0, 1, 1, 0]])
    d, missing = kpm.sample_depth((post, gait), uv, cam, window_px=5)
    np.testing.assert_allclose(d[0, :2], [1.0, 2.5])
    assert missing.tolist() == [[False, False, True, True]]
    assert np.isnan(d[0, 2:]).all()


def test_normalize_2d_keeps_aspect_ratio():
    uv = np.array([[0.0, 0.0], [640.0, 480.0], [320.0, 240.0]])
    n = kpm.normalize_2d(uv, np.array([0, 1, 1]))
    np.testing.assert_allclose(n, [[-1, -1.5], [1, 1.5], [0, 0.75]])


def test_lifter_features_layout_and_backprojection():
    rig = default_rig()
    pts_post = np.array([[0.1, -0.2, 0.9]])
    uv = rig.posture.intrinsics.project(pts_post)
    uvk = np.zeros((1, 17, 2))
    uvk[0, :] = uv[0]
    cam = np.zeros((1, 17), np.int8)
    depth = np.full((1, 17), 0.9)
    depth[0, 5] = np.nan
    f = kpm.lifter_features(uvk, cam, depth, rig).reshape(1, 17, len(kpm.LIFTER_FEATURES))
    np.testing.assert_allclose(f[0, 0, 4:7], pts_post[0], atol=1e-5)
    assert f[0, 0, 2] == pytest.approx(0.09) and f[0, 0, 3] == 0
    assert f[0, 5, 3] == 1 and np.all(f[0, 5, 4:7] == 0) and f[0, 5, 2] == 0


def test_projection_raw_maps_gait_points_into_posture_frame():
    rig = default_rig()
    p_walker = np.array([[-0.5, 0.05, 0.3], [-0.55, -0.1, 1.2]])  # a shin and a chest point
    p_post = rig.posture.from_walker(p_walker)
    p_gait = rig.gait.from_walker(p_walker)
    uv = np.stack(
        [rig.gait.intrinsics.project(p_gait[0]), rig.posture.intrinsics.project(p_post[1])]
    )[None]
    depth = np.array([[p_gait[0, 2], p_post[1, 2]]])
    out = projection_raw(uv, np.array([[1, 0]]), depth, rig)
    np.testing.assert_allclose(out[0], p_post, atol=1e-9)
    nan = projection_raw(uv, np.array([[1, 0]]), np.array([[np.nan, 1.0]]), rig)
    assert np.isnan(nan[0, 0]).all()


def test_mpjpe_2d_and_pck_2d_known_answers():
    gt = np.zeros((2, 17, 2))
    pred = gt.copy()
    pred[0, :, 0] = 3.0  # 3 px
    pred[1, :, :] = [8.0, 6.0]  # 10 px
    assert metrics.mpjpe_2d(pred, gt) == pytest.approx(6.5)
    assert metrics.pck_2d(pred, gt, threshold_px=6) == pytest.approx(50.0)
    mask = np.zeros((2, 17), bool)
    mask[0] = True
    assert metrics.mpjpe_2d(pred, gt, mask=mask) == pytest.approx(3.0)


def test_mpjpe_root_alignment_and_absolute():
    rng = np.random.default_rng(4)
    gt = rng.normal(size=(3, 17, 3))
    pred = gt + np.array([0.1, -0.2, 0.05])  # a pure shift
    assert metrics.mpjpe(pred, gt) == pytest.approx(0.0, abs=1e-12)
    assert metrics.a_mpjpe(pred, gt) == pytest.approx(np.sqrt(0.01 + 0.04 + 0.0025))
    assert metrics.pck_3d(pred, gt) == pytest.approx(100.0)
    assert metrics.pck_3d(pred, gt, align="none") == pytest.approx(0.0)


def test_pa_mpjpe_removes_similarity_and_leaves_known_residual():
    rng = np.random.default_rng(5)
    gt = rng.normal(size=(1, 17, 3))
    angle = 0.7
    r = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    pred = 1.7 * gt @ r.T + np.array([1.0, 2.0, 3.0])
    assert metrics.pa_mpjpe(pred, gt) == pytest.approx(0.0, abs=1e-9)
    # known answer: a shape difference orthogonal to every similarity cannot be removed.
    # Symmetric square in the xy plane vs the same with ±d along z on alternating corners.
    sq = np.array([[1, 1, 0], [-1, 1, 0], [-1, -1, 0], [1, -1, 0]], float)
    d = 0.1
    bent = sq + np.array([[0, 0, d], [0, 0, -d], [0, 0, d], [0, 0, -d]])
    # By symmetry R = I, t = 0 and s = 1 / (1 + d²/2), so every corner ends
    # d / sqrt(1 + d²/2) away from the square.
    aligned = metrics.procrustes_align(bent[None], sq[None])
    np.testing.assert_allclose(aligned[0], bent / (1 + d**2 / 2), atol=1e-9)
    err = metrics.keypoint_errors_3d(bent[None], sq[None], align="procrustes")
    np.testing.assert_allclose(err, d / np.sqrt(1 + d**2 / 2), atol=1e-9)


def test_missing_predictions_count_as_wrong_in_pck():
    gt = np.zeros((1, 17, 3))
    pred = gt.copy()
    pred[0, 3] = np.nan
    err = metrics.keypoint_errors_3d(pred, gt, align="none")
    assert metrics.pck_3d(pred, gt, align="none") == pytest.approx(100 * 16 / 17)
    assert metrics.coverage(err) == pytest.approx(100 * 16 / 17)
    assert metrics.a_mpjpe(pred, gt) == 0.0
    with pytest.raises(InputError, match="shape"):
        metrics.mpjpe(pred[:, :5], gt)


def test_an_ankle_at_the_gait_images_top_edge_is_not_taken_as_seen():
    from gaitlab.analyze.pipeline import _mark_unseen
    from gaitlab.pose.stream import PoseTrack
    from gaitlab.skeleton import KEYPOINT_INDEX, N_KEYPOINTS, UNSEEN_CONF

    la, ra, lk = KEYPOINT_INDEX["l_ankle"], KEYPOINT_INDEX["r_ankle"], KEYPOINT_INDEX["l_knee"]
    uv = np.full((4, N_POSE_KEYPOINTS, 2), 300.0)
    cam = np.ones((4, N_POSE_KEYPOINTS), dtype=np.int8)
    uv[0, la, 1] = 8.0  # beyond the edge, marked on its first rows
    uv[1, la, 1] = kpm.TOP_EDGE_BAND_PX + 1.0  # in view
    uv[2, la, 1], cam[2, la] = 8.0, 0  # the posture camera's: not its business
    uv[3, [lk, ra], 1] = 8.0  # a knee at the edge is the shank's; a missing ankle stays missing
    edge = kpm.at_the_top_edge(uv, cam)
    assert edge[0, la] and edge.sum() == 2 and edge[3, ra]
    kp = np.zeros((4, N_KEYPOINTS, 3))
    kp[3, ra] = np.nan
    track = PoseTrack(time_ns=np.arange(4), keypoints_walker_m=kp,
                      conf=np.full((4, N_KEYPOINTS), 0.9),
                      uv_px=np.concatenate([uv, np.zeros((4, 2, 2))], axis=1),
                      camera_index=np.concatenate([cam, np.full((4, 2), -1, np.int8)], axis=1))
    conf = _mark_unseen(track)
    assert conf[0, la] == UNSEEN_CONF and (conf[np.arange(4) != 0] == 0.9).all()
    assert (np.delete(conf[0], la) == 0.9).all()
    with pytest.raises(InputError, match="at_the_top_edge"):
        kpm.at_the_top_edge(uv[:, :5], cam)


def test_n_keypoints_matches_skeleton():
    assert len(kpm.LIFTER_FEATURES) * N_POSE_KEYPOINTS == 119


def test_runtime_does_not_import_torch():
    import subprocess
    import sys

    code = (
        "import sys, gaitlab.pose, gaitlab.pose.onnx, gaitlab.pose.metrics, "
        "gaitlab.train.evaluate; print('torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
