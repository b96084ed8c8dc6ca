"""Session caches from a Smart Walker Database trial (a small folder written in its layout)."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.bags.swdb import write_swdb_trial
from gaitlab.calibration import default_rig
from gaitlab.cli import main
from gaitlab.errors import DatasetError
from gaitlab.train.dataset import build_session_cache, load_session_cache


@pytest.fixture
def trial(tmp_path):
    rig = default_rig()
    n = 9  # 30 Hz → 3 frame sets at 10 Hz
    time_ns = 1_600_000_000_000_000_000 + np.arange(n, dtype=np.int64) * 33_333_333
    rng = np.random.default_rng(0)
    base = rng.normal(0, 0.05, (17, 3))
    base[:9, 1] += np.linspace(-0.3, 0.2, 9)  # upper body: in the posture camera's view
    base[:9, 2] += 0.7
    walker_legs = np.array([-0.55, 0.0, 0.25]) + rng.normal(0, 0.05, (8, 3))
    base[9:] = rig.posture.from_walker(walker_legs)  # legs: low, in the gait camera's view
    skeleton = base[None] + 0.01 * np.arange(n)[:, None, None]
    depth = [np.full((480, 640), 800 + 10 * i, np.uint16) for i in range(n)]
    folder = write_swdb_trial(
        tmp_path / "db",
        rig=rig,
        time_ns=time_ns,
        posture_depth_mm=depth,
        gait_depth_mm=depth,
        skeleton_posture_m=skeleton,
    )
    return folder, rig, skeleton


def test_swdb_trial_becomes_a_depth_only_session_cache(trial, tmp_path):
    folder, rig, skeleton = trial
    out = build_session_cache(folder, tmp_path / "cache" / "t", rate_hz=10.0)
    c = load_session_cache(out)
    assert c.n_frames == 3 and c.info["kind"] == "smart_walker_database"
    assert np.all(c["inputs.npy"][:, 0] == 0)  # no colour in the database
    np.testing.assert_allclose(c["inputs.npy"][0, 1, 0, 0], 0.08, atol=1e-3)  # 800 mm / 10 m
    np.testing.assert_allclose(c["keypoints_posture_m.npy"], skeleton[[0, 3, 6]], atol=1e-5)
    vis, cam, uv = c["visible.npy"], c["camera_index.npy"], c["keypoints_2d_px.npy"]
    assert vis[:, 2].all() and (cam[:, 2] == 0).all()  # the neck, in the posture image
    assert vis[:, 16].all() and (cam[:, 16] == 1).all()  # a toe, in the gait image
    expect = rig.posture.intrinsics.project(skeleton[0, 2])
    np.testing.assert_allclose(uv[0, 2], expect, atol=0.05)


def test_swdb_trial_without_skeleton_is_refused(trial, tmp_path):
    folder, _, _ = trial
    processed = str(folder).replace("raw_data", "processed_data")
    import pathlib

    (pathlib.Path(processed) / "aligned_skeleton_3d.csv").unlink()
    with pytest.raises(DatasetError) as info:
        build_session_cache(folder, tmp_path / "c")
    assert "aligned_skeleton_3d.csv" in str(info.value) and "\n" not in str(info.value)
    code = main(["dataset", "build", str(folder), "--out", str(tmp_path / "o")])
    assert code == 2
