"""Smart Walker Database trial folders: written here in the documented layout, read back."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from gaitlab.bags.calibration_files import SWDB_POSTURE_MOUNT, load_calibration
from gaitlab.bags.swdb import (
    XSENS_SEGMENTS,
    SwdbTrial,
    is_swdb_trial,
    write_swdb_trial,
)
from gaitlab.calibration import camera_mount, default_rig
from gaitlab.errors import CalibrationError, DatasetError
from gaitlab.skeleton import KEYPOINT_INDEX

SEC = 1589712345


def depth(i: int, cam: int) -> np.ndarray:
    rng = np.random.default_rng(10 * i + cam)
    img = rng.integers(300, 8000, (24, 32)).astype(np.uint16)
    img[0, :5] = 0
    return img


def hand_built(root: Path) -> Path:
    """Three frames, ';'-separated skeleton with an index column, 4×4 intrinsics: by hand."""
    part = root / "raw_data" / "participant03"
    trial = part / "participant03_left_0.3" / "participant03_left_0.3_corridor2"
    for cam in ("gait", "posture"):
        (trial / f"{cam}_depth_registered").mkdir(parents=True)
    for i in range(3):
        frac = f"{i * 33333:06d}"
        cv2.imwrite(
            str(trial / "posture_depth_registered" / f"posture_depth_{i + 10}_{SEC}_{frac}.png"),
            depth(i, 0),
        )
        cv2.imwrite(
            str(trial / "gait_depth_registered" / f"gait_depth_{i + 20}_{SEC}_{frac}.png"),
            depth(i, 1),
        )
    (part / "participant03_intrinsic_calibration.json").write_text(
        json.dumps(
            {
                "posture_camera": [
                    [514.283, 0, 315.242, 0],
                    [0, 514.283, 245.109, 0],
                    [0, 0, 1, 0],
                    [0, 0, 0, 1],
                ],
                "gait_camera": [
                    [519.429, 0, 313.237, 0],
                    [0, 519.429, 239.934, 0],
                    [0, 0, 1, 0],
                    [0, 0, 0, 1],
                ],
            }
        )
    )
    gait_to_posture = np.eye(4)
    c, s = np.cos(np.radians(50)), np.sin(np.radians(50))
    gait_to_posture[1:3, 1:3] = [[c, -s], [s, c]]
    gait_to_posture[:3, 3] = [0.0, 0.58, 0.02]
    (part / "participant03_extrinsic_calibration.json").write_text(
        json.dumps(
            {
                "CamGaitToPostureTransform": gait_to_posture.tolist(),
                "CamPostureToLeftHandleTranslation": [0.2, -0.2, 0.3],
                "CamPostureToRightHandleTranslation": [-0.2, -0.2, 0.3],
                "PropOrientation": [0, 0, 0],
            }
        )
    )
    proc = root / "processed_data" / "participant03" / "participant03_left_0.3" / trial.name
    proc.mkdir(parents=True)
    (proc / "synchronized_data_idx.csv").write_text(
        "depth_posture_idx,depth_gait_idx,xsense_idx\n10,20,0\n11,21,2\n12,22,4\n"
    )
    header = ";" + ";".join(f"{seg}_{a}" for seg in XSENS_SEGMENTS for a in "xyz")
    rows = [header]
    for r in range(3):
        vals = [100 * k + 10 * j + r for k in range(len(XSENS_SEGMENTS)) for j in range(3)]
        rows.append(f"{r};" + ";".join(f"{v / 1000:.3f}" for v in vals))
    (proc / "aligned_skeleton_3d.csv").write_text("\n".join(rows) + "\n")
    return trial


def test_hand_built_trial(tmp_path: Path) -> None:
    raw = hand_built(tmp_path)
    assert is_swdb_trial(raw)
    proc = tmp_path / "processed_data" / "participant03" / "participant03_left_0.3" / raw.name
    assert is_swdb_trial(proc) and not is_swdb_trial(tmp_path)
    for path in (raw, proc):
        trial = SwdbTrial(path)
        assert trial.path == raw.resolve() or trial.path == raw
        assert len(trial) == 3 and trial.participant == "participant03"
        got = list(trial.frame_sets())
        assert [fs.index for fs in got] == [0, 1, 2]
        for i, fs in enumerate(got):
            assert fs.posture_color is None and fs.gait_color is None
            np.testing.assert_array_equal(fs.posture_depth, depth(i, 0))
            np.testing.assert_array_equal(fs.gait_depth, depth(i, 1))
            assert fs.time_ns == SEC * 10**9 + i * 33_333_000
    rig = trial.rig
    assert rig.gait.intrinsics.fx == 519.429 and rig.posture.intrinsics.cy == 245.109
    assert (rig.gait.intrinsics.width, rig.gait.intrinsics.height) == (640, 480)
    np.testing.assert_allclose(rig.posture.walker_from_camera, camera_mount(**SWDB_POSTURE_MOUNT))
    gait_to_posture = json.loads(
        (raw.parents[1] / "participant03_extrinsic_calibration.json").read_text()
    )["CamGaitToPostureTransform"]
    np.testing.assert_allclose(rig.posture_from_gait, gait_to_posture, atol=1e-12)
    kp = trial.skeleton_3d()
    assert kp is not None and kp.shape == (3, 17, 3)
    t12 = XSENS_SEGMENTS.index("t12")
    np.testing.assert_allclose(
        kp[2, KEYPOINT_INDEX["mid_spine"]],
        [0.1 * t12 + 0.002, 0.1 * t12 + 0.012, 0.1 * t12 + 0.022],
    )
    arm = XSENS_SEGMENTS.index("left_upper_arm")
    assert kp[0, KEYPOINT_INDEX["l_shoulder"], 0] == pytest.approx(0.1 * arm)
    foot = XSENS_SEGMENTS.index("right_foot")
    assert kp[1, KEYPOINT_INDEX["r_ankle"], 1] == pytest.approx(0.1 * foot + 0.011)
    table = trial.skeleton_table(frame="walker")
    assert table is not None
    np.testing.assert_allclose(table["time_s"], [0, 0.033333, 0.066666])
    np.testing.assert_allclose(
        table[["neck_x", "neck_y", "neck_z"]].to_numpy(),
        rig.posture.to_walker(kp[:, KEYPOINT_INDEX["neck"]]),
    )
    assert trial.projection_error_px() is None  # no 2D file in this folder
    assert trial.describe()["frame_sets"] == 3


def test_written_trial_round_trip(tmp_path: Path) -> None:
    rig = default_rig()
    n = 6
    t = SEC * 10**9 + np.arange(n) * 33_333_333
    rng = np.random.default_rng(0)
    kp = np.stack([rng.uniform(-0.3, 0.3, (17, 3)) + np.array([0, 0, 1.2]) for _ in range(n)])
    raw = write_swdb_trial(
        tmp_path,
        participant="participant07",
        rig=rig,
        time_ns=t,
        posture_depth_mm=[depth(i, 0) for i in range(n)],
        gait_depth_mm=[depth(i, 1) for i in range(n)],
        skeleton_posture_m=kp,
        gait_offset_ns=4_000_000,
    )
    trial = SwdbTrial(raw)
    got = list(trial.frame_sets(threads=2))
    assert [fs.index for fs in got] == list(range(n))
    np.testing.assert_array_equal(got[5].gait_depth, depth(5, 1))
    assert got[5].stamps["gait_depth"] - got[5].stamps["posture_depth"] == 4_000_000
    np.testing.assert_allclose(trial.skeleton_3d(), kp)
    assert trial.projection_error_px() == pytest.approx(0.0, abs=1e-9)
    uv = trial.skeleton_2d("gait_camera")
    assert uv is not None and uv.shape == (n, 17, 2)
    # The Rig from the written JSON files equals the one written (posture mount as documented).
    back = load_calibration(raw.parents[1])
    np.testing.assert_allclose(back.posture_from_gait, rig.posture_from_gait, atol=1e-12)
    # Without the synchronisation table the two streams are paired by their stamps.
    (
        tmp_path
        / "processed_data"
        / "participant07"
        / "participant07_straight_0.5"
        / raw.name
        / "synchronized_data_idx.csv"
    ).unlink()
    trial = SwdbTrial(raw)
    assert list(trial.sync["depth_gait_idx"]) == list(range(n))
    assert trial.skeleton_3d() is not None  # same rows, still usable


def test_strict_about_the_layout(tmp_path: Path) -> None:
    raw = hand_built(tmp_path)
    proc = tmp_path / "processed_data" / "participant03" / "participant03_left_0.3" / raw.name
    with pytest.raises(DatasetError, match="is not a Smart Walker Database trial: expected"):
        SwdbTrial(tmp_path)
    with pytest.raises(DatasetError, match="is not a folder"):
        SwdbTrial(tmp_path / "nothing")
    # A column of the sync table names a frame that has no PNG.
    sync = proc / "synchronized_data_idx.csv"
    good = sync.read_text()
    sync.write_text(good.replace("12,22,4", "12,99,4"))
    with pytest.raises(DatasetError, match=r"depth_gait_idx names frame\(s\) 99 that have no PNG"):
        SwdbTrial(raw)
    sync.write_text("posture,gait\n10,20\n")
    with pytest.raises(DatasetError, match="lacks column"):
        SwdbTrial(raw)
    sync.write_text(good)
    # A skeleton with a missing segment, or the wrong number of rows.
    sk = proc / "aligned_skeleton_3d.csv"
    text = sk.read_text()
    sk.write_text(text.replace("t12_x", "t12_q"))
    with pytest.raises(DatasetError, match=r"lacks column.*t12_x"):
        SwdbTrial(raw).skeleton_3d()
    sk.write_text("\n".join(text.splitlines()[:-1]) + "\n")
    with pytest.raises(DatasetError, match="has 2 rows, expected one per row"):
        SwdbTrial(raw).skeleton_3d()
    sk.write_text(text)
    # Depth that is not 16-bit, and a stray PNG name.
    folder = raw / "gait_depth_registered"
    first = sorted(folder.iterdir())[0]
    cv2.imwrite(str(first), np.zeros((24, 32), np.uint8))
    with pytest.raises(DatasetError, match="expected a 16-bit single-channel PNG"):
        list(SwdbTrial(raw).frame_sets())
    (folder / "frame_1.png").write_bytes(b"")
    with pytest.raises(DatasetError, match=r"not like gait_depth_<frame>_<sec>_<frac>\.png"):
        SwdbTrial(raw)
    (folder / "frame_1.png").unlink()
    # No calibration beside the trial.
    for f in raw.parents[1].glob("*_calibration.json"):
        f.unlink()
    with pytest.raises(
        CalibrationError, match=r"no calibration for participant03_left_0\.3_corridor2"
    ):
        SwdbTrial(raw)
    shutil.rmtree(raw / "posture_depth_registered")
    with pytest.raises(DatasetError, match="lacks the folder posture_depth_registered"):
        SwdbTrial(raw, calibration=[])
